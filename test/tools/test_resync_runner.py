"""Exact map re-convergence (comms.resync) in the in-process runner, which drives the same
AgentCore and MissionSim as the nodes: an agent restarted with empty maps, one that joins
late and a lossy channel all end with every reading the team took, and with maps equal (to
1e-12) to maps rebuilt from that set of readings alone; without resync they do not.  With
nothing lost, resync changes no result.

The reference maps are rebuilt from scratch by a fresh Belief fed the agent's set of
readings in an order of its own ((step, agent, seq)): fusion is order-independent for these
scenarios (test_belief_properties), so equal sets give equal maps whatever the order."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from coopsearch_agent.core.belief.scenario import Belief
from coopsearch_agent.core.mission.schema import MissionError, parse_mission
from coopsearch_agent.core.search.agent import AgentCore
from coopsearch_tools.runner import advance_all, decide_all, run_mission, start_mission


def mission(threshold=0.9, join_steps=(), **comms):
    return parse_mission(
        {
            'name': 'resync',
            'seed': 5,
            'steps': 60,
            'grid': {'width': 20, 'height': 20},
            'targets': {'count': 2, 'region_size': 6},
            'agents': {'count': 3, 'speed': 2.0, 'join_steps': list(join_steps)},
            'sensor': {'gamma': 0.9, 'epsilon': 0.05, 'footprint': 2},
            'belief': {'scenario': 7, 'threshold': threshold},
            'planner': {'T': 3, 'cooperation': 'geometric'},
            'comms': comms,
        }
    )


def rebuilt(core: AgentCore) -> np.ndarray:
    """The maps of a fresh agent fed exactly the readings ``core`` holds, sorted."""
    belief = Belief(core.mission)
    readings = [r for per in core.log._readings.values() for r in per.values()]
    for r in sorted(readings, key=lambda r: (r.step, r.agent_id, r.seq)):
        belief.apply(r)
    return belief.probabilities()


def held(core: AgentCore) -> set:
    return {
        (j, s)
        for j, seqs in core.log.held.items()
        for lo, hi in seqs.ranges()
        for s in range(lo, hi + 1)
    }


def drive(m, steps: int, at_step=None):
    """Run ``steps`` steps; ``at_step(k, sim, agents)`` is called before step k's decisions.
    Returns the simulator, the agents and every reading taken, {(agent, seq): step}."""
    sim, agents = start_mission(m)
    taken = {}
    for _ in range(steps):
        if sim.done:
            break
        if at_step is not None:
            at_step(sim.step, sim, agents)
        for i in sim.live_ids():
            r = sim.readings[i]
            taken[(r.agent_id, r.seq)] = r.step
        advance_all(sim, decide_all(sim, agents))
    return sim, agents, taken


def restart_agent_2_at(k0):
    def at_step(k, sim, agents):
        if k == k0:  # killed and restarted: a new process, empty maps, nothing fused
            agents[2] = AgentCore(sim.mission, 2)

    return at_step


@pytest.mark.parametrize('delay', [0, 2])
def test_a_restarted_agent_gets_back_every_reading_and_the_same_maps(delay):
    m = mission(delay=delay, resync_batch=8)
    sim, agents, taken = drive(m, 24, restart_agent_2_at(12))
    assert not sim.done and sim.step == 24
    horizon = sim.step - 2 - delay  # readings of these steps have reached everyone
    everything = {key for key, step in taken.items() if step <= horizon}
    assert len(everything) > 3 * 12  # the restart lost more than a batch can carry at once
    for i, core in agents.items():
        assert everything <= held(core), (i, len(everything - held(core)))
        assert_allclose(core.maps.probabilities(), rebuilt(core), rtol=0, atol=1e-12)
    assert agents[2].resent == 0 and agents[1].resent + agents[3].resent >= len(everything) // 2


def test_without_resync_the_restarted_agent_never_learns_what_it_lost():
    m = mission(resync=False)
    sim, agents, taken = drive(m, 30, restart_agent_2_at(12))
    lost = {key for key, step in taken.items() if step < 11 and key[0] != 2}
    assert lost and not lost & held(agents[2])
    assert agents[1].resent == agents[3].resent == 0


def test_a_lossy_channel_is_repaired():
    m = mission(drop=0.3)
    sim, agents, taken = drive(m, 40)
    horizon = sim.step - 6  # a few round trips: a resend is lost too, 30 % of the time
    everything = {key for key, step in taken.items() if step <= horizon}
    for core in agents.values():
        assert everything <= held(core)
        assert_allclose(core.maps.probabilities(), rebuilt(core), rtol=0, atol=1e-12)
    sim, plain, taken = drive(mission(drop=0.3, resync=False), 40)
    assert any(not everything <= held(core) for core in plain.values())


@pytest.mark.parametrize('delay', [0, 3])
def test_with_nothing_lost_resync_changes_no_result_and_resends_nothing(delay):
    on, off = run_mission(mission(delay=delay)), run_mission(mission(delay=delay, resync=False))
    assert [r.found_true for r in on.records] == [r.found_true for r in off.records]
    assert [(r.x_m, r.y_m) for r in on.records] == [(r.x_m, r.y_m) for r in off.records]
    assert all(core.resent == 0 for core in on.agents.values())


def test_both_sides_of_a_healed_partition_converge_to_the_map_of_every_reading():
    """Agent 3 is cut off from 1 and 2 for steps 5 to 16 (comms.outages); both sides go on
    working apart, and a few steps after the heal every agent holds every reading."""
    m = mission(threshold=0.999, delay=1, outages=[[5, 16, [3]]])  # no early finish
    sim, agents, taken = drive(m, 17)
    apart = {key for key, step in taken.items() if 5 <= step <= 15}
    assert not {k for k in apart if k[0] != 3} & held(agents[3])  # 3 heard nothing of 1, 2
    assert not {k for k in apart if k[0] == 3} & held(agents[1])
    sim, agents, taken = drive(m, 26)
    assert not sim.done and sim.step == 26
    horizon = sim.step - 3
    everything = {key for key, step in taken.items() if step <= horizon}
    for core in agents.values():
        assert everything <= held(core)
        assert_allclose(core.maps.probabilities(), rebuilt(core), rtol=0, atol=1e-12)
    # the two sides' maps are one map: 1's and 3's rebuilt from the same readings agree
    common = Belief(m)
    for key in sorted(everything, key=lambda k: (taken[k], k)):
        common.apply(agents[1].log._readings[key[0]][key[1]])
    for i in (1, 3):
        part = Belief(m)
        for key in sorted(everything, key=lambda k: (taken[k], k)):
            part.apply(agents[i].log._readings[key[0]][key[1]])
        assert_allclose(part.probabilities(), common.probabilities(), rtol=0, atol=1e-12)


def test_an_agent_that_joins_late_learns_everything_the_team_saw_before():
    m = mission(join_steps=(0, 0, 12), delay=1, resync_batch=16)
    sim, agents, taken = drive(m, 12)
    assert sim.live_ids() == (1, 2, 3) and agents[3].applied == 0 and agents[3].step is None
    assert all(key[0] != 3 for key in taken)  # it took no reading before its step
    sim, agents, taken = drive(m, 22)
    assert not sim.done and sim.step == 22
    horizon = sim.step - 3
    everything = {key for key, step in taken.items() if step <= horizon}
    assert len([k for k in everything if taken[k] < 12]) == 2 * 12  # the past it never saw
    for core in agents.values():
        assert everything <= held(core)
        assert_allclose(core.maps.probabilities(), rebuilt(core), rtol=0, atol=1e-12)


def test_join_steps_are_checked_by_name():
    with pytest.raises(MissionError, match=r'agents.join_steps: 2 given for agents.count = 3'):
        mission(join_steps=(0, 5))
    with pytest.raises(MissionError, match=r'agents.join_steps\[1\]: must be a step in \[0, 59\]'):
        mission(join_steps=(0, 60, 0))
    with pytest.raises(MissionError, match=r'at least one agent must start at step 0'):
        mission(join_steps=(3, 4, 5))
