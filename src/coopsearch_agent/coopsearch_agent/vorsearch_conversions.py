"""Chapter 6 messages <-> the vorsearch cores' plain values (spec 3.3, section 5).

A chapter 6 agent exchanges with the simulator exactly what a chapter 4 service agent does, so
that ``wmr_node`` can sit between the two for a wheeled robot: in, ``odom``
(``nav_msgs/Odometry``: its pose and velocity, :func:`coopsearch_agent.coverage_conversions.
odom_view`) and its tick (``coopsearch_msgs/CoverageTick`` on ``vorsearch/tick``: the
teammates' positions it knows at step k, :func:`tick_view`); out, ``accel_cmd``
(``geometry_msgs/AccelStamped``, :func:`coopsearch_agent.coverage_conversions.accel_msg`).
Every number on these messages is float64, so positions, velocities and commands cross them
bit for bit; a double integrator's heading is 0 and its quaternion round trip is exact.

Besides, the agent reads the mission's prior density once (``/vorsearch/prior``,
:func:`prior_msg` / :func:`prior_from_msg`) and publishes its ``vorsearch/status``
(:func:`status_msg`) and its limited-range cell and sensing disc as a
``visualization_msgs/MarkerArray`` (:func:`cell_markers`).  Stamps are integer nanoseconds
(``step * dt_ns``).  Every reader raises :class:`ConversionError` naming the field.
"""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import Point, Vector3
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from coopsearch_agent.conversions import FRAME, ConversionError, _array
from coopsearch_agent.core.coverage.voronoi import GridSpec
from coopsearch_agent.coverage_conversions import TickView, ns_to_time, tick_from_msg
from coopsearch_agent.hex_conversions import AGENT_COLOURS
from coopsearch_msgs.msg import VorSearchPrior, VorSearchStatus

#: SeedSequence key of an agent's conflict stream: ``default_rng([seed, CONFLICT_STREAM, id])``,
#: the key :data:`coopsearch_sim.core.vorsearch_world.STREAM_CONFLICT` of the in-process
#: simulation (the agent package does not import the simulator's; a test checks they agree).
CONFLICT_STREAM = 63

#: Points of a drawn circle (the sensing disc, the safety disc).
CIRCLE_POINTS = 48

#: Marker namespaces (ids are the agent's id, so every agent's markers replace themselves).
NS_CELL, NS_DISC, NS_SAFETY = 'vorsearch_cell', 'vorsearch_disc', 'vorsearch_safety'
NS_CENTROID, NS_TARGET = 'vorsearch_centroid', 'vorsearch_target'


def conflict_rng(seed: int, agent_id: int) -> np.random.Generator:
    """Agent ``agent_id``'s own stream for the random conflict rule (O6-6)."""
    return np.random.default_rng([int(seed), CONFLICT_STREAM, int(agent_id)])


# ----------------------------------------------------------------------------- the prior


def prior_msg(phi, grid: GridSpec, phi_star: float, scenario: str, centres=()) -> VorSearchPrior:
    """The prior density ``phi`` ((rows, cols), >= 0) of a mission on ``grid``."""
    phi = np.asarray(phi, dtype=float)
    msg = VorSearchPrior(
        scenario=str(scenario),
        rows=int(grid.rows),
        cols=int(grid.cols),
        cell_m=float(grid.h_m),
        phi_star=float(phi_star),
    )
    msg.header.stamp = ns_to_time(0)
    msg.header.frame_id = FRAME
    msg.phi = _array('d', phi.reshape(-1), np.float64)
    msg.centres = [
        Point(x=float(x), y=float(y)) for x, y in np.asarray(centres, dtype=float).reshape(-1, 2)
    ]
    return msg


def prior_from_msg(msg, grid: GridSpec) -> np.ndarray:
    """``(rows, cols)`` float64 density of a prior message, which must be on ``grid`` (the
    mission's) and finite and >= 0."""
    if (int(msg.rows), int(msg.cols)) != (grid.rows, grid.cols) or float(msg.cell_m) != grid.h_m:
        raise ConversionError(
            f'prior: grid {msg.rows} x {msg.cols} of {msg.cell_m} m cells, expected '
            f'{grid.rows} x {grid.cols} of {grid.h_m} m (the mission\'s)'
        )
    phi = np.asarray(msg.phi, dtype=np.float64)
    if phi.shape != (grid.n_cells,):
        raise ConversionError(f'prior: phi has {phi.size} values for {grid.n_cells} cells')
    if not np.all(np.isfinite(phi)) or phi.min(initial=0.0) < 0.0:
        raise ConversionError('prior: phi must be finite and >= 0')
    return phi.reshape(grid.rows, grid.cols)


# ----------------------------------------------------------------------------- the tick


def tick_view(msg, agent_id: int, n_agents: int, dt_ns: int) -> TickView:
    """The tick of agent ``agent_id``: its stamp must be ``tick * dt_ns`` and the teammates it
    names distinct ids in ``[1, n_agents]`` other than its own, ascending."""
    view = tick_from_msg(msg)
    if view.stamp_ns != view.tick * dt_ns:
        raise ConversionError(
            f'tick: stamp {view.stamp_ns} ns is not tick {view.tick} x {dt_ns} ns'
        )
    ids = view.heard_ids
    if any(not 1 <= j <= n_agents for j in ids) or agent_id in ids:
        raise ConversionError(
            f'tick: heard_ids must be teammates in [1, {n_agents}] other than {agent_id}, got '
            f'{list(ids)}'
        )
    if list(ids) != sorted(set(ids)):
        raise ConversionError(f'tick: heard_ids must be distinct and ascending, got {list(ids)}')
    return view


def teammates(view: TickView) -> dict:
    """``{id: (2,) position [m]}`` of a tick, as the core takes them."""
    return {j: view.heard_positions[k] for k, j in enumerate(view.heard_ids)}


# ----------------------------------------------------------------------------- the status


def _point(xy) -> Point:
    return Point(x=float(xy[0]), y=float(xy[1]))


def norm2(u) -> float:
    """``|u|`` of a 2-vector, ``sqrt(x^2 + y^2)``."""
    return math.sqrt(float(u[0]) * float(u[0]) + float(u[1]) * float(u[1]))


def status_msg(stamp_ns: int, agent_id: int, out, known_ids) -> VorSearchStatus:
    """Agent ``agent_id``'s :class:`~coopsearch_agent.core.vorsearch.agent.VorSearchStep`."""
    q = out.q_star
    msg = VorSearchStatus(
        agent_id=int(agent_id),
        step=int(out.step),
        mode=int(out.mode),
        stalled=bool(out.stalled),
        has_q_star=q is not None,
        mass=float(out.mass),
        n_cells=len(out.cell.inner),
        error_inner=float(out.error_inner),
        error_total=float(out.error_total),
        accel_norm=norm2(out.command),
        accel_raw_norm=norm2(out.command_raw),
        saturated=bool(out.saturated),
        governed=bool(out.governed),
        governor_infeasible=bool(out.infeasible),
        collisions=int(out.collisions),
        min_distance=float(out.min_distance),
    )
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = FRAME
    if q is not None:
        msg.q_star = _point(q)
    msg.centroid = _point(out.centroid)
    msg.accel = Vector3(x=float(out.command[0]), y=float(out.command[1]))
    msg.known_ids = [int(j) for j in known_ids]
    return msg


# ----------------------------------------------------------------------------- viewers


def _circle(centre, radius: float) -> list:
    a = np.linspace(0.0, 2.0 * math.pi, CIRCLE_POINTS + 1)
    x, y = centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a)
    return [Point(x=float(u), y=float(v)) for u, v in zip(x, y)]


def cell_markers(
    grid: GridSpec, agent_id: int, stamp_ns: int, position, out, r_gamma_m: float, r_o_m: float
) -> MarkerArray:
    """Agent ``agent_id``'s limited-range cell ``V'_i`` (its cells' squares, ns
    ``vorsearch_cell``), sensing disc (radius ``r_gamma``, ``vorsearch_disc``), safety disc
    (``r_o``, ``vorsearch_safety``), centroid ``C'_i`` (``vorsearch_centroid``) and target
    ``q*`` (``vorsearch_target``, deleted in NOMINAL), in its colour; frame ``map``, id = the
    agent's id in every namespace."""
    r, g, b = AGENT_COLOURS[(agent_id - 1) % len(AGENT_COLOURS)]
    colour = ColorRGBA(r=r, g=g, b=b, a=1.0)

    def marker(ns: str, kind: int) -> Marker:
        mk = Marker(ns=ns, id=int(agent_id), type=kind, action=Marker.ADD)
        mk.header.stamp = ns_to_time(stamp_ns)
        mk.header.frame_id = FRAME
        mk.pose.orientation.w = 1.0
        mk.color = colour
        return mk

    h = grid.h_m
    cell = marker(NS_CELL, Marker.CUBE_LIST)
    cell.scale.x = cell.scale.y = h
    cell.scale.z = 0.01
    cell.color = ColorRGBA(r=r, g=g, b=b, a=0.35)
    rows, cols = np.divmod(np.asarray(out.cell.inner, dtype=np.int64), grid.cols)
    cell.points = [
        Point(x=float(x), y=float(y)) for x, y in zip((cols + 0.5) * h, (rows + 0.5) * h)
    ]
    disc = marker(NS_DISC, Marker.LINE_STRIP)
    disc.scale.x = 0.02
    disc.points = _circle(position, r_gamma_m)
    safety = marker(NS_SAFETY, Marker.LINE_STRIP)
    safety.scale.x = 0.01
    safety.color = ColorRGBA(r=r, g=g, b=b, a=0.6)
    safety.points = _circle(position, r_o_m)
    centroid = marker(NS_CENTROID, Marker.SPHERE)
    centroid.pose.position = _point(out.centroid)
    centroid.scale.x = centroid.scale.y = centroid.scale.z = 0.08
    target = marker(NS_TARGET, Marker.SPHERE)
    if out.q_star is None:
        target.action = Marker.DELETE
    else:
        target.pose.position = _point(out.q_star)
        target.scale.x = target.scale.y = target.scale.z = 0.12
    return MarkerArray(markers=[cell, disc, safety, centroid, target])
