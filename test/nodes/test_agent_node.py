"""The agent node with real rclpy, driven by a fake simulator in the same process."""

import math

import numpy as np
import pytest
from rclpy.parameter import Parameter
from testing_utils import wait_for

from coopsearch_agent import conversions as conv
from coopsearch_agent import qos
from coopsearch_agent.agent_node import AgentNode
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.core.search.agent import AgentCore
from coopsearch_agent.core.types import Reading
from coopsearch_agent.mission_io import load_mission
from coopsearch_msgs.msg import (
    AgentAction,
    AgentState,
    MissionStatus,
    SensorReading,
    TeamInbox,
    TeamShare,
)

pytestmark = pytest.mark.node


class FakeSim:
    """Publishes one agent's inputs and collects its outputs."""

    def __init__(self, ros, agent_id=1):
        self.node = ros.node('fake_sim', namespace=f'/agent_{agent_id}')
        n = self.node
        self.state = n.create_publisher(AgentState, 'sim/state', qos.STEP)
        self.reading = n.create_publisher(SensorReading, 'sim/reading', qos.STEP)
        self.inbox = n.create_publisher(TeamInbox, 'comms/inbox', qos.STEP)
        self.status = n.create_publisher(MissionStatus, '/mission/status', qos.STEP)
        self.actions, self.shares, self.states = [], [], []
        n.create_subscription(AgentAction, 'action', self.actions.append, qos.STEP)
        n.create_subscription(TeamShare, 'comms/outbox', self.shares.append, qos.STEP)
        n.create_subscription(AgentState, 'state', self.states.append, qos.STEP)

    def send_step(self, mission, agent_id, step, x, y, h, cells, outcomes, seq, inbox=()):
        res, dt, nh = mission.grid.resolution_m, mission.timing.dt_s, mission.agents.n_headings
        self.state.publish(
            conv.state_msg(agent_id, step, x, y, h, nh, 3.0, AgentState.MODE_SEARCHING, res, dt)
        )
        r = Reading(
            agent_id,
            step,
            seq,
            x,
            y,
            h,
            np.asarray(cells, np.int64),
            np.asarray(outcomes, np.int64),
        )
        self.reading.publish(conv.reading_msg(r, res, dt, nh))
        self.inbox.publish(conv.inbox_msg(agent_id, step, list(inbox), dt))
        return r


def make_agent(ros, mission_file, agent_id=1):
    return ros.add(
        AgentNode(
            context=ros.context,
            namespace=f'/agent_{agent_id}',
            parameter_overrides=[
                Parameter('agent_id', value=agent_id),
                Parameter('mission_file', value=str(mission_file)),
            ],
        )
    )


def test_agent_becomes_ready_then_decides_like_its_core(ros, small_mission):
    sim = FakeSim(ros)
    agent = make_agent(ros, small_mission)
    wait_for(
        lambda: any(s.mode == AgentState.MODE_READY for s in sim.states),
        10,
        ros.spin,
        'READY heartbeat',
    )
    mission = resolve(load_mission(small_mission))
    core = AgentCore(mission, 1)
    x, y, h = mission.agents.start[0]
    r = sim.send_step(mission, 1, 0, x, y, h, [3, 4, 19, 20], [0, 1, 0, 0], seq=1)
    wait_for(lambda: sim.actions and sim.shares, 10, ros.spin, 'the first action')
    want = core.decide(0, x, y, h, [r], [])
    got = sim.actions[0]
    assert (got.step, got.turn, list(got.plan)) == (0, want.turn, list(want.plan))
    assert got.expected_gain == pytest.approx(want.expected_gain, rel=1e-12)
    np.testing.assert_allclose(
        agent.core.maps.probabilities(), core.maps.probabilities(), rtol=0, atol=0
    )
    share = sim.shares[0]
    assert share.agent_id == 1 and list(share.readings[0].cells) == [3, 4, 19, 20]


@pytest.mark.parametrize(
    'corrupt,why',
    [
        pytest.param(lambda m: setattr(m.sensor_pose, 'x', math.nan), 'not finite', id='nan-pose'),
        pytest.param(
            lambda m: setattr(m, 'cells', [0, 999]), 'outside the grid', id='cell-outside-grid'
        ),
        pytest.param(lambda m: setattr(m, 'agent_id', 2), 'from agent 2', id='other-agent'),
        pytest.param(
            lambda m: setattr(m, 'outcomes', [1]), 'differ in length', id='length-mismatch'
        ),
        pytest.param(lambda m: setattr(m, 'outcomes', [7, 7]), 'bad outcomes', id='bad-outcome'),
        pytest.param(lambda m: setattr(m, 'seq', 0), 'stale', id='stale-seq'),
    ],
)
def test_malformed_readings_are_dropped_not_applied(ros, small_mission, corrupt, why):
    sim = FakeSim(ros)
    agent = make_agent(ros, small_mission)
    wait_for(lambda: agent.mode == AgentState.MODE_READY, 10, ros.spin, 'READY')
    mission = agent.mission
    agent.core.last_seq[1] = 0  # as if reading 0 had been applied: seq 0 is now stale
    before = agent.core.maps.probabilities().copy()
    bad = conv.reading_msg(
        Reading(1, 0, 5, 3.0, 0.5, 2, np.array([0, 1]), np.array([1, 1])),
        mission.grid.resolution_m,
        1.0,
        mission.agents.n_headings,
    )
    corrupt(bad)
    sim.reading.publish(bad)
    wait_for(lambda: agent.drop_count >= 1, 10, ros.spin, 'the drop')
    assert any(why in reason for reason in agent.core.dropped), dict(agent.core.dropped)
    np.testing.assert_array_equal(agent.core.maps.probabilities(), before)
    assert not sim.actions  # no step taken on bad input


def test_stale_and_far_future_steps_are_dropped(ros, small_mission):
    sim = FakeSim(ros)
    agent = make_agent(ros, small_mission)
    wait_for(lambda: agent.mode == AgentState.MODE_READY, 10, ros.spin, 'READY')
    agent.next_step = 3
    m = agent.mission
    sim.state.publish(conv.state_msg(1, 1, 3.0, 0.5, 2, 8, 3.0, 2, 1.0, 1.0))
    sim.inbox.publish(conv.inbox_msg(1, 5000, [], 1.0))
    wait_for(lambda: agent.drop_count >= 2, 10, ros.spin, 'two drops')
    assert not agent.pending and m.name == 'node-test'


def test_mission_over_publishes_final_belief_and_exits(ros, small_mission):
    from coopsearch_msgs.msg import BeliefMap

    sim = FakeSim(ros)
    agent = make_agent(ros, small_mission)
    from nav_msgs.msg import OccupancyGrid

    beliefs, grids = [], []
    sim.node.create_subscription(BeliefMap, 'belief', beliefs.append, qos.LATCHED)
    sim.node.create_subscription(OccupancyGrid, 'belief_grid', grids.append, qos.LATCHED)
    wait_for(lambda: agent.mode == AgentState.MODE_READY, 10, ros.spin, 'READY')
    msg = MissionStatus(step=4, state=MissionStatus.STATE_FINISHED)
    sim.status.publish(msg)
    wait_for(lambda: agent.done.done(), 10, ros.spin, 'the node to finish')
    assert beliefs and beliefs[-1].step == 4
    layers = conv.belief_layers(beliefs[-1])
    assert layers.shape == (2, 16, 16) and list(beliefs[-1].layer_names) == ['target_1', 'virtual']
    np.testing.assert_allclose(layers.sum(axis=(1, 2)), [1.0, 1.0], rtol=1e-5)
    wait_for(lambda: grids, 10, ros.spin, 'the occupancy grid')
    grid = np.asarray(grids[-1].data).reshape(16, 16)
    assert grid.max() == 100 and grid.min() >= 0  # the most valuable cell is 100
    assert (grids[-1].info.width, grids[-1].info.height) == (16, 16)


def test_planner_parameters_override_the_mission(ros, small_mission):
    node = ros.add(
        AgentNode(
            context=ros.context,
            namespace='/agent_2',
            parameter_overrides=[
                Parameter('agent_id', value=2),
                Parameter('mission_file', value=str(small_mission)),
                Parameter('cooperation', value='intent'),
                Parameter('horizon', value=3),
            ],
        )
    )
    assert node.core.coop.mode == 'intent' and node.core.horizon == 3
    assert node.mission.planner.delay_compensation == 'none'  # not overridden


def test_a_bad_planner_parameter_is_refused_with_its_range(ros, small_mission):
    from coopsearch_agent.core.mission.schema import MissionError

    with pytest.raises(MissionError, match=r"planner\.cooperation: must be one of"):
        AgentNode(
            context=ros.context,
            namespace='/agent_1',
            parameter_overrides=[
                Parameter('agent_id', value=1),
                Parameter('mission_file', value=str(small_mission)),
                Parameter('cooperation', value='telepathy'),
            ],
        )
