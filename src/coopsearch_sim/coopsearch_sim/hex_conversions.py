"""The chapter 5 simulator's messages: metrics, mission status and the obstacle truth."""

from __future__ import annotations

from geometry_msgs.msg import Pose, PoseArray
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from coopsearch_agent.conversions import FRAME, stamp
from coopsearch_agent.core.hex.grid import HexGrid
from coopsearch_agent.hex_conversions import hex_triangles
from coopsearch_msgs.msg import HexMetrics, MissionStatus


def metrics_msg(record, dt_s: float) -> HexMetrics:
    """A :class:`~coopsearch_tools.hex_runner.HexRecord`-shaped record (metrics, score)."""
    m, s = record.metrics, record.score
    msg = HexMetrics(
        step=int(m.step),
        found_true=int(s.true_first),
        found_false=int(s.false_first),
        found_true_union=int(s.true_union),
        found_false_union=int(s.false_union),
        uncertainty=float(m.uncertainty),
        uncertainty_all=float(m.uncertainty_all),
        min_fuel=float(m.min_fuel),
        fuel_outs=int(m.fuel_outs),
        off_grid=int(m.off_grid),
        obstacle=int(m.obstacle),
        collision=int(m.collision),
        refused=int(m.refused),
        refuel_entries=int(m.refuel_entries),
        refuels=int(m.refuels),
        connected=bool(m.connected),
        range_violations=int(m.range_violations),
        shares_sent=int(m.shares_sent),
        shares_lost=int(m.shares_lost),
        shares_refused=int(m.shares_refused),
    )
    msg.header.stamp = stamp(m.step, dt_s)
    msg.header.frame_id = FRAME
    msg.agent_ids = list(range(1, len(m.cells) + 1))
    msg.cells = [int(c) for c in m.cells]
    msg.headings = [int(h) for h in m.headings]
    msg.fuel = [float(f) for f in m.fuel]
    msg.refuel_left = [int(r) for r in m.refuel_left]
    return msg


def hex_status_msg(record, grid: HexGrid, n_targets: int, done: bool, res, dt_s) -> MissionStatus:
    """The mission's progress as every tool reads it (``found`` on agent 1's map, O5-12); a
    chapter 5 mission always runs its ``steps`` (L1989), so it ends TIMED_OUT."""
    m, s = record.metrics, record.score
    xy = grid.map_xy(list(m.cells), res)
    msg = MissionStatus(
        step=int(m.step),
        state=MissionStatus.STATE_TIMED_OUT if done else MissionStatus.STATE_RUNNING,
        n_targets=int(n_targets),
        found_true=int(s.true_first),
        found_false=int(s.false_first),
        live_agents=len(m.cells),
        agent_ids=list(range(1, len(m.cells) + 1)),
        x=[float(v) for v in xy[:, 0]],
        y=[float(v) for v in xy[:, 1]],
        heading_index=[int(h) for h in m.headings],
    )
    msg.header.stamp = stamp(m.step, dt_s)
    msg.header.frame_id = FRAME
    return msg


def hex_targets_msg(grid: HexGrid, cells, res: float) -> PoseArray:
    """True target positions (hex centres) [m] in ``map``."""
    msg = PoseArray()
    msg.header.frame_id = FRAME
    for x, y in grid.map_xy(list(cells), res) if len(cells) else []:
        p = Pose()
        p.position.x, p.position.y = float(x), float(y)
        p.orientation.w = 1.0
        msg.poses.append(p)
    return msg


def obstacle_markers(grid: HexGrid, cells, bases, res: float) -> MarkerArray:
    """The obstacle truth (dark hexagons) and the bases (blue), for RViz and Foxglove."""
    out = []
    for ns, chosen, rgba in (
        ('hex_obstacles', cells, (0.15, 0.15, 0.15, 1.0)),
        ('hex_bases', bases, (0.1, 0.3, 0.9, 0.8)),
    ):
        mk = Marker(ns=ns, id=0, type=Marker.TRIANGLE_LIST, action=Marker.ADD)
        mk.header.frame_id = FRAME
        mk.pose.orientation.w = 1.0
        mk.scale.x = mk.scale.y = mk.scale.z = 1.0
        r, g, b, a = rgba
        mk.color = ColorRGBA(r=r, g=g, b=b, a=a)
        mk.points = hex_triangles(grid, list(chosen), res)
        out.append(mk)
    return MarkerArray(markers=out)
