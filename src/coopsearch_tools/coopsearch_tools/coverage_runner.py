"""``coopsearch run`` of a chapter 4 mission: the search team and the service team in one
process, with the same cores and in the same order as the distributed nodes.

Per tick (spec 1.3): a search step when one is due (every search agent decides with
:class:`AgentCore`, the search world moves them), then the snapshot of the lowest-id live
search agent goes to every service agent (as published: float32), then every service agent
computes its command (:class:`ServiceCore`), the wheeled robots' commands go through the DFL
compensator (:class:`DflController`), and the world integrates.  Headings are read back
through the quaternion round trip the nodes' messages impose, so the bits agree with a
distributed run.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from coopsearch_agent.core import frames
from coopsearch_agent.core.belief.scenario import layer_names
from coopsearch_agent.core.control.dfl import DflController
from coopsearch_agent.core.coverage.service import (
    ServiceCore,
    prior_maps,
    real_target_layers,
    service_params,
)
from coopsearch_agent.core.mission.schema import Mission
from coopsearch_agent.core.search.agent import AgentCore
from coopsearch_sim.core.coverage_world import UNICYCLE, CoverageWorld


@dataclasses.dataclass
class CoverageResult:
    mission: Mission
    records: list  # CoverageRecord at every metrics tick
    search_records: list  # StepRecord of every search step
    found: list
    truth: list
    ranges_m: list
    wall_time_s: float
    snapshots: list = dataclasses.field(default_factory=list)


def wmr_controller(mission: Mission) -> DflController:
    w = mission.coverage.wmr
    return DflController(
        xi0=w.xi0,
        xi_min=w.xi_min,
        v_max=w.v_max,
        w_max=w.w_max,
        cmd_timeout_s=w.cmd_timeout_s,
        substeps=w.substeps,
    )


def odometry_view(world: CoverageWorld, agent_id: int) -> tuple:
    """``(position, map-frame velocity, yaw)`` as a node reads them from the Odometry message."""
    x, y, yaw, vx, vy = world.odometry(agent_id)
    yaw = frames.yaw_round_trip(yaw)
    return np.array([x, y]), np.array(frames.body_to_map(vx, vy, yaw)), yaw


def team_snapshot(world: CoverageWorld, services: dict, paths: dict) -> dict:
    """What a figure of the team at this moment needs (Figs 4-2, 4-3, 4-6): the density the
    lowest-id service agent works with, every service agent's position and path so far, the
    search agents' paths, the true targets."""
    rows, cols = world.mission.grid.height, world.mission.grid.width
    res = world.mission.grid.resolution_m
    first = services[world.ids[0]]
    return {
        't_s': world.t_s,
        'density': first.phi.reshape(rows, cols).copy(),
        'map_step': first.map_step,
        'service_xy': world.pos.copy(),
        'service_paths': {j: list(p) for j, p in paths.items()},
        'search_paths': {
            i: [(x * res, y * res) for x, y in tr] for i, tr in world.search.trajectories.items()
        },
        'targets_xy': world.targets_xy.copy(),
        'kinds': world.kinds,
        'extent_m': (world.width_m, world.height_m),
    }


def run_coverage(mission: Mission, progress=None, snapshot_times_s=()) -> CoverageResult:
    """Run one chapter 4 mission to its end; ``progress(world)`` is called after every tick,
    and :func:`team_snapshot` is taken at each of ``snapshot_times_s`` [s] (metrics times)."""
    t0 = time.perf_counter()
    world = CoverageWorld(mission)
    m = world.mission
    search = world.search
    searchers = {i: AgentCore(m, i) for i in search.ids}
    names = layer_names(m)
    params = service_params(m)
    prior = prior_maps(m)
    services = {j: ServiceCore(params, j, prior) for j in world.ids}
    wmrs = {j: wmr_controller(m) for j, kind in zip(world.ids, world.kinds) if kind == UNICYCLE}
    records, search_records = [], [search.record()]
    paths = {j: [tuple(world.pos[k])] for k, j in enumerate(world.ids)}
    snapshots, wanted = [], sorted(float(s) for s in snapshot_times_s)
    while True:
        if world.search_due:
            turns, shares, found = {}, {}, []
            source = search.live_ids()[0] if search.live_ids() else None
            step = search.step
            for i in search.live_ids():
                d = searchers[i].decide(
                    step,
                    search.x[i],
                    search.y[i],
                    search.h[i],
                    [search.readings[i]],
                    search.inbox.get(i, []),
                )
                turns[i], shares[i] = d.turn, d.share
                found.extend(d.newly_found)
            if source is not None:
                layers = searchers[source].maps.probabilities().astype(np.float32)
                snapshot = real_target_layers(layers, names)
                for core in services.values():
                    core.set_maps(step, snapshot)
            search.advance(turns, shares, found)
            search_records.append(search.record())
        if world.metrics_due:
            records.append(world.record())
            if wanted and abs(world.t_s - wanted[0]) < 1e-9:
                wanted.pop(0)
                snapshots.append(team_snapshot(world, services, paths))
        if world.done:
            if not search.done:  # the search ends with the mission's time, at its last step
                world.finish()
                search_records[-1] = search.record()
            break
        accels, twists = {}, {}
        for j in world.ids:
            p, v, yaw = odometry_view(world, j)
            heard_ids, heard_pos = world.heard(j)
            cmd = services[j].command(p, v, heard_ids, heard_pos)
            if j in wmrs:
                twists[j] = wmrs[j].step(cmd.accel, yaw, world.dt_s)
            else:
                accels[j] = cmd.accel
        world.advance(accels, twists)
        for k, j in enumerate(world.ids):
            paths[j].append(tuple(world.pos[k]))
        if progress:
            progress(world)
    return CoverageResult(
        mission=m,
        records=records,
        search_records=search_records,
        found=search.score.as_list(),
        truth=[int(q) for q in search.truth],
        ranges_m=[float(r) for r in world.ranges],
        wall_time_s=time.perf_counter() - t0,
        snapshots=snapshots,
    )


def write_coverage_run(result: CoverageResult, out, config_text: str) -> dict:
    """``config.yaml``, the search team's ``steps.csv`` and the coverage outputs
    (``coverage.csv``, ``metrics.json``, ``coverage.png``) of an in-process run: the files
    ``coopsearch launch`` rebuilds from its bag, byte for byte where they hold no wall time."""
    import pathlib

    from coopsearch_tools.coverage_outputs import write_coverage_outputs
    from coopsearch_tools.outputs import mission_summary, write_outputs

    m = result.mission
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'config.yaml').write_text(config_text)
    summary = mission_summary(result.search_records, result.truth, m.grid.width)
    extra = {
        'mode': 'run',
        'mission': m.name,
        'seed': m.seed,
        'found': result.found,
        'wall_time_s': result.wall_time_s,
    }
    write_outputs(out, result.search_records, m.agents.count, summary, extra)
    ids = list(range(m.agents.count + 1, m.agents.count + 1 + m.coverage.service_count))
    return write_coverage_outputs(out, result.records, ids, {**summary, **extra})
