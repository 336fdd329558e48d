"""The chapter 6 nodes with real rclpy, in-process: a vorsearch agent node driven by a fake
simulator, and the vorsearch simulator node driven by fake agents.

The test side runs the cores itself (VorSearchWorld, VorSearchAgentCore) on the same inputs and
compares: a node must do exactly what its core does, bit for bit, and drop (and count) what its
core must never see.  The simulator's timeouts run on a fake monotonic clock, so a loaded machine
cannot make an agent look silent."""

import enum
import math

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import AccelStamped, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from sim_fakes import UNHEARD
from testing_utils import wait_for
from visualization_msgs.msg import MarkerArray

from coopsearch_agent import coverage_conversions as cconv
from coopsearch_agent import qos, topics
from coopsearch_agent import vorsearch_conversions as vconv
from coopsearch_agent import wmr_conversions as wconv
from coopsearch_agent.core import frames
from coopsearch_agent.core.control.dfl import DflController
from coopsearch_agent.core.coverage.voronoi import GridSpec
from coopsearch_agent.core.lockstep import Why
from coopsearch_agent.core.mission.schema import WMR_LOCKSTEP_MAX_SUBSTEPS
from coopsearch_agent.core.vorsearch.agent import VorSearchAgentCore
from coopsearch_agent.mission_io import load_mission
from coopsearch_agent.readers import Refused
from coopsearch_agent.vorsearch_agent_node import VorSearchAgentNode
from coopsearch_agent.wmr_node import MAX_SUBSTEPS as WMR_MAX_SUBSTEPS
from coopsearch_agent.wmr_node import PARAMETERS as WMR_PARAMETERS
from coopsearch_agent.wmr_node import WmrNode
from coopsearch_msgs.msg import (
    AgentState,
    CoverageTick,
    MissionStatus,
    VorSearchMetrics,
    VorSearchPrior,
    VorSearchStatus,
)
from coopsearch_sim import vorsearch_conversions as sconv
from coopsearch_sim.core.plant import unicycle_step
from coopsearch_sim.vorsearch_mission import vorsearch_setup
from coopsearch_sim.vorsearch_sim_node import VorSearchSimNode
from coopsearch_tools.vorsearch_outputs import records_from_metrics
from coopsearch_tools.vorsearch_runner import run_vorsearch, wmr_controller

pytestmark = pytest.mark.node

DT_NS = 100_000_000
ME = 2  # the agent node under test; its teammates are 1 and 3
CAP_S = 3.0  # 30 control steps, 31 scans (seed 11: agent 2 in PERTURB from step 18, clamps)


@pytest.fixture
def ch6_mission(tmp_path):
    path = tmp_path / 'ch6.yaml'
    path.write_text(
        yaml.safe_dump(
            {
                'name': 'ch6-node-test',
                'seed': 11,
                'agents': {'count': 3},
                'timing': {'agent_timeout_s': 5.0, 'failure': UNHEARD},
                'vorsearch': {'enabled': True, 'width_m': 2.0, 'height_m': 2.0, 'total': 400.0,
                              'cap_s': CAP_S},
            }
        )
    )  # fmt: skip
    return path


class Team:
    """The test's own world and a reference core per agent."""

    def __init__(self, mission_file):
        self.m = load_mission(mission_file)
        self.setup = s = vorsearch_setup(self.m)
        self.world = s.world()
        self.cores = {
            i: VorSearchAgentCore(i, s.params, s.phi0, vconv.conflict_rng(self.m.seed, i))
            for i in s.ids
        }

    def prior(self):
        s = self.setup
        return vconv.prior_msg(s.phi0, s.params.grid, s.params.phi_star, s.scenario, s.centres)

    def inputs(self, i):
        """Agent i's odometry and tick of the current step (the simulator's messages)."""
        w = self.world
        k = self.setup.ids.index(i)
        stamp = w.step * DT_NS
        mates = [j for j in range(len(self.setup.ids)) if j != k]
        ids = [self.setup.ids[j] for j in mates]
        odom = sconv.odom_msg(stamp, w.positions[k], w.velocities[k])
        tick = sconv.tick_msg(stamp, w.step, ids, w.positions[mates])
        return odom, tick

    def command(self, i, odom, tick):
        """What agent i's core answers to these messages, read as the node reads them (the
        fake agents of the simulator's tests)."""
        view = cconv.odom_view(odom)
        ticked = vconv.tick_view(tick, i, len(self.setup.ids), DT_NS)
        return self.cores[i].step(view.position, view.velocity, vconv.teammates(ticked))

    def true_command(self, i):
        """What agent i's core answers to the world's own state (no message in between)."""
        w, ids = self.world, self.setup.ids
        k = ids.index(i)
        mates = {j: w.positions[ids.index(j)] for j in ids if j != i}
        return self.cores[i].step(w.positions[k], w.velocities[k], mates)


# ----------------------------------------------------------------------------- the agent node


class FakeSim:
    """Publishes agent ME's inputs and the prior, and collects everything the agent sends."""

    def __init__(self, ros):
        n = self.node = ros.node('fake_vorsearch_sim', namespace=f'/agent_{ME}')
        self.odom = n.create_publisher(Odometry, topics.ODOM, qos.STEP)
        self.tick = n.create_publisher(CoverageTick, topics.VORSEARCH_TICK, qos.STEP)
        self.prior = n.create_publisher(VorSearchPrior, topics.VORSEARCH_PRIOR, qos.LATCHED)
        self.mission = n.create_publisher(MissionStatus, topics.STATUS, qos.STEP)
        self.accels, self.status, self.markers, self.states = [], [], [], []
        n.create_subscription(AccelStamped, topics.ACCEL_CMD, self.accels.append, qos.STEP)
        n.create_subscription(VorSearchStatus, topics.VORSEARCH_STATUS, self.status.append,
                              qos.STEP)  # fmt: skip
        n.create_subscription(MarkerArray, topics.VORSEARCH_MARKERS, self.markers.append,
                              qos.LATCHED)  # fmt: skip
        n.create_subscription(AgentState, topics.STATE, self.states.append, qos.STEP)


def make_agent(ros, mission_file, agent_id=ME):
    return ros.add(
        VorSearchAgentNode(
            context=ros.context,
            namespace=f'/agent_{agent_id}',
            parameter_overrides=[
                Parameter('agent_id', value=agent_id),
                Parameter('mission_file', value=str(mission_file)),
            ],
        )
    )


def _spin(ros, n=30):
    for _ in range(n):
        ros.spin()


def _ready(ros, sim, node, team):
    wait_for(
        lambda: node.sub_odom.get_publisher_count() and node.pub_accel.get_subscription_count(),
        10,
        ros.spin,
        'discovery',
    )
    _spin(ros)
    assert node.mode == AgentState.MODE_STARTING  # matched, but no prior yet: not READY
    sim.prior.publish(team.prior())
    wait_for(lambda: any(s.mode == AgentState.MODE_READY for s in sim.states), 10, ros.spin,
             'READY once the prior is in')  # fmt: skip


def _accel(msg):
    return np.array([msg.accel.linear.x, msg.accel.linear.y])


def test_the_agent_commands_as_its_core_on_the_same_inputs(ros, ch6_mission):
    sim = FakeSim(ros)
    node = make_agent(ros, ch6_mission)
    team = Team(ch6_mission)
    _ready(ros, sim, node, team)
    steps, modes = 24, set()
    for k in range(steps):
        team.world.sense()
        odom, tick = team.inputs(ME)
        # the two inputs of a step pair by stamp, in either order
        first, second = ((sim.tick, tick), (sim.odom, odom)) if k % 2 else (
            (sim.odom, odom), (sim.tick, tick)
        )  # fmt: skip
        first[0].publish(first[1])
        if k == 3:
            _spin(ros)
            assert len(sim.accels) == k  # one input is not a step
        second[0].publish(second[1])
        wait_for(lambda: len(sim.accels) > k and len(sim.status) > k, 10, ros.spin, f'step {k}')
        want = team.true_command(ME)
        got = sim.accels[k]
        assert _accel(got).tobytes() == want.command.tobytes(), k
        assert cconv.time_to_ns(got.header.stamp) == k * DT_NS and got.header.frame_id == 'map'
        st = sim.status[k]
        assert (st.agent_id, st.step, st.mode, list(st.known_ids)) == (ME, k, int(want.mode),
                                                                      [1, 3])  # fmt: skip
        assert (st.mass, st.error_inner, st.error_total) == (
            want.mass, want.error_inner, want.error_total
        )  # fmt: skip
        assert st.has_q_star == (want.q_star is not None)
        if st.has_q_star:
            assert (st.q_star.x, st.q_star.y) == tuple(want.q_star)
        modes.add(st.mode)
        u = [_accel(got) if i == ME else team.true_command(i).command for i in team.setup.ids]
        team.world.advance(np.stack(u))
    wait_for(
        lambda: (
            sim.markers
            and cconv.time_to_ns(sim.markers[-1].markers[0].header.stamp) == (steps - 1) * DT_NS
        ),
        10,
        ros.spin,
        'the last markers',
    )
    names = [(mk.ns, mk.id) for mk in sim.markers[-1].markers]
    assert names[:2] == [('vorsearch_cell', ME), ('vorsearch_disc', ME)]
    assert node.core.phi.tobytes() == team.cores[ME].phi.tobytes()  # the same map
    assert not node.dropped and node.next_tick == steps
    assert modes == {VorSearchStatus.MODE_NOMINAL, VorSearchStatus.MODE_PERTURB}
    # final statuses the simulator cannot have sent are refused and the agent stays on: targets
    # (the chapter 6 simulator counts none), an agent the mission has not, a step gone by
    forged = [
        (MissionStatus(step=steps, state=MissionStatus.STATE_FINISHED, n_targets=2),
         Refused.NOT_THIS_MISSION),
        (MissionStatus(step=steps, state=MissionStatus.STATE_FINISHED, agent_ids=[1, 9]),
         Refused.NOT_THIS_MISSION),
        (MissionStatus(step=steps - 2, state=MissionStatus.STATE_TIMED_OUT),
         Refused.STALE_STATUS),
    ]  # fmt: skip
    for k, (msg, why) in enumerate(forged, 1):
        sim.mission.publish(msg)
        wait_for(lambda: node.dropped[('status', why)] >= 1 and sum(node.dropped.values()) == k,
                 10, ros.spin, f'forged status {k}')  # fmt: skip
    assert node.mode != AgentState.MODE_DONE and not node.done.done()
    # the end of the mission
    sim.mission.publish(MissionStatus(step=steps, state=MissionStatus.STATE_FINISHED))
    wait_for(lambda: node.done.done(), 10, ros.spin, 'the node to leave after the mission')
    assert node.mode == AgentState.MODE_DONE and node.done.result() is True


@pytest.mark.parametrize(
    'corrupt, why',
    [
        pytest.param(lambda o, t: setattr(o.pose.pose.position, 'x', math.nan),
                     'odom: odom pose is not finite', id='nan-odom'),
        pytest.param(lambda o, t: setattr(o.twist.twist.linear, 'y', math.inf),
                     'odom: odom twist is not finite', id='inf-twist'),
        pytest.param(lambda o, t: t.heard_ids.__setitem__(0, ME),
                     'vorsearch/tick: tick: heard_ids must be teammates', id='tick-hears-itself'),
        pytest.param(lambda o, t: setattr(t.header.stamp, 'nanosec', 5),
                     'vorsearch/tick: tick: stamp', id='tick-stamp'),
        pytest.param(lambda o, t: t.heard_positions.pop(),
                     'heard ids but 1 positions', id='tick-lengths'),
    ],
)  # fmt: skip
def test_malformed_input_is_dropped_counted_and_never_reaches_the_core(ros, ch6_mission, corrupt,
                                                                       why):  # fmt: skip
    sim = FakeSim(ros)
    node = make_agent(ros, ch6_mission)
    team = Team(ch6_mission)
    # a prior on another grid first: dropped, and no READY on it
    bad = vconv.prior_msg(np.ones((4, 4)), GridSpec(4, 4, 0.5), 0.1, 'uniform')
    sim.prior.publish(bad)
    wait_for(lambda: node.dropped, 10, ros.spin, 'the bad prior dropped')
    assert node.last_drop[('prior', Refused.MALFORMED)].startswith(
        '/vorsearch/prior: prior: grid 4 x 4'
    )
    assert node.core is None
    _ready(ros, sim, node, team)
    team.world.sense()
    odom, tick = team.inputs(ME)
    bad_odom, bad_tick = team.inputs(ME)
    corrupt(bad_odom, bad_tick)
    sim.odom.publish(bad_odom)
    sim.tick.publish(bad_tick)
    wait_for(lambda: sum(node.dropped.values()) == 2, 10, ros.spin, 'the drop')
    assert [d for d in node.last_drop.values() if why in d], node.last_drop
    assert all(isinstance(w, enum.Enum) for _, w in node.dropped)  # a fixed set of keys
    _spin(ros)
    assert sim.accels == [] and node.next_tick == 0
    # the good input of the same step is still taken, as the core takes it
    if 'odom' in why:
        sim.odom.publish(odom)
    else:
        sim.tick.publish(tick)
    wait_for(lambda: len(sim.accels) == 1, 10, ros.spin, 'the command after the bad input')
    assert _accel(sim.accels[0]).tobytes() == team.true_command(ME).command.tobytes()
    # an input of a step already done is stale
    sim.odom.publish(odom)
    wait_for(lambda: sum(node.dropped.values()) == 3, 10, ros.spin, 'the stale odometry')
    assert 'is not a pending step' in node.last_drop[('odom', Why.STALE)]


def test_behind_an_unchanged_wmr_node_the_agent_drives_a_wheeled_robot(ros, ch6_mission):
    """sim -> odom -> agent -> accel_cmd -> wmr_node -> cmd_vel, with the nodes as they are: the
    agent reads a unicycle's odometry (yaw, forward speed) as its map-frame velocity, and the
    WMR node turns its command into the substeps a separate DFL controller computes; the test
    integrates the unicycle exactly with them (the simulator's plant)."""
    sim = FakeSim(ros)
    cmds = []
    sim.node.create_subscription(TwistStamped, topics.CMD_VEL, cmds.append, qos.COMMAND)
    node = make_agent(ros, ch6_mission)
    substeps = 4
    wmr = ros.add(
        WmrNode(
            context=ros.context,
            namespace=f'/agent_{ME}',
            parameter_overrides=[
                Parameter('substeps', value=substeps),
                Parameter('mode', value='lockstep'),
                Parameter('odom_reliability', value='reliable'),
            ],
        )
    )
    team = Team(ch6_mission)
    wait_for(lambda: node.pub_accel.get_subscription_count() >= 2, 10, ros.spin, 'the WMR node')
    _ready(ros, sim, node, team)
    dfl = DflController(**{k: WMR_PARAMETERS[k][0] for k in
                           ('xi0', 'xi_min', 'v_max', 'w_max', 'cmd_timeout_s')},
                        substeps=substeps)  # fmt: skip
    core, p = team.cores[ME], team.setup.positions
    mates = {1: p[0], 3: p[2]}
    (x, y), th, speed = p[ME - 1], 0.3, 0.0
    h_ns = DT_NS // substeps
    for k in range(4):
        stamp = k * DT_NS
        sim.odom.publish(cconv.odom_msg(stamp, x, y, th, speed, 0.0))
        sim.tick.publish(sconv.tick_msg(stamp, k, [1, 3], np.stack([mates[1], mates[3]])))
        wait_for(lambda: len(cmds) >= substeps * (k + 1), 10, ros.spin, f'cmd_vel of step {k}')
        yaw = frames.yaw_round_trip(th)
        want = core.step((x, y), frames.body_to_map(speed, 0.0, yaw), mates)
        assert _accel(sim.accels[k]).tobytes() == want.command.tobytes(), k
        want_cmds = dfl.step(want.command, yaw, 0.1)
        got = cmds[substeps * k : substeps * (k + 1)]
        assert np.array_equal([[c.twist.linear.x, c.twist.angular.z] for c in got], want_cmds)
        assert [cconv.time_to_ns(c.header.stamp) for c in got] == [
            stamp + j * h_ns for j in range(substeps)
        ]
        for v, w in want_cmds:
            x, y, th = (float(a) for a in unicycle_step(x, y, th, v, w, 0.1 / substeps))
        speed = float(want_cmds[-1][0])
    assert speed > 0.0 and not node.dropped and not wmr.dropped


def test_a_mission_that_is_not_chapter_6_or_a_wrong_id_is_refused(ros, ch6_mission, tmp_path):
    with pytest.raises(ValueError, match=r'agent_id: must be in \[1, agents.count = 3\]'):
        make_agent(ros, ch6_mission, agent_id=4)
    other = tmp_path / 'ch3.yaml'
    other.write_text(yaml.safe_dump({'agents': {'count': 3}}))
    with pytest.raises(ValueError, match='is not a chapter 6 mission'):
        make_agent(ros, other, agent_id=1)


# ----------------------------------------------------------------------------- the sim node


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


class FakeAgent:
    """An agent's side of the simulator's protocol; a wheeled one also plays its wmr_node (the
    second reader of its odometry, the writer of its cmd_vel)."""

    def __init__(self, ros, i, wheeled=False):
        self.i = i
        n = self.node = ros.node(f'fake_vorsearch_agent_{i}', namespace=f'/agent_{i}')
        self.state = n.create_publisher(AgentState, topics.STATE, qos.STEP)
        self.accel = n.create_publisher(AccelStamped, topics.ACCEL_CMD, qos.STEP)
        self.odom, self.ticks, self.status = [], [], []
        n.create_subscription(Odometry, topics.ODOM, self.odom.append, qos.STEP)
        if wheeled:
            self.cmd_vel = n.create_publisher(TwistStamped, topics.CMD_VEL, qos.COMMAND)
            n.create_subscription(Odometry, topics.ODOM, lambda msg: None, qos.STEP)
        n.create_subscription(CoverageTick, topics.VORSEARCH_TICK, self.ticks.append, qos.STEP)
        n.create_subscription(MissionStatus, topics.STATUS, self.status.append, qos.STEP)

    def ready(self):
        self.state.publish(AgentState(agent_id=self.i, mode=AgentState.MODE_READY))


def start_sim(ros, mission_file, clock, wheeled=()):
    sim = ros.add(
        VorSearchSimNode(
            context=ros.context,
            monotonic=clock,
            parameter_overrides=[Parameter('mission_file', value=str(mission_file))],
        )
    )
    watcher = ros.node('watcher')
    metrics, priors = [], []
    watcher.create_subscription(VorSearchMetrics, topics.METRICS_VORSEARCH, metrics.append,
                                qos.STEP)  # fmt: skip
    watcher.create_subscription(VorSearchPrior, topics.VORSEARCH_PRIOR, priors.append,
                                qos.LATCHED)  # fmt: skip
    agents = [FakeAgent(ros, i, i in wheeled) for i in (1, 2, 3)]
    wait_for(lambda: all(a.node.count_publishers(topics.ODOM) for a in agents) and priors, 10,
             ros.spin, 'discovery and the prior')  # fmt: skip
    for a in agents:
        a.ready()
    return sim, agents, metrics, priors


def test_the_sim_node_steps_as_the_in_process_run(ros, ch6_mission):
    sim, agents, metrics, priors = start_sim(ros, ch6_mission, FakeClock())
    team = Team(ch6_mission)
    assert vconv.prior_from_msg(priors[0], team.setup.params.grid).tobytes() == (
        team.setup.phi0.tobytes()
    )
    want = run_vorsearch(team.m)
    n_steps = len(want.records) - 1
    assert n_steps == round(CAP_S / 0.1)
    for k in range(n_steps):
        wait_for(lambda: all(len(a.odom) > k and len(a.ticks) > k for a in agents), 10,
                 ros.spin, f'the inputs of step {k}')  # fmt: skip
        outs = [team.command(a.i, a.odom[k], a.ticks[k]) for a in agents]
        assert [list(a.ticks[k].heard_ids) for a in agents] == [[2, 3], [1, 3], [1, 2]]
        for a, out in reversed(list(zip(agents, outs))):  # the order does not matter
            a.accel.publish(cconv.accel_msg(k * DT_NS, out.command))
    wait_for(lambda: len(metrics) == n_steps + 1, 10, ros.spin, 'the last metrics')
    assert records_from_metrics(metrics) == want.records
    assert [m.step for m in metrics] == list(range(n_steps + 1)) and metrics[-1].done
    wait_for(lambda: all(a.status and a.status[-1].step == n_steps for a in agents), 10,
             ros.spin, 'the final status')  # fmt: skip
    final = agents[0].status[-1].state
    assert final == (MissionStatus.STATE_FINISHED if want.records[-1].error == 0.0
                     else MissionStatus.STATE_TIMED_OUT)  # fmt: skip
    assert sim.drop_count == 0 and sim.phase == 'over'


def test_the_sim_drops_bad_commands_and_waits_for_every_agent(ros, ch6_mission):
    sim, agents, metrics, _ = start_sim(ros, ch6_mission, FakeClock())
    team = Team(ch6_mission)
    wait_for(lambda: all(a.odom and a.ticks for a in agents), 10, ros.spin, 'step 0 inputs')
    outs = [team.command(a.i, a.odom[0], a.ticks[0]) for a in agents]
    nan = cconv.accel_msg(0, (math.nan, 0.0))
    framed = cconv.accel_msg(0, (0.1, 0.0))
    framed.header.frame_id = 'base_link'
    ahead = cconv.accel_msg(DT_NS, (0.1, 0.0))
    for i, msg in enumerate((nan, framed, ahead), 1):
        agents[0].accel.publish(msg)
        wait_for(lambda: sim.drop_count == i, 10, ros.spin, f'bad command {i}')
    for a, out in zip(agents[:2], outs):
        a.accel.publish(cconv.accel_msg(0, out.command))
    agents[0].accel.publish(cconv.accel_msg(0, outs[0].command))  # a second one for step 0
    wait_for(lambda: sim.drop_count == 4, 10, ros.spin, 'the duplicate')
    _spin(ros)
    assert len(metrics) == 1 and sim.world.step == 0  # agent 3 has not answered
    agents[2].accel.publish(cconv.accel_msg(0, outs[2].command))
    wait_for(lambda: len(metrics) == 2, 10, ros.spin, 'step 1')
    team.world.sense()
    team.world.advance(np.stack([o.command for o in outs]))
    assert (metrics[1].x[0], metrics[1].vy[2]) == (team.world.positions[0, 0],
                                                   team.world.velocities[2, 1])  # fmt: skip
    # counted by a fixed set of reasons; what was wrong is in the log (and the last detail)
    assert dict(sim.dropped) == {
        ('accel_cmd', Refused.MALFORMED): 2,
        ('command', Why.AHEAD): 1,
        ('command', Why.DUPLICATE): 1,
    }
    assert 'wrong frame' in sim.last_drop[('accel_cmd', Refused.MALFORMED)]
    assert 'too far ahead' in sim.last_drop[('command', Why.AHEAD)]


def test_a_silent_agent_fails_the_mission(ros, ch6_mission):
    clock = FakeClock()
    sim, agents, metrics, _ = start_sim(ros, ch6_mission, clock)
    wait_for(lambda: all(a.odom and a.ticks for a in agents), 10, ros.spin, 'step 0 inputs')
    clock.now = 4.9  # agent_timeout_s is 5: not yet
    _spin(ros, 10)
    assert not sim.done.done()
    clock.now = 5.1
    wait_for(lambda: sim.done.done(), 10, ros.spin, 'the watchdog')
    assert sim.done.result() is False and len(metrics) == 1


# ----------------------------------------------------------------------------- wheeled robots

SUBSTEPS = 4


@pytest.fixture
def ch6_wheeled(tmp_path):
    """Agents 1 and 3 unicycles behind their wmr_nodes, agent 2 a double integrator."""
    path = tmp_path / 'ch6_wmr.yaml'
    path.write_text(
        yaml.safe_dump(
            {
                'name': 'ch6-wmr-node-test',
                'seed': 11,
                'agents': {'count': 3},
                'timing': {'agent_timeout_s': 5.0, 'failure': UNHEARD},
                'vorsearch': {'enabled': True, 'width_m': 2.0, 'height_m': 2.0, 'total': 400.0,
                              'cap_s': CAP_S,
                              'kinds': ['unicycle', 'double_integrator', 'unicycle'],
                              'wmr': {'substeps': SUBSTEPS}},
            }
        )
    )  # fmt: skip
    return path


def test_the_sim_node_steps_wheeled_robots_as_the_in_process_run(ros, ch6_wheeled):
    """The fake wmr_nodes step their own DflController on the yaw each robot's Odometry
    carries and send its substeps on cmd_vel; the simulator must wait for all of them and
    integrate them as the in-process run does, bit for bit."""
    sim, agents, metrics, _ = start_sim(ros, ch6_wheeled, FakeClock(), wheeled=(1, 3))
    team = Team(ch6_wheeled)
    want = run_vorsearch(team.m)
    n_steps = len(want.records) - 1
    dfl = {i: wmr_controller(team.m.vorsearch.wmr) for i in (1, 3)}
    h_ns = DT_NS // SUBSTEPS
    for k in range(n_steps):
        wait_for(lambda: all(len(a.odom) > k and len(a.ticks) > k for a in agents), 10,
                 ros.spin, f'the inputs of step {k}')  # fmt: skip
        outs = [team.command(a.i, a.odom[k], a.ticks[k]) for a in agents]
        if k == 0:  # a wheeled robot's odometry: its heading (facing the centre), at rest
            p = team.setup.positions[0]
            odom = wconv.odom_from_msg(agents[0].odom[0])
            assert odom.yaw == pytest.approx(math.atan2(1.0 - p[1], 1.0 - p[0]), abs=1e-12)
            assert odom.v == 0.0
        if k == 1:  # a broken substep is dropped, and never counts for the step
            agents[0].cmd_vel.publish(wconv.twist_stamped_msg(k * DT_NS, math.nan, 0.0))
            wait_for(lambda: sim.drop_count == 1, 10, ros.spin, 'the NaN substep')
        for a, out in zip(agents, outs):
            if a.i not in dfl:
                a.accel.publish(cconv.accel_msg(k * DT_NS, out.command))
                continue
            cmds = dfl[a.i].step(out.command, wconv.odom_from_msg(a.odom[k]).yaw, 0.1)
            for j, (v, w) in enumerate(cmds):
                if k == 0 and a.i == 3 and j == SUBSTEPS - 1:
                    _spin(ros)
                    assert sim.world.step == 0 and len(metrics) == 1  # one substep missing
                a.cmd_vel.publish(wconv.twist_stamped_msg(k * DT_NS + j * h_ns, v, w))
    wait_for(lambda: len(metrics) == n_steps + 1, 10, ros.spin, 'the last metrics')
    assert records_from_metrics(metrics) == want.records
    assert want.records[-1].clamps_total > 0  # the wall rule was exercised
    assert dict(sim.dropped) == {('cmd_vel', Refused.MALFORMED): 1}
    detail = sim.last_drop[('cmd_vel', Refused.MALFORMED)]
    assert detail.startswith('cmd_vel on /agent_1:') and 'not finite' in detail
    assert sim.drop_count == 1 and sim.phase == 'over'


def test_the_schemas_substep_bound_is_the_wmr_nodes():
    assert WMR_LOCKSTEP_MAX_SUBSTEPS == WMR_MAX_SUBSTEPS
