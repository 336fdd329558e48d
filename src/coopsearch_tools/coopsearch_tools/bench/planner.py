"""``coopsearch bench planner``: time per planning decision.

Measures, in one run on this machine:

* the vectorised planner against horizon ``T = 3 .. 8`` (one agent, no cooperation);
* the recursive reference at the horizons where it is affordable (``--ref-max-horizon``,
  default 5: its cost grows as ``3**T`` Python calls, about 0.15 ms per tree node here), and
  whether the two take the same decision on every timed state (``agrees_with_recursive``; the
  command exits 1 if not);
* each cooperation mode against the number of agents: the discount factor alone and the whole
  decision (discount + plan); ``full`` expands the joint tree (``3**(n T)`` leaves) and is
  run only where ``n * T <= --full-max-levels``.

Every figure is the median of repeated timings (:func:`coopsearch_tools.bench.timing.median_time`,
at least ``--min-repeats`` calls and ``--min-time`` seconds) over a fixed set of seeded random
agent states (scenario of thesis section 3.4.2.2: 20 x 20 grid, 16 headings,
speed 1 cell/step, 2 x 2 footprint, four 5 x 5 target regions plus the virtual target,
miss-posterior after-look with g = 0.9, e = 0.1).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import platform
import sys

import numpy as np

from coopsearch_agent.core.search import cooperation as coop
from coopsearch_agent.core.search import planner as plan
from coopsearch_agent.core.search.kernel import learn_transition_kernel
from coopsearch_agent.core.search.motion import MotionModel
from coopsearch_tools.argtypes import non_negative_int, positive_float, positive_int
from coopsearch_tools.bench.timing import median_time, write_results

#: Goals on the project's 2-core machine (ms per decision, speed-up factor).
GOAL_T5_MS = 2.0
GOAL_T8_MS = 50.0
GOAL_SPEEDUP_T5 = 100.0
GOAL_GEOMETRIC_MS = 1.0
#: Largest difference of expected gain [map probability] at which the vectorised and the
#: recursive planner count as agreeing: they sum the same terms in another order.
AGREE_ATOL = 1e-9


def _horizon(text: str) -> int:
    value = positive_int(text)
    if value > plan.MAX_HORIZON:
        raise argparse.ArgumentTypeError(f'horizon must be <= {plan.MAX_HORIZON}, got {value}')
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--json', type=pathlib.Path, default=None, help='write results here')
    parser.add_argument('--min-horizon', type=_horizon, default=3)
    parser.add_argument('--max-horizon', type=_horizon, default=8)
    parser.add_argument(
        '--ref-max-horizon',
        type=_horizon,
        default=5,
        help='largest horizon at which the recursive reference is timed',
    )
    parser.add_argument(
        '--coop-horizon', type=_horizon, default=5, help='horizon of the cooperation-mode table'
    )
    parser.add_argument(
        '--agents',
        type=positive_int,
        nargs='+',
        default=[2, 3, 4],
        help='team sizes of the cooperation-mode table',
    )
    parser.add_argument(
        '--full-max-levels',
        type=positive_int,
        default=10,
        help="run 'full' only where n_agents * T <= this",
    )
    parser.add_argument(
        '--min-time',
        type=positive_float,
        default=0.3,
        help='minimum time spent per measurement [s]',
    )
    parser.add_argument('--min-repeats', type=positive_int, default=7)
    parser.add_argument('--seed', type=non_negative_int, default=0)


def _scenario(rng: np.random.Generator):
    model = MotionModel(20, 20, 1.0, 16, 1, 2)
    maps = np.zeros((5, 20, 20))
    for i in range(4):  # four 5 x 5 regions, uniform prior
        r, c = rng.integers(0, 16, 2)
        maps[i, r : r + 5, c : c + 5] = 1.0 / 25.0
    maps[4] = 1.0 / 400.0  # the virtual target
    return model, maps


def _states(rng, model, n):
    return np.column_stack(
        [
            rng.uniform(3, model.width - 3, n),
            rng.uniform(3, model.height - 3, n),
            rng.integers(0, model.n_headings, n),
        ]
    )


def _median_ms(fn, cases, min_time, min_repeats, max_repeats=100000):
    """Median [ms] and count of repeated timings of ``fn(case)``, cycling through ``cases``."""
    timing = median_time(
        fn,
        [(case,) for case in cases],
        min_time_s=min_time,
        min_repeats=min_repeats,
        max_repeats=max_repeats,
    )
    return timing.median_ms, timing.repeats


def _agree(a: plan.Plan, b: plan.Plan) -> bool:
    """The same decision: same path (index and turns), same gain to :data:`AGREE_ATOL`."""
    return (
        a.path_index == b.path_index
        and a.turns == b.turns
        and a.n_feasible_steps == b.n_feasible_steps
        and abs(a.expected_gain - b.expected_gain) <= AGREE_ATOL
    )


def run(args) -> dict:
    if args.min_horizon > args.max_horizon:
        raise ValueError(
            f'--min-horizon: must be <= --max-horizon = {args.max_horizon}, got {args.min_horizon}'
        )
    rng = np.random.default_rng(args.seed)
    model, maps = _scenario(rng)
    al = plan.miss_posterior_after_look(0.9, 0.1)
    cases = [tuple(s) for s in _states(rng, model, 16)]
    results = {'horizon': [], 'coop': []}

    for horizon in range(args.min_horizon, args.max_horizon + 1):
        vec_ms, n_vec = _median_ms(
            lambda s: plan.plan_vectorised(model, s, maps, horizon, after_look=al),
            cases,
            args.min_time,
            args.min_repeats,
        )
        row = {
            'T': horizon,
            'n_paths': 3**horizon,
            'vectorised_ms': vec_ms,
            'vectorised_repeats': n_vec,
            'recursive_ms': None,
            'speedup': None,
            'agrees_with_recursive': None,
        }
        if horizon <= args.ref_max_horizon:
            ref_ms, n_ref = _median_ms(
                lambda s: plan.plan_recursive(model, s, maps, horizon, after_look=al),
                cases,
                args.min_time,
                3,
                max_repeats=max(3, args.min_repeats),
            )
            # outside the timed calls: the two planners decide alike on every case
            agree = all(
                _agree(
                    plan.plan_vectorised(model, s, maps, horizon, after_look=al),
                    plan.plan_recursive(model, s, maps, horizon, after_look=al),
                )
                for s in cases
            )
            row.update(
                recursive_ms=ref_ms,
                recursive_repeats=n_ref,
                speedup=ref_ms / vec_ms,
                agrees_with_recursive=agree,
            )
        results['horizon'].append(row)

    kernel = learn_transition_kernel(model, np.random.default_rng(args.seed), n_samples=2000)
    horizon = args.coop_horizon
    for n_agents in args.agents:
        teams = [_states(rng, model, n_agents) for _ in range(8)]
        intents = [
            [
                plan.plan_vectorised(model, tuple(m), maps, horizon, after_look=al).positions
                for m in team[1:]
            ]
            for team in teams
        ]
        cases_t = list(range(len(teams)))
        discounts = {
            'none': None,
            'geometric': lambda k: coop.geometric_discount(model, teams[k][1:], horizon),
            'probabilistic': lambda k: coop.probabilistic_discount(
                model, kernel, teams[k][1:], horizon
            ),
            'intent': lambda k: coop.intent_discount(model, teams[k][1:], intents[k], horizon),
            'full': None,
        }
        for mode in coop.MODES:
            row = {
                'mode': mode,
                'n_agents': n_agents,
                'T': horizon,
                'discount_ms': None,
                'decision_ms': None,
            }
            if mode == 'full' and n_agents * horizon > args.full_max_levels:
                row['skipped'] = f'n_agents * T = {n_agents * horizon} > {args.full_max_levels}'
                results['coop'].append(row)
                continue
            if discounts[mode] is not None:
                row['discount_ms'], _ = _median_ms(
                    discounts[mode], cases_t, args.min_time, args.min_repeats
                )
            params = coop.CoopParams(mode=mode)

            def decide(k, params=params):
                team = teams[k]
                return coop.plan_cooperative(
                    model,
                    tuple(team[0]),
                    maps,
                    horizon,
                    after_look=al,
                    params=params,
                    teammates=team[1:],
                    plans=intents[k],
                    kernel=kernel,
                )

            row['decision_ms'], _ = _median_ms(
                decide, cases_t, args.min_time, args.min_repeats if mode != 'full' else 3
            )
            results['coop'].append(row)
        # 'full' at the largest affordable horizon for this team size, for scale.
        t_full = min(args.full_max_levels // n_agents, plan.MAX_HORIZON)
        if t_full >= 1 and t_full != horizon:
            params = coop.CoopParams(mode='full')
            ms, _ = _median_ms(
                lambda k: coop.plan_cooperative(
                    model,
                    tuple(teams[k][0]),
                    maps,
                    t_full,
                    after_look=al,
                    params=params,
                    teammates=teams[k][1:],
                ),
                cases_t,
                args.min_time,
                3,
            )
            results['coop'].append(
                {
                    'mode': 'full',
                    'n_agents': n_agents,
                    'T': t_full,
                    'discount_ms': None,
                    'decision_ms': ms,
                }
            )

    by_t = {r['T']: r for r in results['horizon']}
    geo = [r['discount_ms'] for r in results['coop'] if r['mode'] == 'geometric']
    results['goals'] = {
        'T5_ms<=2': None if 5 not in by_t else by_t[5]['vectorised_ms'] <= GOAL_T5_MS,
        'T8_ms<=50': None if 8 not in by_t else by_t[8]['vectorised_ms'] <= GOAL_T8_MS,
        'speedup_T5>=100': None
        if 5 not in by_t or by_t[5]['speedup'] is None
        else by_t[5]['speedup'] >= GOAL_SPEEDUP_T5,
        'geometric_ms<1': None if not geo else max(geo) < GOAL_GEOMETRIC_MS,
    }
    results['machine'] = {
        'python': platform.python_version(),
        'numpy': np.__version__,
        'cpus': os.cpu_count(),
        'platform': platform.platform(),
    }
    results['scenario'] = (
        '20x20 grid, 16 headings, speed 1, footprint 2, 4 target regions + '
        'virtual target, miss-posterior after-look; median of perf_counter '
        'timings over 16 (or 8 teams of) seeded random states'
    )
    return results


def _fmt(v, spec='.3f'):
    return '-' if v is None else format(v, spec)


def format_tables(results: dict) -> str:
    lines = [
        'Planner, one agent, no cooperation (ms per decision, median)',
        '',
        '| T | paths | vectorised [ms] | recursive [ms] | speed-up | same decisions |',
        '|---|------:|----------------:|---------------:|---------:|---|',
    ]
    agree_text = {None: '-', True: 'yes', False: 'NO'}
    for r in results['horizon']:
        lines.append(
            f"| {r['T']} | {r['n_paths']} | {_fmt(r['vectorised_ms'])} | "
            f"{_fmt(r['recursive_ms'], '.1f')} | {_fmt(r['speedup'], '.0f')} | "
            f"{agree_text[r['agrees_with_recursive']]} |"
        )
    lines += [
        '',
        'Cooperation modes (ms, median)',
        '',
        '| mode | agents | T | discount [ms] | decision [ms] |',
        '|------|-------:|--:|--------------:|--------------:|',
    ]
    for r in results['coop']:
        dec = r.get('skipped') or _fmt(r['decision_ms'])
        lines.append(
            f"| {r['mode']} | {r['n_agents']} | {r['T']} | {_fmt(r['discount_ms'])} | {dec} |"
        )
    lines += ['', 'Goals: ' + ', '.join(f'{k}: {v}' for k, v in results['goals'].items())]
    return '\n'.join(lines)


def main(args) -> int:
    try:
        results = run(args)
    except ValueError as exc:
        print(f'coopsearch bench planner: {exc}', file=sys.stderr)
        return 2
    print(format_tables(results))
    write_results(args.json, results, indent=2)
    if any(r['agrees_with_recursive'] is False for r in results['horizon']):
        print(
            'coopsearch bench planner: the vectorised and the recursive planner disagree',
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == '__main__':
    p = argparse.ArgumentParser(prog='coopsearch bench planner')
    add_arguments(p)
    sys.exit(main(p.parse_args()))
