"""``coopsearch bench planner``: time per planning decision.

Measures, in one run on this machine:

* the production planner, the compiled kernel (:func:`plan.plan_kernel`), against horizon
  ``T = 3 .. 10`` (one agent, no cooperation), beside the vectorised numpy planner (up to
  ``--numpy-max-horizon``) and the recursive reference (up to ``--ref-max-horizon``, default
  5: its cost grows as ``3**T`` Python calls); whether the kernel takes the same decision as
  each on every timed state, to the last bit of the value (``agrees_with_*``; the command
  exits 1 if not);
* the work a decision cannot avoid: the cells it reads (one per swept cell of every edge
  walked), and ``limit_ms``, what reading them costs at the rate of a compiled loop that does
  nothing but read and count cells (:func:`_read_rate`), measured here in the same run;
* the exact joint tree (``joint``) of 2 and 3 agents, kernel beside the numpy engine;
* each cooperation mode against the number of agents: the discount factor alone and the whole
  decision (discount + plan); ``full`` is the central plan (member by member), ``joint`` the
  exact joint tree, run only where ``n * T <= --full-max-levels``;
* the first-call cost: compiling the kernel in a fresh process with an empty numba cache, and
  loading it from the cache (what every later process pays), outside every timed decision.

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
import subprocess
import sys
import tempfile

import numba
import numpy as np

from coopsearch_agent.core.search import cooperation as coop
from coopsearch_agent.core.search import planner as plan
from coopsearch_agent.core.search import tree_kernel
from coopsearch_agent.core.search.kernel import learn_transition_kernel
from coopsearch_agent.core.search.motion import MotionModel
from coopsearch_tools.argtypes import non_negative_int, positive_float, positive_int
from coopsearch_tools.bench.timing import median_time, write_results

#: Goals on the project's 2-core machine (ms per decision, speed-up factor).
GOAL_T5_MS = 0.25
GOAL_T8_MS = 3.0
GOAL_SPEEDUP_T5 = 100.0
GOAL_JOINT_3X4_MS = 1000.0
#: The central ('full') plan of 3 agents at T = 5 against a non-cooperative decision.
GOAL_CENTRAL_VS_NONE = 4.0
GOAL_GEOMETRIC_MS = 1.0


def _horizon(text: str) -> int:
    value = positive_int(text)
    if value > plan.MAX_HORIZON:
        raise argparse.ArgumentTypeError(f'horizon must be <= {plan.MAX_HORIZON}, got {value}')
    return value


def _joint_case(text: str) -> tuple:
    try:
        n, horizon = (int(v) for v in text.lower().split('x'))
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected AGENTSxT such as 3x4, got {text!r}') from None
    if n < 1 or horizon < 1 or n * horizon > plan.MAX_JOINT_LEVELS:
        raise argparse.ArgumentTypeError(
            f'AGENTSxT needs agents >= 1, T >= 1 and agents * T <= {plan.MAX_JOINT_LEVELS}, '
            f'got {text!r}'
        )
    return n, horizon


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--json', type=pathlib.Path, default=None, help='write results here')
    parser.add_argument('--min-horizon', type=_horizon, default=3)
    parser.add_argument('--max-horizon', type=_horizon, default=plan.MAX_HORIZON)
    parser.add_argument(
        '--numpy-max-horizon',
        type=_horizon,
        default=8,
        help='largest horizon at which the vectorised numpy planner is timed',
    )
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
        help="run 'joint' (the exact joint tree) only where n_agents * T <= this",
    )
    parser.add_argument(
        '--joint',
        type=_joint_case,
        nargs='*',
        default=[(2, 3), (2, 4), (2, 5), (3, 3), (3, 4)],
        help='joint trees to time, as AGENTSxT (kernel beside the numpy engine)',
    )
    parser.add_argument(
        '--joint-numpy-max-levels',
        type=positive_int,
        default=10,
        help='time the numpy joint engine only where n_agents * T <= this',
    )
    parser.add_argument(
        '--skip-first-call',
        action='store_true',
        help='do not measure the compilation in a fresh process (about 10 s)',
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
    """The same decision: same path (index and turns), same value to the last bit (the three
    planners sum the same terms in the same order) and the same predicted states."""
    return (
        a.path_index == b.path_index
        and a.turns == b.turns
        and a.n_feasible_steps == b.n_feasible_steps
        and a.expected_gain == b.expected_gain
        and a.positions.tobytes() == b.positions.tobytes()
    )


@numba.njit(cache=True)
def _read_loop(vr, counts, locs, repeats):  # pragma: no cover - compiled
    total = 0.0
    for _ in range(repeats):
        for k in range(locs.size):
            loc = locs[k]
            total += vr[counts[loc], loc]
            counts[loc] += 1
        for k in range(locs.size):
            counts[locs[k]] -= 1
    return total


def _read_rate(n_slots: int, rng: np.random.Generator, min_time: float) -> float:
    """Seconds per cell read of a compiled loop that only reads cells: a gather of a look
    count and of a value, an add, and the count's increment and decrement (what the kernel
    does per swept cell, without the geometry, the tree or the selection)."""
    vr = rng.random((8, n_slots))
    counts = np.zeros(n_slots, dtype=np.int64)
    locs = rng.integers(0, n_slots, 4096)
    _read_loop(vr, counts, locs, 1)  # compile (or load) outside the timing
    timing = median_time(
        lambda: _read_loop(vr, counts, locs, 64), [()], min_time_s=min_time, min_repeats=7,
        max_repeats=10000,
    )  # fmt: skip
    return timing.median_s / (64 * locs.size)


_PROBE = (
    'import time; t0 = time.perf_counter()\n'
    'from coopsearch_agent.core.search import tree_kernel as k\n'
    't1 = time.perf_counter(); k.warm_up()\n'
    'print(t1 - t0, k.first_call_s)\n'
)


def _first_call() -> dict:
    """The kernel's first-call cost in fresh processes: with an empty numba cache (it
    compiles) and then with that cache filled (it loads), and the import time."""
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, 'NUMBA_CACHE_DIR': cache}
        for key in ('compile_s', 'cached_s'):
            res = subprocess.run(
                [sys.executable, '-c', _PROBE], env=env, capture_output=True, text=True, check=True
            )
            import_s, out[key] = (float(v) for v in res.stdout.split())
    out['import_s'] = import_s
    return out


def run(args) -> dict:
    if args.min_horizon > args.max_horizon:
        raise ValueError(
            f'--min-horizon: must be <= --max-horizon = {args.max_horizon}, got {args.min_horizon}'
        )
    rng = np.random.default_rng(args.seed)
    model, maps = _scenario(rng)
    al = plan.miss_posterior_after_look(0.9, 0.1)
    cases = [tuple(s) for s in _states(rng, model, 16)]
    results = {'horizon': [], 'joint': [], 'coop': []}

    results['first_call'] = None if args.skip_first_call else _first_call()
    tree_kernel.warm_up()
    read_s = _read_rate(2048, np.random.default_rng(args.seed), args.min_time)
    results['read_ns_per_cell'] = 1e9 * read_s
    for horizon in range(args.min_horizon, args.max_horizon + 1):
        kernel_ms, n_kernel = _median_ms(
            lambda s: plan.plan_kernel(model, s, maps, horizon, after_look=al),
            cases,
            args.min_time,
            args.min_repeats,
        )
        reads = int(
            np.median(
                [plan.kernel_cell_reads(model, s, maps, horizon, after_look=al) for s in cases]
            )
        )
        row = {
            'T': horizon,
            'n_paths': 3**horizon,
            'kernel_ms': kernel_ms,
            'kernel_repeats': n_kernel,
            'cells_read': reads,
            'limit_ms': 1e3 * reads * read_s,
            'vectorised_ms': None,
            'recursive_ms': None,
            'speedup': None,
            'speedup_vs_vectorised': None,
            'agrees_with_vectorised': None,
            'agrees_with_recursive': None,
        }
        row['limit_ratio'] = kernel_ms / row['limit_ms']
        if horizon <= args.numpy_max_horizon:
            vec_ms, n_vec = _median_ms(
                lambda s: plan.plan_vectorised(model, s, maps, horizon, after_look=al),
                cases,
                args.min_time,
                min(3, args.min_repeats) if horizon > 7 else args.min_repeats,
            )
            agree = all(
                _agree(
                    plan.plan_kernel(model, s, maps, horizon, after_look=al),
                    plan.plan_vectorised(model, s, maps, horizon, after_look=al),
                )
                for s in cases
            )
            row.update(
                vectorised_ms=vec_ms,
                vectorised_repeats=n_vec,
                speedup_vs_vectorised=vec_ms / kernel_ms,
                agrees_with_vectorised=agree,
            )
        if horizon <= args.ref_max_horizon:
            ref_ms, n_ref = _median_ms(
                lambda s: plan.plan_recursive(model, s, maps, horizon, after_look=al),
                cases,
                args.min_time,
                3,
                max_repeats=max(3, args.min_repeats),
            )
            # outside the timed calls: the kernel and the reference decide alike on every case
            agree = all(
                _agree(
                    plan.plan_kernel(model, s, maps, horizon, after_look=al),
                    plan.plan_recursive(model, s, maps, horizon, after_look=al),
                )
                for s in cases
            )
            row.update(
                recursive_ms=ref_ms,
                recursive_repeats=n_ref,
                speedup=ref_ms / kernel_ms,
                agrees_with_recursive=agree,
            )
        results['horizon'].append(row)

    results['joint'] = []
    for n_agents, horizon in args.joint:
        teams = [_states(rng, model, n_agents) for _ in range(4)]
        row = {'n_agents': n_agents, 'T': horizon, 'n_paths': 3 ** (n_agents * horizon)}
        big = 3 ** (n_agents * horizon) > 3**9
        row['kernel_ms'], _ = _median_ms(
            lambda team: plan.plan_joint(model, team, 0, maps, horizon, after_look=al),
            teams,
            0.0 if big else args.min_time,
            1 if big else args.min_repeats,
            max_repeats=len(teams) if big else 100000,
        )
        row['numpy_ms'] = row['agrees_with_numpy'] = None
        if n_agents * horizon <= args.joint_numpy_max_levels:
            row['numpy_ms'], _ = _median_ms(
                lambda team: plan.plan_joint(
                    model, team, 0, maps, horizon, after_look=al, engine='numpy'
                ),
                teams,
                args.min_time,
                min(3, args.min_repeats),
            )
            row['agrees_with_numpy'] = all(
                _agree(
                    plan.plan_joint(model, team, 0, maps, horizon, after_look=al),
                    plan.plan_joint(model, team, 0, maps, horizon, after_look=al, engine='numpy'),
                )
                for team in teams
            )
        results['joint'].append(row)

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
            'joint': None,
        }
        for mode in coop.MODES:
            row = {
                'mode': mode,
                'n_agents': n_agents,
                'T': horizon,
                'discount_ms': None,
                'decision_ms': None,
            }
            if mode == 'joint' and n_agents * horizon > args.full_max_levels:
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
                decide, cases_t, args.min_time, args.min_repeats if mode != 'joint' else 3
            )
            results['coop'].append(row)
        # 'joint' at the largest affordable horizon for this team size, for scale.
        t_full = min(args.full_max_levels // n_agents, plan.MAX_HORIZON)
        if t_full >= 1 and t_full != horizon:
            params = coop.CoopParams(mode='joint')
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
                    'mode': 'joint',
                    'n_agents': n_agents,
                    'T': t_full,
                    'discount_ms': None,
                    'decision_ms': ms,
                }
            )

    by_t = {r['T']: r for r in results['horizon']}
    geo = [r['discount_ms'] for r in results['coop'] if r['mode'] == 'geometric']
    joint_3x4 = [r['kernel_ms'] for r in results['joint'] if (r['n_agents'], r['T']) == (3, 4)]
    decisions = {(r['mode'], r['n_agents'], r['T']): r['decision_ms'] for r in results['coop']}
    central = decisions.get(('full', 3, 5)), decisions.get(('none', 3, 5))
    results['goals'] = {
        'T5_ms<=0.25': None if 5 not in by_t else by_t[5]['kernel_ms'] <= GOAL_T5_MS,
        'T8_ms<=3': None if 8 not in by_t else by_t[8]['kernel_ms'] <= GOAL_T8_MS,
        'speedup_T5>=100': None
        if 5 not in by_t or by_t[5]['speedup'] is None
        else by_t[5]['speedup'] >= GOAL_SPEEDUP_T5,
        'joint_3x4_ms<=1000': None if not joint_3x4 else joint_3x4[0] <= GOAL_JOINT_3X4_MS,
        'central_3xT5<=4x_none': None
        if None in central
        else central[0] <= GOAL_CENTRAL_VS_NONE * central[1],
        'geometric_ms<1': None if not geo else max(geo) < GOAL_GEOMETRIC_MS,
    }
    results['machine'] = {
        'python': platform.python_version(),
        'numpy': np.__version__,
        'numba': numba.__version__,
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
        '| T | paths | kernel [ms] | numpy [ms] | recursive [ms] | vs recursive | vs numpy '
        '| same decisions | cells read | read limit [ms] | kernel / limit |',
        '|---|------:|------------:|-----------:|---------------:|-------------:|---------:'
        '|---|-----------:|----------------:|---------------:|',
    ]
    agree_text = {None: '-', True: 'yes', False: 'NO'}
    for r in results['horizon']:
        same = [r['agrees_with_recursive'], r['agrees_with_vectorised']]
        same = [s for s in same if s is not None]
        lines.append(
            f"| {r['T']} | {r['n_paths']} | {_fmt(r['kernel_ms'])} | "
            f"{_fmt(r['vectorised_ms'])} | {_fmt(r['recursive_ms'], '.1f')} | "
            f"{_fmt(r['speedup'], '.0f')} | {_fmt(r['speedup_vs_vectorised'], '.1f')} | "
            f"{agree_text[all(same) if same else None]} | {r['cells_read']} | "
            f"{_fmt(r['limit_ms'], '.4f')} | {_fmt(r['limit_ratio'], '.1f')} |"
        )
    lines += [
        '',
        f"Cell reads of a compiled read-only loop: {results['read_ns_per_cell']:.2f} ns each",
        '',
        'Joint tree ("joint", exact), ms per decision',
        '',
        '| agents | T | leaves | kernel [ms] | numpy [ms] | same decisions |',
        '|-------:|--:|-------:|------------:|-----------:|---|',
    ]
    for r in results['joint']:
        lines.append(
            f"| {r['n_agents']} | {r['T']} | {r['n_paths']} | {_fmt(r['kernel_ms'])} | "
            f"{_fmt(r['numpy_ms'])} | {agree_text[r['agrees_with_numpy']]} |"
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
    first = results['first_call']
    if first is not None:
        lines += [
            '',
            f"First call (fresh process): compile {first['compile_s']:.2f} s, from the disk "
            f"cache {first['cached_s']:.2f} s, import {first['import_s']:.2f} s",
        ]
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
    disagree = [
        f"T = {r['T']} ({name})"
        for r in results['horizon']
        for name in ('recursive', 'vectorised')
        if r[f'agrees_with_{name}'] is False
    ] + [
        f"joint {r['n_agents']}x{r['T']} (numpy)"
        for r in results['joint']
        if r['agrees_with_numpy'] is False
    ]
    if disagree:
        print(
            'coopsearch bench planner: the kernel and a reference planner disagree at '
            + ', '.join(disagree),
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == '__main__':
    p = argparse.ArgumentParser(prog='coopsearch bench planner')
    add_arguments(p)
    sys.exit(main(p.parse_args()))
