"""``coopsearch run`` of a chapter 6 mission: the continuous team in one process, with the cores
and the order of the distributed nodes (spec 3.3).

Per step ``k``: the world scans from the true positions (:meth:`VorSearchWorld.sense`) and its
truth is recorded (:func:`~coopsearch_sim.vorsearch_mission.scan_record`, what the simulator
node publishes on ``/metrics/vorsearch``); the run stops at ``E = 0`` or the cap; every agent
reads its position and velocity as the node reads them from its ``Odometry`` (the quaternion
round trip of its yaw, 0 for a double integrator, and the body-to-map rotation of its twist:
chapter 4's :func:`~coopsearch_tools.coverage_runner.odometry_view`), takes every teammate's
position (``vorsearch/tick``: float64, exact) and computes its command
(:meth:`VorSearchAgentCore.step`, float64 on ``accel_cmd``: exact).  A wheeled robot's command
then goes through its own :class:`DflController` (:func:`wmr_controller`: the ``wmr_node``'s
core with the mission's limits), stepped with the yaw its odometry carries, as ``wmr_node``
pairs ``accel_cmd`` and ``odom`` of one stamp in lockstep; its ``substeps`` (v, w) rows are
what the simulator receives on ``cmd_vel`` (float64: exact).  The world integrates them all and
clamps to the walls.  So a lockstep launch of the same mission writes the same files.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from coopsearch_agent.core.control.dfl import DflController
from coopsearch_agent.core.mission.schema import Mission, WmrConfig
from coopsearch_agent.core.vorsearch.agent import VorSearchAgentCore
from coopsearch_sim.core.vorsearch_world import STREAM_CONFLICT, UNICYCLE
from coopsearch_sim.vorsearch_mission import scan_record, vorsearch_setup
from coopsearch_tools import coverage_runner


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
    governed: bool = False
    infeasible: bool = False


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
        governed=bool(out.governed),
        infeasible=bool(out.infeasible),
    )


@dataclasses.dataclass
class VorSearchResult:
    mission: Mission
    records: list  # ScanRecord per scan 0 .. K-1
    agent_records: list  # AgentStepRecord per agent per control step 0 .. K-2
    start_positions: np.ndarray  # (n, 2) [m]
    centres: np.ndarray  # (m, 2) scenario 2's Gaussian centres [m]
    wall_time_s: float


def odometry_view(world, k: int) -> tuple:
    """``(position, map-frame velocity, yaw)`` of agent ``k`` (0-based) as its agent node and
    its ``wmr_node`` read them from the simulator's Odometry: chapter 4's reader
    (:func:`coopsearch_tools.coverage_runner.odometry_view`: the yaw through its quaternion,
    the twist rotated body to map) on :meth:`VorSearchWorld.odometry`."""
    return coverage_runner.odometry_view(world, k)


def wmr_controller(config: WmrConfig) -> DflController:
    """A wheeled robot's DFL compensator with the limits of ``config`` (``vorsearch.wmr``): the
    core ``wmr_node`` builds from the parameters the launcher gives it (lockstep: ``substeps``
    per call)."""
    if not isinstance(config, WmrConfig):
        raise ValueError(f'config must be a WmrConfig, got {type(config).__name__}')
    return DflController(**config.model_dump())


def run_vorsearch(mission: Mission, progress=None) -> VorSearchResult:
    """Run one chapter 6 mission to ``E = 0`` or its cap; ``progress(record)`` after every
    scan."""
    t0 = time.perf_counter()
    s = vorsearch_setup(mission)
    world = s.world()
    dt_s = s.params.dt_s

    def rng(i):
        return np.random.default_rng([s.seed, STREAM_CONFLICT, i])

    agents = [VorSearchAgentCore(i, s.params, s.phi0, rng(i)) for i in s.ids]
    wmrs = {
        k: wmr_controller(mission.vorsearch.wmr)
        for k, kind in enumerate(s.kinds)
        if kind == UNICYCLE
    }
    records, agent_records = [], []
    clamps = total = 0
    while True:
        rec = scan_record(world, world.sense(), clamps, total, s.steps)
        records.append(rec)
        if progress:
            progress(rec)
        if rec.done:
            break
        p = world.positions
        u = np.zeros_like(p)
        twists = {}
        for k, (i, core) in enumerate(zip(s.ids, agents)):
            pos, vel, yaw = odometry_view(world, k)
            mates = {s.ids[j]: p[j].copy() for j in range(len(s.ids)) if j != k}
            out = core.step(pos, vel, mates)
            agent_records.append(agent_record(i, out))
            if k in wmrs:
                twists[k] = wmrs[k].step(out.command, yaw, dt_s)
            else:
                u[k] = out.command
        clamps = world.advance(u, twists)
        total += clamps
    return VorSearchResult(
        mission=mission,
        records=records,
        agent_records=agent_records,
        start_positions=s.positions,
        centres=s.centres,
        wall_time_s=time.perf_counter() - t0,
    )
