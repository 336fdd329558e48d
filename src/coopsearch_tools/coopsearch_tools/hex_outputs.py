"""What a chapter 5 mission leaves behind.

* ``steps.csv``: one row per step, the simulator's truth (found targets on agent 1's map and
  on any map, the reference uncertainty U(t), fuel, refusals, REFUEL entries, connectivity,
  every agent's cell, heading and fuel);
* ``agents.csv``: one row per agent per step, what it decided (mode, fuel, plan value, region
  size, its term of H (5-3), its own uncertainty total, its finds);
* ``metrics.json``: the final numbers and the curves of Figs 5-9 and 5-10;
* ``hex.png``: the terrain (obstacles, bases, targets), the trails and the curves.

The in-process runner writes them from its records; ``coopsearch launch`` rebuilds the same
records from the bag's ``/metrics/hex`` and ``/agent_<id>/hex/status`` messages, so both write
the same bytes (:func:`hex_sequence`: the simulator's and the agents' own messages, up to the
mission's end, an abort's or a recall's too).
"""

from __future__ import annotations

import csv
import io
import json
import math
import pathlib

from coopsearch_agent.core.hex.grid import N_HEADINGS, HexGrid
from coopsearch_agent.core.hex.types import HexMode
from coopsearch_sim.core.hex_world import HexMetrics, HexRecord, HexScore
from coopsearch_sim.core.world import MissionState
from coopsearch_tools.hex_runner import AgentRecord

STEP_COLUMNS = (
    'step',
    'found_true',
    'found_false',
    'found_true_union',
    'found_false_union',
    'uncertainty',
    'uncertainty_all',
    'min_fuel',
    'fuel_outs',
    'off_grid',
    'obstacle',
    'collision',
    'refused',
    'refuel_entries',
    'refuels',
    'connected',
    'range_violations',
    'shares_sent',
    'shares_lost',
    'shares_refused',
)
AGENT_COLUMNS = (
    'step',
    'agent_id',
    'mode',
    'fuel',
    'plan_value',
    'region_size',
    'coverage_cost',
    'total_uncertainty',
    'found',
    'known_obstacles',
)


def _cell(v) -> str:
    """Floats as Python's shortest round-trip repr (identical bits, identical text)."""
    if isinstance(v, bool):
        return str(int(v))
    return repr(v) if isinstance(v, float) else str(v)


def steps_csv_text(records, n_agents: int) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator='\n')
    head = list(STEP_COLUMNS)
    for j in range(1, n_agents + 1):
        head += [f'agent_{j}_cell', f'agent_{j}_heading', f'agent_{j}_fuel']
    w.writerow(head)
    for r in records:
        m, s = r.metrics, r.score
        row = [
            m.step,
            s.true_first,
            s.false_first,
            s.true_union,
            s.false_union,
            m.uncertainty,
            m.uncertainty_all,
            m.min_fuel,
            m.fuel_outs,
            m.off_grid,
            m.obstacle,
            m.collision,
            m.refused,
            m.refuel_entries,
            m.refuels,
            m.connected,
            m.range_violations,
            m.shares_sent,
            m.shares_lost,
            m.shares_refused,
        ]
        for c, h, f in zip(m.cells, m.headings, m.fuel):
            row += [c, h, f]
        w.writerow([_cell(v) for v in row])
    return buf.getvalue()


def agents_csv_text(agent_records) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator='\n')
    w.writerow(AGENT_COLUMNS)
    for r in sorted(agent_records, key=lambda r: (r.step, r.agent)):
        w.writerow(
            _cell(v)
            for v in (
                r.step,
                r.agent + 1,
                r.mode,
                r.fuel,
                r.plan_value,
                r.region_size,
                r.coverage_cost,
                r.total_uncertainty,
                r.found,
                r.known_obstacles,
            )
        )
    return buf.getvalue()


def hex_summary(records, agent_records) -> dict:
    """The final numbers, the safety counters, and the curves of Figs 5-9 and 5-10."""
    last = records[-1]
    m, s = last.metrics, last.score
    cost = {}
    for r in agent_records:
        cost[r.step] = cost.get(r.step, 0.0) + r.coverage_cost
    return {
        'steps': m.step,
        'found_true_final': s.true_first,
        'found_false_final': s.false_first,
        'found_true_union_final': s.true_union,
        'found_false_union_final': s.false_union,
        'uncertainty_final': m.uncertainty,
        'min_fuel_ever': min(r.metrics.min_fuel for r in records),
        'fuel_outs': m.fuel_outs,
        'violations': m.off_grid + m.obstacle + m.collision,
        'refuel_entries': m.refuel_entries,
        'refuels': m.refuels,
        'disconnected_steps': sum(not r.metrics.connected for r in records),
        'range_violation_steps': sum(r.metrics.range_violations > 0 for r in records),
        'step': [r.metrics.step for r in records],
        'found_true': [r.score.true_first for r in records],
        'found_true_union': [r.score.true_union for r in records],
        'uncertainty': [r.metrics.uncertainty for r in records],
        'coverage_cost': [cost[k] for k in sorted(cost)],
    }


def write_hex_outputs(out, result_records, agent_records, n_agents: int, extra: dict) -> dict:
    """``steps.csv``, ``agents.csv`` and ``metrics.json`` (the summary plus ``extra``)."""
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'steps.csv').write_text(steps_csv_text(result_records, n_agents))
    (out / 'agents.csv').write_text(agents_csv_text(agent_records))
    summary = {**hex_summary(result_records, agent_records), **extra}
    (out / 'metrics.json').write_text(json.dumps(summary, indent=2, sort_keys=True) + '\n')
    return summary


# ---- from a bag ----


def records_from_metrics(messages) -> list:
    """HexRecords from ``/metrics/hex`` messages (rclpy or a bag reader's)."""
    out = []
    for msg in messages:
        n = len(msg.agent_ids)
        for name in ('cells', 'headings', 'fuel', 'refuel_left'):
            if len(getattr(msg, name)) != n:
                raise ValueError(
                    f'/metrics/hex at step {msg.step}: {name} has {len(getattr(msg, name))} '
                    f'entries for {n} agent_ids'
                )
        metrics = HexMetrics(
            step=int(msg.step),
            cells=tuple(int(v) for v in msg.cells),
            headings=tuple(int(v) for v in msg.headings),
            fuel=tuple(float(v) for v in msg.fuel),
            refuel_left=tuple(int(v) for v in msg.refuel_left),
            min_fuel=float(msg.min_fuel),
            fuel_outs=int(msg.fuel_outs),
            off_grid=int(msg.off_grid),
            obstacle=int(msg.obstacle),
            collision=int(msg.collision),
            refused=int(msg.refused),
            refuel_entries=int(msg.refuel_entries),
            refuels=int(msg.refuels),
            connected=bool(msg.connected),
            range_violations=int(msg.range_violations),
            uncertainty=float(msg.uncertainty),
            uncertainty_all=float(msg.uncertainty_all),
            shares_sent=int(msg.shares_sent),
            shares_lost=int(msg.shares_lost),
            shares_refused=int(msg.shares_refused),
        )
        score = HexScore(
            int(msg.found_true),
            int(msg.found_false),
            int(msg.found_true_union),
            int(msg.found_false_union),
        )
        out.append(HexRecord(metrics, score))
    return out


def agent_records_from_status(messages) -> list:
    """AgentRecords from ``/agent_<id>/hex/status`` messages (rclpy or a bag reader's)."""
    return [
        AgentRecord(
            step=int(msg.step),
            agent=int(msg.agent_id) - 1,
            mode=int(msg.mode),
            fuel=float(msg.fuel),
            plan_value=float(msg.plan_value),
            region_size=len(msg.region_cells),
            coverage_cost=float(msg.coverage_cost),
            total_uncertainty=float(msg.total_uncertainty),
            found=len(msg.found_cells),
            known_obstacles=int(msg.known_obstacles),
        )
        for msg in messages
    ]


def run_extra(mission, n_targets: int) -> dict:
    """What both drivers add to ``metrics.json``: the mission and the truth's size."""
    return {'mission': mission.name, 'seed': mission.seed, 'n_targets': n_targets}


#: The counters of a /metrics/hex record that never go back (totals so far, and the targets
#: declared: a declaration is never taken back).
_TOTALS = (
    'fuel_outs',
    'off_grid',
    'obstacle',
    'collision',
    'refused',
    'refuel_entries',
    'refuels',
    'shares_sent',
    'shares_lost',
    'shares_refused',
)


def _totals(rec: HexRecord) -> tuple:
    return tuple(getattr(rec.metrics, name) for name in _TOTALS) + tuple(rec.score)


def record_from_metrics(msg) -> HexRecord:
    """One ``/metrics/hex`` message as a HexRecord; ``ValueError`` when its per-agent arrays
    differ in length (:func:`records_from_metrics`) or a number is NaN (the simulator
    publishes neither)."""
    (rec,) = records_from_metrics([msg])
    m = rec.metrics
    if any(math.isnan(v) for v in (m.uncertainty, m.uncertainty_all, m.min_fuel, *m.fuel)):
        raise ValueError(f'/metrics/hex at step {m.step}: a number is NaN')
    return rec


def agent_record_from_status(msg) -> AgentRecord:
    """One ``hex/status`` message as an AgentRecord; ``ValueError`` for a mode not in
    :class:`HexMode` or a NaN (an agent publishes neither; ``plan_value`` may be inf)."""
    (rec,) = agent_records_from_status([msg])
    if rec.mode not in {int(m) for m in HexMode}:
        raise ValueError(f'hex/status mode must be one of {[int(m) for m in HexMode]}')
    floats = (rec.fuel, rec.plan_value, rec.coverage_cost, rec.total_uncertainty)
    if any(math.isnan(v) for v in floats):
        raise ValueError('hex/status: a number is NaN')
    return rec


class HexRules:
    """What the chapter 5 simulator's own ``/metrics/hex`` and ``/mission/status`` keep to
    (``hex_sim_node``; the rules :func:`coopsearch_tools.results.team_sequence` takes them
    by): the mission's team on its grid; at step 0 nothing counted yet and every agent's
    tank full (``hex.fuel``); from a step to the next, every agent in its cell or the next
    one and no total going back; a step's status says what its metrics say (positions the
    cells' centres, headings, the targets found on agent 1's map), TIMED_OUT at
    ``steps`` and RUNNING before (or the operator's states)."""

    def __init__(self, mission):
        self.ids = tuple(range(1, mission.agents.count + 1))
        self.grid = HexGrid(mission.grid.width, mission.grid.height)
        self.res = float(mission.grid.resolution_m)
        self.fuel = float(mission.hex.fuel)
        self.steps = int(mission.steps)
        self.neighbours = self.grid.neighbours()

    record = staticmethod(record_from_metrics)

    @staticmethod
    def step(rec: HexRecord) -> int:
        return rec.metrics.step

    def problem(self, rec: HexRecord, msg) -> str | None:
        m = rec.metrics
        ok = (
            tuple(int(i) for i in msg.agent_ids) == self.ids
            and all(c < self.grid.n_cells for c in m.cells)
            and all(h < N_HEADINGS for h in m.headings)
        )
        return None if ok else 'not this mission'

    def status_problem(self, status, msg) -> str | None:
        return None if status.agent_ids == self.ids else 'not this mission'

    def first(self, rec: HexRecord) -> bool:
        m = rec.metrics
        return (
            m.step == 0
            and not any(_totals(rec))
            and m.fuel == (self.fuel,) * len(self.ids)
            and not any(m.refuel_left)
        )

    def follows(self, prev: HexRecord, rec: HexRecord) -> bool:
        was, now = prev.metrics.cells, rec.metrics.cells
        return (
            rec.metrics.step == prev.metrics.step + 1
            and all(b >= a for a, b in zip(_totals(prev), _totals(rec)))
            and all(c == p or c in self.neighbours[p] for p, c in zip(was, now))
        )

    def agrees(self, rec: HexRecord, status) -> bool:
        m, s = rec.metrics, rec.score
        if status.state is MissionState.RUNNING and m.step >= self.steps:
            return False
        if status.state is MissionState.TIMED_OUT and m.step != self.steps:
            return False
        xy = self.grid.map_xy(list(m.cells), self.res)
        return (
            status.step == m.step
            and (status.found_true, status.found_false) == (s.true_first, s.false_first)
            and status.heading_index == m.headings
            and status.x_m == tuple(float(v) for v in xy[:, 0])
            and status.y_m == tuple(float(v) for v in xy[:, 1])
        )


def hex_sequence(mission, got: dict, where, dropped=None) -> tuple:
    """``(sequence, agent_records)`` of a chapter 5 mission from its messages ``got``
    (``{topic: [(t_ns, msg), ...]}`` in bag order, :func:`coopsearch_tools.results.read_topics`'s;
    ``where`` names them in errors): the simulator's own steps 0 .. K, K the step of its final
    status (its ``steps``, an abort's or a recall's end), as a
    :class:`~coopsearch_tools.results.TeamSequence` (:func:`~.results.team_sequence`
    by :class:`HexRules`), and each agent's ``hex/status`` of the steps whose actions the
    simulator applied (those before an abort's or a recall's step;
    :func:`~coopsearch_tools.results.agent_sequence`), agent by agent.  Messages published
    into the mission by anyone else that keep to neither are left out, counted by topic and
    reason into ``dropped`` (a dict, if given).  Raises ``RuntimeError`` when a step of either
    is missing."""
    from coopsearch_agent import topics
    from coopsearch_tools.results import agent_sequence, team_sequence

    dropped = {} if dropped is None else dropped
    seq = team_sequence(
        got.get(topics.METRICS_HEX, []),
        got.get(topics.STATUS, []),
        HexRules(mission),
        where,
        topics.METRICS_HEX,
        dropped,
    )
    agent_records = []
    for i in range(mission.agents.count):
        name = f'{topics.agent_ns(i + 1)}/{topics.HEX_STATUS}'
        agent_records += agent_sequence(
            got.get(name, []),
            seq.applied,
            agent_record_from_status,
            lambda rec, msg, i=i: None if rec.agent == i else 'not this mission',
            where,
            name,
            dropped,
        )
    return seq, agent_records


def hex_outputs_from_bag(
    mission, bag_dir: pathlib.Path, out: pathlib.Path, extra: dict, dropped=None
) -> dict:
    """``steps.csv``, ``agents.csv`` and ``metrics.json`` of a chapter 5 mission from its bag
    (:func:`hex_sequence`, which counts the messages left out into ``dropped``, a dict if
    given, and says when it raises ``RuntimeError``); ``metrics.json`` adds the
    operator's end (:func:`~coopsearch_tools.results.operator_end`)."""
    from coopsearch_agent import topics
    from coopsearch_tools.results import bag_counts, operator_end, read_topics

    n = mission.agents.count
    status = [f'{topics.agent_ns(i)}/{topics.HEX_STATUS}' for i in range(1, n + 1)]
    bag = read_topics(bag_dir, [topics.METRICS_HEX, topics.STATUS, topics.TARGETS, *status])
    seq, agent_records = hex_sequence(mission, bag, bag_dir, dropped)
    targets = bag[topics.TARGETS]
    n_targets = len(targets[-1][1].poses) if targets else 0
    return write_hex_outputs(
        out,
        list(seq.records),
        agent_records,
        n,
        {
            **extra,
            **run_extra(mission, n_targets),
            **operator_end(seq.final),
            'bag_message_counts': bag_counts(bag_dir),
        },
    )
