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
the same bytes.
"""

from __future__ import annotations

import csv
import io
import json
import pathlib

from coopsearch_sim.core.hex_world import HexMetrics, HexRecord, HexScore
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


def hex_outputs_from_bag(mission, bag_dir: pathlib.Path, out: pathlib.Path, extra: dict) -> dict:
    """``steps.csv``, ``agents.csv`` and ``metrics.json`` of a chapter 5 mission from its bag.

    Raises ``RuntimeError`` when the bag misses a step of ``/metrics/hex`` or of an agent's
    ``hex/status``.
    """
    from coopsearch_agent import topics
    from coopsearch_tools.results import bag_counts, read_topics

    n = mission.agents.count
    status = [f'{topics.agent_ns(i)}/{topics.HEX_STATUS}' for i in range(1, n + 1)]
    bag = read_topics(bag_dir, [topics.METRICS_HEX, topics.TARGETS, *status])
    try:
        records = records_from_metrics([m for _, m in bag[topics.METRICS_HEX]])
    except ValueError as exc:
        raise RuntimeError(str(exc)) from None
    steps = [r.metrics.step for r in records]
    if steps != list(range(mission.steps + 1)):
        raise RuntimeError(
            f'/metrics/hex in {bag_dir} has steps {steps[:3]}...{steps[-3:]} ({len(steps)} '
            f'messages), not 0..{mission.steps}'
        )
    agent_records = []
    for name in status:
        got = agent_records_from_status([m for _, m in bag[name]])
        if [r.step for r in got] != list(range(mission.steps)):
            raise RuntimeError(f'{name} in {bag_dir} misses steps ({len(got)} messages)')
        agent_records.extend(got)
    targets = bag[topics.TARGETS]
    n_targets = len(targets[-1][1].poses) if targets else 0
    return write_hex_outputs(
        out,
        records,
        agent_records,
        n,
        {
            **extra,
            **run_extra(mission, n_targets),
            'bag_message_counts': bag_counts(bag_dir),
        },
    )
