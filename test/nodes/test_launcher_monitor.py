"""The launcher's progress monitor with real rclpy: what anyone on the domain publishes on
/mission/status (or latched there by an earlier launch in the same domain) is left out and
counted, and the monitor carries on with the mission's own statuses."""

import pytest
from testing_utils import wait_for

from coopsearch_agent import qos
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.mission_io import load_mission
from coopsearch_msgs.msg import MissionStatus
from coopsearch_sim.conversions import status_msg
from coopsearch_sim.core.world import MissionSim
from coopsearch_tools.launcher import StatusMonitor

pytestmark = pytest.mark.node


def test_statuses_not_of_the_mission_are_counted_and_the_monitor_carries_on(ros, small_mission):
    mission = resolve(load_mission(small_mission))
    rogue = ros.node('rogue').create_publisher(MissionStatus, '/mission/status', qos.STEP)
    rogue.publish(MissionStatus(step=3, state=9))  # latched before the monitor exists
    monitor = StatusMonitor(ros.node('launcher'), mission)
    wait_for(lambda: monitor.dropped, 10, ros.spin, 'the latched status')
    sim = MissionSim(mission)
    genuine = sim.record()
    ros.node('sim').create_publisher(MissionStatus, '/mission/status', qos.STEP).publish(
        status_msg(genuine, mission.timing.dt_s)
    )
    wait_for(lambda: monitor.latest is not None, 10, ros.spin, 'the genuine status')
    assert monitor.latest == genuine
    short = status_msg(genuine, mission.timing.dt_s)
    short.x = [0.5]  # agent 2's position missing
    rogue.publish(short)
    far = status_msg(genuine, mission.timing.dt_s)
    far.step, far.state = 4_000_000_000, MissionStatus.STATE_FINISHED  # would end the bar
    rogue.publish(far)
    wait_for(lambda: sum(monitor.dropped.values()) == 3, 10, ros.spin, 'two more drops')
    assert dict(monitor.dropped) == {'malformed': 2, 'not this mission': 1}
    assert monitor.latest == genuine


def test_a_second_status_of_the_step_counts_only_as_its_end(ros, small_mission):
    """The simulator's second status of a step ends it and is otherwise the first (an abort):
    a forged 'ABORTED' of the newest step with other positions would end the progress bar
    there, and every genuine status after it would be left out."""
    mission = resolve(load_mission(small_mission))
    monitor = StatusMonitor(ros.node('launcher'), mission)
    sim = MissionSim(mission)
    genuine = sim.record()
    pub = ros.node('sim').create_publisher(MissionStatus, '/mission/status', qos.STEP)
    wait_for(lambda: pub.get_subscription_count(), 10, ros.spin, 'the monitor')
    pub.publish(status_msg(genuine, mission.timing.dt_s))
    wait_for(lambda: monitor.latest is not None, 10, ros.spin, 'the genuine status')
    forged = status_msg(genuine, mission.timing.dt_s)
    forged.state, forged.x = MissionStatus.STATE_ABORTED, [5.5, 6.5]
    again = status_msg(genuine, mission.timing.dt_s)  # the same step running again
    for msg in (forged, again):
        pub.publish(msg)
    wait_for(lambda: sum(monitor.dropped.values()) == 2, 10, ros.spin, 'the two drops')
    assert dict(monitor.dropped) == {'out of order': 2} and monitor.latest == genuine
    sim.abort()
    ended = sim.record()  # the simulator's own abort: the same step, ABORTED
    pub.publish(status_msg(ended, mission.timing.dt_s))
    wait_for(lambda: monitor.latest == ended, 10, ros.spin, 'the end of the step')
    assert ended.state.name == 'ABORTED' and ended.step == genuine.step
