"""The chapter 6 simulator's messages: each agent's odometry and tick, the per-scan truth on
``/metrics/vorsearch`` and the mission's progress on ``/mission/status``.

Odometry follows the service team's (:func:`coopsearch_agent.coverage_conversions.odom_msg`,
REP 105): a double integrator has yaw 0, so its body frame is the map frame and the twist is
its map-frame velocity.  A tick (``coopsearch_msgs/CoverageTick``) names every teammate the
agent knows at the step with its position (``map_step = -1``, ``map_source = 0``: chapter 6 has
no search team's maps).  Stamps are ``step * dt_ns`` [ns].
"""

from __future__ import annotations

from geometry_msgs.msg import AccelStamped
from nav_msgs.msg import Odometry

from coopsearch_agent import coverage_conversions as cconv
from coopsearch_agent import wmr_conversions as wconv
from coopsearch_agent.conversions import FRAME
from coopsearch_msgs.msg import CoverageTick, MissionStatus, VorSearchMetrics
from coopsearch_sim.vorsearch_mission import ScanRecord


def odom_msg(stamp_ns: int, position, velocity) -> Odometry:
    """A double integrator's odometry: ``position`` [m] and ``velocity`` [m/s], yaw 0."""
    return cconv.odom_msg(
        stamp_ns,
        float(position[0]),
        float(position[1]),
        0.0,
        float(velocity[0]),
        float(velocity[1]),
    )


def tick_msg(stamp_ns: int, step: int, ids, positions) -> CoverageTick:
    """The teammates ``ids`` (ascending) an agent knows at ``step`` and their ``positions``
    ((K, 2) [m])."""
    return cconv.tick_msg(stamp_ns, step, -1, 0, ids, positions)


def metrics_msg(stamp_ns: int, rec: ScanRecord) -> VorSearchMetrics:
    msg = VorSearchMetrics(
        step=rec.step,
        error=rec.error,
        error0=rec.error0,
        error_fraction=rec.error / rec.error0 if rec.error0 > 0.0 else 0.0,
        phi_min=rec.phi_min,
        min_distance=rec.min_distance,
        collisions=rec.collisions,
        clamps=rec.clamps,
        clamps_total=rec.clamps_total,
        done=rec.done,
    )
    msg.header.stamp = cconv.ns_to_time(stamp_ns)
    msg.header.frame_id = FRAME
    msg.agent_ids = list(range(1, len(rec.x) + 1))
    msg.x, msg.y, msg.vx, msg.vy = list(rec.x), list(rec.y), list(rec.vx), list(rec.vy)
    return msg


def status_msg(stamp_ns: int, rec: ScanRecord) -> MissionStatus:
    """The mission's progress as every tool reads it: RUNNING, then FINISHED when ``E = 0``
    (every cell at or below phi*) or TIMED_OUT at the cap; there are no targets to count."""
    if not rec.done:
        state = MissionStatus.STATE_RUNNING
    elif rec.error == 0.0:
        state = MissionStatus.STATE_FINISHED
    else:
        state = MissionStatus.STATE_TIMED_OUT
    n = len(rec.x)
    msg = MissionStatus(
        step=rec.step,
        state=state,
        live_agents=n,
        agent_ids=list(range(1, n + 1)),
        x=list(rec.x),
        y=list(rec.y),
        heading_index=[0] * n,
    )
    msg.header.stamp = cconv.ns_to_time(stamp_ns)
    msg.header.frame_id = FRAME
    return msg


def accel_value(msg: AccelStamped) -> tuple:
    """``(stamp_ns, (ux, uy))`` of an agent's ``accel_cmd`` (the WMR node's reader: finite,
    frame ``map``, stamp >= 0)."""
    cmd = wconv.accel_from_msg(msg)
    return cmd.stamp_ns, (cmd.ux, cmd.uy)
