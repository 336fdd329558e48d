"""The simulator node with real rclpy, driven by fake agents in the same process.

The node's timeouts run on a fake monotonic clock that the tests move by hand, so a loaded
machine cannot make an agent look silent and nothing here waits for a timeout to pass.
"""

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import Point
from rclpy.parameter import Parameter
from sim_fakes import UNHEARD, FakeAgent, FakeClock
from testing_utils import wait_for

from coopsearch_agent.core.lockstep import Why
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.core.search.agent import Rejected
from coopsearch_agent.mission_io import load_mission
from coopsearch_agent.readers import Refused
from coopsearch_msgs.msg import (
    AgentAction,
    FoundTarget,
    SensorReading,
    TeamShare,
)
from coopsearch_sim.core.world import MissionSim
from coopsearch_sim.sim_node import SimNode

pytestmark = pytest.mark.node


def make_sim(ros, mission_file, clock):
    sim = ros.add(
        SimNode(
            context=ros.context,
            monotonic=clock,
            parameter_overrides=[Parameter('mission_file', value=str(mission_file))],
        )
    )
    agents = [FakeAgent(ros, i) for i in (1, 2)]
    wait_for(
        lambda: all(a.node.count_publishers('sim/reading') for a in agents),
        10,
        ros.spin,
        'discovery',
    )
    return sim, agents


def start(ros, mission_file, clock=None):
    clock = FakeClock() if clock is None else clock
    sim, agents = make_sim(ros, mission_file, clock)
    for a in agents:
        a.ready()
    wait_for(lambda: all(a.readings for a in agents), 10, ros.spin, 'step 0')
    return sim, agents, clock


def with_timing(tmp_path, small_mission, **timing):
    raw = yaml.safe_load(small_mission.read_text())
    raw['timing'] = {'failure': UNHEARD, **timing}
    path = tmp_path / 'timing.yaml'
    path.write_text(yaml.safe_dump(raw))
    return path


def test_lockstep_steps_match_the_core(ros, small_mission):
    sim, agents, _ = start(ros, small_mission)
    core = MissionSim(resolve(load_mission(small_mission)))
    turns = [(1, -1), (0, 0), (-1, 1)]
    for k, (t1, t2) in enumerate(turns):
        agents[1].act(k, t2)  # the order of the agents does not matter
        agents[0].act(k, t1)
        wait_for(
            lambda: all(len(a.readings) >= k + 2 for a in agents), 10, ros.spin, f'step {k + 1}'
        )
        core.advance({1: t1, 2: t2}, {1: None, 2: None}, [])
    for a in agents:
        got = a.readings[-1]
        want = core.readings[a.i]
        assert got.step == want.step == len(turns)
        np.testing.assert_array_equal(np.asarray(got.cells), want.cells)
        np.testing.assert_array_equal(np.asarray(got.outcomes), want.outcomes)
        assert a.states[-1].pose.x == pytest.approx(want.x, abs=0)
    # the channel relays each share to the teammate one step later (delay 0)
    assert [m.agent_id for m in agents[0].inboxes[1].messages] == [2]
    assert agents[0].inboxes[0].messages == []
    assert sim.drop_count == 0
    # the node keeps no trajectory (it may run as long as the robots fly)
    assert all(list(t) == [(sim.sim.x[i], sim.sim.y[i])] for i, t in sim.sim.trajectories.items())


def test_the_mission_starts_only_when_every_agent_is_ready(ros, small_mission):
    clock = FakeClock()
    sim, agents = make_sim(ros, small_mission, clock)
    agents[0].ready()
    wait_for(lambda: sim.gate.ready_ids == (1,), 10, ros.spin, 'agent 1 READY')
    clock.ticks(ros)
    assert not sim.started and not agents[0].readings  # agent 2 is not ready
    agents[1].ready()
    wait_for(lambda: all(a.readings for a in agents), 10, ros.spin, 'step 0')
    assert sim.started and agents[0].readings[0].step == 0


def test_the_start_times_out_when_an_agent_never_comes_up(ros, small_mission, tmp_path):
    path = with_timing(tmp_path, small_mission, start_timeout_s=30.0)
    clock = FakeClock()
    sim, agents = make_sim(ros, path, clock)
    agents[0].ready()
    clock.t = 30.0  # exactly the timeout: still waiting
    clock.ticks(ros)
    assert not sim.done.done()
    clock.t = 30.001
    wait_for(lambda: sim.done.done(), 10, ros.spin, 'the start timeout')
    assert sim.done.result() is False and not sim.started and not agents[0].readings


def test_bad_actions_are_dropped_by_name_and_the_step_waits(ros, small_mission):
    sim, agents, _ = start(ros, small_mission)
    agents[0].action.publish(AgentAction(agent_id=1, step=0, turn=5))  # invalid turn
    agents[0].action.publish(AgentAction(agent_id=2, step=0, turn=0))  # wrong id on /agent_1
    agents[1].act(7, 0)  # a step the simulator is not at
    agents[0].act(0, 1)
    agents[0].act(0, -1)  # a second answer for step 0
    wait_for(lambda: sim.drop_count >= 6, 10, ros.spin, 'the drops')
    assert sim.last_drop == {
        ('action', Refused.MALFORMED): 'action on /agent_1: turn must be -1, 0 or +1, got 5',
        ('action', Refused.WRONG_AGENT): 'action on /agent_1 claims agent 2',
        ('share', Why.AHEAD): 'share from agent 2 for step 7 is too far ahead (expecting step 0)',
        ('action', Why.AHEAD): 'action from agent 2 for step 7 is too far ahead '
        '(expecting step 0)',
        (
            'share',
            Why.DUPLICATE,
        ): 'share from agent 1 for step 0 is a duplicate (expecting step 0)',
        ('action', Why.DUPLICATE): 'action from agent 1 for step 0 is a duplicate '
        '(expecting step 0)',
    }
    assert dict(sim.dropped) == dict.fromkeys(sim.last_drop, 1)
    assert sim.sim.step == 0
    agents[1].act(0, 0)
    wait_for(lambda: sim.sim.step == 1, 10, ros.spin, 'step 1')
    core = MissionSim(resolve(load_mission(small_mission)))
    core.advance({1: 1, 2: 0}, {}, [])  # agent 1's first answer (turn +1) is the one applied
    assert (sim.sim.x[1], sim.sim.y[1], sim.sim.h[1]) == (core.x[1], core.y[1], core.h[1])


@pytest.mark.parametrize(
    'corrupt,key',
    [
        pytest.param(
            lambda m: setattr(m.state.pose, 'x', float('nan')), Refused.MALFORMED, id='nan-pose'
        ),
        pytest.param(
            lambda m: setattr(m.state.pose, 'y', -7.5), Rejected.OUTSIDE_GRID, id='outside-grid'
        ),
        pytest.param(lambda m: setattr(m, 'plan', [5]), Refused.MALFORMED, id='bad-plan-turn'),
        pytest.param(
            lambda m: setattr(m, 'intent', [Point(x=1e9, y=-1e9)]),
            Rejected.BAD_PLAN,
            id='a-plan-1e9-cells-away',
        ),
        pytest.param(
            lambda m: setattr(m.state, 'speed', float('inf')), Refused.MALFORMED, id='inf-speed'
        ),
        pytest.param(
            lambda m: m.readings.append(
                SensorReading(agent_id=1, step=0, seq=1, cells=[999], outcomes=[0])
            ),
            Rejected.BAD_READING,
            id='a-reading-off-the-grid',
        ),
        pytest.param(
            lambda m: m.readings.append(
                SensorReading(agent_id=1, step=0, seq=2**63, cells=[0], outcomes=[0])
            ),
            Rejected.IMPLAUSIBLE_SEQ,
            id='a-reading-with-seq-2-to-the-63',
        ),
        pytest.param(
            lambda m: m.found.append(FoundTarget(target_id=0, cell=0, probability=0.9)),
            Rejected.BAD_FOUND,
            id='target-0-of-a-known-number',
        ),
    ],
)
def test_a_share_its_receivers_would_refuse_is_not_relayed(ros, small_mission, corrupt, key):
    """Published on /agent_1/comms/outbox ahead of agent 1's genuine share of step 0, it must
    not take the genuine one's place: the inbox of agent 2 at step 1 relays the genuine one."""
    sim, agents, _ = start(ros, small_mission)
    bad = TeamShare(agent_id=1, step=0)
    corrupt(bad)
    agents[0].outbox.publish(bad)
    wait_for(lambda: sim.drop_count >= 1, 10, ros.spin, 'the drop')
    assert dict(sim.dropped) == {('share', key): 1}
    genuine = TeamShare(agent_id=1, step=0)
    genuine.state.pose.x = 3.25
    agents[0].outbox.publish(genuine)
    agents[0].action.publish(AgentAction(agent_id=1, step=0, turn=0, plan=[0]))
    agents[1].act(0, 0)
    wait_for(lambda: len(agents[1].inboxes) >= 2, 10, ros.spin, 'the inbox of step 1')
    (relayed,) = agents[1].inboxes[1].messages
    assert relayed.state.pose.x == 3.25 and sim.drop_count == 1


def test_a_silent_agent_is_declared_failed_after_the_timeout(ros, small_mission, tmp_path):
    path = with_timing(tmp_path, small_mission, agent_timeout_s=5.0)
    sim, agents, clock = start(ros, path, FakeClock(t=100.0))
    agents[0].act(0, 0)
    wait_for(lambda: sim.barrier.silent(1e9) == (2,), 10, ros.spin, "agent 1's answer")
    clock.t = 105.0  # exactly the timeout after step 0 began: not yet
    clock.ticks(ros)
    assert sim.sim.step == 0 and sim.sim.live_ids() == (1, 2)
    clock.t = 105.001
    wait_for(lambda: sim.sim.step == 1, 10, ros.spin, 'step 1 without agent 2')
    assert sim.sim.live_ids() == (1,)
    wait_for(lambda: any(s.step == 1 for s in agents[0].status), 10, ros.spin, 'status of step 1')
    assert [s.live_agents for s in agents[0].status if s.step == 1] == [1]
    assert not any(r.step == 1 for r in agents[1].readings)  # no input for a failed agent
    agents[1].act(0, 0)  # too late
    wait_for(lambda: sim.drop_count >= 2, 10, ros.spin, 'the late answer dropped')
    assert sim.last_drop == {
        (kind, Why.FAILED): f'{kind} from agent 2 for step 0 comes from an agent declared '
        'failed (expecting step 1)'
        for kind in ('action', 'share')
    }
    assert dict(sim.dropped) == dict.fromkeys(sim.last_drop, 1)
    # agent 1 alone now drives the lockstep
    agents[0].act(1, 0)
    wait_for(lambda: sim.sim.step == 2, 10, ros.spin, 'step 2')


def test_the_sequential_order_holds_each_inbox_until_its_predecessors_decided(
    ros, small_mission, tmp_path
):
    """planner.decision_order: sequential: agent 2's inbox of a step waits for agent 1's share
    of that step and carries agent 1's decision (no readings, no found targets); when agent 1
    is declared failed instead, agent 2's inbox goes out without it."""
    raw = yaml.safe_load(small_mission.read_text())
    raw['planner'] = {'decision_order': 'sequential'}
    raw['timing'] = {'agent_timeout_s': 5.0, 'failure': UNHEARD}
    path = tmp_path / 'sequential.yaml'
    path.write_text(yaml.safe_dump(raw))
    sim, agents, clock = start(ros, path, FakeClock(t=100.0))
    wait_for(lambda: agents[0].inboxes, 10, ros.spin, "agent 1's inbox of step 0")
    clock.ticks(ros)  # the node keeps running; agent 1 has not decided
    assert not agents[1].inboxes
    reading = agents[0].readings[-1]  # a share with a reading and a found target: both stay home
    agents[0].outbox.publish(
        TeamShare(
            agent_id=1, step=0, readings=[reading], found=[FoundTarget(target_id=1, cell=70)]
        )
    )
    agents[0].action.publish(AgentAction(agent_id=1, step=0, turn=1, plan=[1]))
    wait_for(lambda: agents[1].inboxes, 10, ros.spin, "agent 2's inbox of step 0")
    inbox = agents[1].inboxes[-1]
    assert inbox.step == 0 and [(m.agent_id, m.step) for m in inbox.messages] == [(1, 0)]
    told = inbox.messages[0]
    assert list(told.readings) == [] and list(told.found) == []
    agents[1].act(0, 0)
    wait_for(lambda: sim.sim.step == 1, 10, ros.spin, 'step 1')
    wait_for(lambda: any(i.step == 1 for i in agents[0].inboxes), 10, ros.spin, 'inbox 1')
    clock.ticks(ros)
    assert not any(i.step == 1 for i in agents[1].inboxes)
    clock.t = 105.001  # agent 1 silent for longer than the timeout of step 1
    wait_for(lambda: any(i.step == 1 for i in agents[1].inboxes), 10, ros.spin, 'inbox 2')
    assert sim.sim.live_ids() == (2,)
    (late,) = [i for i in agents[1].inboxes if i.step == 1]
    assert [(m.agent_id, m.step) for m in late.messages] == [(1, 0)]  # the regular share only


def test_the_start_waits_a_lease_for_an_agent_whose_liveliness_is_not_heard(
    ros, small_mission, tmp_path, request
):
    """timing.failure liveliness: agent 1 offers liveliness, agent 2 (as if discovery had not
    yet reported its writer, or a node of the user's own) does not; both READY.  The start
    waits liveliness_lease_s of the simulator's clock for agent 2, then goes without it."""
    path = with_timing(tmp_path, small_mission, failure='liveliness', liveliness_lease_s=0.5)
    clock = FakeClock(t=100.0)
    sim, agents = make_sim(ros, path, clock)
    agents[0].offer_liveliness(ros, 0.5)
    request.addfinalizer(agents[0].die)
    wait_for(lambda: sim.liveliness.core.seen == {1}, 10, ros.spin, 'agent 1 alive')
    for a in agents:
        a.ready()
    wait_for(lambda: sim.gate.all_ready, 10, ros.spin, 'both ready')
    clock.ticks(ros)
    clock.t += 0.49
    clock.ticks(ros)
    assert not sim.started and not any(a.readings for a in agents)  # waiting for agent 2
    clock.t += 0.01
    wait_for(lambda: all(a.readings for a in agents), 10, ros.spin, 'step 0')
    assert sim.liveliness.unheard() == [2]  # held to the silence rule from here


def test_a_slow_agent_whose_process_lives_is_never_declared_failed(
    ros, small_mission, tmp_path, request
):
    """timing.failure liveliness (the default): agent 2 answers nothing for far longer than
    agent_timeout_s and stays in the team while its process lives; gone, it is declared failed
    once the lease has passed on the mission clock."""
    path = with_timing(
        tmp_path, small_mission, failure='liveliness', agent_timeout_s=5.0, liveliness_lease_s=0.5
    )
    clock = FakeClock(t=100.0)
    sim, agents = make_sim(ros, path, clock)
    for a in agents:
        a.offer_liveliness(ros, 0.5)
        request.addfinalizer(a.die)
    wait_for(lambda: sim.liveliness.core.seen == {1, 2}, 10, ros.spin, 'both agents alive')
    for a in agents:
        a.ready()
    wait_for(lambda: all(a.readings for a in agents), 10, ros.spin, 'step 0')
    agents[0].act(0, 0)
    wait_for(lambda: sim.barrier.silent(1e9) == (2,), 10, ros.spin, "agent 1's answer")
    clock.t = 100.0 + 3600.0  # an hour on one decision: silent, but alive
    clock.ticks(ros)
    assert sim.sim.step == 0 and sim.sim.live_ids() == (1, 2)
    agents[1].die()
    wait_for(lambda: sim.liveliness.core._lost_at.get(2) is not None, 10, ros.spin, 'the loss')
    clock.ticks(ros)
    assert sim.sim.live_ids() == (1, 2)  # within the lease of the mission clock
    clock.t += 0.501
    wait_for(lambda: sim.sim.step == 1, 10, ros.spin, 'step 1 without agent 2')
    assert sim.sim.live_ids() == (1,)


def test_realtime_flies_a_late_action_along_its_plan(ros, small_mission, tmp_path):
    """timing.mode realtime: agent 2's action of step 0 comes when the world is at step 1; the
    simulator flies agent 2 along that plan (turns +1, -1 at steps 1, 2), then straight; agent 1,
    which sends nothing, flies straight."""
    path = with_timing(tmp_path, small_mission, mode='realtime', rate_hz=2.0)
    sim, agents, _ = start(ros, path)
    wait_for(lambda: any(s.step == 1 for s in agents[1].states), 10, ros.spin, 'step 1')
    agents[1].action.publish(AgentAction(agent_id=2, step=0, turn=0, plan=[0, 1, -1]))
    wait_for(
        lambda: all(any(s.step == 4 for s in a.states) for a in agents), 10, ros.spin, 'step 4'
    )
    nh = sim.sim.mission.agents.n_headings

    def turns(agent):
        h = {s.step: s.heading_index for s in agent.states if s.step <= 4}
        return [((h[k + 1] - h[k] + nh // 2) % nh) - nh // 2 for k in range(4)]

    assert turns(agents[1]) == [0, 1, -1, 0]
    assert turns(agents[0]) == [0, 0, 0, 0]
    assert sim.held.applied == {2: 2}
