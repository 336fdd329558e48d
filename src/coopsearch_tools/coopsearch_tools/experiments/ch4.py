"""Thesis chapter 4 experiments: search agents plus service agents (4.3.3 and 4.3.4).

``ch4-table41`` repeats ``missions/ch4_table41.yaml`` with the service team's communication
ranges of Table 4-1 (no limit, 200, 100, 75 m, heterogeneous in [75, 200] m), paired by seed
(run ``r`` of every row meets the same regions, targets and bases); ``ch4-qbot`` runs the QBot
experiment of 4.3.4 (3 of the 10 service agents are wheeled robots through the DFL
compensator).  Each run is :func:`coopsearch_tools.coverage_runner.run_coverage`, the cores the
nodes run.  What is measured: the true coverage cost H (4-3) under the exact density at every
metrics step, and the targets found.  The absolute scale of Table 4-1 matches no unit of ours
(spec 1.4), so the results compare orderings and ratios; :func:`acceptance` states the checks
of spec 1.7 as met or not.

Outputs in ``out/``: ``results.json``, ``runs/<row>_seed<k>.csv`` (coverage.csv of every run),
``<name>.png`` (H(t)/H(0) per row with 95 % bands beside the thesis's, and the found targets
over time), ``<name>_snapshot.png`` (the team at two moments of the first run) and
``table.md``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import sys
import time
import types
from collections.abc import Mapping

import numpy as np

from coopsearch_tools.experiments import statistics
from coopsearch_tools.experiments.jobs import run_jobs
from coopsearch_tools.experiments.spec import merge, read_mission_file

#: Table 4-1 (L1659-L1666): H at 0, 120, 160, 200, 240 s per service communication range.
TABLE_4_1 = {
    'no limit': (2.4339, 0.6771, 0.6235, 0.5948, 0.5443),
    '200 m': (2.4339, 0.6884, 0.6294, 0.5989, 0.5468),
    '100 m': (2.4339, 0.7801, 0.6433, 0.6127, 0.5578),
    '75 m': (2.4339, 1.4026, 0.8925, 0.7127, 0.5872),
    'heterogeneous [75, 200] m': (2.4339, 0.8810, 0.6728, 0.6321, 0.5692),
}
TABLE_TIMES_S = (0.0, 120.0, 160.0, 200.0, 240.0)
#: The ordering the thesis's table shows at every time after the start (spec 1.4).
ORDER = ('no limit', '200 m', '100 m', 'heterogeneous [75, 200] m', '75 m')


@dataclasses.dataclass(frozen=True)
class CoverageExperiment:
    """One chapter 4 experiment: a base mission file, variants on top, seeded paired runs."""

    name: str
    title: str
    mission_file: str
    variants: Mapping
    runs: int
    report_times_s: tuple
    snapshot_times_s: tuple
    thesis: str

    def __post_init__(self):
        object.__setattr__(self, 'variants', types.MappingProxyType(dict(self.variants)))


TABLE41 = CoverageExperiment(
    name='ch4-table41',
    title='Thesis 4.3.3, Table 4-1: coverage cost H by service communication range',
    mission_file='ch4_table41.yaml',
    variants={
        'no limit': {},
        '200 m': {'coverage': {'range_m': 200.0}},
        '100 m': {'coverage': {'range_m': 100.0}},
        '75 m': {'coverage': {'range_m': 75.0}},
        'heterogeneous [75, 200] m': {'coverage': {'range_min_m': 75.0, 'range_max_m': 200.0}},
    },
    runs=25,
    report_times_s=TABLE_TIMES_S,
    snapshot_times_s=(100.0, 240.0),
    thesis='Table 4-1: H falls from 2.4339 to 0.5443 (no limit) by 240 s; limited ranges are '
    'worse (no limit < 200 < 100 < heterogeneous < 75 m) but the gap closes by 240 s '
    '(75 m: +7.9 %); "about 25 %" better after the search (H(120)/H(240) = 1.244, L1653); '
    'Fig. 4-4: H falls as targets are detected.',
)
QBOT = CoverageExperiment(
    name='ch4-qbot',
    title='Thesis 4.3.4, Figs 4-5 to 4-7: 7 virtual + 3 wheeled service robots (DFL)',
    mission_file='ch4_qbot.yaml',
    variants={'qbot': {}},
    runs=1,
    report_times_s=(0.0, 30.0, 50.0, 65.0, 80.0),
    snapshot_times_s=(30.0, 80.0),
    thesis='Fig. 4-7: H (exact density) "decreases dramatically at 45 s, 60 s and 75 s", '
    'when a new target is detected (L1728).',
)
EXPERIMENTS = (TABLE41, QBOT)


def get(name: str) -> CoverageExperiment:
    for exp in EXPERIMENTS:
        if exp.name == name:
            return exp
    raise ValueError(f'name: must be one of {[e.name for e in EXPERIMENTS]}, got {name!r}')


def mission_for(exp: CoverageExperiment, label: str, seed: int):
    from coopsearch_agent.core.mission.schema import parse_mission

    raw = merge(read_mission_file(exp.mission_file), exp.variants[label])
    raw['seed'] = int(seed)
    return parse_mission(raw)


def run_one(job: tuple) -> dict:
    """One seeded run: ``job = (experiment name, variant label, seed, snapshots?)``."""
    from coopsearch_tools.coverage_runner import run_coverage

    name, label, seed, snap = job
    exp = get(name)
    result = run_coverage(
        mission_for(exp, label, seed), snapshot_times_s=exp.snapshot_times_s if snap else ()
    )
    rec = result.records
    return {
        'variant': label,
        'seed': int(seed),
        'time_s': [r.t_s for r in rec],
        'cost': [r.cost_exact for r in rec],
        'found_true': [r.found_true for r in rec],
        'found_false': [r.found_false for r in rec],
        'records': rec,
        'ranges_m': result.ranges_m,
        'wall_time_s': result.wall_time_s,
        'snapshots': result.snapshots,
    }


def _at(row: dict, t: float) -> float:
    times = np.asarray(row['time_s'])
    k = int(np.argmin(np.abs(times - t)))
    if abs(times[k] - t) > 1e-6:
        raise ValueError(f'run {row["variant"]} seed {row["seed"]} has no record at {t} s')
    return row['cost'][k]


def _number(x):
    return None if x is None or not math.isfinite(x) else float(x)


def summarise(exp: CoverageExperiment, rows: list) -> dict:
    """Per variant: H at the report times (mean, 95 % t interval), H(t)/H(0) curves with
    bands, found targets over time; paired differences to 'no limit' at each report time."""
    out = {}
    by = {
        label: sorted((r for r in rows if r['variant'] == label), key=lambda r: r['seed'])
        for label in exp.variants
    }
    first = next(iter(exp.variants))
    for label, rs in by.items():
        at = {}
        for t in exp.report_times_s:
            iv = statistics.t_interval([_at(r, t) for r in rs])
            at[f'{t:g}'] = {'mean': iv.mean, 'low': _number(iv.low), 'high': _number(iv.high)}
        ratio = np.array([[c / r['cost'][0] for c in r['cost']] for r in rs])
        mean, low, high = statistics.band(ratio)
        found_mean, found_low, found_high = statistics.band(
            np.array([r['found_true'] for r in rs], dtype=float)
        )
        entry = {
            'runs': len(rs),
            'cost_at': at,
            'time_s': rs[0]['time_s'],
            'ratio_mean': mean.tolist(),
            'ratio_low': [_number(v) for v in low],
            'ratio_high': [_number(v) for v in high],
            'found_mean': found_mean.tolist(),
            'found_low': [_number(v) for v in found_low],
            'found_high': [_number(v) for v in found_high],
        }
        if label != first:
            diffs = {}
            for t in exp.report_times_s[1:]:
                d = statistics.paired_difference(
                    [_at(r, t) for r in rs], [_at(r, t) for r in by[first]]
                )
                diffs[f'{t:g}'] = {
                    'mean': d.mean,
                    'low': _number(d.low),
                    'high': _number(d.high),
                    'method': d.method,
                }
            entry['minus_first'] = diffs
        out[label] = entry
    return out


def acceptance(exp: CoverageExperiment, summary: dict, rows: list) -> list:
    """The checks of spec 1.7 for Table 4-1 and Fig. 4-4, each as ``{check, met, value}``."""
    from scipy.stats import spearmanr

    checks = []
    mean = {
        label: {t: s['cost_at'][t]['mean'] for t in s['cost_at']} for label, s in summary.items()
    }
    times = [f'{t:g}' for t in exp.report_times_s]
    h0 = {
        label: [
            _at(r, 0.0) for r in sorted(rows, key=lambda r: r['seed']) if r['variant'] == label
        ]
        for label in exp.variants
    }
    same = all(v == next(iter(h0.values())) for v in h0.values())
    checks.append(
        {
            'check': 'every row equal at t = 0 (same bases, targets, seeds)',
            'met': bool(same),
            'value': {k: v[:3] for k, v in h0.items()},
        }
    )
    for label in exp.variants:
        seq = [mean[label][t] for t in times]
        ok = all(b <= a * (1 + 1e-12) for a, b in zip(seq, seq[1:]))
        checks.append(
            {
                'check': f'{label}: seed-average H non-increasing over {times} s',
                'met': bool(ok),
                'value': seq,
            }
        )
    if exp is TABLE41:
        at120 = [mean[label]['120'] for label in ORDER]
        checks.append(
            {
                'check': 'at 120 s: no limit < 200 m < 100 m < heterogeneous < 75 m',
                'met': bool(all(a < b for a, b in zip(at120, at120[1:]))),
                'value': dict(zip(ORDER, at120)),
            }
        )
        r = mean['no limit']['120'] / mean['no limit']['240']
        checks.append(
            {
                'check': 'no limit: H(120)/H(240) in [1.1, 1.8] (thesis 1.244)',
                'met': bool(1.1 <= r <= 1.8),
                'value': r,
            }
        )
        gap = mean['75 m']['240'] / mean['no limit']['240'] - 1.0
        checks.append(
            {
                'check': '75 m within 20 % of no limit at 240 s (thesis +7.9 %)',
                'met': bool(abs(gap) <= 0.2),
                'value': gap,
            }
        )
    found = np.array(summary[next(iter(exp.variants))]['found_mean'])
    checks.append(
        {
            'check': 'average detected count non-decreasing in time (Fig. 4-4)',
            'met': bool(np.all(np.diff(found) >= 0)),
            'value': float(found[-1]),
        }
    )
    hs = np.concatenate([r['cost'] for r in rows])
    fs = np.concatenate([r['found_true'] for r in rows])
    if np.ptp(fs) == 0:
        checks.append(
            {
                'check': 'Spearman correlation of detected count and H negative',
                'met': False,
                'value': 'undefined: no target was detected in any run',
            }
        )
    else:
        rho = float(spearmanr(fs, hs).statistic)
        checks.append(
            {
                'check': 'Spearman correlation of detected count and H negative',
                'met': bool(rho < 0),
                'value': rho,
            }
        )
    return checks


def plot(exp: CoverageExperiment, summary: dict, path: pathlib.Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10.0, 3.8), layout='constrained')
    ax_h, ax_f = fig.subplots(1, 2)
    for k, (label, s) in enumerate(summary.items()):
        color = f'C{k}'
        t = np.asarray(s['time_s'])
        ax_h.plot(t, s['ratio_mean'], color=color, label=f'{label} (ours)')
        low = np.array([np.nan if v is None else v for v in s['ratio_low']])
        high = np.array([np.nan if v is None else v for v in s['ratio_high']])
        ax_h.fill_between(t, low, high, color=color, alpha=0.2, linewidth=0)
        if label in TABLE_4_1:
            ref = np.asarray(TABLE_4_1[label])
            ax_h.plot(
                TABLE_TIMES_S,
                ref / ref[0],
                'o--',
                color=color,
                markersize=4,
                linewidth=0.8,
                label=f'{label} (thesis)',
            )
        ax_f.plot(t, s['found_mean'], color=color, label=label)
    ax_h.set_yscale('log')
    ax_h.set_xlabel('time [s]')
    ax_h.set_ylabel('H(t) / H(0), exact density')
    ax_h.set_title('coverage cost (95 % bands)')
    ax_h.legend(fontsize='x-small', ncol=2)
    ax_f.set_xlabel('time [s]')
    ax_f.set_ylabel('targets truly found (mean)')
    ax_f.set_title('detected targets (Fig. 4-4)')
    ax_f.legend(fontsize='x-small')
    fig.suptitle(exp.title, fontsize='small')
    fig.savefig(path, dpi=110)


def plot_snapshots(exp: CoverageExperiment, snapshots: list, path: pathlib.Path) -> None:
    """The team at the snapshot times: density, Voronoi cells, service robots and their paths,
    search paths, true targets (Figs 4-2, 4-3, 4-6)."""
    from matplotlib.figure import Figure

    from coopsearch_agent.core.coverage import density, voronoi

    if not snapshots:
        return
    fig = Figure(figsize=(4.6 * len(snapshots), 4.4), layout='constrained')
    axes = np.atleast_1d(fig.subplots(1, len(snapshots)))
    for ax, snap in zip(axes, snapshots):
        w, h = snap['extent_m']
        rows, cols = snap['density'].shape
        ax.imshow(snap['density'], origin='lower', extent=(0, w, 0, h), cmap='Greens')
        centres = density.grid_centres_m((rows, cols), w / cols)
        owner = voronoi.owners(snap['service_xy'], centres).reshape(rows, cols)
        ax.contour(
            np.linspace(0, w, cols),
            np.linspace(0, h, rows),
            owner,
            levels=np.arange(owner.max()) + 0.5,
            colors='0.3',
            linewidths=0.6,
        )
        for _j, p in snap['service_paths'].items():
            p = np.asarray(p)
            ax.plot(p[:, 0], p[:, 1], color='tab:blue', linewidth=0.6, alpha=0.7)
        for k, (x, y) in enumerate(snap['service_xy']):
            marker = 's' if snap['kinds'][k] == 'unicycle' else 'o'
            ax.plot(x, y, marker, color='tab:blue', markersize=5)
        for p in snap['search_paths'].values():
            p = np.asarray(p)
            ax.plot(p[:, 0], p[:, 1], color='tab:orange', linewidth=0.8)
        t = snap['targets_xy']
        ax.plot(t[:, 0], t[:, 1], '*', color='tab:red', markersize=10)
        ax.set_xlim(0, w)
        ax.set_ylim(0, h)
        ax.set_title(
            f't = {snap["t_s"]:g} s (maps of search step {snap["map_step"]})', fontsize='small'
        )
        ax.set_aspect('equal')
    fig.suptitle(
        f'{exp.title}: density, Voronoi cells, service robots (o, wheeled: s) with '
        'paths, search paths, targets (*)',
        fontsize='x-small',
    )
    fig.savefig(path, dpi=110)


def table(exp: CoverageExperiment, summary: dict) -> str:
    times = [f'{t:g}' for t in exp.report_times_s]
    lines = [f'### {exp.title}', '']
    head = '| row (ours: mean [95 % CI]) | ' + ' | '.join(f'{t} s' for t in times) + ' |'
    lines += [head, '|' + ' --- |' * (len(times) + 1)]
    for label, s in summary.items():
        cells = []
        for t in times:
            c = s['cost_at'][t]
            ci = '' if c['low'] is None else f' [{c["low"]:.4g}, {c["high"]:.4g}]'
            cells.append(f'{c["mean"]:.4g}{ci}')
        lines.append(f'| {label} | ' + ' | '.join(cells) + ' |')
    if exp is TABLE41:
        lines += [
            '',
            '| row: H(t)/H(0) | ' + ' | '.join(f'{t} s' for t in times[1:]) + ' |',
            '|' + ' --- |' * len(times),
        ]
        for label, s in summary.items():
            h0 = s['cost_at']['0']['mean']
            ours = [s['cost_at'][t]['mean'] / h0 for t in times[1:]]
            ref = np.asarray(TABLE_4_1[label])
            lines.append(
                f'| {label} | '
                + ' | '.join(f'{a:.3f} (thesis {b:.3f})' for a, b in zip(ours, ref[1:] / ref[0]))
                + ' |'
            )
    return '\n'.join(lines)


def _jsonable(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in ('records', 'snapshots')}


def run_coverage_experiment(
    name: str, runs: int | None, jobs: int, out: pathlib.Path, seed: int = 0, stream=sys.stderr
) -> dict:
    """Run chapter 4 experiment ``name`` and write its outputs to ``out``."""
    from coopsearch_sim.core.coverage_world import CoverageRecord  # noqa: F401 (pickling)
    from coopsearch_tools.coverage_outputs import coverage_csv_text

    exp = get(name)
    runs = exp.runs if runs is None else runs
    if runs < 1 or jobs < 1:
        raise ValueError(f'runs and jobs: must be >= 1, got {runs}, {jobs}')
    jobs_list = [
        (name, label, seed + r, r == 0 and k == 0)
        for k, label in enumerate(exp.variants)
        for r in range(runs)
    ]
    out = pathlib.Path(out)
    (out / 'runs').mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    stream.write(f'experiment {name}: {len(exp.variants)} rows x {runs} runs on {jobs} job(s)\n')
    rows = run_jobs(run_one, jobs_list, jobs, name, stream)
    from coopsearch_tools.experiments.run import slug

    for row in rows:
        n = len(row['records'][0].x_m)
        (out / 'runs' / f'{slug(row["variant"])}_seed{row["seed"]}.csv').write_text(
            coverage_csv_text(row['records'], list(range(1, n + 1)))
        )
    summary = summarise(exp, rows)
    checks = acceptance(exp, summary, rows)
    result = {
        'experiment': name,
        'title': exp.title,
        'thesis_reports': exp.thesis,
        'thesis_table_4_1': TABLE_4_1 if exp is TABLE41 else None,
        'runs_per_variant': runs,
        'first_seed': seed,
        'mission_file': f'missions/{exp.mission_file}',
        'base_mission': read_mission_file(exp.mission_file),
        'variants': dict(exp.variants),
        'summary': summary,
        'acceptance': checks,
        'runs': [_jsonable(r) for r in rows],
        'wall_time_s': time.monotonic() - t0,
        'jobs': jobs,
        'command': f'coopsearch experiment {name} --runs {runs} --jobs {jobs} --seed {seed} '
        f'--out {out}',
    }
    (out / 'results.json').write_text(json.dumps(result, indent=2, default=float) + '\n')
    plot(exp, summary, out / f'{slug(name)}.png')
    snaps = next((r['snapshots'] for r in rows if r['snapshots']), [])
    plot_snapshots(exp, snaps, out / f'{slug(name)}_snapshot.png')
    text = table(exp, summary)
    text += '\n\nAcceptance (spec 1.7):\n\n' + '\n'.join(
        f'- {"met" if c["met"] else "NOT met"}: {c["check"]} ({c["value"]})' for c in checks
    )
    (out / 'table.md').write_text(text + '\n')
    stream.write(text + '\n')
    return result
