"""What a chapter 6 mission leaves behind.

* ``steps.csv``: one row per scan k (``t = k dt``), the simulator's truth: E (O6-2), E / E0, the
  smallest phi, the smallest pairwise distance, the pairs at ``d <= 2 r_o`` (O6-9), the wall
  clamps of the move into k (O6-7), and per agent its position and velocity at k and the command
  of step k (the mode's name, ``|u|`` [m/s^2] and whether it was saturated; blank on the last
  row, after which no command follows);
* ``agents.csv``: one row per agent per control step, its status (mode, stall, q*, M', C', the
  cell's size, e', e, the command, collisions and the nearest teammate it knows);
* ``metrics.json``: the final numbers (times to 50 %, 10 %, 1 % and 0 of E0, the smallest
  distance, collisions, clamps, the saturated share, mean |u| and |v|, mode switches).

The in-process runner writes them from its records; ``coopsearch launch`` rebuilds the same
records from the bag's ``/metrics/vorsearch`` and ``/agent_<id>/vorsearch/status`` messages
(every value float64 on the wire), so both write the same bytes.
"""

from __future__ import annotations

import csv
import io
import json
import math
import pathlib

from coopsearch_agent.core.vorsearch.control import Mode
from coopsearch_sim.vorsearch_mission import ScanRecord
from coopsearch_tools.vorsearch_runner import AgentStepRecord

STEP_COLUMNS = (
    'step',
    't_s',
    'error',
    'error_fraction',
    'phi_min',
    'min_distance',
    'collisions',
    'clamps',
)
AGENT_STEP_COLUMNS = ('x', 'y', 'vx', 'vy', 'mode', 'u', 'saturated')
AGENT_COLUMNS = (
    'step',
    'agent_id',
    'mode',
    'stalled',
    'q_star_x',
    'q_star_y',
    'mass',
    'centroid_x',
    'centroid_y',
    'n_cells',
    'error_inner',
    'error_total',
    'u_x',
    'u_y',
    'u',
    'saturated',
    'collisions',
    'min_distance',
    'governed',
    'infeasible',
)
#: Fractions of E0 whose first time is reported (0: E = 0, every cell at or below phi*).
FRACTIONS = (0.5, 0.1, 0.01, 0.0)


def _cell(v) -> str:
    """Floats as Python's shortest round-trip repr (identical bits, identical text); None blank."""
    if v is None:
        return ''
    if isinstance(v, bool):
        return str(int(v))
    return repr(v) if isinstance(v, float) else str(v)


def norm(x: float, y: float) -> float:
    """``|(x, y)|`` = ``sqrt(x^2 + y^2)`` (one formula for both drivers)."""
    return math.sqrt(x * x + y * y)


def t_s(step: int, dt_s: float) -> float:
    return round(step * dt_s, 9)


def fraction(rec: ScanRecord) -> float:
    """``E / E0`` (0 when E0 = 0)."""
    return rec.error / rec.error0 if rec.error0 > 0.0 else 0.0


def _by_step(agent_records) -> dict:
    out: dict = {}
    for r in agent_records:
        out.setdefault(r.step, {})[r.agent_id] = r
    return out


def steps_csv_text(records, agent_records, n_agents: int, dt_s: float) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator='\n')
    head = list(STEP_COLUMNS)
    for j in range(1, n_agents + 1):
        head += [f'agent_{j}_{c}' for c in AGENT_STEP_COLUMNS]
    w.writerow(head)
    cmds = _by_step(agent_records)
    for r in records:
        row = [
            r.step,
            t_s(r.step, dt_s),
            r.error,
            fraction(r),
            r.phi_min,
            r.min_distance,
            r.collisions,
            r.clamps,
        ]
        step_cmds = cmds.get(r.step, {})
        for k, j in enumerate(range(1, n_agents + 1)):
            a = step_cmds.get(j)
            row += [r.x[k], r.y[k], r.vx[k], r.vy[k]]
            if a is None:
                row += [None, None, None]
            else:
                row += [Mode(a.mode).name, norm(a.ux, a.uy), a.saturated]
        w.writerow([_cell(v) for v in row])
    return buf.getvalue()


def agents_csv_text(agent_records) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator='\n')
    w.writerow(AGENT_COLUMNS)
    for r in sorted(agent_records, key=lambda r: (r.step, r.agent_id)):
        q = r.q_star or (None, None)
        w.writerow(
            _cell(v)
            for v in (
                r.step,
                r.agent_id,
                Mode(r.mode).name,
                r.stalled,
                q[0],
                q[1],
                r.mass,
                r.centroid[0],
                r.centroid[1],
                r.n_cells,
                r.error_inner,
                r.error_total,
                r.ux,
                r.uy,
                norm(r.ux, r.uy),
                r.saturated,
                r.collisions,
                r.min_distance,
                r.governed,
                r.infeasible,
            )
        )
    return buf.getvalue()


def _finite_or_none(v: float):
    return v if math.isfinite(v) else None


def vorsearch_summary(records, agent_records, n_agents: int, dt_s: float) -> dict:
    """The final numbers of a run (JSON-ready: an unreached time or an infinite distance is
    null)."""
    last = records[-1]
    e0 = last.error0
    times = {}
    for f in FRACTIONS:
        hit = next((r.step for r in records if r.error <= f * e0), None)
        times[f'time_to_{f:g}_s'] = None if hit is None else t_s(hit, dt_s)
    ordered = sorted(agent_records, key=lambda r: (r.agent_id, r.step))
    switches, u_sum, v_sum = {}, 0.0, 0.0
    by_id = {r.step: r for r in records}
    for r in ordered:
        switches.setdefault(r.agent_id, [])
        switches[r.agent_id].append(r.mode)
        u_sum += norm(r.ux, r.uy)
        s = by_id[r.step]
        k = r.agent_id - 1
        v_sum += norm(s.vx[k], s.vy[k])
    n_cmd = len(agent_records)
    return {
        'steps': last.step,
        't_final_s': t_s(last.step, dt_s),
        'n_agents': n_agents,
        'e0': e0,
        'error_final': last.error,
        'error_fraction_final': fraction(last),
        'reached_zero': last.error == 0.0,
        **times,
        'min_distance': _finite_or_none(min(r.min_distance for r in records)),
        'collision_scans': sum(r.collisions > 0 for r in records),
        'collisions_max': max(r.collisions for r in records),
        'clamps': last.clamps_total,
        'saturated_fraction': sum(r.saturated for r in agent_records) / n_cmd if n_cmd else 0.0,
        'stalls': sum(r.stalled for r in agent_records),
        'governed_fraction': sum(r.governed for r in agent_records) / n_cmd if n_cmd else 0.0,
        'infeasible_steps': sum(r.infeasible for r in agent_records),
        'mean_u': u_sum / n_cmd if n_cmd else 0.0,
        'mean_v': v_sum / n_cmd if n_cmd else 0.0,
        'mode_switches': [
            sum(a != b for a, b in zip(m, m[1:])) for _, m in sorted(switches.items())
        ],
        'mode_steps': {mode.name: sum(r.mode == mode for r in agent_records) for mode in Mode},
    }


def write_vorsearch_outputs(out, records, agent_records, n_agents: int, dt_s: float, extra):
    """``steps.csv``, ``agents.csv`` and ``metrics.json`` (the summary plus ``extra``)."""
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'steps.csv').write_text(steps_csv_text(records, agent_records, n_agents, dt_s))
    (out / 'agents.csv').write_text(agents_csv_text(agent_records))
    summary = {**vorsearch_summary(records, agent_records, n_agents, dt_s), **extra}
    (out / 'metrics.json').write_text(json.dumps(summary, indent=2, sort_keys=True) + '\n')
    return summary


def run_extra(mission) -> dict:
    """What both drivers add to ``metrics.json``."""
    x = mission.vorsearch
    return {
        'mission': mission.name,
        'seed': mission.seed,
        'scenario': x.scenario,
        'starts': x.starts,
        'mass_scale': x.mass_scale,
        'safety': x.safety,
    }


# ---- from a bag ----


def _tuple(values, n: int, what: str) -> tuple:
    out = tuple(float(v) for v in values)
    if len(out) != n:
        raise ValueError(f'{what} has {len(out)} entries for {n} agent_ids')
    return out


def records_from_metrics(messages) -> list:
    """ScanRecords from ``/metrics/vorsearch`` messages (rclpy or a bag reader's)."""
    out = []
    for msg in messages:
        n = len(msg.agent_ids)
        where = f'/metrics/vorsearch at step {msg.step}'
        out.append(
            ScanRecord(
                step=int(msg.step),
                error=float(msg.error),
                error0=float(msg.error0),
                phi_min=float(msg.phi_min),
                min_distance=float(msg.min_distance),
                collisions=int(msg.collisions),
                clamps=int(msg.clamps),
                clamps_total=int(msg.clamps_total),
                done=bool(msg.done),
                x=_tuple(msg.x, n, f'{where}: x'),
                y=_tuple(msg.y, n, f'{where}: y'),
                vx=_tuple(msg.vx, n, f'{where}: vx'),
                vy=_tuple(msg.vy, n, f'{where}: vy'),
            )
        )
    return out


def agent_records_from_status(messages) -> list:
    """AgentStepRecords from ``/agent_<id>/vorsearch/status`` messages (rclpy or a bag
    reader's)."""
    return [
        AgentStepRecord(
            step=int(msg.step),
            agent_id=int(msg.agent_id),
            mode=int(msg.mode),
            stalled=bool(msg.stalled),
            q_star=(float(msg.q_star.x), float(msg.q_star.y)) if msg.has_q_star else None,
            mass=float(msg.mass),
            centroid=(float(msg.centroid.x), float(msg.centroid.y)),
            n_cells=int(msg.n_cells),
            error_inner=float(msg.error_inner),
            error_total=float(msg.error_total),
            ux=float(msg.accel.x),
            uy=float(msg.accel.y),
            saturated=bool(msg.saturated),
            collisions=int(msg.collisions),
            min_distance=float(msg.min_distance),
            governed=bool(msg.governed),
            infeasible=bool(msg.governor_infeasible),
        )
        for msg in messages
    ]


def vorsearch_outputs_from_bag(mission, bag_dir: pathlib.Path, out: pathlib.Path, extra) -> dict:
    """``steps.csv``, ``agents.csv`` and ``metrics.json`` of a chapter 6 mission from its bag.

    Raises ``RuntimeError`` when the bag misses a scan of ``/metrics/vorsearch`` (they must run
    0, 1, ... up to the one marked done) or a step of an agent's ``vorsearch/status``.
    """
    from coopsearch_agent import topics
    from coopsearch_tools.results import bag_counts, read_topics

    n = mission.agents.count
    status = [f'{topics.agent_ns(i)}/{topics.VORSEARCH_STATUS}' for i in range(1, n + 1)]
    bag = read_topics(bag_dir, [topics.METRICS_VORSEARCH, *status])
    try:
        records = records_from_metrics([m for _, m in bag[topics.METRICS_VORSEARCH]])
    except ValueError as exc:
        raise RuntimeError(str(exc)) from None
    steps = [r.step for r in records]
    if not records or steps != list(range(len(records))) or not records[-1].done:
        raise RuntimeError(
            f'{topics.METRICS_VORSEARCH} in {bag_dir} has steps {steps[:3]}...{steps[-3:]} '
            f'({len(steps)} messages), not 0..K up to the last scan'
        )
    agent_records = []
    for name in status:
        got = agent_records_from_status([m for _, m in bag[name]])
        if [r.step for r in got] != list(range(len(records) - 1)):
            raise RuntimeError(f'{name} in {bag_dir} misses steps ({len(got)} messages)')
        agent_records.extend(got)
    return write_vorsearch_outputs(
        out,
        records,
        agent_records,
        n,
        mission.vorsearch.dt_s,
        {**extra, **run_extra(mission), 'bag_message_counts': bag_counts(bag_dir)},
    )
