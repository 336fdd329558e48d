"""A chapter 2-3 search agent's state as a ``visualization_msgs/MarkerArray`` for RViz and
Foxglove: one array per agent and step, on ``/agent_<id>/markers`` (latched).

Positions are the cores' grid coordinates [cells] times the resolution, in frame ``map``, as
in :mod:`coopsearch_agent.conversions`: cell ``(i, j)`` has its centre at
``((j + 0.5) res, (i + 0.5) res)`` and the agent's ``OccupancyGrid`` (origin 0, the same
resolution) covers the same squares.  Every marker has the agent's id as its id, in one
namespace per kind (:data:`NAMESPACES`), so a team's arrays never collide and each step's array
replaces the previous one marker by marker.  Lifetimes are 0 (until replaced): the topic is
latched and the agent publishes a whole array at every step, so a viewer that joins late, or
a bag replayed from its middle, shows the last state, and the final picture stays at the end.
A marker with nothing to draw (no target found yet, no regions) is sent as DELETE, not as an
empty list, which some viewers warn about.
"""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from coopsearch_agent.conversions import FRAME, stamp
from coopsearch_agent.core.frames import quaternion_from_yaw
from coopsearch_agent.core.grid import flat_centres
from coopsearch_agent.hex_conversions import AGENT_COLOURS

NS_POSE = 'pose'  # ARROW: position and heading
NS_LABEL = 'label'  # TEXT_VIEW_FACING: "agent <id>" above the arrow
NS_PLAN = 'plan'  # LINE_STRIP: the position now and the planned positions k+1..k+T
NS_FOOTPRINT = 'footprint'  # LINE_STRIP: outline of the cells the sensor reads at the pose
NS_FOUND = 'found'  # SPHERE_LIST: cells of the targets this agent holds as found
NS_REGIONS = 'regions'  # LINE_LIST: outlines of the targets' uncertainty regions (its prior)
#: The namespaces of every array, in its order.
NAMESPACES = (NS_POSE, NS_LABEL, NS_PLAN, NS_FOOTPRINT, NS_FOUND, NS_REGIONS)

#: Heights [m] above the map (z = 0), so that the markers are drawn over the grid and the arrow
#: over the lines.
Z_LINES_M = 0.05
Z_POSE_M = 0.1


def _point(x_cells: float, y_cells: float, res: float, z: float = 0.0) -> Point:
    return Point(x=float(x_cells * res), y=float(y_cells * res), z=float(z))


def _rectangle(c0: int, r0: int, nc: int, nr: int, res: float) -> list:
    """The four corners of the cells ``c0 <= j < c0 + nc``, ``r0 <= i < r0 + nr`` [m]."""
    return [
        _point(c0, r0, res, Z_LINES_M),
        _point(c0 + nc, r0, res, Z_LINES_M),
        _point(c0 + nc, r0 + nr, res, Z_LINES_M),
        _point(c0, r0 + nr, res, Z_LINES_M),
    ]


def agent_markers(
    agent_id: int,
    step: int,
    pose,
    n_headings: int,
    plan_positions,
    footprint_cells,
    found_cells,
    regions,
    width: int,
    res: float,
    dt_s: float,
) -> MarkerArray:
    """Agent ``agent_id``'s markers at ``step`` (one per namespace of :data:`NAMESPACES`).

    Parameters
    ----------
    agent_id : int
        1-based; the id of every marker, and its colour.
    step : int
        Decision step; the stamp is ``step * dt_s``.
    pose : (x, y, heading_index)
        The agent's state [cells, cells, index of ``n_headings``]; yaw ``2 pi h / n_headings``
        counter-clockwise from x, as in ``AgentState``.
    plan_positions : ((x, y), ...)
        The planned positions for steps k+1..k+T [cells] (``Decision.plan_positions``).
    footprint_cells : (N,) array_like of int
        Flat indices ``q = i * width + j`` the sensor reads at the pose (the motion model's
        ``footprint_cells``, clipped to the grid); drawn as the outline of their block.
    found_cells : (M,) array_like of int
        Flat indices of the targets declared found.
    regions : iterable of (col0, row0, n_cols, n_rows)
        The targets' uncertainty regions [cells].
    width : int
        Grid width [cells].
    res, dt_s : float
        Grid resolution [m/cell] and step period [s].
    """
    red, green, blue = AGENT_COLOURS[(agent_id - 1) % len(AGENT_COLOURS)]
    header_stamp = stamp(step, dt_s)

    def marker(ns: str, kind: int, alpha: float = 1.0) -> Marker:
        mk = Marker(ns=ns, id=int(agent_id), type=kind, action=Marker.ADD)
        mk.header.stamp = header_stamp
        mk.header.frame_id = FRAME
        mk.pose.orientation.w = 1.0
        mk.color = ColorRGBA(r=red, g=green, b=blue, a=alpha)
        return mk

    x, y, heading = pose
    arrow = marker(NS_POSE, Marker.ARROW)
    arrow.pose.position = _point(x, y, res, Z_POSE_M)
    qx, qy, qz, qw = quaternion_from_yaw(2.0 * math.pi * int(heading) / n_headings)
    arrow.pose.orientation.x, arrow.pose.orientation.y = qx, qy
    arrow.pose.orientation.z, arrow.pose.orientation.w = qz, qw
    arrow.scale.x, arrow.scale.y, arrow.scale.z = 2.0 * res, 0.5 * res, 0.5 * res

    label = marker(NS_LABEL, Marker.TEXT_VIEW_FACING)
    label.pose.position = _point(x, y + 1.5, res, Z_POSE_M)  # 1.5 cells north of the arrow
    label.scale.z = 1.2 * res  # text height
    label.text = f'agent {agent_id}'

    plan = marker(NS_PLAN, Marker.LINE_STRIP)
    plan.scale.x = 0.15 * res  # line width
    plan.points = [_point(px, py, res, Z_LINES_M) for px, py in ((x, y), *plan_positions)]

    foot = marker(NS_FOOTPRINT, Marker.LINE_STRIP, alpha=0.8)
    foot.scale.x = 0.1 * res
    cells = np.asarray(footprint_cells, dtype=np.int64)
    if cells.size:
        rows, cols = np.divmod(cells, int(width))
        c0, r0 = int(cols.min()), int(rows.min())
        corners = _rectangle(c0, r0, int(cols.max()) + 1 - c0, int(rows.max()) + 1 - r0, res)
        foot.points = corners + corners[:1]
    else:
        foot.action = Marker.DELETE

    found = marker(NS_FOUND, Marker.SPHERE_LIST)
    found.scale.x = found.scale.y = found.scale.z = 0.8 * res
    centres = flat_centres(np.asarray(found_cells, dtype=np.int64), int(width))
    found.points = [_point(cx, cy, res, Z_POSE_M) for cx, cy in centres]
    if not found.points:
        found.action = Marker.DELETE

    outline = marker(NS_REGIONS, Marker.LINE_LIST, alpha=0.6)
    outline.scale.x = 0.08 * res
    for c0, r0, nc, nr in regions:
        sw, se, ne, nw = _rectangle(c0, r0, nc, nr, res)
        outline.points += [sw, se, se, ne, ne, nw, nw, sw]
    if not outline.points:
        outline.action = Marker.DELETE
    return MarkerArray(markers=[arrow, label, plan, foot, found, outline])
