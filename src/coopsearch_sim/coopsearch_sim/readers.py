"""Readers of the simulator's messages that touch attributes only (rclpy or bag messages
alike, no message class imported): MissionStatus -> StepRecord, the truth's PoseArray -> cells."""

from __future__ import annotations

import math

from coopsearch_agent.readers import ConversionError, status_arrays
from coopsearch_sim.core.world import MissionState, StepRecord


def status_from_msg(msg) -> StepRecord:
    """The step record of a MissionStatus; a state not in :class:`MissionState` (a newer
    simulator's) is a ConversionError naming the known ones, and so are per-agent arrays that
    are not each ``live_agents`` long, agent ids not distinct and ascending, and non-finite
    positions (the simulator never publishes those)."""
    try:
        state = MissionState(int(msg.state))
    except ValueError:
        known = ', '.join(f'{s.name} ({s.value})' for s in MissionState)
        raise ConversionError(f'state must be one of {known}, got {msg.state}') from None
    n = int(msg.live_agents)
    ids, x_m, y_m, heading = status_arrays(msg)
    return StepRecord(
        step=int(msg.step),
        state=state,
        n_targets=int(msg.n_targets),
        found_true=int(msg.found_true),
        found_false=int(msg.found_false),
        live_agents=n,
        positives=int(msg.positives),
        cells_sensed=int(msg.cells_sensed),
        agent_ids=ids,
        x_m=x_m,
        y_m=y_m,
        heading_index=heading,
    )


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
