"""Mission control of the chapter 4, 5 and 6 simulators with real rclpy: fake agents and an
operator in the test's executor, the watchdogs on a fake monotonic clock moved by hand (so a
silent agent is declared failed only when the test says the time has come).

Each simulator takes and refuses the four requests by state, holds its lockstep and its
watchdog while paused, aborts at its step and flies its team home on a recall; expected values
are the mission's (starts, bases) and the messages of core/control.py's table."""

import re

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import AccelStamped
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from sim_fakes import UNHEARD, FakeAgent, FakeClock, Operator
from testing_utils import wait_for

from coopsearch_agent import coverage_conversions as cconv
from coopsearch_agent import hex_conversions as hconv
from coopsearch_agent import qos, topics
from coopsearch_agent.core.hex.types import HexAction, HexActionKind, HexMode, HexShare
from coopsearch_msgs.msg import (
    AgentState,
    CoverageMetrics,
    CoverageTick,
    HexInbox,
    HexMetrics,
    HexObservation,
    MissionStatus,
    VorSearchMetrics,
)
from coopsearch_msgs.msg import HexAction as HexActionMsg
from coopsearch_msgs.msg import HexShare as HexShareMsg
from coopsearch_sim.coverage_sim_node import CoverageSimNode
from coopsearch_sim.hex_sim_node import HexSimNode
from coopsearch_sim.vorsearch_sim_node import VorSearchSimNode

pytestmark = pytest.mark.node

S = MissionStatus
TIMEOUT_S = 5.0  # every mission's timing.agent_timeout_s
NOT_STARTED = (False, 'the mission has not started (the team is still coming up)')


def write(tmp_path, raw) -> str:
    path = tmp_path / 'mission.yaml'
    path.write_text(yaml.safe_dump(raw))
    return str(path)


def start_sim(ros, cls, path, clock):
    return ros.add(
        cls(
            context=ros.context,
            monotonic=clock,
            parameter_overrides=[
                Parameter('mission_file', value=path),
                Parameter('exit_on_done', value=True),
            ],
        )
    )


def watch(ros, topic, kind):
    got = []
    ros.node(f'watch_{kind.__name__.lower()}').create_subscription(
        kind, topic, got.append, qos.STEP
    )
    return got


def refused_after_the_end(operator, state_name, step):
    for name in ('pause', 'resume', 'abort', 'recall'):
        assert operator(name) == (False, f'the mission is over ({state_name} at step {step})')


# ----------------------------------------------------------------------------- chapter 5


def hex_mission(tmp_path):
    return write(tmp_path, {
        'name': 'hex-control-test', 'seed': 2, 'steps': 40,
        'grid': {'width': 8, 'height': 6},
        'targets': {'count': 1, 'region_size': 1},
        'agents': {'count': 2},
        'sensor': {'footprint': 1, 'gamma': 0.9, 'epsilon': 0.1},
        'belief': {'scenario': 1},
        'timing': {'agent_timeout_s': TIMEOUT_S, 'failure': UNHEARD},
        'hex': {'enabled': True, 'bases': [[0, 0], [7, 5]], 'fuel': 100.0},
    })  # fmt: skip


class HexFake:
    """Hex agent ``i``: bare shares, and actions forward when the cell in front is free (else
    a turn), so the team leaves its bases."""

    def __init__(self, ros, i):
        self.i = i
        n = self.node = ros.node(f'fake_hex_{i}', namespace=f'/agent_{i}')
        self.state = n.create_publisher(AgentState, topics.STATE, qos.STEP)
        self.share = n.create_publisher(HexShareMsg, topics.HEX_SHARE, qos.STEP)
        self.action = n.create_publisher(HexActionMsg, topics.HEX_ACTION, qos.STEP)
        self.obs, self.inboxes, self.status = [], [], []
        n.create_subscription(HexObservation, topics.HEX_OBSERVATION, self.obs.append, qos.STEP)
        n.create_subscription(HexInbox, topics.HEX_INBOX, self.inboxes.append, qos.STEP)
        n.create_subscription(MissionStatus, topics.STATUS, self.status.append, qos.STEP)

    def ready(self):
        self.state.publish(AgentState(agent_id=self.i, mode=AgentState.MODE_READY))

    def send_share(self, k):
        o = self.obs[k]
        share = HexShare(self.i - 1, k, o.cell, o.heading, o.fuel, HexMode.NORMAL, (), ())
        self.share.publish(hconv.share_msg(share, 1.0))

    def send_action(self, k):
        kind = HexActionKind.LEFT if self.obs[k].front_blocked else HexActionKind.FORWARD
        self.action.publish(
            hconv.action_msg(HexAction(self.i - 1, k, kind, HexMode.NORMAL), (), 1.0)
        )


def hex_team(ros, tmp_path, clock):
    sim = start_sim(ros, HexSimNode, hex_mission(tmp_path), clock)
    metrics = watch(ros, topics.METRICS_HEX, HexMetrics)
    agents = [HexFake(ros, i) for i in (1, 2)]
    operator = Operator(ros)
    wait_for(lambda: all(a.node.count_publishers(topics.HEX_OBSERVATION) for a in agents), 10,
             ros.spin, 'discovery')  # fmt: skip
    return sim, agents, operator, metrics


def hex_step(ros, sim, agents, k):
    wait_for(lambda: all(len(a.obs) > k for a in agents), 10, ros.spin, f'observations {k}')
    for a in agents:
        a.send_share(k)
    wait_for(lambda: all(len(a.inboxes) > k for a in agents), 10, ros.spin, f'inboxes {k}')
    for a in agents:
        a.send_action(k)
    wait_for(lambda: sim.world.step == k + 1, 10, ros.spin, f'step {k + 1}')


def test_hex_requests_by_state_and_a_pause_that_holds_the_lockstep(ros, tmp_path):
    clock = FakeClock(t=100.0)
    sim, agents, operator, metrics = hex_team(ros, tmp_path, clock)
    for name in ('pause', 'resume', 'abort', 'recall'):
        assert operator(name) == NOT_STARTED
    for a in agents:
        a.ready()
    for k in range(3):
        hex_step(ros, sim, agents, k)
    assert operator('resume') == (False, 'not paused (running at step 3)')
    assert operator('pause') == (True, 'paused at step 3')
    assert operator('pause') == (False, 'already paused at step 3')
    wait_for(lambda: all(len(a.obs) > 3 for a in agents), 10, ros.spin, 'observations 3')
    for a in agents:
        a.send_share(3)  # every share of step 3 comes in ...
    wait_for(lambda: sim.shares.complete, 10, ros.spin, 'the shares of step 3')
    clock.t += 10 * TIMEOUT_S  # ... far past the watchdog's timeout
    clock.ticks(ros, 5)
    assert sim.phase == 'share' and not any(len(a.inboxes) > 3 for a in agents)  # no inbox
    assert not sim.done.done() and len(metrics) == 4
    ok, message = operator('resume')
    assert ok and message.startswith('resumed at step 3 after 50.0 s paused')
    wait_for(lambda: all(len(a.inboxes) > 3 for a in agents), 10, ros.spin, 'the inboxes')
    for a in agents:
        a.send_action(3)
    wait_for(lambda: sim.world.step == 4, 10, ros.spin, 'step 4')
    clock.t += TIMEOUT_S - 0.5  # 4.5 s of mission time: not yet silent
    clock.ticks(ros, 5)
    assert not sim.done.done()
    clock.t += 1.0
    wait_for(lambda: sim.done.done(), 10, ros.spin, 'the watchdog')  # it runs again
    assert sim.done.result() is False and sim.drop_count == 0


def test_hex_abort_ends_the_mission_at_its_step(ros, tmp_path):
    sim, agents, operator, metrics = hex_team(ros, tmp_path, FakeClock())
    for a in agents:
        a.ready()
    for k in range(2):
        hex_step(ros, sim, agents, k)
    assert operator('abort') == (True, 'aborted at step 2: the agents stay where they are')
    wait_for(lambda: sim.done.done(), 10, ros.spin, 'the node to finish')
    status = agents[0].status
    wait_for(lambda: status[-1].state == S.STATE_ABORTED, 10, ros.spin, 'ABORTED')
    assert [(s.step, s.state) for s in status] == [
        (0, S.STATE_RUNNING), (1, S.STATE_RUNNING), (2, S.STATE_RUNNING), (2, S.STATE_ABORTED),
    ]  # fmt: skip
    assert [m.step for m in metrics] == [0, 1, 2] and list(status[-1].x) == list(status[-2].x)
    refused_after_the_end(operator, 'ABORTED', 2)


def test_hex_recall_flies_every_agent_to_its_base(ros, tmp_path):
    sim, agents, operator, metrics = hex_team(ros, tmp_path, FakeClock())
    for a in agents:
        a.ready()
    for k in range(6):
        hex_step(ros, sim, agents, k)
    bases = list(metrics[0].cells)  # where the mission started
    assert list(metrics[-1].cells) != bases
    ok, message = operator('recall')
    assert ok and message.startswith('recalled at step 6: the agents fly back to their starts')
    wait_for(lambda: sim.done.done(), 10, ros.spin, 'the flight home')
    status = agents[0].status
    wait_for(lambda: status[-1].state == S.STATE_RECALLED, 10, ros.spin, 'RECALLED')
    # the node is done once it published them: the last metrics may still be on their way
    wait_for(lambda: metrics[-1].step == status[-1].step, 10, ros.spin, 'the last metrics')
    home = [s for s in status if s.step > 6]
    assert [s.step for s in status] == list(range(len(status)))  # one status a step
    assert {s.state for s in home[:-1]} <= {S.STATE_RETURNING}
    assert list(metrics[-1].cells) == bases and metrics[-1].step == status[-1].step
    assert all(len(a.obs) == 7 for a in agents)  # nothing asked of the agents after step 6
    refused_after_the_end(operator, 'RECALLED', status[-1].step)


# ----------------------------------------------------------------------------- chapter 6


def ch6_mission(tmp_path, kinds=()):
    raw = {
        'name': 'ch6-control-test', 'seed': 3,
        'agents': {'count': 3},
        'timing': {'agent_timeout_s': TIMEOUT_S, 'failure': UNHEARD},
        'vorsearch': {'enabled': True, 'width_m': 3.0, 'height_m': 3.0, 'total': 900.0,
                      'cap_s': 30.0},
    }  # fmt: skip
    if kinds:
        raw['vorsearch']['kinds'] = list(kinds)
    return write(tmp_path, raw)


class Ch6Fake:
    """Vorsearch agent ``i`` (a double integrator): a fixed push away from the start."""

    def __init__(self, ros, i, wheeled=False):
        self.i = i
        n = self.node = ros.node(f'fake_ch6_{i}', namespace=f'/agent_{i}')
        self.state = n.create_publisher(AgentState, topics.STATE, qos.STEP)
        self.accel = n.create_publisher(AccelStamped, topics.ACCEL_CMD, qos.STEP)
        self.odom, self.ticks, self.status = [], [], []
        n.create_subscription(Odometry, topics.ODOM, self.odom.append, qos.STEP)
        n.create_subscription(CoverageTick, topics.VORSEARCH_TICK, self.ticks.append, qos.STEP)
        n.create_subscription(MissionStatus, topics.STATUS, self.status.append, qos.STEP)
        if wheeled:  # the second reader of its odometry and the writer of its cmd_vel
            from geometry_msgs.msg import TwistStamped

            self.cmd_vel = n.create_publisher(TwistStamped, topics.CMD_VEL, qos.COMMAND)
            n.create_subscription(Odometry, topics.ODOM, lambda msg: None, qos.STEP)

    def ready(self):
        self.state.publish(AgentState(agent_id=self.i, mode=AgentState.MODE_READY))

    def push(self, k):
        u = (0.3, 0.2) if self.i % 2 else (-0.2, 0.3)
        self.accel.publish(cconv.accel_msg(k * 100_000_000, u))


def ch6_team(ros, tmp_path, clock, kinds=()):
    sim = start_sim(ros, VorSearchSimNode, ch6_mission(tmp_path, kinds), clock)
    metrics = watch(ros, topics.METRICS_VORSEARCH, VorSearchMetrics)
    agents = [Ch6Fake(ros, i, bool(kinds) and kinds[i - 1] == 'unicycle') for i in (1, 2, 3)]
    operator = Operator(ros)
    wait_for(lambda: all(a.node.count_publishers(topics.ODOM) for a in agents), 10, ros.spin,
             'discovery')  # fmt: skip
    return sim, agents, operator, metrics


def ch6_step(ros, sim, agents, k, wait=True):
    wait_for(lambda: all(len(a.ticks) > k for a in agents), 10, ros.spin, f'the ticks of {k}')
    for a in agents:
        a.push(k)
    if wait:
        wait_for(lambda: sim.world.step == k + 1, 10, ros.spin, f'step {k + 1}')


def test_ch6_before_the_start_and_a_recall_that_ends_a_pause(ros, tmp_path):
    sim, agents, operator, metrics = ch6_team(ros, tmp_path, FakeClock(t=50.0))
    assert operator('pause') == NOT_STARTED
    for a in agents:
        a.ready()
    for k in range(4):
        ch6_step(ros, sim, agents, k)
    assert operator('pause') == (True, 'paused at step 4')
    ok, message = operator('recall')
    last = sim.recall.last_step
    assert ok and message == (
        'recalled at step 4: the agents fly back to their starts '
        f'(at most {last - 4} steps, until step {last})'
    )
    assert not sim.control.paused and sim.phase in ('returning', 'over')


def test_ch6_a_pause_holds_the_step_and_the_watchdog(ros, tmp_path):
    clock = FakeClock(t=50.0)
    sim, agents, operator, metrics = ch6_team(ros, tmp_path, clock)
    for a in agents:
        a.ready()
    for k in range(3):
        ch6_step(ros, sim, agents, k)
    assert operator('pause') == (True, 'paused at step 3')
    assert operator('pause') == (False, 'already paused at step 3')
    ch6_step(ros, sim, agents, 3, wait=False)  # every command of step 3 comes in ...
    wait_for(lambda: sim.commands.complete, 10, ros.spin, 'the commands of step 3')
    clock.t += 10 * TIMEOUT_S
    clock.ticks(ros, 5)
    assert sim.world.step == 3 and len(metrics) == 4 and not sim.done.done()  # ... held
    assert operator('resume')[0]
    wait_for(lambda: sim.world.step == 4, 10, ros.spin, 'step 4 at once')
    assert operator('resume') == (False, 'not paused (running at step 4)')
    clock.t += TIMEOUT_S - 0.5  # 4.5 s of mission time on step 4: not yet silent
    clock.ticks(ros, 5)
    assert not sim.done.done()
    clock.t += 1.0
    wait_for(lambda: sim.done.done(), 10, ros.spin, 'the watchdog')  # it runs again
    assert sim.done.result() is False and sim.drop_count == 0


def test_ch6_abort_and_recall(ros, tmp_path):
    sim, agents, operator, metrics = ch6_team(ros, tmp_path, FakeClock())
    for a in agents:
        a.ready()
    for k in range(15):
        ch6_step(ros, sim, agents, k)
    starts = np.stack([metrics[0].x, metrics[0].y], axis=1)  # scan 0: the starts
    ok, message = operator('recall')
    assert ok and message.startswith('recalled at step 15: the agents fly back to their starts')
    # the flight goes on between the calls: the step is whichever it has reached
    ok, message = operator('recall')
    assert not ok and re.fullmatch(r'already returning to base \(step \d+\)', message)
    ok, message = operator('pause')
    assert not ok and re.fullmatch(
        r'the team is returning to base \(step \d+\): only abort stops it', message
    )
    wait_for(lambda: sim.done.done(), 30, ros.spin, 'the flight home')
    status = agents[0].status
    wait_for(lambda: status[-1].state == S.STATE_RECALLED, 10, ros.spin, 'RECALLED')
    # the node is done once it published them: the last metrics may still be on their way
    wait_for(lambda: metrics[-1].done, 10, ros.spin, 'the last metrics')
    assert [s.step for s in status] == list(range(len(status)))
    assert {s.state for s in status[16:-1]} == {S.STATE_RETURNING}
    last = metrics[-1]
    assert last.done and last.step == status[-1].step and not any(m.done for m in metrics[:-1])
    end = np.stack([last.x, last.y], axis=1)
    assert (np.hypot(*(end - starts).T) <= 0.1).all()  # home: within a cell (0.1 m)
    assert (np.array(last.vx) == 0).all() and (np.array(last.vy) == 0).all()
    assert last.error == metrics[15].error  # nothing sensed on the way home
    assert all(len(a.ticks) == 16 for a in agents)  # nothing asked of the agents after 15
    refused_after_the_end(operator, 'RECALLED', status[-1].step)


def test_ch6_abort_ends_the_mission_at_its_step(ros, tmp_path):
    sim, agents, operator, metrics = ch6_team(ros, tmp_path, FakeClock())
    for a in agents:
        a.ready()
    for k in range(2):
        ch6_step(ros, sim, agents, k)
    assert operator('abort') == (True, 'aborted at step 2: the agents stay where they are')
    wait_for(lambda: sim.done.done(), 10, ros.spin, 'the node to finish')
    status = agents[0].status
    wait_for(lambda: status[-1].state == S.STATE_ABORTED, 10, ros.spin, 'ABORTED')
    assert [(s.step, s.state) for s in status][-2:] == [(2, S.STATE_RUNNING),
                                                       (2, S.STATE_ABORTED)]  # fmt: skip
    assert len(metrics) == 3 and list(status[-1].x) == list(metrics[-1].x)
    refused_after_the_end(operator, 'ABORTED', 2)


def test_ch6_a_team_with_wheeled_robots_refuses_the_recall_and_runs_on(ros, tmp_path):
    kinds = ('double_integrator', 'unicycle', 'double_integrator')
    sim, agents, operator, metrics = ch6_team(ros, tmp_path, FakeClock(), kinds)
    for a in agents:
        a.ready()
    wait_for(lambda: sim.started, 10, ros.spin, 'the start')
    ok, message = operator('recall')
    assert not ok and message.startswith('this mission cannot be recalled: the team has wheeled')
    assert sim.phase == 'commands' and sim.state.name == 'RUNNING'
    assert operator('pause') == (True, 'paused at step 0')  # the rest works


# ----------------------------------------------------------------------------- chapter 4

DT_NS = 100_000_000


def ch4_mission(tmp_path):
    return write(tmp_path, {
        'name': 'ch4-control-test', 'seed': 3, 'steps': 20,
        'grid': {'width': 12, 'height': 12, 'resolution_m': 10.0},
        'targets': {'count': 1, 'region_size': 4},
        # tight turns (a turning radius of 1.3 cells): chapter 3's recall lands them
        'agents': {'count': 2, 'speed': 1.0, 'phi_deg': 45.0, 'n_headings': 8,
                   'start': [[0.5, 0.5, 1], [1.5, 0.5, 1]]},
        'sensor': {'footprint': 2},
        'record': {'belief_every': 1},
        'timing': {'agent_timeout_s': TIMEOUT_S, 'failure': UNHEARD},
        'coverage': {'service_count': 2, 'sigma_m': 30.0, 'search_start_s': 0.2,
                     'decision_period_s': 0.2, 'duration_s': 3.0, 'metrics_period_s': 0.5},
    })  # fmt: skip


class ServiceFake:
    """Service agent ``j`` (a double integrator): a fixed push into the terrain."""

    def __init__(self, ros, j):
        self.j = j
        n = self.node = ros.node(f'fake_service_{j}', namespace=f'/agent_{j}')
        self.state = n.create_publisher(AgentState, topics.STATE, qos.STEP)
        self.accel = n.create_publisher(AccelStamped, topics.ACCEL_CMD, qos.STEP)
        self.odom, self.ticks, self.status = [], [], []
        n.create_subscription(Odometry, topics.ODOM, self.odom.append, qos.STEP)
        n.create_subscription(CoverageTick, topics.COVERAGE_TICK, self.ticks.append, qos.STEP)
        n.create_subscription(MissionStatus, topics.STATUS, self.status.append, qos.STEP)

    def ready(self):
        self.state.publish(AgentState(agent_id=self.j, mode=AgentState.MODE_READY))

    def push(self, tick):
        self.accel.publish(cconv.accel_msg(tick * DT_NS, (4.0, 3.0)))


def ch4_team(ros, tmp_path, clock):
    sim = start_sim(ros, CoverageSimNode, ch4_mission(tmp_path), clock)
    metrics = watch(ros, topics.METRICS_COVERAGE, CoverageMetrics)
    search = [FakeAgent(ros, i) for i in (1, 2)]
    service = [ServiceFake(ros, j) for j in (3, 4)]
    operator = Operator(ros)
    wait_for(lambda: all(a.node.count_publishers('sim/reading') for a in search)
             and all(s.node.count_publishers(topics.ODOM) for s in service), 10, ros.spin,
             'discovery')  # fmt: skip
    for a in search:
        a.ready()
    for s in service:
        s.ready()
    wait_for(lambda: sim.started, 10, ros.spin, 'the start')
    return sim, search, service, operator, metrics


def ch4_tick(ros, sim, search, service, wait=True):
    """Answer the current tick: the search step first if one is due, then the commands."""
    t = sim.world.tick
    wait_for(lambda: sim.phase in ('search', 'service'), 10, ros.spin, f'tick {t}')
    if sim.phase == 'search':
        k = sim.sim.step
        for a in search:
            a.act(k)
        wait_for(lambda: sim.phase == 'service', 10, ros.spin, f'search step {k}')
    wait_for(lambda: all(len(s.ticks) > t for s in service), 10, ros.spin, f'the ticks of {t}')
    for s in service:
        s.push(t)
    if wait:
        wait_for(lambda: sim.world.tick == t + 1, 10, ros.spin, f'tick {t + 1}')


def test_ch4_a_pause_holds_both_teams_and_the_watchdogs(ros, tmp_path):
    clock = FakeClock(t=10.0)
    sim, search, service, operator, metrics = ch4_team(ros, tmp_path, clock)
    for _ in range(5):
        ch4_tick(ros, sim, search, service)
    assert sim.world.tick == 5 and sim.sim.step == 2  # search steps at ticks 2 and 4
    ok, message = operator('pause')
    assert (ok, message) == (True, 'paused at step 2 (t = 0.5 s)')
    assert operator('pause') == (False, 'already paused at step 2')
    ch4_tick(ros, sim, search, service, wait=False)  # the commands of tick 5 come in ...
    wait_for(lambda: sim.commands.complete, 10, ros.spin, 'the commands of tick 5')
    clock.t += 10 * TIMEOUT_S
    clock.ticks(ros, 5)
    assert sim.world.tick == 5 and not sim.service_failed and sim.sim.live_ids() == (1, 2)
    assert operator('resume')[0]
    wait_for(lambda: sim.world.tick == 6, 10, ros.spin, 'tick 6 at once')
    # paused in a search step: the search team's answers wait too
    wait_for(lambda: sim.phase == 'search', 10, ros.spin, 'the search step of tick 6')
    assert operator('pause')[0]
    for a in search:
        a.act(sim.sim.step)
    wait_for(lambda: sim.barrier.complete, 10, ros.spin, 'the search answers')
    clock.t += 10 * TIMEOUT_S
    clock.ticks(ros, 5)
    assert sim.phase == 'search' and sim.sim.step == 2  # the step of tick 6 waits
    assert operator('resume')[0]
    wait_for(lambda: sim.sim.step == 3 and sim.phase == 'service', 10, ros.spin, 'step 3')
    clock.ticks(ros, 5)  # the watchdogs counted only the time the mission ran
    assert not sim.service_failed and sim.sim.live_ids() == (1, 2) and sim.drop_count == 0
    clock.t += TIMEOUT_S + 0.5  # the service agents stay silent on tick 6: now they fail
    wait_for(lambda: sim.service_failed == {3, 4}, 10, ros.spin, 'the watchdog')


def test_ch4_abort_ends_the_mission_at_its_tick(ros, tmp_path):
    sim, search, service, operator, metrics = ch4_team(ros, tmp_path, FakeClock())
    for _ in range(7):
        ch4_tick(ros, sim, search, service)
    ok, message = operator('abort')
    assert (ok, message) == (True, 'aborted at step 3: the agents stay where they are (t = 0.7 s)')
    wait_for(lambda: sim.done.done(), 10, ros.spin, 'the node to finish')
    status = search[0].status
    wait_for(lambda: status[-1].state == S.STATE_ABORTED, 10, ros.spin, 'ABORTED')
    assert (status[-1].step, status[-2].step) == (3, 3)
    wait_for(lambda: metrics and metrics[-1].tick == 7, 10, ros.spin, 'the metrics')
    assert [m.tick for m in metrics] == [0, 5, 7]  # every 0.5 s, then the end
    refused_after_the_end(operator, 'ABORTED', 3)


def test_ch4_recall_flies_both_teams_home(ros, tmp_path):
    sim, search, service, operator, metrics = ch4_team(ros, tmp_path, FakeClock())
    for _ in range(9):
        ch4_tick(ros, sim, search, service)
    bases = np.stack([metrics[0].x_m, metrics[0].y_m], axis=1)  # t = 0: the service bases
    ok, message = operator('recall')
    assert ok and message.startswith(
        'recalled at step 4: the agents fly back to their starts (t = 0.9 s; at most'
    )
    wait_for(lambda: sim.done.done(), 30, ros.spin, 'the flight home')
    status = search[0].status
    wait_for(lambda: status[-1].state == S.STATE_RECALLED, 10, ros.spin, 'RECALLED')
    steps = [s.step for s in status]
    assert steps == sorted(steps) and steps[-1] > 4  # the search team flew home in steps
    assert {s.state for s in status if s.step > 4} <= {S.STATE_RETURNING, S.STATE_RECALLED}
    for k, (sx, sy) in enumerate(((5.0, 5.0), (15.0, 5.0))):  # starts: cells * 10 m
        assert np.hypot(status[-1].x[k] - sx, status[-1].y[k] - sy) <= 1.0 * 10.0  # one step
    wait_for(lambda: metrics[-1].tick == sim.world.tick, 10, ros.spin, 'the last metrics')
    end = np.stack([metrics[-1].x_m, metrics[-1].y_m], axis=1)
    assert (np.hypot(*(end - bases).T) <= 10.0).all()  # within a cell of the bases
    refused_after_the_end(operator, 'RECALLED', status[-1].step)
