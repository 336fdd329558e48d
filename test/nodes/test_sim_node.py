"""The simulator node with real rclpy, driven by fake agents in the same process."""

import numpy as np
import pytest
from rclpy.parameter import Parameter
from testing_utils import wait_for

from coopsearch_agent import qos
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.mission_io import load_mission
from coopsearch_msgs.msg import (
    AgentAction,
    AgentState,
    MissionStatus,
    SensorReading,
    TeamInbox,
    TeamShare,
)
from coopsearch_sim.core.world import MissionSim
from coopsearch_sim.sim_node import SimNode

pytestmark = pytest.mark.node


class FakeAgent:
    def __init__(self, ros, i):
        self.i = i
        n = self.node = ros.node(f'fake_agent_{i}', namespace=f'/agent_{i}')
        self.state = n.create_publisher(AgentState, 'state', qos.STEP)
        self.action = n.create_publisher(AgentAction, 'action', qos.STEP)
        self.outbox = n.create_publisher(TeamShare, 'comms/outbox', qos.STEP)
        self.readings, self.inboxes, self.states, self.status = [], [], [], []
        n.create_subscription(SensorReading, 'sim/reading', self.readings.append, qos.STEP)
        n.create_subscription(TeamInbox, 'comms/inbox', self.inboxes.append, qos.STEP)
        n.create_subscription(AgentState, 'sim/state', self.states.append, qos.STEP)
        n.create_subscription(MissionStatus, '/mission/status', self.status.append, qos.STEP)

    def ready(self):
        self.state.publish(AgentState(agent_id=self.i, mode=AgentState.MODE_READY))

    def act(self, step, turn):
        self.outbox.publish(TeamShare(agent_id=self.i, step=step))
        self.action.publish(AgentAction(agent_id=self.i, step=step, turn=turn, plan=[turn]))


def start(ros, mission_file):
    sim = ros.add(
        SimNode(
            context=ros.context,
            parameter_overrides=[Parameter('mission_file', value=str(mission_file))],
        )
    )
    agents = [FakeAgent(ros, i) for i in (1, 2)]
    wait_for(
        lambda: (
            (ros.spin() or True) and all(a.node.count_publishers('sim/reading') for a in agents)
        ),
        10,
        None,
        'discovery',
    )
    for a in agents:
        a.ready()
    wait_for(lambda: all(a.readings for a in agents), 10, ros.spin, 'step 0')
    return sim, agents


def test_lockstep_steps_match_the_core(ros, small_mission):
    sim, agents = start(ros, small_mission)
    core = MissionSim(resolve(load_mission(small_mission)))
    turns = [(1, -1), (0, 0), (-1, 1)]
    for k, (t1, t2) in enumerate(turns):
        agents[0].act(k, t1)
        agents[1].act(k, t2)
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


def test_bad_actions_are_dropped_and_the_step_waits(ros, small_mission):
    sim, agents = start(ros, small_mission)
    agents[0].action.publish(AgentAction(agent_id=1, step=0, turn=5))  # invalid turn
    agents[0].action.publish(AgentAction(agent_id=2, step=0, turn=0))  # wrong id on /agent_1
    agents[1].act(7, 0)  # wrong step
    wait_for(lambda: sim.drop_count >= 4, 10, ros.spin, 'the drops')
    assert sim.sim.step == 0
    agents[0].act(0, 0)
    agents[1].act(0, 0)
    wait_for(lambda: sim.sim.step == 1, 10, ros.spin, 'step 1')


def test_silent_agent_is_declared_failed(ros, small_mission, tmp_path):
    import yaml

    raw = yaml.safe_load(small_mission.read_text())
    raw['timing'] = {'agent_timeout_s': 0.5}
    path = tmp_path / 'timeout.yaml'
    path.write_text(yaml.safe_dump(raw))
    sim, agents = start(ros, path)
    agents[0].act(0, 0)
    wait_for(lambda: sim.sim.step == 1, 10, ros.spin, 'step 1 without agent 2')
    assert sim.sim.live_ids() == (1,)
    wait_for(lambda: any(s.step == 1 for s in agents[0].status), 10, ros.spin, 'status of step 1')
    assert [s.live_agents for s in agents[0].status if s.step == 1] == [1]
