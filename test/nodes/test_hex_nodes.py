"""The chapter 5 nodes with real rclpy, in-process: a hex agent node driven by a fake
simulator, and the hex simulator node driven by fake agents.

The test side runs the cores itself (HexWorld, HexAgentCore) on the same inputs, converted
through the same messages, and compares: a node must do exactly what its core does, and drop
(and count) what its core must never see.  The simulator's timeouts run on a fake monotonic
clock, so a loaded machine cannot make an agent look silent."""

import numpy as np
import pytest
import yaml
from rclpy.parameter import Parameter
from sim_fakes import UNHEARD
from testing_utils import wait_for
from visualization_msgs.msg import MarkerArray

from coopsearch_agent import hex_conversions as hconv
from coopsearch_agent import qos, topics
from coopsearch_agent.core.hex.agent import HexAgentCore, hex_params
from coopsearch_agent.core.hex.types import HexShare
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.hex_agent_node import HexAgentNode
from coopsearch_agent.mission_io import load_mission
from coopsearch_agent.readers import Refused
from coopsearch_msgs.msg import (
    AgentState,
    HexAction,
    HexInbox,
    HexMetrics,
    HexObservation,
    HexStatus,
    MissionStatus,
)
from coopsearch_msgs.msg import HexShare as HexShareMsg
from coopsearch_sim import hex_conversions as sconv
from coopsearch_sim.core.hex_world import HexRecord, HexWorld
from coopsearch_sim.hex_sim_node import HexSimNode
from coopsearch_tools.hex_outputs import records_from_metrics

pytestmark = pytest.mark.node

DT = 1.0
STEPS = 8


@pytest.fixture
def hex_mission(tmp_path):
    path = tmp_path / 'hex.yaml'
    path.write_text(
        yaml.safe_dump(
            {
                'name': 'hex-node-test',
                'seed': 4,
                'steps': STEPS,
                'grid': {'width': 8, 'height': 6},
                'targets': {'count': 2, 'region_size': 1},
                'agents': {'count': 2},
                'sensor': {'model': 'bernoulli', 'gamma': 0.9, 'epsilon': 0.1, 'footprint': 1},
                'belief': {'scenario': 1},
                'planner': {'kind': 'dp', 'T': 3},
                # 6 units of fuel: REFUEL and REFUELLING within the few steps
                'hex': {'enabled': True, 'structure': 'scattered', 'fuel': 6.0,
                        'refuel_steps': 2, 'bases': [[0, 0], [7, 5]]},
                'timing': {'failure': UNHEARD},
            }
        )
    )  # fmt: skip
    return path


# ----------------------------------------------------------------------------- the agent node


class FakeSim:
    """Publishes agent 1's two inputs and collects everything it sends."""

    def __init__(self, ros):
        n = self.node = ros.node('fake_hex_sim', namespace='/agent_1')
        self.obs = n.create_publisher(HexObservation, topics.HEX_OBSERVATION, qos.STEP)
        self.inbox = n.create_publisher(HexInbox, topics.HEX_INBOX, qos.STEP)
        self.status_pub = n.create_publisher(MissionStatus, topics.STATUS, qos.STEP)
        self.shares, self.actions, self.status, self.regions, self.states = [], [], [], [], []
        n.create_subscription(HexShareMsg, topics.HEX_SHARE, self.shares.append, qos.STEP)
        n.create_subscription(HexAction, topics.HEX_ACTION, self.actions.append, qos.STEP)
        n.create_subscription(HexStatus, topics.HEX_STATUS, self.status.append, qos.STEP)
        n.create_subscription(MarkerArray, topics.HEX_REGIONS, self.regions.append, qos.LATCHED)
        n.create_subscription(AgentState, topics.STATE, self.states.append, qos.STEP)


def ready_agent(ros, mission_file):
    sim = FakeSim(ros)
    node = ros.add(
        HexAgentNode(
            context=ros.context,
            namespace='/agent_1',
            parameter_overrides=[
                Parameter('agent_id', value=1),
                Parameter('mission_file', value=str(mission_file)),
            ],
        )
    )
    wait_for(
        lambda: any(s.mode == AgentState.MODE_READY for s in sim.states),
        10,
        ros.spin,
        'READY heartbeat',
    )
    return sim, node


class Team:
    """The test's own world, a reference core for agent 1 and the core of agent 2."""

    def __init__(self, mission_file):
        self.m = resolve(load_mission(mission_file))
        self.world = HexWorld(self.m)
        p = hex_params(self.m)
        self.grid, self.n = p.grid, p.n_agents
        self.ref, self.mate = HexAgentCore(p, 0), HexAgentCore(p, 1)

    def shares(self):
        """Both agents' (state, reading) and shares of this step (agent 1's from the ref)."""
        obs = self.world.observe()
        shares = [self.ref.sense(*obs[0]), self.mate.sense(*obs[1])]
        return obs, shares

    def through_wire(self, inbox_msg):
        return [hconv.share_from_msg(m, self.grid, self.n) for m in inbox_msg.messages]


def _action_key(msg):
    return (msg.agent_id, msg.step, msg.action, msg.mode, list(msg.newly_found))


def _status_key(msg):
    return (
        msg.agent_id,
        msg.step,
        msg.mode,
        msg.fuel,
        msg.plan_value,
        list(msg.plan),
        list(msg.region_cells),
        msg.coverage_cost,
        msg.total_uncertainty,
        list(msg.found_cells),
        msg.known_obstacles,
    )


def _step(ros, sim, team, k, before_obs=None):
    """One lockstep step against the node; returns the reference decision.

    ``before_obs(obs, inbox_msg)`` may publish inputs of its own first (the junk of the drop
    test); the node must then still answer exactly as the reference core."""
    obs, shares = team.shares()
    inboxes = team.world.route(shares)
    inbox = hconv.inbox_msg(0, k, inboxes[0], DT)
    if before_obs is not None:
        before_obs(obs, inbox)
    n_shares, n_actions = len(sim.shares), len(sim.actions)
    sim.obs.publish(hconv.observation_msg(*obs[0], DT))
    wait_for(lambda: len(sim.shares) > n_shares, 10, ros.spin, f'the share of step {k}')
    got = hconv.share_from_msg(sim.shares[-1], team.grid, team.n)
    assert got == shares[0], k
    if before_obs is None:
        sim.inbox.publish(inbox)
    wait_for(lambda: len(sim.actions) > n_actions, 10, ros.spin, f'the action of step {k}')
    want = team.ref.decide(team.through_wire(inbox))
    mate = team.mate.decide(inboxes[1])
    want_msg = hconv.action_msg(want.action, want.newly_found, DT)
    assert _action_key(sim.actions[-1]) == _action_key(want_msg), k
    action, _ = hconv.action_from_msg(sim.actions[-1], team.grid, team.n)
    team.world.apply([action, mate.action])
    return want


def test_the_agent_node_decides_as_its_core_on_the_same_inputs(ros, hex_mission):
    sim, node = ready_agent(ros, hex_mission)
    team = Team(hex_mission)
    modes = set()
    for k in range(STEPS):
        want = _step(ros, sim, team, k)
        modes.add(want.action.mode)
        wait_for(lambda: len(sim.status) > k and len(sim.regions) > k, 10, ros.spin, 'status')
        state = team.ref.state
        want_status = hconv.status_msg(0, k, state.fuel, want, DT)
        assert _status_key(sim.status[k]) == _status_key(want_status), k
        region, pose = sim.regions[k].markers
        assert len(region.points) == 18 * int((want.region == 0).sum())
        x, y = team.grid.map_xy([state.cell], team.m.grid.resolution_m)[0]
        assert (pose.pose.position.x, pose.pose.position.y) == (x, y)
    assert modes == {0, 1, 2}, modes  # NORMAL, REFUEL and REFUELLING
    np.testing.assert_array_equal(node.core.zeta, team.ref.zeta)
    np.testing.assert_array_equal(node.core.prob.probabilities(), team.ref.prob.probabilities())
    np.testing.assert_array_equal(node.core.blocked, team.ref.blocked)
    assert node.drop_count == 0 and team.world.metrics().refused == 0
    # a final status the simulator cannot have sent is refused and the agent stays on: another
    # target count, an agent the mission has not, a step gone by; then the genuine one
    end = MissionStatus.STATE_TIMED_OUT
    forged = [
        (MissionStatus(step=STEPS, state=end, n_targets=3, agent_ids=[1, 2]),
         Refused.NOT_THIS_MISSION),
        (MissionStatus(step=STEPS, state=end, n_targets=2, agent_ids=[1, 3]),
         Refused.NOT_THIS_MISSION),
        (MissionStatus(step=STEPS - 3, state=end, n_targets=2, agent_ids=[1, 2]),
         Refused.STALE_STATUS),
    ]  # fmt: skip
    for k, (msg, why) in enumerate(forged, 1):
        sim.status_pub.publish(msg)
        wait_for(lambda: node.drop_count == k and node.dropped[('status', why)] >= 1, 10,
                 ros.spin, f'forged status {k}')  # fmt: skip
    assert node.mode != AgentState.MODE_DONE
    sim.status_pub.publish(MissionStatus(step=STEPS, state=end, n_targets=2, agent_ids=[1, 2]))
    wait_for(lambda: node.mode == AgentState.MODE_DONE, 10, ros.spin, 'the end of the mission')


def test_malformed_and_out_of_turn_inputs_are_dropped_and_change_nothing(ros, hex_mission):
    sim, node = ready_agent(ros, hex_mission)
    team = Team(hex_mission)
    for k in range(3):
        _step(ros, sim, team, k)
    # DDS keeps the order on a topic, not across topics: each junk input is sent only after
    # the node has taken the previous one
    arrived = []
    add = node._add
    node._add = lambda phase, step, value: (arrived.append((step, phase)), add(phase, step, value))

    def junk(obs, inbox):
        state, reading = obs[0]
        drops = node.drop_count
        bad = [
            hconv.observation_msg(state._replace(agent=1), reading._replace(agent=1), DT),
            hconv.observation_msg(state._replace(cell=48), reading._replace(cell=48), DT),
            hconv.observation_msg(state._replace(step=2), reading._replace(step=2), DT),
        ]
        for i, msg in enumerate(bad, 1):
            sim.obs.publish(msg)
            wait_for(lambda: node.drop_count == drops + i, 10, ros.spin, f'junk observation {i}')
        # the step's inbox before its observation, with one share that cannot be read: refused
        # whole (the simulator relays no such share, so it cannot take the genuine inbox's
        # place); then the genuine inbox, a second inbox for the step and one for agent 2
        good = list(inbox.messages)
        broken = hconv.share_msg(HexShare(1, 3, 0, 0, 1.0, 0, ((0, 1),), ()), DT)
        broken.cell = 999
        first = HexInbox(agent_id=1, step=3, messages=[*good, broken])
        first.header = inbox.header
        sim.inbox.publish(first)
        wait_for(lambda: node.drop_count == drops + 4, 10, ros.spin, 'the inbox refused')
        assert (3, 'inbox') not in arrived
        assert node.dropped[('inbox', Refused.MALFORMED)] == 1
        sim.inbox.publish(inbox)
        wait_for(lambda: (3, 'inbox') in arrived, 10, ros.spin, 'the genuine inbox')
        second = hconv.inbox_msg(0, 3, [], DT)
        sim.inbox.publish(second)
        wait_for(lambda: node.drop_count == drops + 5, 10, ros.spin, 'the duplicate inbox')
        sim.inbox.publish(hconv.inbox_msg(1, 3, [], DT))
        wait_for(lambda: node.drop_count == drops + 6, 10, ros.spin, 'the inbox for agent 2')

    _step(ros, sim, team, 3, before_obs=junk)
    assert node.drop_count == 6 and len(sim.shares) == len(sim.actions) == 4
    for k in range(4, 6):  # and the node goes on in step
        _step(ros, sim, team, k)
    np.testing.assert_array_equal(node.core.zeta, team.ref.zeta)
    assert node.drop_count == 6


# ----------------------------------------------------------------------------- the sim node


class FakeClock:
    """Monotonic seconds that never move: no agent ever looks silent."""

    def __call__(self):
        return 0.0


class FakeAgent:
    def __init__(self, ros, i):
        self.i = i
        n = self.node = ros.node(f'fake_hex_agent_{i}', namespace=f'/agent_{i}')
        self.state = n.create_publisher(AgentState, topics.STATE, qos.STEP)
        self.share = n.create_publisher(HexShareMsg, topics.HEX_SHARE, qos.STEP)
        self.action = n.create_publisher(HexAction, topics.HEX_ACTION, qos.STEP)
        self.obs, self.inboxes, self.status = [], [], []
        n.create_subscription(HexObservation, topics.HEX_OBSERVATION, self.obs.append, qos.STEP)
        n.create_subscription(HexInbox, topics.HEX_INBOX, self.inboxes.append, qos.STEP)
        n.create_subscription(MissionStatus, topics.STATUS, self.status.append, qos.STEP)

    def ready(self):
        self.state.publish(AgentState(agent_id=self.i, mode=AgentState.MODE_READY))


def test_the_sim_node_steps_as_the_hex_world(ros, hex_mission):
    sim = ros.add(
        HexSimNode(
            context=ros.context,
            monotonic=FakeClock(),
            parameter_overrides=[Parameter('mission_file', value=str(hex_mission))],
        )
    )
    metrics = []
    ros.nodes[-1].create_subscription(HexMetrics, topics.METRICS_HEX, metrics.append, qos.STEP)
    agents = [FakeAgent(ros, i) for i in (1, 2)]
    wait_for(
        lambda: all(a.node.count_publishers(topics.HEX_OBSERVATION) for a in agents),
        10,
        ros.spin,
        'discovery',
    )
    for a in agents:
        a.ready()
    team = Team(hex_mission)
    cores = [team.ref, team.mate]
    declared = [set(), set()]
    for k in range(STEPS):
        wait_for(lambda: all(len(a.obs) > k for a in agents), 10, ros.spin, f'observations {k}')
        want = team.world.observe()
        got = [hconv.observation_from_msg(a.obs[k], team.grid, team.n) for a in agents]
        assert got == want, k
        shares = [c.sense(*o) for c, o in zip(cores, got)]
        for a, s in zip(agents[::-1], shares[::-1]):  # the order of the agents does not matter
            a.share.publish(hconv.share_msg(s, DT))
        wait_for(lambda: all(len(a.inboxes) > k for a in agents), 10, ros.spin, f'inbox {k}')
        want_inboxes = team.world.route(shares)
        steps = []
        for i, a in enumerate(agents):
            assert (a.inboxes[k].agent_id, a.inboxes[k].step) == (i + 1, k)
            inbox = team.through_wire(a.inboxes[k])
            assert inbox == want_inboxes[i], k
            steps.append(cores[i].decide(inbox))
        for a, d in zip(agents, steps):
            a.action.publish(hconv.action_msg(d.action, d.newly_found, DT))
        for i, d in enumerate(steps):
            declared[i].update(d.newly_found)
        team.world.apply([d.action for d in steps])
    wait_for(lambda: len(metrics) == STEPS + 1, 10, ros.spin, 'the last metrics')
    # the metrics of the end of the mission, as the world has them
    want = HexRecord(team.world.metrics(), team.world.score(declared))
    assert records_from_metrics(metrics)[-1] == want
    assert [m.step for m in metrics] == list(range(STEPS + 1))
    wait_for(lambda: all(a.status and a.status[-1].step == STEPS for a in agents), 10, ros.spin,
             'the final status')  # fmt: skip
    assert agents[0].status[-1].state == MissionStatus.STATE_TIMED_OUT
    assert sim.drop_count == 0 and want.metrics.refused == 0
    assert sconv.metrics_msg(want, DT).step == STEPS
