"""The launcher's monitor with real rclpy: it follows the simulator's pauses, so that the
launch's deadline leaves them out, and it leaves out what cannot be this launch's
/mission/status (latched by an earlier launch, or going back).  The simulator node is the real
one, driven by fake agents and an operator in this process; the monitor's monotonic clock is a
fake one moved by hand (sim_fakes.FakeClock), so no test waits for a pause to last."""

import time

import pytest
import yaml
from rclpy.parameter import Parameter
from sim_fakes import UNHEARD, FakeAgent, FakeClock
from std_msgs.msg import Bool
from std_srvs.srv import Trigger
from testing_utils import wait_for

from coopsearch_agent import qos, topics
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.mission_io import load_mission
from coopsearch_msgs.msg import MissionStatus
from coopsearch_sim.conversions import status_msg
from coopsearch_sim.core.world import MissionSim, MissionState
from coopsearch_sim.sim_node import SimNode
from coopsearch_tools.launcher import StatusMonitor

pytestmark = pytest.mark.node


def mission_file(tmp_path):
    path = tmp_path / 'mission.yaml'
    raw = {
        'name': 'pause-test',
        'seed': 5,
        'steps': 30,
        'grid': {'width': 24, 'height': 24},
        'targets': {'count': 1, 'regions': [[4, 4, 6, 6]]},
        'agents': {'count': 2, 'start': [[6.0, 0.5, 2], [18.0, 0.5, 2]]},
        'belief': {'threshold': 0.999},
        'timing': {'failure': UNHEARD},
    }
    path.write_text(yaml.safe_dump(raw))
    return path


def call(ros, client):
    wait_for(client.service_is_ready, 10, ros.spin, client.srv_name)
    future = client.call_async(Trigger.Request())
    wait_for(future.done, 10, ros.spin, f'the answer of {client.srv_name}')
    return future.result().success


def test_the_monitor_leaves_the_simulators_pauses_out_of_the_mission_time(ros, tmp_path):
    path = mission_file(tmp_path)
    clock = FakeClock(t=50.0)
    monitor = StatusMonitor(ros.node('launcher'), resolve(load_mission(path)), monotonic=clock)
    sim = ros.add(
        SimNode(
            context=ros.context,
            monotonic=FakeClock(),
            parameter_overrides=[
                Parameter('mission_file', value=str(path)),
                Parameter('exit_on_done', value=False),
            ],
        )
    )
    agents = [FakeAgent(ros, i) for i in (1, 2)]
    operator = ros.node('operator')
    pause, resume = (
        operator.create_client(Trigger, f'/mission/{name}') for name in ('pause', 'resume')
    )
    heard = []
    operator.create_subscription(Bool, topics.PAUSED, lambda m: heard.append(m.data), qos.LATCHED)
    wait_for(lambda: heard == [False], 10, ros.spin, 'the latched "not paused"')
    wait_for(
        lambda: all(a.node.count_publishers('sim/reading') for a in agents), 10, ros.spin, 'sim'
    )
    for a in agents:
        a.ready()
    wait_for(lambda: monitor.latest is not None, 10, ros.spin, 'the status of step 0')
    assert monitor.mission_time() == 50.0
    assert call(ros, pause)
    wait_for(lambda: heard == [False, True], 10, ros.spin, 'the announced pause')
    wait_for(lambda: monitor.control.paused, 10, ros.spin, "the monitor's pause")
    clock.t = 1050.0  # 1000 s paused
    assert monitor.mission_time() == 50.0
    assert call(ros, resume)
    wait_for(lambda: not monitor.control.paused, 10, ros.spin, "the monitor's resume")
    assert heard == [False, True, False]
    clock.t = 1052.5
    assert monitor.mission_time() == 52.5
    assert monitor.control.paused_total_s == 1000.0
    for a in agents:
        a.act(0)
    wait_for(lambda: monitor.latest.step == 1, 10, ros.spin, 'step 1')
    assert not monitor.dropped and sim.drop_count == 0


def _status(sim, **fields):
    msg = status_msg(sim.record(), sim.mission.timing.dt_s)
    for key, value in fields.items():
        setattr(msg, key, value)
    return msg


def test_a_well_formed_status_latched_by_an_earlier_launch_is_left_out(ros, small_mission):
    """An earlier launch of the same mission (or anyone) left a FINISHED status latched on the
    domain: it would end the progress line at once; and a pause latched with it would stop the
    deadline for good."""
    mission = resolve(load_mission(small_mission))
    sim = MissionSim(mission)
    earlier = ros.node('earlier')
    stale = earlier.create_publisher(MissionStatus, '/mission/status', qos.STEP)
    stale.publish(_status(sim, step=6, state=MissionStatus.STATE_FINISHED, found_true=1))
    earlier.create_publisher(Bool, topics.PAUSED, qos.LATCHED).publish(Bool(data=True))
    since = time.time_ns()
    clock = FakeClock(t=10.0)
    monitor = StatusMonitor(ros.node('launcher'), mission, since, clock)
    wait_for(lambda: monitor.dropped, 10, ros.spin, 'the latched status')
    assert dict(monitor.dropped) == {'before this launch': 1} and monitor.latest is None
    ours = ros.node('sim').create_publisher(MissionStatus, '/mission/status', qos.STEP)
    ours.publish(_status(sim))
    wait_for(lambda: monitor.latest is not None, 10, ros.spin, 'the genuine status')
    assert monitor.latest == sim.record()
    clock.t = 25.0
    assert not monitor.control.paused and monitor.mission_time() == 25.0


def test_statuses_that_go_back_or_follow_the_end_are_out_of_order(ros, small_mission):
    mission = resolve(load_mission(small_mission))
    sim = MissionSim(mission)
    monitor = StatusMonitor(ros.node('launcher'), mission)
    pub = ros.node('sim').create_publisher(MissionStatus, '/mission/status', qos.STEP)
    rogue = ros.node('rogue').create_publisher(MissionStatus, '/mission/status', qos.STEP)
    pub.publish(_status(sim, step=3))
    wait_for(lambda: monitor.latest is not None, 10, ros.spin, 'step 3')
    rogue.publish(_status(sim, step=2))  # would move the bar back
    pub.publish(_status(sim, step=3, state=MissionStatus.STATE_ABORTED))  # the same step, ended
    wait_for(lambda: monitor.latest.state is MissionState.ABORTED, 10, ros.spin, 'the end')
    rogue.publish(_status(sim, step=4))  # after the end
    wait_for(lambda: sum(monitor.dropped.values()) == 2, 10, ros.spin, 'two drops')
    assert dict(monitor.dropped) == {'out of order': 2}
    assert (monitor.latest.step, monitor.latest.state) == (3, MissionState.ABORTED)


def test_a_pause_nobody_ends_is_over_when_a_later_step_comes_in(ros, small_mission):
    """Anyone can say 'paused' on the domain; the simulator advances no step while paused, so a
    status of a later step published after the pause ends it (else a forged pause would hold
    the launch's deadline for good)."""
    mission = resolve(load_mission(small_mission))
    sim = MissionSim(mission)
    clock = FakeClock(t=0.0)
    monitor = StatusMonitor(ros.node('launcher'), mission, monotonic=clock)
    pub = ros.node('sim').create_publisher(MissionStatus, '/mission/status', qos.STEP)
    pub.publish(_status(sim))
    wait_for(lambda: monitor.latest is not None, 10, ros.spin, 'step 0')
    ros.node('rogue').create_publisher(Bool, topics.PAUSED, qos.LATCHED).publish(Bool(data=True))
    wait_for(lambda: monitor.control.paused, 10, ros.spin, 'the forged pause')
    clock.t = 30.0
    pub.publish(_status(sim))  # step 0 again: no news of a step
    pub.publish(_status(sim, step=1))
    wait_for(lambda: monitor.latest.step == 1, 10, ros.spin, 'step 1')
    assert not monitor.control.paused
    clock.t = 40.0
    assert monitor.mission_time() == 10.0  # 30 s held, then running
