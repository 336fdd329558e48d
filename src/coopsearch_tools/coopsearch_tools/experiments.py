"""``coopsearch experiment NAME``: the thesis's chapter 3 experiments, reproduced.

Each experiment is a base mission (the thesis's setting, the same as the file in
``missions/``), a few variants (cooperation mode, delay, ...) and many seeded
runs.  Runs are in-process (``runner.run_mission``, the cores the nodes use), one
process per job, with a progress line.  A variant's run ``r`` uses seed
``seed + r``: every variant sees the same regions and the same targets, so the
comparison is paired.  Outputs: ``results.json`` (configuration, seeds, curves
with 95 % confidence intervals, summary), one CSV per run, and PNG plots.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import copy
import dataclasses
import json
import math
import os
import pathlib
import re
import sys
import time

import numpy as np

from coopsearch_tools.argtypes import positive_int

#: Step limit for time-to-find-all (Table 3-1; ERRATA 9: the printed 30-step cap cannot give 72).
TABLE31_STEP_CAP = 300

_CH3_GEOMETRIC = {
    'name': 'ch3-geometric',
    'seed': 0,
    'steps': 25,
    'grid': {'width': 80, 'height': 80},
    'targets': {'count': 3, 'region_size': 15, 'virtual': True},
    'agents': {
        'count': 3,
        'speed': 3.0,
        'phi_deg': 45.0,
        'n_headings': 8,
        # the thesis fixes the start poses but does not give them: together at the south
        # edge, heading north, where cooperation has the most to decide
        'start': [[38.5, 0.5, 2], [40.5, 0.5, 2], [42.5, 0.5, 2]],
    },
    'sensor': {'gamma': 0.9, 'epsilon': 0.05, 'footprint': 2},
    'belief': {'scenario': 7, 'form': 'relative', 'threshold': 0.9},
    'planner': {
        'kind': 'dp',
        'T': 4,
        'cooperation': 'geometric',
        'K': 0.25,
        'alpha': 0.0,
        'beta': 0.5,
        'lambda': 1.0,
    },
}
_CH3_PROBABILISTIC = {
    'name': 'ch3-probabilistic',
    'seed': 0,
    'steps': 30,
    'grid': {'width': 20, 'height': 20},
    'targets': {'count': 4, 'region_size': 5, 'virtual': True},
    'agents': {
        'count': 3,
        'speed': 1.0,
        'phi_deg': 22.5,
        'n_headings': 16,
        'start': [[0.5, 0.5, 2], [1.5, 0.5, 2], [0.5, 1.5, 2]],
    },
    'sensor': {'gamma': 0.9, 'epsilon': 0.1, 'footprint': 2},
    'belief': {'scenario': 7, 'form': 'relative', 'threshold': 0.9},
    'planner': {'kind': 'dp', 'T': 5, 'cooperation': 'probabilistic', 'K': 0.25, 'beta': 0.5},
}


@dataclasses.dataclass(frozen=True)
class Experiment:
    name: str
    title: str
    base: dict
    variants: dict  # label -> overrides of the base mission
    runs: int  # the thesis's number of runs
    metric: str  # 'found' or 'uncertainty'
    thesis: str  # what the thesis reports


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = {**out.get(k, {}), **v} if isinstance(v, dict) else v
    return out


def _delay_variants() -> dict:
    out = {}
    for coop in ('geometric', 'probabilistic'):
        for d in (0, 2, 4):
            for comp in ('none', 'known') if d else ('none',):
                label = f'{coop}, d={d}' + (f', {comp} compensation' if d else '')
                out[label] = {
                    'comms': {'delay': d},
                    'planner': {'cooperation': coop, 'delay_compensation': comp},
                }
    return out


EXPERIMENTS = {
    e.name: e
    for e in [
        Experiment(
            'ch3-geometric',
            'Geometric cooperation, 80x80 (thesis 3.4.1.2, Figure 3-5)',
            _CH3_GEOMETRIC,
            {
                'cooperative (geometric)': {},
                'geometric, K = 2 (stronger discount)': {'planner': {'K': 2.0}},
                'intent sharing (ours)': {'planner': {'cooperation': 'intent'}},
                'non-cooperative': {'planner': {'cooperation': 'none'}},
            },
            75,
            'found',
            'about +25 % found targets at the end of the mission (25 steps)',
        ),
        Experiment(
            'ch3-geometric-uncertainty',
            'Geometric cooperation, uncertainty reduction (Figure 3-6)',
            _merge(
                _CH3_GEOMETRIC,
                {
                    'name': 'ch3-geometric-uncertainty',
                    'belief': {
                        'objective': 'uncertainty',
                        'mu': 0.1,
                        'zeta_region': 0.1,
                        'zeta_outside': 0.01,
                    },
                },
            ),
            {
                'cooperative (geometric)': {},
                'non-cooperative': {'planner': {'cooperation': 'none'}},
            },
            75,
            'uncertainty',
            'the cooperative team reduces the total uncertainty faster',
        ),
        Experiment(
            'ch3-probabilistic',
            'Probabilistic cooperation, 20x20 (thesis 3.4.2.2, Figure 3-10)',
            _CH3_PROBABILISTIC,
            {
                'cooperative (probabilistic)': {},
                'intent sharing (ours)': {'planner': {'cooperation': 'intent'}},
                'non-cooperative': {'planner': {'cooperation': 'none'}},
            },
            50,
            'found',
            'about +20 % found targets at the end of the mission (30 steps)',
        ),
        Experiment(
            'ch3-table31',
            'Table 3-1: steps to find all targets and computation per decision',
            _merge(_CH3_PROBABILISTIC, {'name': 'ch3-table31', 'steps': TABLE31_STEP_CAP}),
            {
                'geometric': {'planner': {'cooperation': 'geometric'}},
                'probabilistic': {'planner': {'cooperation': 'probabilistic'}},
                # the joint tree of 3 agents at T = 5 has 3^15 leaves; T = 3 keeps it tractable
                'fully cooperative (T=3)': {'planner': {'cooperation': 'full', 'T': 3}},
                'non-cooperative': {'planner': {'cooperation': 'none'}},
                'intent sharing (ours)': {'planner': {'cooperation': 'intent'}},
            },
            50,
            'found',
            'steps 48 / 37 / 29 / 72 and 508 / 545 / 1500 / 500 ms per decision '
            '(geometric / probabilistic / full / none, Matlab 2.4 GHz)',
        ),
        Experiment(
            'ch3-delay',
            'Communication delay with and without compensation (Figures 3-16 to 3-19)',
            _merge(_CH3_PROBABILISTIC, {'name': 'ch3-delay'}),
            _delay_variants(),
            50,
            'found',
            'compensation recovers most of the found targets lost to a delay of 2 or 4 steps',
        ),
    ]
}


def mission_for(exp: Experiment, label: str, seed: int):
    from coopsearch_agent.core.mission.schema import parse_mission

    return parse_mission(_merge(exp.base, {**exp.variants[label], 'seed': int(seed)}))


def _run_one(job) -> dict:
    """One seeded run of one variant (top level so that worker processes can take it)."""
    exp_name, label, seed = job
    from coopsearch_agent.core.belief.priors import uncertainty_prior
    from coopsearch_tools.runner import run_mission

    exp = EXPERIMENTS[exp_name]
    mission = mission_for(exp, label, seed)
    team_uncertainty, coverage = [], []
    state = {}

    def observe(sim, agents):
        # distinct cells the team has read: what cooperation is meant to raise
        if 'seen' not in state:
            state['seen'] = np.zeros(sim.motion.n_cells, dtype=bool)
        for i in sim.live_ids():
            state['seen'][sim.readings[i].cells] = True
        coverage.append(int(state['seen'].sum()))
        if exp.metric == 'uncertainty':
            # the team's uncertainty Z(t) with every reading shared (3.3.1): all readings of the
            # step
            if 'zeta' not in state:
                state['zeta'] = uncertainty_prior(sim.mission).ravel()
            for i in sim.live_ids():
                state['zeta'][sim.readings[i].cells] *= sim.mission.belief.mu
            team_uncertainty.append(float(state['zeta'].sum()))

    result = run_mission(mission, observer=observe)
    rec = result.records
    dt = np.asarray(result.decision_times_s) if result.decision_times_s else np.zeros(1)
    return {
        'variant': label,
        'seed': int(seed),
        'steps': rec[-1].step,
        'outcome': rec[-1].state.name,
        'found_true': [r.found_true for r in rec],
        'found_false': [r.found_false for r in rec],
        'uncertainty': team_uncertainty,
        'coverage': coverage,
        'time_to_find_all': next((r.step for r in rec if r.found_true == r.n_targets), None),
        'n_targets': rec[-1].n_targets,
        'decision_time_mean_s': float(dt.mean()),
        'decision_time_median_s': float(np.median(dt)),
        'wall_time_s': result.wall_time_s,
    }


def _pad(series: list, length: int) -> np.ndarray:
    """A finished mission keeps its last value until the step limit."""
    a = np.asarray(series, dtype=float)
    if a.size < length:
        a = np.concatenate([a, np.full(length - a.size, a[-1] if a.size else np.nan)])
    return a[:length]


def _band(curves: np.ndarray) -> dict:
    n = curves.shape[0]
    mean = curves.mean(axis=0)
    half = 1.96 * curves.std(axis=0, ddof=1) / math.sqrt(n) if n > 1 else np.zeros_like(mean)
    return {
        'mean': mean.tolist(),
        'ci95_low': (mean - half).tolist(),
        'ci95_high': (mean + half).tolist(),
    }


def summarise(exp: Experiment, rows: list) -> dict:
    steps_cap = exp.base['steps']
    out = {}
    for label in exp.variants:
        rs = sorted((r for r in rows if r['variant'] == label), key=lambda r: r['seed'])
        if not rs:
            continue
        found = np.array([_pad(r['found_true'], steps_cap + 1) for r in rs])
        falsely = np.array([_pad(r['found_false'], steps_cap + 1) for r in rs])
        ttfa = [r['time_to_find_all'] for r in rs]
        reached = [t for t in ttfa if t is not None]
        entry = {
            'runs': len(rs),
            'seeds': [r['seed'] for r in rs],
            'found_true': _band(found),
            'found_false': _band(falsely),
            'final_found_mean': float(found[:, -1].mean()),
            'final_found_false_mean': float(falsely[:, -1].mean()),
            'time_to_find_all_mean': float(np.mean(reached)) if reached else None,
            'runs_not_finding_all': sum(1 for t in ttfa if t is None),
            'runs_hitting_cap': sum(1 for r in rs if r['steps'] >= steps_cap),
            'runs_with_false_finds': sum(1 for r in rs if r['found_false'][-1] > 0),
            'decision_time_mean_ms': 1e3 * float(np.mean([r['decision_time_mean_s'] for r in rs])),
            'decision_time_median_ms': 1e3
            * float(np.median([r['decision_time_median_s'] for r in rs])),
        }
        cov = np.array([_pad(r['coverage'], steps_cap + 1) for r in rs])
        entry['coverage'] = _band(cov)
        entry['final_coverage_mean'] = float(cov[:, -1].mean())
        if exp.metric == 'uncertainty':
            unc = np.array([_pad(r['uncertainty'], steps_cap + 1) for r in rs])
            entry['uncertainty'] = _band(unc)
            entry['final_uncertainty_mean'] = float(unc[:, -1].mean())
        out[label] = entry
    _paired(exp, rows, out)
    return out


#: The variant every other is compared with, when the experiment has it.
BASELINE = 'non-cooperative'


def _paired(exp: Experiment, rows: list, out: dict) -> None:
    """Paired differences of the final metric against the baseline (same seeds), with a 95 %
    confidence interval (normal approximation of the mean difference)."""
    key = 'uncertainty' if exp.metric == 'uncertainty' else 'found_true'
    cap = exp.base['steps'] + 1
    final, cov_final = {}, {}
    for r in rows:
        final.setdefault(r['variant'], {})[r['seed']] = float(_pad(r[key], cap)[-1])
        cov_final.setdefault(r['variant'], {})[r['seed']] = r['coverage']
    base = final.get(BASELINE) or final.get(next(iter(exp.variants)))
    base_label = BASELINE if BASELINE in final else next(iter(exp.variants))
    for label, values in final.items():
        if label == base_label:
            continue
        seeds = sorted(set(values) & set(base))
        d = np.array([values[k] - base[k] for k in seeds])
        if d.size == 0:
            continue
        half = 1.96 * d.std(ddof=1) / math.sqrt(d.size) if d.size > 1 else float('nan')
        ref = np.mean([base[k] for k in seeds])
        cov_d = np.array(
            [
                _pad(cov_final[label][k], cap)[-1] - _pad(cov_final[base_label][k], cap)[-1]
                for k in seeds
            ]
        )
        cov_half = (
            1.96 * cov_d.std(ddof=1) / math.sqrt(cov_d.size) if cov_d.size > 1 else float('nan')
        )
        out[label]['paired_coverage_vs'] = {
            'mean_difference': float(cov_d.mean()),
            'ci95': [float(cov_d.mean() - cov_half), float(cov_d.mean() + cov_half)],
        }
        out[label]['paired_vs'] = {
            'baseline': base_label,
            'runs': int(d.size),
            'mean_difference': float(d.mean()),
            'ci95': [float(d.mean() - half), float(d.mean() + half)],
            'relative': float(d.mean() / ref) if ref else None,
        }


def _slug(text: str) -> str:
    return re.sub(r'[^a-z0-9]+', '_', text.lower()).strip('_')


def write_run_csv(path: pathlib.Path, row: dict) -> None:
    lines = [
        'step,found_true,found_false,cells_covered'
        + (',team_uncertainty' if row['uncertainty'] else '')
    ]
    for k, (t, f, c) in enumerate(zip(row['found_true'], row['found_false'], row['coverage'])):
        extra = f',{row["uncertainty"][k]!r}' if row['uncertainty'] else ''
        lines.append(f'{k},{t},{f},{c}{extra}')
    path.write_text('\n'.join(lines) + '\n')


def plot(exp: Experiment, summary: dict, path: pathlib.Path) -> None:
    """The experiment's metric over time (left) and the distinct cells covered (right), each
    variant's mean with its 95 % confidence band."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    key = 'uncertainty' if exp.metric == 'uncertainty' else 'found_true'
    fig, axes = plt.subplots(1, 2, figsize=(12.0, 4.4), dpi=100)
    for ax, k, ylabel in (
        (
            axes[0],
            key,
            'total uncertainty of the team map'
            if key == 'uncertainty'
            else 'targets found (truly)',
        ),
        (axes[1], 'coverage', 'distinct cells covered'),
    ):
        for label, s in summary.items():
            band = s[k]
            steps = np.arange(len(band['mean']))
            ax.plot(steps, band['mean'], label=f'{label} (n={s["runs"]})')
            ax.fill_between(steps, band['ci95_low'], band['ci95_high'], alpha=0.2)
        ax.set_xlabel('time step')
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(exp.title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def table(exp: Experiment, summary: dict) -> str:
    """Markdown table of the summary: final metric, paired difference to the baseline."""
    unc = exp.metric == 'uncertainty'
    first = 'uncertainty at the end' if unc else 'found at the end'
    head = (
        f'| variant | runs | {first} | vs baseline (95 % CI) | cells covered | vs baseline (95 % '
        f'CI) | '
        f'falsely found | steps to find all | runs not finding all (cap / false find) | ms per '
        f'decision (median) |'
    )
    lines = [head, '|' + '---|' * 10]
    for label, s in summary.items():
        ttfa = (
            f'{s["time_to_find_all_mean"]:.1f}' if s['time_to_find_all_mean'] is not None else '-'
        )
        value = s['final_uncertainty_mean'] if unc else s['final_found_mean']
        p = s.get('paired_vs')
        if p:
            rel = f' ({100 * p["relative"]:+.0f} %)' if p['relative'] is not None else ''
            vs = f'{p["mean_difference"]:+.2f} [{p["ci95"][0]:+.2f}, {p["ci95"][1]:+.2f}]{rel}'
        else:
            vs = 'baseline'
        pc = s.get('paired_coverage_vs')
        cvs = (
            f'{pc["mean_difference"]:+.1f} [{pc["ci95"][0]:+.1f}, {pc["ci95"][1]:+.1f}]'
            if pc
            else 'baseline'
        )
        lines.append(
            f'| {label} | {s["runs"]} | {value:.3g} | {vs} | {s["final_coverage_mean"]:.1f} | '
            f'{cvs} | '
            f'{s["final_found_false_mean"]:.2f} | '
            f'{ttfa} | {s["runs_not_finding_all"]} ({s["runs_hitting_cap"]} / '
            f'{s["runs_with_false_finds"]}) | '
            f'{s["decision_time_median_ms"]:.2f} |'
        )
    return '\n'.join(lines)


def _progress(done: int, total: int, t0: float, stream) -> None:
    width = 30
    filled = int(width * done / total)
    elapsed = time.monotonic() - t0
    eta = elapsed / done * (total - done) if done else float('nan')
    bar = '#' * filled + '-' * (width - filled)
    line = f'[{bar}] {done}/{total} runs  {elapsed:.0f} s elapsed, ETA {eta:.0f} s'
    if stream.isatty():
        stream.write('\r' + line + ('\n' if done == total else ''))
    elif done == total or done % max(1, total // 10) == 0:
        stream.write(line + '\n')
    stream.flush()


def run_experiment(
    name: str, runs: int | None, jobs: int, out: pathlib.Path, seed: int = 0, stream=sys.stderr
) -> dict:
    exp = EXPERIMENTS[name]
    runs = exp.runs if runs is None else runs
    jobs_list = [(name, label, seed + r) for label in exp.variants for r in range(runs)]
    out.mkdir(parents=True, exist_ok=True)
    (out / 'runs').mkdir(exist_ok=True)
    rows = []
    t0 = time.monotonic()
    stream.write(
        f'experiment {name}: {len(exp.variants)} variants x {runs} runs on {jobs} job(s)\n'
    )
    if jobs > 1:
        with cf.ProcessPoolExecutor(max_workers=jobs) as pool:
            for row in pool.map(_run_one, jobs_list, chunksize=1):
                rows.append(row)
                _progress(len(rows), len(jobs_list), t0, stream)
    else:
        for job in jobs_list:
            rows.append(_run_one(job))
            _progress(len(rows), len(jobs_list), t0, stream)
    for row in rows:
        write_run_csv(out / 'runs' / f'{_slug(row["variant"])}_seed{row["seed"]}.csv', row)
    summary = summarise(exp, rows)
    result = {
        'experiment': name,
        'title': exp.title,
        'thesis_reports': exp.thesis,
        'runs_per_variant': runs,
        'first_seed': seed,
        'base_mission': exp.base,
        'variants': exp.variants,
        'summary': summary,
        'wall_time_s': time.monotonic() - t0,
        'jobs': jobs,
        'command': f'coopsearch experiment {name} --runs {runs} --jobs {jobs} --seed {seed} --out '
        '{out}',
    }
    (out / 'results.json').write_text(json.dumps(result, indent=2) + '\n')
    plot(exp, summary, out / f'{_slug(name)}.png')
    text = table(exp, summary)
    (out / 'table.md').write_text(text + '\n')
    stream.write(text + '\n')
    return result


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('name', choices=sorted(EXPERIMENTS), help='which experiment')
    parser.add_argument(
        '--runs', type=positive_int, default=None, help='runs per variant (default: the thesis\'s)'
    )
    parser.add_argument(
        '--jobs',
        type=positive_int,
        default=max(1, min(2, os.cpu_count() or 1)),
        help='worker processes',
    )
    parser.add_argument('--seed', type=int, default=0, help='seed of the first run')
    parser.add_argument(
        '--out', type=pathlib.Path, default=None, help='output folder (default runs/<name>)'
    )


def main(args) -> int:
    out = args.out or pathlib.Path('runs') / args.name
    run_experiment(args.name, args.runs, args.jobs, out, args.seed)
    return 0
