"""What a chapter 4 mission leaves behind: ``coverage.csv`` (one row per metrics step: the true
coverage cost H (4-3), the found targets, every service agent's position), ``metrics.json``
(H at the thesis's report times, found targets over time) and ``coverage.png`` (H(t) and the
found targets, like Figs 4-4 and 4-7).  The in-process runner writes them from its records;
``coopsearch launch`` rebuilds the same records from the bag's ``/metrics/coverage``
(:func:`coverage_sequence`: the simulator's own messages, up to the mission's end, which an
abort or a recall's end puts at any tick, a recall's flight home past ``coverage.duration_s``).
"""

from __future__ import annotations

import csv
import io
import json
import math
import pathlib
from collections import Counter

from coopsearch_agent.core.control.wmr_sync import dt_ns
from coopsearch_sim.core.coverage_world import CoverageRecord, ticks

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


def record_from_metrics(msg) -> CoverageRecord:
    """One ``/metrics/coverage`` message as a CoverageRecord; ``ValueError`` when its arrays
    differ in length or a value is not finite (the simulator publishes neither)."""
    (rec,) = records_from_metrics([msg])
    n = len(msg.agent_ids)
    if not len(rec.x_m) == len(rec.y_m) == n:
        raise ValueError(
            f'/metrics/coverage at tick {rec.tick}: x_m ({len(rec.x_m)}) and y_m '
            f'({len(rec.y_m)}) must each have an entry per agent_ids ({n})'
        )
    if not all(math.isfinite(v) for v in (rec.cost_exact, *rec.x_m, *rec.y_m)):
        raise ValueError(f'/metrics/coverage at tick {rec.tick}: a value is not finite')
    return rec


class CoverageRules:
    """What the chapter 4 simulator's own ``/metrics/coverage`` keep to
    (``coverage_sim_node``): one message at tick 0 and at every ``coverage.metrics_period_s``
    after it, stamped ``tick * dt``, for the mission's service team, and one at the tick the
    mission ends (its time up, an abort, a recall's end: a recall's flight home may run past
    ``coverage.duration_s``); search steps and found targets never go back."""

    def __init__(self, mission):
        c = mission.coverage
        first = mission.agents.count + 1
        self.ids = tuple(range(first, first + c.service_count))
        self.dt_ns = dt_ns(c.dt_s)
        self.every = max(1, ticks(c.metrics_period_s, c.dt_s))  # CoverageWorld.metric_ticks
        self.end_tick = ticks(c.duration_s, c.dt_s)

    def problem(self, rec: CoverageRecord, msg) -> str | None:
        if tuple(int(j) for j in msg.agent_ids) != self.ids:
            return 'not this mission'
        if rec.t_s != round(rec.tick * self.dt_ns / 1e9, 9):
            return 'malformed'  # the stamp is not the tick's time
        return None

    def next_ticks(self, prev: CoverageRecord):
        """The ticks a message may have after ``prev``: up to the next period's (an end may
        come before it); none after an end between two periods'."""
        if prev.tick % self.every:
            return ()
        return range(prev.tick + 1, prev.tick + self.every + 1)

    @staticmethod
    def follows(prev: CoverageRecord, rec: CoverageRecord) -> bool:
        return (
            rec.search_step >= prev.search_step
            and rec.found_true >= prev.found_true
            and rec.found_false >= prev.found_false
        )

    def ends(self, rec: CoverageRecord, summary: dict) -> bool:
        """Whether ``rec`` can be the metrics of the mission's end, whose last status
        ``summary`` (:func:`coopsearch_tools.outputs.mission_summary`) gives: its search step
        and found targets, at ``coverage.duration_s`` when the mission ran its time."""
        if summary['outcome'] in ('FINISHED', 'TIMED_OUT') and rec.tick != self.end_tick:
            return False
        last = (summary['steps'], summary['found_true'], summary['found_false'])
        return (rec.search_step, rec.found_true, rec.found_false) == last


def coverage_sequence(mission, messages, summary: dict, where, dropped=None) -> list:
    """The chapter 4 simulator's CoverageRecords from its ``/metrics/coverage`` messages
    (``[(t_ns, msg), ...]`` in bag order; ``where`` names them in errors), up to the
    mission's end, whose last status ``summary`` gives (:class:`CoverageRules`): the sequence
    it published (:func:`coopsearch_tools.results.metrics_chain`; a message published into
    the mission by anyone else that does not keep to it is left out, counted by reason into
    ``dropped['/metrics/coverage']``, a dict if given).  Raises ``RuntimeError`` naming
    ``where`` when there is no such sequence."""
    from coopsearch_agent import topics
    from coopsearch_tools.results import metrics_chain, sequence_candidates

    rules = CoverageRules(mission)
    dropped = {} if dropped is None else dropped
    d = dropped.setdefault(topics.METRICS_COVERAGE, Counter())
    cands = sequence_candidates(messages, record_from_metrics, rules.problem, d)
    path = metrics_chain(
        cands,
        step=lambda r: r.tick,
        first=lambda r: r.tick == 0,
        follows=rules.follows,
        next_steps=rules.next_ticks,
        ends=lambda r: rules.ends(r, summary),
        dropped=d,
    )
    if path is None:
        raise RuntimeError(
            f'the bag has no coverage metrics up to the end in {where}: no sequence of '
            f'{topics.METRICS_COVERAGE} the simulator could have published (ticks 0, '
            f'{rules.every}, {2 * rules.every}, ... up to the one of the final status, '
            f'{summary["outcome"]} at search step {summary["steps"]} with its found targets) '
            f'among {len(cands)} messages'
        )
    return [cands[i][1] for i in path]


def coverage_from_bag(mission, bag_dir: pathlib.Path, summary: dict, dropped=None) -> list:
    """:func:`coverage_sequence` of the bag's ``/metrics/coverage``."""
    from coopsearch_agent import topics
    from coopsearch_tools.results import read_topic

    messages = read_topic(bag_dir, topics.METRICS_COVERAGE)
    return coverage_sequence(mission, messages, summary, bag_dir, dropped)
