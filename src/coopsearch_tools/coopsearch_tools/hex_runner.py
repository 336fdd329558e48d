"""``coopsearch run`` of a chapter 5 mission: the hex team in one process, with the cores and
the order of the distributed nodes (spec 2.4).

Per step ``k``: the world's observations (:meth:`HexWorld.observe`); every agent senses and
shares (:meth:`HexAgentCore.sense`); the channel delivers (:meth:`HexWorld.route`); every agent
decides (:meth:`HexAgentCore.decide`); its newly found cells are declared; the world applies the
actions.  Records are taken at the start of every step and at the end, as the simulator node
publishes them, so a lockstep launch of the same mission writes the same CSV files.
"""

from __future__ import annotations

import dataclasses
import time

from coopsearch_agent.core.hex.agent import HexAgentCore, hex_params
from coopsearch_agent.core.mission.schema import Mission
from coopsearch_agent.core.mission.world import resolve
from coopsearch_sim.core.hex_world import HexRecord, HexWorld


@dataclasses.dataclass(frozen=True)
class AgentRecord:
    """One row of ``agents.csv``: what an agent decided at ``step`` (its ``HexStatus``)."""

    step: int
    agent: int  # index (id - 1)
    mode: int
    fuel: float
    plan_value: float
    region_size: int
    coverage_cost: float
    total_uncertainty: float
    found: int
    known_obstacles: int


@dataclasses.dataclass
class HexResult:
    mission: Mission
    records: list  # HexRecord per step, and at the end
    agent_records: list  # AgentRecord per agent per step
    targets: list  # true target cells
    obstacles: list  # true obstacle cells
    bases: list
    trails: list  # per agent: the cells at every step
    regions: dict  # step -> (n_cells,) owner of agent 1's limited partition, at snapshot steps
    wall_time_s: float


def agent_record(step: int, agent: int, fuel: float, d) -> AgentRecord:
    """The :class:`AgentRecord` of an agent's :class:`HexStep` (as its ``HexStatus`` says)."""
    return AgentRecord(
        step=int(step),
        agent=int(agent),
        mode=int(d.action.mode),
        fuel=float(fuel),
        plan_value=float(d.value),
        region_size=int((d.region == agent).sum()),
        coverage_cost=float(d.coverage_cost),
        total_uncertainty=float(d.total_uncertainty),
        found=len(d.found),
        known_obstacles=int(d.known_obstacles),
    )


def run_hex(mission: Mission, progress=None, snapshot_steps=()) -> HexResult:
    """Run one chapter 5 mission to its end; ``progress(step)`` after every step; agent 1's
    view of the partition is kept at ``snapshot_steps``."""
    t0 = time.perf_counter()
    m = resolve(mission)
    world = HexWorld(m)
    params = hex_params(m)
    agents = [HexAgentCore(params, i) for i in range(world.n_agents)]
    declared = [set() for _ in agents]
    records, agent_records, regions = [], [], {}
    trails = [[int(c)] for c in world.cell]
    wanted = {int(s) for s in snapshot_steps}
    while True:
        records.append(HexRecord(world.metrics(), world.score(declared)))
        if world.done:
            break
        k = world.step
        shares = [a.sense(state, reading) for a, (state, reading) in zip(agents, world.observe())]
        inboxes = world.route(shares)
        steps = [a.decide(inbox) for a, inbox in zip(agents, inboxes)]
        for i, d in enumerate(steps):
            declared[i].update(d.newly_found)
            agent_records.append(agent_record(k, i, agents[i].state.fuel, d))
        if k in wanted:
            regions[k] = steps[0].region.copy()
        world.apply([d.action for d in steps])
        for i, c in enumerate(world.cell):
            trails[i].append(int(c))
        if progress:
            progress(k)
    return HexResult(
        mission=m,
        records=records,
        agent_records=agent_records,
        targets=[int(c) for c in world.targets],
        obstacles=[int(c) for c in world.blocked.nonzero()[0]],
        bases=[int(c) for c in world.bases],
        trails=trails,
        regions=regions,
        wall_time_s=time.perf_counter() - t0,
    )
