"""``coopsearch run`` of a chapter 6 mission: the continuous team in one process, with the cores
and the order of the distributed nodes (spec 3.3).

Per step ``k``: the world scans from the true positions (:meth:`VorSearchWorld.sense`) and its
truth is recorded (:func:`~coopsearch_sim.vorsearch_mission.scan_record`, what the simulator
node publishes on ``/metrics/vorsearch``); the run stops at ``E = 0`` or the cap; every agent
reads its position and velocity as the node reads them from its ``Odometry`` (the quaternion
round trip of its yaw 0 and the body-to-map rotation of its twist, :func:`odometry_view`),
takes every teammate's position (``vorsearch/tick``: float64, exact) and computes its command
(:meth:`VorSearchAgentCore.step`, float64 on ``accel_cmd``: exact); the world integrates them
all and clamps to the walls.  So a lockstep launch of the same mission writes the same files.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from coopsearch_agent.core import frames
from coopsearch_agent.core.mission.schema import Mission
from coopsearch_agent.core.vorsearch.agent import VorSearchAgentCore
from coopsearch_sim.core.vorsearch_world import STREAM_CONFLICT
from coopsearch_sim.vorsearch_mission import scan_record, vorsearch_setup


@dataclasses.dataclass(frozen=True)
class AgentStepRecord:
    """One row of ``agents.csv``: what agent ``agent_id`` computed at ``step`` (its
    ``VorSearchStatus``).  ``q_star`` is None in NOMINAL; ``mode`` a
    :class:`~coopsearch_agent.core.vorsearch.control.Mode` value; ``ux, uy`` [m/s^2] the
    command sent; masses and errors [phi m^2]; distances [m] (inf: no teammate known)."""

    step: int
    agent_id: int
    mode: int
    stalled: bool
    q_star: tuple | None
    mass: float
    centroid: tuple
    n_cells: int
    error_inner: float
    error_total: float
    ux: float
    uy: float
    saturated: bool
    collisions: int
    min_distance: float


def agent_record(agent_id: int, out) -> AgentStepRecord:
    """The :class:`AgentStepRecord` of a :class:`VorSearchStep` (as its status message says)."""
    q = out.q_star
    return AgentStepRecord(
        step=int(out.step),
        agent_id=int(agent_id),
        mode=int(out.mode),
        stalled=bool(out.stalled),
        q_star=None if q is None else (float(q[0]), float(q[1])),
        mass=float(out.mass),
        centroid=(float(out.centroid[0]), float(out.centroid[1])),
        n_cells=len(out.cell.inner),
        error_inner=float(out.error_inner),
        error_total=float(out.error_total),
        ux=float(out.command[0]),
        uy=float(out.command[1]),
        saturated=bool(out.saturated),
        collisions=int(out.collisions),
        min_distance=float(out.min_distance),
    )


@dataclasses.dataclass
class VorSearchResult:
    mission: Mission
    records: list  # ScanRecord per scan 0 .. K-1
    agent_records: list  # AgentStepRecord per agent per control step 0 .. K-2
    start_positions: np.ndarray  # (n, 2) [m]
    centres: np.ndarray  # (m, 2) scenario 2's Gaussian centres [m]
    wall_time_s: float


def odometry_view(position, velocity) -> tuple:
    """``(position, map-frame velocity)`` as an agent node reads a double integrator's
    Odometry: the pose's yaw 0 through its quaternion, the twist rotated body to map."""
    yaw = frames.yaw_round_trip(0.0)
    vx, vy = frames.body_to_map(float(velocity[0]), float(velocity[1]), yaw)
    return np.array([float(position[0]), float(position[1])], dtype=float), np.array([vx, vy])


def run_vorsearch(mission: Mission, progress=None) -> VorSearchResult:
    """Run one chapter 6 mission to ``E = 0`` or its cap; ``progress(record)`` after every
    scan."""
    t0 = time.perf_counter()
    s = vorsearch_setup(mission)
    world = s.world()

    def rng(i):
        return np.random.default_rng([s.seed, STREAM_CONFLICT, i])

    agents = [
        VorSearchAgentCore(i, s.params, s.phi0, rng(i))
        for i in s.ids
    ]
    records, agent_records = [], []
    clamps = total = 0
    while True:
        rec = scan_record(world, world.sense(), clamps, total, s.steps)
        records.append(rec)
        if progress:
            progress(rec)
        if rec.done:
            break
        p, v = world.positions, world.velocities
        u = np.zeros_like(p)
        for k, (i, core) in enumerate(zip(s.ids, agents)):
            pos, vel = odometry_view(p[k], v[k])
            mates = {s.ids[j]: p[j].copy() for j in range(len(s.ids)) if j != k}
            out = core.step(pos, vel, mates)
            agent_records.append(agent_record(i, out))
            u[k] = out.command
        clamps = world.advance(u)
        total += clamps
    return VorSearchResult(
        mission=mission,
        records=records,
        agent_records=agent_records,
        start_positions=s.positions,
        centres=s.centres,
        wall_time_s=time.perf_counter() - t0,
    )
