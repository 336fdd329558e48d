"""MissionStatus <-> StepRecord, and the ground-truth PoseArray <-> cells.

The ``*_from_msg`` functions read attributes only, so they work for rclpy messages and for
rosbags-deserialised ones alike, and raise :class:`ConversionError` on what they cannot map.
"""

from __future__ import annotations

import math

from geometry_msgs.msg import Pose, PoseArray

from coopsearch_agent.conversions import FRAME, ConversionError, stamp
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
    """The step record of a MissionStatus; a state not in :class:`MissionState` (a newer
    simulator's) is a ConversionError naming the known ones."""
    try:
        state = MissionState(int(msg.state))
    except ValueError:
        known = ', '.join(f'{s.name} ({s.value})' for s in MissionState)
        raise ConversionError(f'state must be one of {known}, got {msg.state}') from None
    return StepRecord(
        step=int(msg.step),
        state=state,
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


def targets_from_msg(msg, width: int, res: float) -> list:
    """The flat cell indices of the true targets in a :func:`targets_msg` PoseArray."""
    cells = []
    for p in msg.poses:
        x, y = p.position.x, p.position.y
        if not (math.isfinite(x) and math.isfinite(y) and 0 <= x < width * res and y >= 0):
            raise ConversionError(
                f'target position must be finite, in [0, {width * res}) x [0, inf) m, '
                f'got ({x}, {y})'
            )
        cells.append(int(y / res) * width + int(x / res))
    return cells
