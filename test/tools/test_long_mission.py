"""A long mission keeps its memory flat: the cores a node runs for as long as the robots fly
(the agents' AgentCore, the simulator's MissionSim as sim_node makes it) grow nothing per step.

Measured as the process's resident memory after a warm-up and at the end: a per-step leak of a
single 64-byte tuple would add several megabytes over these runs; the allowance is a quarter of
that (allocator slack)."""

import gc

import pytest

from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.core.search.agent import AgentCore
from coopsearch_sim.core.world import MissionSim
from coopsearch_tools.runner import advance_all, decide_all


def _rss_bytes() -> int:
    gc.collect()
    with open('/proc/self/statm') as fh:
        return int(fh.read().split()[1]) * 4096


def _mission(n_agents: int, steps: int):
    return resolve(
        parse_mission(
            {
                'name': 'long',
                'seed': 1,
                'steps': steps,
                'grid': {'width': 6, 'height': 6},
                'targets': {'count': 1, 'region_size': 3},
                'agents': {'count': n_agents, 'speed': 1.0},
                'sensor': {'gamma': 0.51, 'epsilon': 0.5, 'footprint': 1},  # barely informative
                # nothing is ever declared: the mission runs every step
                'belief': {'threshold': 0.999999999},
                'planner': {'T': 1},
                'comms': {'resync_window': 20},  # the log keeps 20 steps of readings
                'record': {'belief_every': 0},
            }
        )
    )


@pytest.mark.parametrize('n_agents,steps', [(1, 100_000), (2, 10_000)])
def test_a_long_mission_grows_no_memory_per_step(n_agents, steps):
    sim = MissionSim(_mission(n_agents, steps), trajectory_window=1)  # as sim_node makes it
    agents = {i: AgentCore(sim.mission, i) for i in sim.ids}
    warm = steps // 5
    for _ in range(warm):
        advance_all(sim, decide_all(sim, agents))
    before = _rss_bytes()
    while not sim.done:
        advance_all(sim, decide_all(sim, agents))
    grown = _rss_bytes() - before
    assert sim.step == steps
    leak = 64 * n_agents * (steps - warm)  # one small tuple per agent and step
    assert grown < leak / 4, (grown, leak)
    # what the cores hold is bounded: a window of readings, the last position
    assert all(len(t) == 1 for t in sim.trajectories.values())
    for core in agents.values():
        assert len(core.log) <= 21 * n_agents, len(core.log)
