"""The simulator's mission control services with real rclpy: fake agents and an operator in
the same process, the node's timeouts on a fake monotonic clock moved by hand (so nothing
waits for a timeout to pass and a loaded machine cannot make an agent look silent)."""

import math

import pytest
import yaml
from rclpy.parameter import Parameter
from sim_fakes import UNHEARD, FakeAgent, FakeClock, Operator
from testing_utils import wait_for

from coopsearch_agent.core.lockstep import Why
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.mission_io import load_mission
from coopsearch_msgs.msg import (
    AgentState,
    MissionStatus,
)
from coopsearch_sim.core.world import MissionSim
from coopsearch_sim.sim_node import SimNode

pytestmark = pytest.mark.node


def mission_file(tmp_path, **timing):
    path = tmp_path / 'mission.yaml'
    raw = {
        'name': 'control-test',
        'seed': 5,
        'steps': 30,
        'grid': {'width': 24, 'height': 24},
        'targets': {'count': 1, 'regions': [[4, 4, 6, 6]]},
        'agents': {'count': 2, 'start': [[6.0, 0.5, 2], [18.0, 0.5, 2]]},
        'belief': {'threshold': 0.999},
    }
    raw['timing'] = {'failure': UNHEARD, **timing}
    path.write_text(yaml.safe_dump(raw))
    return path


def start(ros, path, clock, exit_on_done=False):
    sim = ros.add(
        SimNode(
            context=ros.context,
            monotonic=clock,
            parameter_overrides=[
                Parameter('mission_file', value=str(path)),
                Parameter('exit_on_done', value=exit_on_done),
            ],
        )
    )
    agents = [FakeAgent(ros, i) for i in (1, 2)]
    operator = Operator(ros)
    wait_for(
        lambda: all(a.node.count_publishers('sim/reading') for a in agents),
        10,
        ros.spin,
        'discovery',
    )
    return sim, agents, operator


def go(ros, sim, agents):
    for a in agents:
        a.state.publish(AgentState(agent_id=a.i, mode=AgentState.MODE_READY))
    wait_for(lambda: all(a.readings for a in agents), 10, ros.spin, 'step 0')


def step(ros, sim, agents, k):
    for a in agents:
        a.act(k)
    wait_for(lambda: sim.sim.step == k + 1, 10, ros.spin, f'step {k + 1}')


def test_requests_before_the_start_are_refused(ros, tmp_path):
    sim, agents, operator = start(ros, mission_file(tmp_path), FakeClock())
    for name in ('pause', 'resume', 'abort', 'recall'):
        assert operator(name) == (
            False,
            'the mission has not started (the team is still coming up)',
        )
    go(ros, sim, agents)  # and the mission still starts
    assert sim.started and not sim.control.paused


def test_a_paused_mission_holds_its_step_until_resumed(ros, tmp_path):
    clock = FakeClock()
    sim, agents, operator = start(ros, mission_file(tmp_path), clock)
    go(ros, sim, agents)
    step(ros, sim, agents, 0)
    assert operator('pause') == (True, 'paused at step 1')
    assert operator('pause') == (False, 'already paused at step 1')
    for a in agents:
        a.act(1)  # every answer of step 1 comes in ...
    wait_for(lambda: sim.barrier.complete, 10, ros.spin, 'the answers of step 1')
    clock.ticks(ros)
    clock.t = 1000.0
    clock.ticks(ros)
    assert sim.sim.step == 1  # ... and the step does not advance
    assert max(s.step for s in agents[0].status) == 1 and len(agents[0].readings) == 2
    ok, message = operator('resume')
    assert ok and message.startswith('resumed at step 1 after 1000.0 s paused')
    wait_for(lambda: sim.sim.step == 2, 10, ros.spin, 'step 2 at once')
    assert operator('resume') == (False, 'not paused (running at step 2)')
    assert sim.drop_count == 0


def test_the_silent_agent_watchdog_counts_only_unpaused_time(ros, tmp_path):
    clock = FakeClock(t=100.0)
    sim, agents, operator = start(ros, mission_file(tmp_path, agent_timeout_s=5.0), clock)
    go(ros, sim, agents)  # step 0 began at t = 100
    agents[0].act(0)  # agent 2 stays silent
    wait_for(lambda: sim.barrier.silent(1e9) == (2,), 10, ros.spin, "agent 1's answer")
    clock.t = 103.0
    assert operator('pause')[0]
    clock.t = 500.0  # far past the timeout, but paused
    clock.ticks(ros)
    assert sim.sim.live_ids() == (1, 2) and sim.sim.step == 0
    assert operator('resume')[0]
    clock.t = 501.999  # 3 s before the pause + 1.999 s after it: not yet 5 s
    clock.ticks(ros)
    assert sim.sim.live_ids() == (1, 2) and sim.sim.step == 0
    clock.t = 502.001
    wait_for(lambda: sim.sim.step == 1, 10, ros.spin, 'step 1 without agent 2')
    assert sim.sim.live_ids() == (1,)


def test_abort_ends_the_mission_at_its_step(ros, tmp_path):
    sim, agents, operator = start(ros, mission_file(tmp_path), FakeClock(), exit_on_done=True)
    go(ros, sim, agents)
    for k in range(3):
        step(ros, sim, agents, k)
    ok, message = operator('abort')
    assert (ok, message) == (True, 'aborted at step 3: the agents stay where they are')
    wait_for(lambda: sim.done.done(), 10, ros.spin, 'the node to finish')
    assert sim.done.result() is True
    # the node is done once it published the ABORTED status: it may still be on its way
    received = agents[0].status
    wait_for(lambda: received[-1].state == MissionStatus.STATE_ABORTED, 10, ros.spin, 'ABORTED')
    status = {(s.step, s.state) for s in received}
    assert (3, MissionStatus.STATE_RUNNING) in status and (
        3,
        MissionStatus.STATE_ABORTED,
    ) in status
    assert max(s.step for s in agents[0].status) == 3
    assert operator('resume') == (False, 'the mission is over (ABORTED at step 3)')
    agents[0].act(3)  # too late: the mission is over
    wait_for(lambda: sim.drop_count >= 2, 10, ros.spin, 'the late answer dropped')
    assert set(sim.dropped) == {('action', Why.OVER), ('share', Why.OVER)}
    core = MissionSim(resolve(load_mission(mission_file(tmp_path))))
    for _ in range(3):
        core.advance({1: 0, 2: 0}, {}, [])
    last, res = agents[0].status[-1], core.mission.grid.resolution_m
    assert (list(last.x), list(last.y)) == (
        [core.x[1] * res, core.x[2] * res],
        [core.y[1] * res, core.y[2] * res],
    )  # where step 3 left them


def test_recall_flies_the_team_home_and_ends_the_mission(ros, tmp_path):
    clock = FakeClock()
    sim, agents, operator = start(ros, mission_file(tmp_path), clock)
    go(ros, sim, agents)
    for k in range(5):
        step(ros, sim, agents, k)
    assert operator('pause')[0]  # a recall ends a pause
    ok, message = operator('recall')
    assert ok and message.startswith('recalled at step 5: the agents fly back to their starts')
    assert sim.sim.step == 5 and not sim.control.paused
    wait_for(lambda: sim.sim.done, 10, ros.spin, 'the flight home')
    status = agents[0].status
    wait_for(lambda: status[-1].state == MissionStatus.STATE_RECALLED, 10, ros.spin, 'RECALLED')
    steps = [s.step for s in status]
    assert steps == list(range(len(steps)))  # one status per step, no repeat
    homeward = [s for s in status if s.step > 5]
    assert {s.state for s in homeward[:-1]} <= {MissionStatus.STATE_RETURNING}
    assert all(s.positives == 0 and s.cells_sensed == 0 for s in homeward)
    assert len(agents[0].readings) == 6  # no agent input after the recall: steps 0..5
    starts = ((6.0, 0.5), (18.0, 0.5))
    for k, (sx, sy) in enumerate(starts):
        assert math.hypot(status[-1].x[k] - sx, status[-1].y[k] - sy) <= 3.0
    assert operator('abort') == (
        False,
        f'the mission is over (RECALLED at step {status[-1].step})',
    )
    agents[1].act(5)  # the team's answers no longer count
    wait_for(lambda: sim.drop_count >= 2, 10, ros.spin, 'the late answer dropped')
    assert set(sim.dropped) == {('action', Why.OVER), ('share', Why.OVER)}


def test_a_paused_realtime_mission_holds_its_step_too(ros, tmp_path):
    """In realtime mode the timer advances the world with whatever arrived: paused, it may
    not."""
    clock = FakeClock()
    path = mission_file(tmp_path, mode='realtime', rate_hz=50.0)
    sim, agents, operator = start(ros, path, clock)
    go(ros, sim, agents)
    wait_for(lambda: sim.sim.step >= 2, 10, ros.spin, 'two realtime steps')
    ok, message = operator('pause')
    held = sim.sim.step
    assert ok and message == f'paused at step {held}'
    clock.ticks(ros, 10)  # 10 timer periods
    assert sim.sim.step == held
    assert operator('resume')[0]
    wait_for(lambda: sim.sim.step >= held + 2, 10, ros.spin, 'the steps after the pause')


def test_a_recall_with_the_team_at_its_starts_ends_the_mission_at_once(ros, tmp_path):
    sim, agents, operator = start(ros, mission_file(tmp_path), FakeClock())
    go(ros, sim, agents)  # step 0: every agent at its start
    assert operator('recall') == (
        True,
        'recalled at step 0: the agents fly back to their starts '
        '(every agent is within one step of it already)',
    )
    status = agents[0].status
    wait_for(lambda: len(status) >= 2, 10, ros.spin, 'the status that ends step 0')
    assert [(s.step, s.state) for s in status] == [
        (0, MissionStatus.STATE_RUNNING),
        (0, MissionStatus.STATE_RECALLED),
    ]
    assert sim.sim.done and sim.sim.away() == ()
