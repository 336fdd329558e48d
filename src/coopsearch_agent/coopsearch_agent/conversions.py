"""Messages <-> core dataclasses.  The only place that knows both worlds.

Positions travel in metres in the ``map`` frame (cells * resolution); the cores
work in cells.  Every ``*_from_msg`` raises :class:`ConversionError` on input
the cores must never see (non-finite numbers, wrong array sizes); range checks
against the grid stay in the cores.
"""

from __future__ import annotations

import math
from array import array

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, Pose2D, PoseStamped
from nav_msgs.msg import OccupancyGrid, Path

from coopsearch_agent.core.types import Decision, Found, Reading, Share
from coopsearch_agent.readers import (  # noqa: F401 (re-exported)
    ConversionError,
    _finite,
    action_from_msg,
    belief_layers,
    found_from_msg,
    status_arrays,
)
from coopsearch_msgs.msg import (
    AgentAction,
    AgentState,
    BeliefMap,
    FoundTarget,
    MissionStatus,
    SensorReading,
    TeamInbox,
    TeamShare,
)

FRAME = 'map'


def stamp(step: int, dt_s: float) -> Time:
    ns = int(round(step * dt_s * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _array(typecode: str, values, dtype) -> array:
    """A numpy array as the array.array rclpy stores numeric sequences in (no per-element copy)."""
    out = array(typecode)
    out.frombytes(np.ascontiguousarray(values, dtype=dtype).tobytes())
    return out


def state_msg(
    agent_id, step, x, y, heading_index, n_headings, speed, mode, res, dt_s
) -> AgentState:
    msg = AgentState(
        agent_id=int(agent_id),
        step=int(step),
        heading_index=int(heading_index),
        speed=float(speed * res),
        mode=int(mode),
    )
    msg.header.stamp = stamp(step, dt_s)
    msg.header.frame_id = FRAME
    msg.pose = Pose2D(
        x=float(x * res), y=float(y * res), theta=float(heading_index * 2 * math.pi / n_headings)
    )
    return msg


def state_from_msg(msg: AgentState, res: float) -> tuple:
    """``(agent_id, step, x, y, heading_index)`` in cells."""
    _finite('pose', msg.pose.x, msg.pose.y, msg.pose.theta)
    _finite('speed', msg.speed)
    return (
        int(msg.agent_id),
        int(msg.step),
        msg.pose.x / res,
        msg.pose.y / res,
        int(msg.heading_index),
    )


def reading_msg(r: Reading, res: float, dt_s: float, n_headings: int) -> SensorReading:
    msg = SensorReading(
        agent_id=int(r.agent_id),
        step=int(r.step),
        seq=int(r.seq),
        kind=SensorReading.KIND_WHOLE_FOOTPRINT if r.whole else SensorReading.KIND_PER_CELL,
    )
    msg.header.stamp = stamp(r.step, dt_s)
    msg.header.frame_id = FRAME
    msg.sensor_pose = Pose2D(
        x=float(r.x * res),
        y=float(r.y * res),
        theta=float(r.heading_index * 2 * math.pi / n_headings),
    )
    msg.cells = _array('I', r.cells, np.uint32)
    msg.outcomes = _array('B', r.outcomes, np.uint8)
    return msg


def reading_from_msg(msg: SensorReading, res: float, n_headings: int) -> Reading:
    _finite('sensor_pose', msg.sensor_pose.x, msg.sensor_pose.y, msg.sensor_pose.theta)
    if msg.kind not in (SensorReading.KIND_PER_CELL, SensorReading.KIND_WHOLE_FOOTPRINT):
        raise ConversionError(
            f'kind must be KIND_PER_CELL (0) or KIND_WHOLE_FOOTPRINT (1), got {msg.kind}'
        )
    whole = msg.kind == SensorReading.KIND_WHOLE_FOOTPRINT
    cells = np.asarray(msg.cells, dtype=np.int64)
    outcomes = np.asarray(msg.outcomes, dtype=np.int64)
    if whole and outcomes.size != 1:
        raise ConversionError(f'a whole-footprint reading has one outcome, got {outcomes.size}')
    if not whole and cells.shape != outcomes.shape:
        raise ConversionError(
            f'cells ({cells.size}) and outcomes ({outcomes.size}) differ in length'
        )
    if cells.size > 1 and not np.all(np.diff(cells) > 0):
        # as the message defines them: a footprint lists each cell once, ascending
        raise ConversionError('cells must be sorted ascending without duplicates')
    heading = int(round(msg.sensor_pose.theta / (2 * math.pi / n_headings))) % n_headings
    return Reading(
        agent_id=int(msg.agent_id),
        step=int(msg.step),
        seq=int(msg.seq),
        x=msg.sensor_pose.x / res,
        y=msg.sensor_pose.y / res,
        heading_index=heading,
        cells=cells,
        outcomes=outcomes,
        whole=whole,
    )


def found_msg(f: Found) -> FoundTarget:
    return FoundTarget(
        target_id=int(f.target_id),
        cell=int(f.cell),
        probability=float(f.probability),
        step=int(f.step),
        agent_id=int(f.agent_id),
    )


def share_msg(
    s: Share, res: float, dt_s: float, n_headings: int, speed: float, mode: int
) -> TeamShare:
    msg = TeamShare(agent_id=int(s.agent_id), step=int(s.step))
    msg.header.stamp = stamp(s.step, dt_s)
    msg.header.frame_id = FRAME
    msg.state = state_msg(
        s.agent_id, s.step, s.x, s.y, s.heading_index, n_headings, speed, mode, res, dt_s
    )
    msg.readings = [reading_msg(r, res, dt_s, n_headings) for r in s.readings]
    msg.found = [found_msg(f) for f in s.found]
    msg.intent = [Point(x=float(x * res), y=float(y * res), z=0.0) for x, y in s.intent]
    msg.plan = [int(t) for t in s.plan]
    ranges = [(j, lo, hi) for j, rs in s.digest for lo, hi in rs]
    msg.digest_agent = _array('I', [j for j, _, _ in ranges], np.uint32)
    msg.digest_lo = _array('Q', [lo for _, lo, _ in ranges], np.uint64)
    msg.digest_hi = _array('Q', [hi for _, _, hi in ranges], np.uint64)
    return msg


def digest_from_msg(msg: TeamShare) -> tuple:
    """A share's digest ``((agent_id, ((lo, hi), ...)), ...)`` from its three arrays, grouped
    by agent in the order the agents first appear (the share check refuses a bad order)."""
    n = len(msg.digest_agent)
    if not len(msg.digest_lo) == len(msg.digest_hi) == n:
        raise ConversionError(
            f'digest arrays differ in length: {n} agents, {len(msg.digest_lo)} lo, '
            f'{len(msg.digest_hi)} hi'
        )
    out: dict[int, list] = {}
    for j, lo, hi in zip(msg.digest_agent, msg.digest_lo, msg.digest_hi):
        out.setdefault(int(j), []).append((int(lo), int(hi)))
    return tuple((j, tuple(rs)) for j, rs in out.items())


def share_from_msg(msg: TeamShare, res: float, n_headings: int) -> Share:
    agent_id, step, x, y, h = state_from_msg(msg.state, res)
    for p in msg.intent:
        _finite('intent', p.x, p.y)
    if any(t not in (-1, 0, 1) for t in msg.plan):
        raise ConversionError(f'plan turns must be -1, 0 or +1, got {list(msg.plan)}')
    return Share(
        agent_id=int(msg.agent_id),
        step=int(msg.step),
        x=x,
        y=y,
        heading_index=h,
        readings=tuple(reading_from_msg(r, res, n_headings) for r in msg.readings),
        found=tuple(found_from_msg(f) for f in msg.found),
        intent=tuple((p.x / res, p.y / res) for p in msg.intent),
        plan=tuple(int(t) for t in msg.plan),
        digest=digest_from_msg(msg),
    )


def inbox_msg(agent_id: int, step: int, shares: list, dt_s: float) -> TeamInbox:
    msg = TeamInbox(agent_id=int(agent_id), step=int(step), messages=list(shares))
    msg.header.stamp = stamp(step, dt_s)
    msg.header.frame_id = FRAME
    return msg


def action_msg(agent_id: int, d: Decision, res: float, dt_s: float) -> AgentAction:
    msg = AgentAction(
        agent_id=int(agent_id),
        step=int(d.step),
        turn=int(d.turn),
        expected_gain=float(d.expected_gain),
        plan=[int(t) for t in d.plan],
        decision_time_s=float(d.decision_time_s),
    )
    msg.header.stamp = stamp(d.step, dt_s)
    msg.header.frame_id = FRAME
    msg.plan_positions = [
        Point(x=float(x * res), y=float(y * res), z=0.0) for x, y in d.plan_positions
    ]
    msg.newly_found = [found_msg(f) for f in d.newly_found]
    return msg


#: MissionStatus states after which nothing more happens.
_OVER = (
    MissionStatus.STATE_FINISHED,
    MissionStatus.STATE_TIMED_OUT,
    MissionStatus.STATE_ABORTED,
    MissionStatus.STATE_RECALLED,
)
_UNDERWAY = (
    MissionStatus.STATE_WAITING,
    MissionStatus.STATE_RUNNING,
    MissionStatus.STATE_RETURNING,
)


def mission_over(msg: MissionStatus) -> bool:
    """True when the status says the mission has ended (FINISHED, TIMED_OUT, ABORTED or
    RECALLED), False while it is WAITING, RUNNING or RETURNING (recalled, flying home); a state
    this code does not know is a :class:`ConversionError`, so a newer simulator's state is
    refused, not taken for either."""
    if msg.state in _OVER:
        return True
    if msg.state in _UNDERWAY:
        return False
    raise ConversionError(
        'state must be WAITING (0), RUNNING (1), FINISHED (2), TIMED_OUT (3), ABORTED (4), '
        f'RETURNING (5) or RECALLED (6), got {msg.state}'
    )


def plan_path(d: Decision, x: float, y: float, res: float, dt_s: float) -> Path:
    path = Path()
    path.header.stamp = stamp(d.step, dt_s)
    path.header.frame_id = FRAME
    for k, (px, py) in enumerate(((x, y),) + tuple(d.plan_positions)):
        ps = PoseStamped()
        ps.header.stamp = stamp(d.step + k, dt_s)
        ps.header.frame_id = FRAME
        ps.pose.position = Point(x=float(px * res), y=float(py * res), z=0.0)
        path.poses.append(ps)
    return path


def belief_msg(
    agent_id: int,
    step: int,
    version: int,
    layers: np.ndarray,
    names: list,
    res: float,
    dt_s: float,
    double: bool = False,
) -> BeliefMap:
    """A snapshot of an agent's maps; ``double``: in float64 (``data64``) instead of float32."""
    n, h, w = layers.shape
    msg = BeliefMap(
        agent_id=int(agent_id),
        step=int(step),
        version=int(version),
        resolution=float(res),
        width=int(w),
        height=int(h),
        layer_names=list(names),
    )
    msg.header.stamp = stamp(step, dt_s)
    msg.header.frame_id = FRAME
    msg.origin = Pose()
    msg.origin.orientation.w = 1.0
    if double:
        msg.data64 = _array('d', layers.ravel(), np.float64)
    else:
        msg.data = _array('f', layers.ravel(), np.float32)
    return msg


def occupancy_grid(step: int, search_value: np.ndarray, res: float, dt_s: float) -> OccupancyGrid:
    """The search value of a map as an OccupancyGrid for RViz and Foxglove: 0..100 = the cell's
    share of the largest value (the probability maps themselves are in BeliefMap)."""
    h, w = search_value.shape
    top = float(search_value.max())
    scaled = np.zeros((h, w)) if top <= 0 else search_value / top * 100.0
    msg = OccupancyGrid()
    msg.header.stamp = stamp(step, dt_s)
    msg.header.frame_id = FRAME
    msg.info.resolution = float(res)
    msg.info.width = int(w)
    msg.info.height = int(h)
    msg.info.origin.orientation.w = 1.0
    msg.data = _array('b', np.clip(np.round(scaled), 0, 100).ravel(), np.int8)
    return msg
