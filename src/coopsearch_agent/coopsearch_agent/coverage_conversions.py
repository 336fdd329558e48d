"""Chapter 4 messages <-> plain values: a service agent's odometry, its per-step tick, its
coverage status, its markers for RViz and Foxglove (:func:`service_markers`) and the
simulator's coverage metrics.

Stamps are integer nanoseconds (``tick * dt_ns``), so pairing an odometry message with its
tick is exact.  Headings travel as quaternions and are read back with
:mod:`coopsearch_agent.core.frames`, as the in-process runner does.  Odometry follows REP 105:
the pose in ``map``, the twist in the body frame (a double integrator has yaw 0, so its body
frame is the map frame and the twist is its map-frame velocity).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import AccelStamped, Point, Quaternion
from nav_msgs.msg import Odometry
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from coopsearch_agent.conversions import FRAME, ConversionError, _finite
from coopsearch_agent.core import frames
from coopsearch_agent.core.control.wmr_sync import NS_PER_S, dt_ns  # noqa: F401 (re-exported)
from coopsearch_agent.core.grid import cells_outline
from coopsearch_agent.hex_conversions import AGENT_COLOURS
from coopsearch_msgs.msg import CoverageMetrics, CoverageStatus, CoverageTick

#: Frame of a service agent's body (the twist of its odometry).
BASE_FRAME = 'base_link'

# A service agent's markers (:func:`service_markers`): one (namespace, id = agent id) per kind.
NS_POSE = 'coverage_pose'  # CYLINDER: the robot where it is
NS_CELL = 'coverage_cell'  # LINE_LIST: outline of its local Voronoi cell (4-4)
NS_CENTROID = 'coverage_centroid'  # SPHERE: the cell's centroid C_i (4-5)
NS_GOAL = 'coverage_goal'  # LINE_LIST: from the robot to C_i, where (4-10) pulls it
#: The namespaces of every array, in its order.
NAMESPACES = (NS_POSE, NS_CELL, NS_CENTROID, NS_GOAL)
#: Heights [m] above the map: lines over the grid, the robot over the lines.
Z_LINES_M = 0.05
Z_POSE_M = 0.1


def ns_to_time(ns: int) -> Time:
    return Time(sec=int(ns) // NS_PER_S, nanosec=int(ns) % NS_PER_S)


def time_to_ns(t: Time) -> int:
    return int(t.sec) * NS_PER_S + int(t.nanosec)


@dataclass(frozen=True, eq=False)
class OdomView:
    """What a service agent reads from its odometry."""

    stamp_ns: int
    position: np.ndarray  # (2,) [m], frame map
    velocity: np.ndarray  # (2,) [m/s], frame map
    yaw: float  # [rad]


def odom_msg(stamp_ns: int, x: float, y: float, yaw: float, vx: float, vy: float) -> Odometry:
    """Pose ``(x, y, yaw)`` in ``map`` and body-frame velocity ``(vx, vy)``."""
    msg = Odometry()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = FRAME
    msg.child_frame_id = BASE_FRAME
    msg.pose.pose.position.x = float(x)
    msg.pose.pose.position.y = float(y)
    qx, qy, qz, qw = frames.quaternion_from_yaw(yaw)
    msg.pose.pose.orientation = Quaternion(x=qx, y=qy, z=qz, w=qw)
    msg.twist.twist.linear.x = float(vx)
    msg.twist.twist.linear.y = float(vy)
    return msg


def odom_view(msg: Odometry) -> OdomView:
    p, q, t = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear
    _finite('odom pose', p.x, p.y, q.x, q.y, q.z, q.w)
    _finite('odom twist', t.x, t.y)
    try:
        yaw = frames.yaw_from_quaternion(q.x, q.y, q.z, q.w)
    except ValueError as exc:
        raise ConversionError(f'odom: {exc}') from None
    vx, vy = frames.body_to_map(float(t.x), float(t.y), yaw)
    return OdomView(
        time_to_ns(msg.header.stamp), np.array([p.x, p.y], dtype=float), np.array([vx, vy]), yaw
    )


@dataclass(frozen=True, eq=False)
class TickView:
    stamp_ns: int
    tick: int
    map_step: int
    map_source: int
    heard_ids: tuple
    heard_positions: np.ndarray  # (K, 2) [m]


def tick_msg(
    stamp_ns: int, tick: int, map_step: int, map_source: int, heard_ids, heard_positions
) -> CoverageTick:
    msg = CoverageTick(tick=int(tick), map_step=int(map_step), map_source=int(map_source))
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = FRAME
    msg.heard_ids = [int(j) for j in heard_ids]
    msg.heard_positions = [
        Point(x=float(x), y=float(y))
        for x, y in np.asarray(heard_positions, dtype=float).reshape(-1, 2)
    ]
    return msg


def tick_from_msg(msg: CoverageTick) -> TickView:
    ids = tuple(int(j) for j in msg.heard_ids)
    if len(ids) != len(msg.heard_positions):
        raise ConversionError(
            f'coverage tick: {len(ids)} heard ids but {len(msg.heard_positions)} positions'
        )
    pos = np.array([[p.x, p.y] for p in msg.heard_positions], dtype=float).reshape(-1, 2)
    _finite('coverage tick heard positions', *pos.ravel())
    return TickView(
        time_to_ns(msg.header.stamp),
        int(msg.tick),
        int(msg.map_step),
        int(msg.map_source),
        ids,
        pos,
    )


def accel_msg(stamp_ns: int, accel) -> AccelStamped:
    msg = AccelStamped()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = FRAME
    msg.accel.linear.x = float(accel[0])
    msg.accel.linear.y = float(accel[1])
    return msg


def status_msg(stamp_ns: int, agent_id: int, tick: int, cmd) -> CoverageStatus:
    msg = CoverageStatus(
        agent_id=int(agent_id),
        tick=int(tick),
        mass=float(cmd.mass),
        n_cells=int(cmd.n_cells),
        cost=float(cmd.cost),
        map_step=int(cmd.map_step),
    )
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = FRAME
    msg.centroid = Point(x=float(cmd.centroid[0]), y=float(cmd.centroid[1]))
    msg.neighbour_ids = [int(j) for j in cmd.neighbours]
    return msg


def metrics_msg(stamp_ns: int, record, ids) -> CoverageMetrics:
    msg = CoverageMetrics(
        tick=int(record.tick),
        search_step=int(record.search_step),
        cost_exact=float(record.cost_exact),
        found_true=int(record.found_true),
        found_false=int(record.found_false),
    )
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = FRAME
    msg.agent_ids = [int(j) for j in ids]
    msg.x_m = [float(x) for x in record.x_m]
    msg.y_m = [float(y) for y in record.y_m]
    return msg


def service_markers(
    agent_id: int, stamp_ns: int, position, cmd, shape, resolution_m: float
) -> MarkerArray:
    """Service agent ``agent_id``'s markers at one control step, in its colour, frame ``map``:
    its position (:data:`NS_POSE`, a disc of one cell's diameter, at least 5 cm), the outline
    of its local cell (``cmd.cells`` on the grid ``shape`` of ``resolution_m`` metres:
    :data:`NS_CELL`), the centroid ``cmd.centroid`` (:data:`NS_CENTROID`) and the line from
    the robot to it (:data:`NS_GOAL`).  Every marker has the agent's id as its id, so each
    array replaces the previous one marker by marker (lifetime 0: until replaced); a cell with
    no cells (a robot off the density) has its outline sent as DELETE."""
    r, g, b = AGENT_COLOURS[(agent_id - 1) % len(AGENT_COLOURS)]
    res = float(resolution_m)
    x, y = (float(v) for v in position)
    cx, cy = (float(v) for v in cmd.centroid)

    def marker(ns: str, kind: int, alpha: float = 1.0) -> Marker:
        mk = Marker(ns=ns, id=int(agent_id), type=kind, action=Marker.ADD)
        mk.header.stamp = ns_to_time(stamp_ns)
        mk.header.frame_id = FRAME
        mk.pose.orientation.w = 1.0
        mk.color = ColorRGBA(r=r, g=g, b=b, a=alpha)
        return mk

    size = max(res, 0.05)
    pose = marker(NS_POSE, Marker.CYLINDER)
    pose.pose.position = Point(x=x, y=y, z=Z_POSE_M)
    pose.scale.x = pose.scale.y = size
    pose.scale.z = 0.2 * size
    cell = marker(NS_CELL, Marker.LINE_LIST, 0.8)
    cell.scale.x = 0.15 * size
    segments = cells_outline(cmd.cells, shape) * res
    if len(segments):
        cell.points = [
            Point(x=float(u), y=float(v), z=Z_LINES_M) for u, v in segments.reshape(-1, 2)
        ]
    else:
        cell.action = Marker.DELETE
    centroid = marker(NS_CENTROID, Marker.SPHERE)
    centroid.pose.position = Point(x=cx, y=cy, z=Z_LINES_M)
    centroid.scale.x = centroid.scale.y = centroid.scale.z = 0.5 * size
    goal = marker(NS_GOAL, Marker.LINE_LIST, 0.6)
    goal.scale.x = 0.1 * size
    goal.points = [Point(x=x, y=y, z=Z_LINES_M), Point(x=cx, y=cy, z=Z_LINES_M)]
    return MarkerArray(markers=[pose, cell, centroid, goal])
