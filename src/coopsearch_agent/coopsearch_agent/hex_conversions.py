"""Chapter 5 messages <-> the hex cores' plain values (:mod:`coopsearch_agent.core.hex.types`).

On the wire agents have 1-based ids (``/agent_<id>``); in the cores they are indices
``id - 1``.  Every reader checks what the cores would otherwise trust (ids, cells and headings
in range, finite fuel, equal array lengths) and raises :class:`ConversionError` naming the
field.
"""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from coopsearch_agent.conversions import FRAME, ConversionError, stamp
from coopsearch_agent.core.hex.grid import N_HEADINGS, HexGrid
from coopsearch_agent.core.hex.types import (
    HexAction,
    HexActionKind,
    HexMode,
    HexReading,
    HexShare,
    HexState,
)
from coopsearch_msgs.msg import HexAction as HexActionMsg
from coopsearch_msgs.msg import HexInbox, HexObservation, HexStatus
from coopsearch_msgs.msg import HexShare as HexShareMsg


def _agent(agent_id: int, n_agents: int, field: str) -> int:
    if not 1 <= agent_id <= n_agents:
        raise ConversionError(f'{field}: must be in [1, {n_agents}], got {agent_id}')
    return int(agent_id) - 1


def _cell(cell: int, grid: HexGrid, field: str, allow_none: bool = False) -> int:
    low = -1 if allow_none else 0
    if not low <= cell < grid.n_cells:
        raise ConversionError(f'{field}: must be in [{low}, {grid.n_cells - 1}], got {cell}')
    return int(cell)


def _heading(h: int, field: str) -> int:
    if not 0 <= h < N_HEADINGS:
        raise ConversionError(f'{field}: must be in [0, {N_HEADINGS - 1}], got {h}')
    return int(h)


def _fuel(f: float, field: str) -> float:
    if not (math.isfinite(f) and f >= 0):
        raise ConversionError(f'{field}: must be finite and >= 0, got {f!r}')
    return float(f)


def _mode(m: int, field: str) -> HexMode:
    try:
        return HexMode(m)
    except ValueError:
        raise ConversionError(
            f'{field}: must be one of {[int(v) for v in HexMode]}, got {m}'
        ) from None


# ---- sim -> agent ----


def observation_msg(state: HexState, reading: HexReading, dt_s: float) -> HexObservation:
    msg = HexObservation(
        agent_id=state.agent + 1,
        step=int(state.step),
        cell=int(state.cell),
        heading=int(state.heading),
        fuel=float(state.fuel),
        refuel_left=int(state.refuel_left),
        outcome=bool(reading.outcome),
        front_cell=int(reading.front_cell),
        front_blocked=bool(reading.front_blocked),
    )
    msg.header.stamp = stamp(state.step, dt_s)
    msg.header.frame_id = FRAME
    return msg


def observation_from_msg(msg, grid: HexGrid, n_agents: int) -> tuple[HexState, HexReading]:
    a = _agent(msg.agent_id, n_agents, 'agent_id')
    cell = _cell(msg.cell, grid, 'cell')
    state = HexState(
        agent=a,
        step=int(msg.step),
        cell=cell,
        heading=_heading(msg.heading, 'heading'),
        fuel=_fuel(msg.fuel, 'fuel'),
        refuel_left=int(msg.refuel_left),
    )
    reading = HexReading(
        agent=a,
        step=int(msg.step),
        cell=cell,
        outcome=int(bool(msg.outcome)),
        front_cell=_cell(msg.front_cell, grid, 'front_cell', allow_none=True),
        front_blocked=bool(msg.front_blocked),
    )
    return state, reading


# ---- agent <-> channel ----


def share_msg(share: HexShare, dt_s: float) -> HexShareMsg:
    msg = HexShareMsg(
        agent_id=share.sender + 1,
        step=int(share.step),
        cell=int(share.cell),
        heading=int(share.heading),
        fuel=float(share.fuel),
        mode=int(share.mode),
    )
    msg.header.stamp = stamp(share.step, dt_s)
    msg.reading_cells = [int(c) for c, _ in share.readings]
    msg.reading_outcomes = [bool(o) for _, o in share.readings]
    msg.obstacles = [int(c) for c in share.obstacles]
    return msg


def share_from_msg(msg, grid: HexGrid, n_agents: int) -> HexShare:
    sender = _agent(msg.agent_id, n_agents, 'agent_id')
    cells = [int(c) for c in msg.reading_cells]
    outcomes = [int(bool(o)) for o in msg.reading_outcomes]
    if len(cells) != len(outcomes):
        raise ConversionError(
            f'reading_cells: {len(cells)} cells but {len(outcomes)} reading_outcomes'
        )
    for c in cells:
        _cell(c, grid, 'reading_cells')
    obstacles = tuple(_cell(int(c), grid, 'obstacles') for c in msg.obstacles)
    return HexShare(
        sender=sender,
        step=int(msg.step),
        cell=_cell(msg.cell, grid, 'cell'),
        heading=_heading(msg.heading, 'heading'),
        fuel=_fuel(msg.fuel, 'fuel'),
        mode=_mode(msg.mode, 'mode'),
        readings=tuple(zip(cells, outcomes)),
        obstacles=obstacles,
    )


def inbox_msg(agent: int, step: int, shares, dt_s: float) -> HexInbox:
    msg = HexInbox(agent_id=int(agent) + 1, step=int(step))
    msg.header.stamp = stamp(step, dt_s)
    msg.messages = [share_msg(s, dt_s) for s in sorted(shares, key=lambda s: (s.step, s.sender))]
    return msg


# ---- agent -> sim ----


def action_msg(action: HexAction, newly_found, dt_s: float) -> HexActionMsg:
    msg = HexActionMsg(
        agent_id=action.agent + 1,
        step=int(action.step),
        action=int(action.action),
        mode=int(action.mode),
    )
    msg.header.stamp = stamp(action.step, dt_s)
    msg.newly_found = [int(c) for c in newly_found]
    return msg


def action_from_msg(msg, grid: HexGrid, n_agents: int) -> tuple[HexAction, tuple[int, ...]]:
    a = _agent(msg.agent_id, n_agents, 'agent_id')
    try:
        kind = HexActionKind(msg.action)
    except ValueError:
        raise ConversionError(
            f'action: must be one of {[int(v) for v in HexActionKind]}, got {msg.action}'
        ) from None
    found = tuple(_cell(int(c), grid, 'newly_found') for c in msg.newly_found)
    return HexAction(a, int(msg.step), kind, _mode(msg.mode, 'mode')), found


def status_msg(agent: int, step: int, fuel: float, decision, dt_s: float) -> HexStatus:
    """The agent's :class:`~coopsearch_agent.core.hex.agent.HexStep` as a ``HexStatus``."""
    msg = HexStatus(
        agent_id=int(agent) + 1,
        step=int(step),
        mode=int(decision.action.mode),
        fuel=float(fuel),
        plan_value=float(decision.value),
        coverage_cost=float(decision.coverage_cost),
        total_uncertainty=float(decision.total_uncertainty),
        known_obstacles=int(decision.known_obstacles),
    )
    msg.header.stamp = stamp(step, dt_s)
    msg.header.frame_id = FRAME
    msg.plan = [int(a) for a in decision.plan]
    msg.region_cells = [int(c) for c in np.flatnonzero(decision.region == agent)]
    msg.found_cells = [int(c) for c in decision.found]
    return msg


# ---- viewers ----

#: One colour per agent (tab10), for regions and poses.
AGENT_COLOURS = (
    (0.12, 0.47, 0.71),
    (1.00, 0.50, 0.05),
    (0.17, 0.63, 0.17),
    (0.84, 0.15, 0.16),
    (0.58, 0.40, 0.74),
    (0.55, 0.34, 0.29),
    (0.89, 0.47, 0.76),
    (0.50, 0.50, 0.50),
    (0.74, 0.74, 0.13),
    (0.09, 0.75, 0.81),
)

#: Corners of a pointy-top hexagon of unit centre spacing (circumradius 1/sqrt(3)).
_CORNERS = np.array(
    [(math.cos(math.radians(30 + 60 * k)), math.sin(math.radians(30 + 60 * k))) for k in range(6)]
) / math.sqrt(3.0)


def hex_triangles(grid: HexGrid, cells, res: float) -> list:
    """``Point`` list of a TRIANGLE_LIST drawing ``cells`` as hexagons [m], frame ``map``."""
    cells = np.asarray(cells, dtype=np.int64)
    if cells.size == 0:
        return []
    centre = grid.map_xy(cells, 1.0)
    a = centre[:, None, :] + _CORNERS[None, :, :]
    b = centre[:, None, :] + np.roll(_CORNERS, -1, axis=0)[None, :, :]
    tri = np.stack([np.repeat(centre[:, None, :], 6, axis=1), a, b], axis=2).reshape(-1, 2) * res
    return [Point(x=float(x), y=float(y)) for x, y in tri]


def region_markers(
    grid: HexGrid, agent: int, step: int, cell: int, heading: int, region_cells, res, dt_s
) -> MarkerArray:
    """The agent's region (hexagons in its colour) and its pose (an arrow), ids stable."""
    r, g, b = AGENT_COLOURS[agent % len(AGENT_COLOURS)]
    region = Marker(ns='hex_region', id=agent + 1, type=Marker.TRIANGLE_LIST, action=Marker.ADD)
    region.header.stamp = stamp(step, dt_s)
    region.header.frame_id = FRAME
    region.pose.orientation.w = 1.0
    region.scale.x = region.scale.y = region.scale.z = 1.0
    region.color = ColorRGBA(r=r, g=g, b=b, a=0.35)
    region.points = hex_triangles(grid, region_cells, res)
    pose = Marker(ns='hex_pose', id=agent + 1, type=Marker.ARROW, action=Marker.ADD)
    pose.header = region.header
    x, y = grid.map_xy([cell], res)[0]
    yaw = heading * math.pi / 3.0
    pose.pose.position.x, pose.pose.position.y = float(x), float(y)
    pose.pose.orientation.z, pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    pose.scale.x, pose.scale.y, pose.scale.z = 0.9 * res, 0.25 * res, 0.25 * res
    pose.color = ColorRGBA(r=r, g=g, b=b, a=1.0)
    return MarkerArray(markers=[region, pose])
