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
(every value float64 on the wire), so both write the same bytes (:func:`vorsearch_sequence`:
the simulator's and the agents' own messages, up to the mission's end, an abort's or a
recall's too).
"""

from __future__ import annotations

import csv
import io
import json
import math
import pathlib

from coopsearch_agent.core.vorsearch.control import Mode
from coopsearch_sim.core.world import MissionState
from coopsearch_sim.vorsearch_mission import ScanRecord, vorsearch_setup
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


def record_from_metrics(msg) -> ScanRecord:
    """One ``/metrics/vorsearch`` message as a ScanRecord; ``ValueError`` when its per-agent
    arrays differ in length (:func:`records_from_metrics`) or a number is NaN or, but the
    smallest distance (inf for one agent), infinite (the simulator publishes neither)."""
    (rec,) = records_from_metrics([msg])
    values = (rec.error, rec.error0, rec.phi_min, *rec.x, *rec.y, *rec.vx, *rec.vy)
    if not all(math.isfinite(v) for v in values) or math.isnan(rec.min_distance):
        raise ValueError(f'/metrics/vorsearch at step {rec.step}: a number is not finite')
    return rec


def agent_record_from_status(msg) -> AgentStepRecord:
    """One ``vorsearch/status`` message as an AgentStepRecord; ``ValueError`` for a mode not
    in :class:`Mode` (``steps.csv`` names it) or a NaN (an agent publishes neither;
    ``min_distance`` is inf when it knows no teammate)."""
    (rec,) = agent_records_from_status([msg])
    if rec.mode not in {int(m) for m in Mode}:
        raise ValueError(f'vorsearch/status mode must be one of {[int(m) for m in Mode]}')
    floats = (
        *(rec.q_star or ()),
        rec.mass,
        *rec.centroid,
        rec.error_inner,
        rec.error_total,
        rec.ux,
        rec.uy,
        rec.min_distance,
    )
    if any(math.isnan(v) for v in floats):
        raise ValueError('vorsearch/status: a number is NaN')
    return rec


class VorSearchRules:
    """What the chapter 6 simulator's own ``/metrics/vorsearch`` and ``/mission/status``
    keep to (``vorsearch_sim_node``; the rules :func:`coopsearch_tools.results.team_sequence`
    takes them by): the mission's team inside its walls; at step 0 every agent at its start
    (:func:`~coopsearch_sim.vorsearch_mission.vorsearch_setup`) and no clamp yet; from a step
    to the next, the same E0, the clamps adding up, and none after a scan marked done; a
    step's status has its metrics' positions, RUNNING while no scan is marked done, then
    FINISHED (E = 0) or TIMED_OUT (or the operator's states: RETURNING on the way home, the
    flight's last scan done and RECALLED)."""

    def __init__(self, mission):
        setup = vorsearch_setup(mission)
        self.ids = setup.ids
        self.starts = (
            tuple(float(v) for v in setup.positions[:, 0]),
            tuple(float(v) for v in setup.positions[:, 1]),
        )
        self.box = (setup.params.width_m, setup.params.height_m)

    record = staticmethod(record_from_metrics)

    @staticmethod
    def step(rec: ScanRecord) -> int:
        return rec.step

    def problem(self, rec: ScanRecord, msg) -> str | None:
        w, h = self.box
        ok = (
            tuple(int(i) for i in msg.agent_ids) == self.ids
            and all(0.0 <= x <= w for x in rec.x)
            and all(0.0 <= y <= h for y in rec.y)
        )
        return None if ok else 'not this mission'

    def status_problem(self, status, msg) -> str | None:
        ok = status.agent_ids == self.ids and (status.n_targets, status.found_true) == (0, 0)
        return None if ok else 'not this mission'

    def first(self, rec: ScanRecord) -> bool:
        return rec.step == 0 and (rec.x, rec.y) == self.starts and rec.clamps_total == 0

    @staticmethod
    def follows(prev: ScanRecord, rec: ScanRecord) -> bool:
        return (
            rec.step == prev.step + 1
            and not prev.done
            and rec.error0 == prev.error0
            and rec.clamps_total == prev.clamps_total + rec.clamps
        )

    @staticmethod
    def agrees(rec: ScanRecord, status) -> bool:
        want = {
            MissionState.RUNNING: not rec.done,
            MissionState.FINISHED: rec.done and rec.error == 0.0,
            MissionState.TIMED_OUT: rec.done and rec.error != 0.0,
            MissionState.RETURNING: not rec.done,
            MissionState.RECALLED: rec.done,
        }
        return (
            want.get(status.state, False)
            and status.step == rec.step
            and (status.x_m, status.y_m) == (rec.x, rec.y)
        )


def vorsearch_sequence(mission, got: dict, where, dropped=None) -> tuple:
    """``(sequence, agent_records)`` of a chapter 6 mission from its messages ``got``
    (``{topic: [(t_ns, msg), ...]}`` in bag order, :func:`coopsearch_tools.results.read_topics`'s;
    ``where`` names them in errors): the simulator's own scans 0 .. K, K the step of its
    final status (the scan marked done, an abort's step, a recall's end), as a
    :class:`~coopsearch_tools.results.TeamSequence` (:func:`~.results.team_sequence`
    by :class:`VorSearchRules`), and each agent's ``vorsearch/status`` of the steps whose
    commands the simulator applied (those before the last scan, an abort's or a recall's
    step; :func:`~coopsearch_tools.results.agent_sequence`), agent by agent.  Messages
    published into the mission by anyone else that keep to neither are left out, counted by
    topic and reason into ``dropped`` (a dict, if given).  Raises ``RuntimeError`` when a
    step of either is missing."""
    from coopsearch_agent import topics
    from coopsearch_tools.results import agent_sequence, team_sequence

    dropped = {} if dropped is None else dropped
    seq = team_sequence(
        got.get(topics.METRICS_VORSEARCH, []),
        got.get(topics.STATUS, []),
        VorSearchRules(mission),
        where,
        topics.METRICS_VORSEARCH,
        dropped,
    )
    agent_records = []
    for i in range(1, mission.agents.count + 1):
        name = f'{topics.agent_ns(i)}/{topics.VORSEARCH_STATUS}'
        agent_records += agent_sequence(
            got.get(name, []),
            seq.applied,
            agent_record_from_status,
            lambda rec, msg, i=i: None if rec.agent_id == i else 'not this mission',
            where,
            name,
            dropped,
        )
    return seq, agent_records


def vorsearch_outputs_from_bag(
    mission, bag_dir: pathlib.Path, out: pathlib.Path, extra, dropped=None
) -> dict:
    """``steps.csv``, ``agents.csv`` and ``metrics.json`` of a chapter 6 mission from its bag
    (:func:`vorsearch_sequence`, which counts the messages left out into ``dropped``, a dict
    if given, and says when it raises ``RuntimeError``); ``metrics.json`` adds the
    operator's end (:func:`~coopsearch_tools.results.operator_end`)."""
    from coopsearch_agent import topics
    from coopsearch_tools.results import bag_counts, operator_end, read_topics

    n = mission.agents.count
    status = [f'{topics.agent_ns(i)}/{topics.VORSEARCH_STATUS}' for i in range(1, n + 1)]
    bag = read_topics(bag_dir, [topics.METRICS_VORSEARCH, topics.STATUS, *status])
    seq, agent_records = vorsearch_sequence(mission, bag, bag_dir, dropped)
    return write_vorsearch_outputs(
        out,
        list(seq.records),
        agent_records,
        n,
        mission.vorsearch.dt_s,
        {
            **extra,
            **run_extra(mission),
            **operator_end(seq.final),
            'bag_message_counts': bag_counts(bag_dir),
        },
    )
