"""What a chapter 4 mission leaves behind: ``coverage.csv`` (one row per metrics step: the true
coverage cost H (4-3), the found targets, every service agent's position), ``metrics.json``
(H at the thesis's report times, found targets over time) and ``coverage.png`` (H(t) and the
found targets, like Figs 4-4 and 4-7).  The in-process runner writes them from its records;
``coopsearch launch`` rebuilds the same records from the bag's ``/metrics/coverage``.
"""

from __future__ import annotations

import csv
import io
import json
import pathlib

from coopsearch_sim.core.coverage_world import CoverageRecord

#: The times of Table 4-1 [s] (L1661); each is reported where the mission lasts that long.
REPORT_TIMES_S = (0.0, 120.0, 160.0, 200.0, 240.0)


def coverage_csv_text(records, agent_ids) -> str:
    """One row per record; floats as Python's shortest round-trip repr (identical bits give
    identical text in both drivers)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator='\n')
    head = ['t_s', 'tick', 'search_step', 'cost_exact', 'found_true', 'found_false']
    for j in agent_ids:
        head += [f'agent_{j}_x_m', f'agent_{j}_y_m']
    writer.writerow(head)
    for r in records:
        row = [repr(r.t_s), r.tick, r.search_step, repr(r.cost_exact), r.found_true, r.found_false]
        for x, y in zip(r.x_m, r.y_m):
            row += [repr(x), repr(y)]
        writer.writerow(row)
    return buf.getvalue()


def coverage_summary(records) -> dict:
    """H at the report times the mission reached, its ratios, and found targets over time."""
    at = {}
    for t in REPORT_TIMES_S:
        hit = [r for r in records if abs(r.t_s - t) < 1e-9]
        if hit:
            at[f'{t:g}'] = hit[0].cost_exact
    out = {
        'cost_at': at,
        'cost_final': records[-1].cost_exact,
        'found_true_final': records[-1].found_true,
        'found_false_final': records[-1].found_false,
        'time_s': [r.t_s for r in records],
        'cost': [r.cost_exact for r in records],
        'found_true': [r.found_true for r in records],
    }
    if '120' in at and '240' in at:
        out['cost_120_over_240'] = at['120'] / at['240']
    return out


def write_coverage_outputs(out: pathlib.Path, records, agent_ids, extra: dict) -> dict:
    """``coverage.csv``, ``metrics.json`` (the summary plus ``extra``) and ``coverage.png``."""
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'coverage.csv').write_text(coverage_csv_text(records, agent_ids))
    summary = {**coverage_summary(records), **extra}
    (out / 'metrics.json').write_text(json.dumps(summary, indent=2, sort_keys=True) + '\n')
    coverage_png(out / 'coverage.png', records, title=str(extra.get('mission', '')))
    return summary


def coverage_png(path: pathlib.Path, records, title: str = '') -> pathlib.Path:
    """Two panels: the true coverage cost H(t) and the targets found over time."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 3.2), layout='constrained')
    ax_h, ax_f = fig.subplots(1, 2)
    t = [r.t_s for r in records]
    ax_h.plot(t, [r.cost_exact for r in records], color='tab:blue')
    ax_h.set_xlabel('time [s]')
    ax_h.set_ylabel('H (4-3), exact density')
    ax_h.set_title('coverage cost')
    ax_f.step(
        t, [r.found_true for r in records], where='post', color='tab:green', label='truly found'
    )
    ax_f.step(
        t, [r.found_false for r in records], where='post', color='tab:red', label='falsely found'
    )
    ax_f.set_xlabel('time [s]')
    ax_f.set_ylabel('targets')
    ax_f.set_title('found targets')
    ax_f.legend(loc='upper left', fontsize='small')
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=110)
    return pathlib.Path(path)


def records_from_metrics(messages) -> list:
    """CoverageRecords from ``/metrics/coverage`` messages (as the bag holds them)."""
    out = []
    for msg in messages:
        t_ns = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        out.append(
            CoverageRecord(
                tick=int(msg.tick),
                t_s=round(t_ns / 1e9, 9),
                search_step=int(msg.search_step),
                cost_exact=float(msg.cost_exact),
                found_true=int(msg.found_true),
                found_false=int(msg.found_false),
                x_m=tuple(float(x) for x in msg.x_m),
                y_m=tuple(float(y) for y in msg.y_m),
            )
        )
    return out
