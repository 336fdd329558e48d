"""MissionStatus <-> StepRecord, and the ground-truth PoseArray."""

from __future__ import annotations

from geometry_msgs.msg import Pose, PoseArray

from coopsearch_agent.conversions import FRAME, stamp
from coopsearch_msgs.msg import MissionStatus
from coopsearch_sim.core.world import MissionState, StepRecord


def status_msg(rec: StepRecord, dt_s: float) -> MissionStatus:
    msg = MissionStatus(
        step=int(rec.step),
        state=int(rec.state),
        n_targets=int(rec.n_targets),
        found_true=int(rec.found_true),
        found_false=int(rec.found_false),
        live_agents=int(rec.live_agents),
        positives=int(rec.positives),
        cells_sensed=int(rec.cells_sensed),
        agent_ids=[int(i) for i in rec.agent_ids],
        x=[float(v) for v in rec.x_m],
        y=[float(v) for v in rec.y_m],
        heading_index=[int(v) for v in rec.heading_index],
    )
    msg.header.stamp = stamp(rec.step, dt_s)
    msg.header.frame_id = FRAME
    return msg


def status_from_msg(msg) -> StepRecord:
    """Works for rclpy messages and for rosbags-deserialised ones alike."""
    return StepRecord(
        step=int(msg.step),
        state=MissionState(int(msg.state)),
        n_targets=int(msg.n_targets),
        found_true=int(msg.found_true),
        found_false=int(msg.found_false),
        live_agents=int(msg.live_agents),
        positives=int(msg.positives),
        cells_sensed=int(msg.cells_sensed),
        agent_ids=tuple(int(i) for i in msg.agent_ids),
        x_m=tuple(float(v) for v in msg.x),
        y_m=tuple(float(v) for v in msg.y),
        heading_index=tuple(int(v) for v in msg.heading_index),
    )


def targets_msg(truth_cells, width: int, res: float) -> PoseArray:
    """True target positions (cell centres) [m] in `map`."""
    msg = PoseArray()
    msg.header.frame_id = FRAME
    for q in truth_cells:
        p = Pose()
        p.position.x = (int(q) % width + 0.5) * res
        p.position.y = (int(q) // width + 0.5) * res
        p.orientation.w = 1.0
        msg.poses.append(p)
    return msg
