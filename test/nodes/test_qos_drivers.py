"""QoS that meets real drivers, with real rclpy: an agent fed by best-effort, volatile
publishers (a robot's localisation and sensor drivers), QoS overrides from parameters, and every
endpoint of the simulator and the agents asking for the profile the topic table names."""

import numpy as np
import pytest
import yaml
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from testing_utils import wait_for

from coopsearch_agent import conversions as conv
from coopsearch_agent import qos, topics
from coopsearch_agent.agent_node import AgentNode
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.core.search.agent import AgentCore
from coopsearch_agent.core.types import Reading
from coopsearch_agent.mission_io import load_mission
from coopsearch_msgs.msg import AgentAction, AgentState, SensorReading, TeamInbox, TeamShare

pytestmark = pytest.mark.node

#: What a typical driver offers (rclpy's qos_profile_sensor_data): best effort, volatile.
DRIVER = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=5,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
#: Own pose and a reading per step: positives at distinct cells, so each decision depends on
#: the reading fused at that step.
STEPS = [
    ((3.0, 0.5, 2), [3, 4, 19, 20], [0, 1, 0, 0]),
    ((3.0, 2.0, 2), [35, 36, 51, 52], [1, 0, 0, 0]),
    ((3.5, 3.0, 3), [67, 68, 83, 84], [0, 0, 1, 1]),
]


def _mission(tmp_path, mode):
    path = tmp_path / f'{mode}.yaml'
    path.write_text(
        yaml.safe_dump(
            {
                'name': 'drivers',
                'seed': 5,
                'steps': 8,
                'grid': {'width': 16, 'height': 16},
                'targets': {'count': 1, 'regions': [[4, 4, 6, 6]]},
                'agents': {'count': 2, 'start': [[3.0, 0.5, 2], [12.0, 0.5, 2]]},
                'timing': {'mode': mode},
            }
        )
    )
    return path


class Drivers:
    """Agent 1's pose and sensor drivers (``state``, ``reading`` profile) and its radio
    bridge (the simulator's ``STEP`` inbox); collects the agent's actions and states."""

    def __init__(self, ros, mission, state=DRIVER, reading=DRIVER):
        self.res, self.dt = mission.grid.resolution_m, mission.timing.dt_s
        self.nh = mission.agents.n_headings
        n = self.node = ros.node('drivers', namespace='/agent_1')
        self.state = n.create_publisher(AgentState, topics.SIM_STATE, state)
        self.reading = n.create_publisher(SensorReading, topics.SIM_READING, reading)
        self.inbox = n.create_publisher(TeamInbox, topics.INBOX, qos.STEP)
        self.actions, self.states = [], []
        n.create_subscription(AgentAction, topics.ACTION, self.actions.append, qos.STEP_IN)
        n.create_subscription(TeamShare, topics.OUTBOX, lambda m: None, qos.STEP_IN)
        n.create_subscription(AgentState, topics.STATE, self.states.append, qos.STEP_IN)

    def matched(self) -> bool:
        """Both ends see each other: a best-effort writer drops what it writes before then."""
        return all(p.get_subscription_count() >= 1 for p in (self.state, self.reading))

    def send_step(self, k):
        (x, y, h), cells, outcomes = STEPS[k]
        state = conv.state_msg(
            1, k, x, y, h, self.nh, 3.0, AgentState.MODE_SEARCHING, self.res, self.dt
        )
        reading = Reading(
            1, k, k + 1, x, y, h, np.asarray(cells, np.int64), np.asarray(outcomes, np.int64)
        )
        msg = conv.reading_msg(reading, self.res, self.dt, self.nh)
        self.state.publish(state)
        self.reading.publish(msg)
        self.inbox.publish(conv.inbox_msg(1, k, [], self.dt))
        return conv.state_from_msg(state, self.res)[2:], conv.reading_from_msg(
            msg, self.res, self.nh
        )


def _agent(ros, path, **params):
    overrides = [Parameter('agent_id', value=1), Parameter('mission_file', value=str(path))]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return ros.add(
        AgentNode(context=ros.context, namespace='/agent_1', parameter_overrides=overrides)
    )


def _decides_like_its_core(ros, drivers, agent):
    wait_for(
        lambda: drivers.matched() and any(s.mode == AgentState.MODE_READY for s in drivers.states),
        10,
        ros.spin,
        'READY, matched with best-effort drivers',
    )
    core, want = AgentCore(agent.mission, 1), []
    for k in range(len(STEPS)):
        (x, y, h), reading = drivers.send_step(k)
        want.append(core.decide(k, x, y, h, [reading], []))
        wait_for(lambda: len(drivers.actions) > k, 10, ros.spin, f'the action of step {k}')
    got = [(a.step, a.turn, list(a.plan), a.expected_gain) for a in drivers.actions]
    assert got == [(d.step, d.turn, list(d.plan), d.expected_gain) for d in want]
    assert agent.drop_count == 0


def test_a_realtime_agent_decides_from_best_effort_volatile_drivers(ros, tmp_path):
    """In realtime (a robot's mode) the sensor inputs are best effort by default."""
    path = _mission(tmp_path, 'realtime')
    drivers = Drivers(ros, resolve(load_mission(path)))
    _decides_like_its_core(ros, drivers, _agent(ros, path))


def test_a_lockstep_agent_takes_best_effort_drivers_with_qos_overrides(ros, tmp_path):
    """In lockstep the sensor inputs are reliable by default (every message counts); two
    parameters make them best effort."""
    path = _mission(tmp_path, 'lockstep')
    drivers = Drivers(ros, resolve(load_mission(path)))
    agent = _agent(
        ros,
        path,
        **{
            f'qos_overrides./agent_1/{t}.subscription.reliability': 'best_effort'
            for t in (topics.SIM_STATE, topics.SIM_READING)
        },
    )
    _decides_like_its_core(ros, drivers, agent)


def _sub_qos(node, topic, node_name):
    infos = [i for i in node.get_subscriptions_info_by_topic(topic) if i.node_name == node_name]
    assert len(infos) == 1, (topic, node_name, infos)
    return infos[0].qos_profile


@pytest.mark.parametrize(
    'mode,params,want',
    [
        pytest.param('lockstep', {}, ReliabilityPolicy.RELIABLE, id='lockstep-default'),
        pytest.param('realtime', {}, ReliabilityPolicy.BEST_EFFORT, id='realtime-default'),
        pytest.param(
            'lockstep',
            {'qos_overrides./agent_1/sim/reading.subscription.reliability': 'best_effort'},
            ReliabilityPolicy.BEST_EFFORT,
            id='lockstep-overridden',
        ),
        pytest.param(
            'realtime',
            {'qos_overrides./agent_1/sim/reading.subscription.reliability': 'reliable'},
            ReliabilityPolicy.RELIABLE,
            id='realtime-overridden',
        ),
    ],
)
def test_a_parameter_overrides_the_reading_subscriptions_reliability(
    ros, tmp_path, mode, params, want
):
    agent = _agent(ros, _mission(tmp_path, mode), **params)
    wait_for(
        lambda: agent.get_subscriptions_info_by_topic('/agent_1/sim/reading'),
        10,
        ros.spin,
        'the subscription in the graph',
    )
    got = _sub_qos(agent, '/agent_1/sim/reading', 'agent')
    assert got.reliability == want and got.durability == DurabilityPolicy.VOLATILE
    # only the overridden endpoint changed: the state keeps the mode's default
    state = _sub_qos(agent, '/agent_1/sim/state', 'agent')
    default = ReliabilityPolicy.RELIABLE if mode == 'lockstep' else ReliabilityPolicy.BEST_EFFORT
    assert state.reliability == default
    assert (
        agent.get_parameter('qos_overrides./agent_1/sim/reading.subscription.reliability').value
        == want.name.lower()
    )


def test_a_depth_override_on_one_publisher_leaves_the_others_alone(ros, tmp_path):
    """rclpy writes overrides into the profile it is given: each endpoint has its own copy.
    (DDS discovery does not carry the depth: the endpoints' own profiles are read.)"""
    agent = _agent(
        ros,
        _mission(tmp_path, 'lockstep'),
        **{'qos_overrides./agent_1/action.publisher.depth': 7},
    )
    assert agent.pub_action.qos_profile.depth == 7
    assert agent.pub_share.qos_profile.depth == qos.STEP_DEPTH == qos.STEP.depth


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_every_endpoint_of_the_sim_and_agents_has_its_table_profile(ros, tmp_path, mode):
    """Each topic of the mission: the publisher offers ``topics``'s profile and every
    subscription of ours asks for ``topics.subscribed_with``'s (README's table is checked
    against the same tables)."""
    from coopsearch_sim.sim_node import SimNode

    path = _mission(tmp_path, mode)
    sim = ros.add(
        SimNode(
            context=ros.context,
            parameter_overrides=[Parameter('mission_file', value=str(path))],
        )
    )
    agents = [_agent(ros, path)]
    table = topics.topics_of(load_mission(path))
    ours = {'sim', 'agent'}

    def graph_complete():
        return all(sim.get_publishers_info_by_topic(t) for t in table if '/agent_2/' not in t)

    wait_for(graph_complete, 10, ros.spin, 'every publisher in the graph')
    checked = 0
    for topic, (_, pub_name) in table.items():
        for info in sim.get_publishers_info_by_topic(topic):
            if info.node_name in ours:
                _assert_profile(info.qos_profile, qos.PROFILES[pub_name], topic)
                checked += 1
        want = topics.subscribed_with(topic, mode)
        for info in sim.get_subscriptions_info_by_topic(topic):
            if info.node_name in ours:
                assert want is not None, f'{topic}: subscribed by {info.node_name}'
                _assert_profile(info.qos_profile, qos.SUBSCRIPTION_PROFILES[want], topic)
                checked += 1
    assert checked >= 20 and agents


def _assert_profile(got, want, topic):
    # (DDS discovery carries reliability and durability, not the depth)
    assert (got.reliability, got.durability) == (want.reliability, want.durability), topic
