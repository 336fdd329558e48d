"""MissionStatus <-> StepRecord, and the ground-truth PoseArray <-> cells.

The ``*_from_msg`` functions read attributes only, so they work for rclpy messages and for
rosbags-deserialised ones alike, and raise :class:`ConversionError` on what they cannot map.
"""

from __future__ import annotations

from geometry_msgs.msg import Pose, PoseArray

from coopsearch_agent.conversions import FRAME, stamp
from coopsearch_msgs.msg import MissionStatus
from coopsearch_sim.core.world import StepRecord
from coopsearch_sim.readers import status_from_msg, targets_from_msg  # noqa: F401 (re-exported)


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
