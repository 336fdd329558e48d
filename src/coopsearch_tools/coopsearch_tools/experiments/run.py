"""Run an experiment: every variant x every seed, in-process, then statistics, CSV, plot, table.

Runs use :func:`coopsearch_tools.runner.run_mission` (the cores the nodes use), one worker
process per job.  What each run measures besides the step records: the distinct cells the team
has read (``coverage``) and, for the uncertainty metric, the team's uncertainty ``Z(t)`` with
every reading shared (3.3.1).  Outputs in ``out/``: ``results.json`` (configuration, seeds,
curves with 95 % confidence bands, summary with paired differences), ``runs/<variant>_seed<k>.csv``
per run, ``<name>.png`` and ``table.md``.
"""

from __future__ import annotations

import csv
import json
import math
import pathlib
import re
import sys
import time

import numpy as np

from coopsearch_tools.experiments import statistics
from coopsearch_tools.experiments.jobs import run_jobs
from coopsearch_tools.experiments.registry import get
from coopsearch_tools.experiments.spec import Experiment, base_mission, mission_for


def run_one(job: tuple) -> dict:
    """One seeded run of one variant: ``job = (experiment name, variant label, seed)``.

    Top level (not a closure) so that worker processes can take it.
    """
    exp_name, label, seed = job
    from coopsearch_agent.core.belief.priors import uncertainty_prior
    from coopsearch_tools.runner import run_mission

    exp = get(exp_name)
    mission = mission_for(exp, label, seed)
    team_uncertainty, coverage = [], []
    state = {}

    first_seen: dict = {}  # target index -> first step a reading was positive at its cell
    targets_seen = []

    def observe(sim, agents):
        # distinct cells the team has read: what cooperation is meant to raise
        if 'seen' not in state:
            state['seen'] = np.zeros(sim.motion.n_cells, dtype=bool)
        for i in sim.live_ids():
            r = sim.readings[i]
            state['seen'][r.cells] = True
            # first detections: a positive outcome at a true target's cell (a whole-footprint
            # reading is positive for every cell it covers)
            hit = r.cells if r.whole else r.cells[np.asarray(r.outcomes) > 0]
            if r.whole and not int(r.outcomes[0]):
                hit = hit[:0]
            for t, cell in enumerate(sim.truth):
                if t not in first_seen and int(cell) in hit:
                    first_seen[t] = sim.step
        coverage.append(int(state['seen'].sum()))
        targets_seen.append(len(first_seen))
        if exp.metric == 'uncertainty':
            # the team's uncertainty Z(t) with every reading shared (3.3.1): all readings of
            # the step
            if 'zeta' not in state:
                state['zeta'] = uncertainty_prior(sim.mission).ravel()
            for i in sim.live_ids():
                state['zeta'][sim.readings[i].cells] *= sim.mission.belief.mu
            team_uncertainty.append(float(state['zeta'].sum()))

    result = run_mission(mission, observer=observe)
    rec = result.records
    dt = np.asarray(result.decision_times_s) if result.decision_times_s else np.zeros(1)
    declared = _true_declarations(result.truth, result.found)
    seen_steps = [first_seen.get(t) for t in range(len(result.truth))]
    lags = [d - s for s, d in zip(seen_steps, declared) if s is not None and d is not None]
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
        'targets_seen': targets_seen,
        'first_seen_steps': seen_steps,
        'declared_steps': declared,
        'declaration_lags': lags,
        'n_targets': rec[-1].n_targets,
        'decision_time_mean_s': float(dt.mean()),
        'decision_time_median_s': float(np.median(dt)),
        'wall_time_s': result.wall_time_s,
    }


def _true_declarations(truth: list, found: list) -> list:
    """Per true target, the step of its first true declaration (None if never): by target id
    when the number is known, by cell when it is not (target id 0)."""
    out = []
    for t, cell in enumerate(truth):
        steps = [
            d['step']
            for d in found
            if d['true']
            and (d['target_id'] == t + 1 or (d['target_id'] == 0 and d['cell'] == cell))
        ]
        out.append(min(steps) if steps else None)
    return out


def _pad(series: list, length: int) -> np.ndarray:
    """A finished mission keeps its last value until the step limit."""
    a = np.asarray(series, dtype=float)
    if a.size < length:
        a = np.concatenate([a, np.full(length - a.size, a[-1] if a.size else np.nan)])
    return a[:length]


def _mean_or_none(values: list):
    return float(np.mean(values)) if values else None


def _json_number(x: float):
    """A float for JSON: NaN (no interval) becomes null."""
    return float(x) if math.isfinite(x) else None


def _band(curves: np.ndarray) -> dict:
    mean, low, high = statistics.band(curves)
    return {
        'mean': mean.tolist(),
        'ci95_low': [_json_number(v) for v in low],
        'ci95_high': [_json_number(v) for v in high],
    }


def _metric_key(exp: Experiment) -> str:
    return 'uncertainty' if exp.metric == 'uncertainty' else 'found_true'


def summarise(exp: Experiment, rows: list) -> dict:
    """Per variant: curves with bands, final means, counts, and paired differences against
    the baseline (same seeds)."""
    cap = base_mission(exp)['steps'] + 1
    out = {}
    for label in exp.variants:
        rs = sorted((r for r in rows if r['variant'] == label), key=lambda r: r['seed'])
        if not rs:
            continue
        found = np.array([_pad(r['found_true'], cap) for r in rs])
        falsely = np.array([_pad(r['found_false'], cap) for r in rs])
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
            # runs that never find every target counted at the step cap, not dropped
            'time_to_find_all_capped_mean': float(
                np.mean([cap - 1 if t is None else t for t in ttfa])
            ),
            'final_targets_seen_mean': float(
                np.mean([_pad(r['targets_seen'], cap)[-1] for r in rs])
            ),
            'declaration_lag_mean': _mean_or_none([g for r in rs for g in r['declaration_lags']]),
            'first_seen_step_mean': _mean_or_none(
                [s for r in rs for s in r['first_seen_steps'] if s is not None]
            ),
            'runs_not_finding_all': sum(1 for t in ttfa if t is None),
            'runs_hitting_cap': sum(1 for r in rs if r['steps'] >= cap - 1),
            'runs_with_false_finds': sum(1 for r in rs if r['found_false'][-1] > 0),
            'decision_time_mean_ms': 1e3 * float(np.mean([r['decision_time_mean_s'] for r in rs])),
            'decision_time_median_ms': 1e3
            * float(np.median([r['decision_time_median_s'] for r in rs])),
        }
        cov = np.array([_pad(r['coverage'], cap) for r in rs])
        entry['coverage'] = _band(cov)
        entry['final_coverage_mean'] = float(cov[:, -1].mean())
        if exp.metric == 'uncertainty':
            unc = np.array([_pad(r['uncertainty'], cap) for r in rs])
            entry['uncertainty'] = _band(unc)
            entry['final_uncertainty_mean'] = float(unc[:, -1].mean())
        out[label] = entry
    _paired(exp, rows, out, cap)
    return out


def _interval_json(iv: statistics.Interval) -> dict:
    return {
        'mean_difference': iv.mean,
        'ci95': [_json_number(iv.low), _json_number(iv.high)],
        'interval': iv.method,
    }


def _paired(exp: Experiment, rows: list, out: dict, cap: int) -> None:
    """Paired differences of the final metric and of the final coverage against the baseline
    (the seeds both have), with 95 % intervals (:func:`statistics.paired_difference`)."""
    key = _metric_key(exp)
    final, cov_final, steps_capped = {}, {}, {}
    for r in rows:
        final.setdefault(r['variant'], {})[r['seed']] = float(_pad(r[key], cap)[-1])
        cov_final.setdefault(r['variant'], {})[r['seed']] = float(_pad(r['coverage'], cap)[-1])
        t = r['time_to_find_all']
        steps_capped.setdefault(r['variant'], {})[r['seed']] = float(cap - 1 if t is None else t)
    for label, values in final.items():
        baseline = exp.baseline_of(label)
        base = final.get(baseline)
        if label == baseline or base is None:
            continue
        seeds = sorted(set(values) & set(base))
        if not seeds:
            continue
        diff = statistics.paired_difference([values[k] for k in seeds], [base[k] for k in seeds])
        cov_diff = statistics.paired_difference(
            [cov_final[label][k] for k in seeds], [cov_final[baseline][k] for k in seeds]
        )
        steps_diff = statistics.paired_difference(
            [steps_capped[label][k] for k in seeds],
            [steps_capped[baseline][k] for k in seeds],
        )
        ref = float(np.mean([base[k] for k in seeds]))
        out[label]['paired_coverage_vs'] = _interval_json(cov_diff)
        out[label]['paired_steps_to_find_all_vs'] = _interval_json(steps_diff)
        out[label]['paired_vs'] = {
            'baseline': baseline,
            'runs': diff.n,
            **_interval_json(diff),
            'relative': diff.mean / ref if ref else None,
        }


def slug(text: str) -> str:
    """A file-name form of a label: lower case, runs of other characters as one ``_``."""
    return re.sub(r'[^a-z0-9]+', '_', text.lower()).strip('_')


def write_run_csv(path: pathlib.Path, row: dict) -> None:
    """One run's curves: step, found_true, found_false, cells_covered, targets_seen (true targets
    seen positive at least once)[, team_uncertainty]."""
    header = ['step', 'found_true', 'found_false', 'cells_covered', 'targets_seen']
    columns = [row['found_true'], row['found_false'], row['coverage'], row['targets_seen']]
    if row['uncertainty']:
        header.append('team_uncertainty')
        columns.append(row['uncertainty'])
    with open(path, 'w', newline='') as f:
        writer = csv.writer(f, lineterminator='\n')
        writer.writerow(header)
        for k, values in enumerate(zip(*columns)):
            writer.writerow([k, *values])


def plot(exp: Experiment, summary: dict, path: pathlib.Path) -> None:
    """The experiment's metric over time (left) and the distinct cells covered (right), each
    variant's mean with its 95 % confidence band (none with a single run)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    key = _metric_key(exp)
    fig = Figure(figsize=(12.0, 4.4), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2)
    panels = (
        (
            axes[0],
            key,
            'total uncertainty of the team map'
            if key == 'uncertainty'
            else 'targets found (truly)',
        ),
        (axes[1], 'coverage', 'distinct cells covered'),
    )
    for ax, k, ylabel in panels:
        for label, s in summary.items():
            band = s[k]
            steps = np.arange(len(band['mean']))
            ax.plot(steps, band['mean'], label=f'{label} (n={s["runs"]})')
            low = np.asarray(band['ci95_low'], dtype=float)  # null -> NaN: nothing drawn
            high = np.asarray(band['ci95_high'], dtype=float)
            ax.fill_between(steps, low, high, alpha=0.2)
        ax.set_xlabel('time step')
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(exp.title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)


def _ci_text(ci: list, spec: str) -> str:
    if ci[0] is None:
        return '[-, -]'
    return f'[{ci[0]:{spec}}, {ci[1]:{spec}}]'


def table(exp: Experiment, summary: dict) -> str:
    """Markdown table of the summary: final metric, paired difference to the baseline."""
    unc = exp.metric == 'uncertainty'
    first = 'uncertainty at the end' if unc else 'found at the end'
    head = (
        f'| variant | runs | {first} | vs baseline (95 % CI) | cells covered | vs baseline (95 % '
        f'CI) | falsely found | steps to find all | runs not finding all (cap / false find) | '
        f'steps to find all, cap counted | vs baseline (95 % CI) | seen positive | '
        f'lag seen to declared | ms per decision (median) |'
    )
    lines = [head, '|' + '---|' * 14]
    for label, s in summary.items():
        ttfa = (
            f'{s["time_to_find_all_mean"]:.1f}' if s['time_to_find_all_mean'] is not None else '-'
        )
        value = s['final_uncertainty_mean'] if unc else s['final_found_mean']
        p = s.get('paired_vs')
        if p:
            rel = f' ({100 * p["relative"]:+.0f} %)' if p['relative'] is not None else ''
            vs = f'{p["mean_difference"]:+.2f} {_ci_text(p["ci95"], "+.2f")}{rel}'
        else:
            vs = 'baseline'
        pc = s.get('paired_coverage_vs')
        cvs = f'{pc["mean_difference"]:+.1f} {_ci_text(pc["ci95"], "+.1f")}' if pc else 'baseline'
        ps = s.get('paired_steps_to_find_all_vs')
        svs = f'{ps["mean_difference"]:+.1f} {_ci_text(ps["ci95"], "+.1f")}' if ps else 'baseline'
        lag = s['declaration_lag_mean']
        lines.append(
            f'| {label} | {s["runs"]} | {value:.3g} | {vs} | {s["final_coverage_mean"]:.1f} | '
            f'{cvs} | {s["final_found_false_mean"]:.2f} | {ttfa} | '
            f'{s["runs_not_finding_all"]} ({s["runs_hitting_cap"]} / '
            f'{s["runs_with_false_finds"]}) | {s["time_to_find_all_capped_mean"]:.1f} | {svs} | '
            f'{s["final_targets_seen_mean"]:.2f} | {"-" if lag is None else f"{lag:.1f}"} | '
            f'{s["decision_time_median_ms"]:.2f} |'
        )
    return '\n'.join(lines)


def run_experiment(
    name: str, runs: int | None, jobs: int, out: pathlib.Path, seed: int = 0, stream=sys.stderr
) -> dict:
    """Run experiment ``name`` (``runs`` per variant, default the thesis's; seeds ``seed`` ..
    ``seed + runs - 1``) on ``jobs`` worker processes and write its outputs to ``out``.

    Returns the contents of ``results.json``.
    """
    exp = get(name)
    runs = exp.runs if runs is None else runs
    if runs < 1:
        raise ValueError(f'runs: must be >= 1, got {runs}')
    if jobs < 1:
        raise ValueError(f'jobs: must be >= 1, got {jobs}')
    job_list = [(name, label, seed + r) for label in exp.variants for r in range(runs)]
    out = pathlib.Path(out)
    (out / 'runs').mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    stream.write(
        f'experiment {name}: {len(exp.variants)} variants x {runs} runs on {jobs} job(s)\n'
    )
    rows = run_jobs(run_one, job_list, jobs, name, stream)
    for row in rows:
        write_run_csv(out / 'runs' / f'{slug(row["variant"])}_seed{row["seed"]}.csv', row)
    summary = summarise(exp, rows)
    result = {
        'experiment': name,
        'title': exp.title,
        'thesis_reports': exp.thesis,
        'runs_per_variant': runs,
        'first_seed': seed,
        'mission_file': f'missions/{exp.mission_file}',
        'base_mission': base_mission(exp),
        'variants': dict(exp.variants),
        'baseline': exp.baseline,
        'baselines': dict(exp.baselines),
        'confidence_intervals': (
            f'{statistics.CONFIDENCE:.0%}: curves, Student t; paired differences, paired t, '
            f'or BCa bootstrap ({statistics.BOOTSTRAP_RESAMPLES} resamples, seed '
            f'{statistics.BOOTSTRAP_SEED}) where at least {statistics.BOOTSTRAP_MIN_RUNS} '
            f'differences have |skewness| > {statistics.SKEW_LIMIT:g}'
        ),
        'summary': summary,
        'wall_time_s': time.monotonic() - t0,
        'jobs': jobs,
        'command': f'coopsearch experiment {name} --runs {runs} --jobs {jobs} --seed {seed} '
        f'--out {out}',
    }
    (out / 'results.json').write_text(json.dumps(result, indent=2, allow_nan=False) + '\n')
    plot(exp, summary, out / f'{slug(name)}.png')
    text = table(exp, summary)
    (out / 'table.md').write_text(text + '\n')
    stream.write(text + '\n')
    return result
