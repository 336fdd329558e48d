"""Single malformed or implausible messages, each on the input topic of a real simulator node
in this process, as the fuzzing of a live mission (test/system/test_fuzz_live.py) met them:
refused for a fixed reason, and the node goes on exactly as without them (the agent node's
own: test_agent_node.py).

Plain DDS names no sender, so every defence is a content check: what the message itself
breaks, or what it contradicts of what the node knows (the mission, the steps it decided)."""

import math

import pytest
import yaml
from geometry_msgs.msg import AccelStamped, Point, TwistStamped
from rclpy.parameter import Parameter
from sim_fakes import UNHEARD, FakeAgent, FakeClock
from testing_utils import wait_for

from coopsearch_agent import coverage_conversions as cconv
from coopsearch_agent import qos, topics
from coopsearch_agent.core.search.agent import Rejected
from coopsearch_agent.readers import Refused
from coopsearch_msgs.msg import AgentAction, AgentState, FoundTarget
from coopsearch_sim.coverage_sim_node import CoverageSimNode
from coopsearch_sim.sim_node import SimNode

pytestmark = pytest.mark.node


def _node(ros, cls, path, **kw):
    return ros.add(
        cls(
            context=ros.context,
            parameter_overrides=[Parameter('mission_file', value=str(path))],
            **kw,
        )
    )


# ----------------------------------------------------------------------------- chapter 4


def test_the_coverage_simulator_refuses_malformed_commands_by_reason(ros, tmp_path):
    """A double integrator's accel_cmd and a wheeled robot's cmd_vel with a NaN: each refused
    for MALFORMED (they raised a TypeError in the drop counter, which ended the simulator)."""
    path = tmp_path / 'mission.yaml'
    path.write_text(
        yaml.safe_dump(
            {
                'name': 'ch4-hostile',
                'seed': 3,
                'steps': 20,
                'grid': {'width': 12, 'height': 12, 'resolution_m': 10.0},
                'targets': {'count': 1, 'region_size': 4},
                'agents': {'count': 2, 'speed': 1.0},
                'record': {'belief_every': 1},
                'timing': {'failure': UNHEARD},
                'coverage': {
                    'service_count': 2,
                    'kinds': ['double_integrator', 'unicycle'],
                    'duration_s': 3.0,
                    'search_start_s': 0.2,
                },
            }
        )
    )
    sim = _node(ros, CoverageSimNode, path, monotonic=FakeClock())
    n = ros.node('intruder')
    accel = n.create_publisher(AccelStamped, f'/agent_3/{topics.ACCEL_CMD}', qos.STEP)
    cmd_vel = n.create_publisher(TwistStamped, f'/agent_4/{topics.CMD_VEL}', qos.COMMAND)
    wait_for(
        lambda: accel.get_subscription_count() and cmd_vel.get_subscription_count(),
        10,
        ros.spin,
        'the simulator subscribed',
    )
    accel.publish(cconv.accel_msg(0, (math.nan, 0.0)))
    bad = TwistStamped()
    bad.twist.linear.x = math.inf
    cmd_vel.publish(bad)
    wait_for(lambda: sim.drop_count == 2, 10, ros.spin, 'the two drops')
    assert dict(sim.dropped) == {
        ('accel_cmd', Refused.MALFORMED): 1,
        ('cmd_vel', Refused.MALFORMED): 1,
    }
    assert sim.last_drop[('accel_cmd', Refused.MALFORMED)].startswith('accel_cmd on /agent_3:')
    assert sim.last_drop[('cmd_vel', Refused.MALFORMED)].startswith('cmd_vel on /agent_4:')


# ----------------------------------------------------------------------------- chapters 2-3


def test_a_ready_state_with_a_nan_pose_does_not_count_an_agent_in(ros, small_mission):
    """The start gate opens on every agent's READY: a malformed one is not its agent's."""
    sim = _node(ros, SimNode, small_mission, monotonic=FakeClock())
    agents = [FakeAgent(ros, i) for i in (1, 2)]
    bad = AgentState(agent_id=1, mode=AgentState.MODE_READY)
    bad.pose.x = math.nan
    odd = AgentState(agent_id=2, mode=9)
    wait_for(lambda: agents[1].state.get_subscription_count(), 10, ros.spin, 'discovery')
    agents[0].state.publish(bad)
    agents[1].state.publish(odd)
    wait_for(lambda: sim.drop_count == 2, 10, ros.spin, 'the drops')
    assert dict(sim.dropped) == {('state', Refused.MALFORMED): 2}
    assert sim.gate.ready_ids == ()
    for a in agents:
        a.ready()
    wait_for(lambda: sim.started, 10, ros.spin, 'the start on the genuine READYs')


def _found(**kw):
    f = FoundTarget(target_id=1, cell=5, probability=0.95, step=0, agent_id=1)
    for k, v in kw.items():
        setattr(f, k, v)
    return f


@pytest.mark.parametrize(
    'action,key',
    [
        pytest.param(
            AgentAction(agent_id=1, step=0, turn=1, newly_found=[_found(target_id=0)]),
            Rejected.BAD_FOUND,
            id='target-0-of-a-known-number',
        ),
        pytest.param(
            AgentAction(agent_id=1, step=0, turn=1, newly_found=[_found(cell=256)]),
            Rejected.BAD_FOUND,
            id='a-cell-off-the-grid',
        ),
        pytest.param(
            AgentAction(agent_id=1, step=0, turn=1, newly_found=[_found(agent_id=2)]),
            Rejected.BAD_FOUND,
            id='declared-by-another-agent',
        ),
        pytest.param(
            AgentAction(agent_id=1, step=0, turn=1, plan=[0, 1]),
            Refused.MALFORMED,
            id='a-plan-that-is-not-its-turn',
        ),
        pytest.param(
            AgentAction(agent_id=1, step=0, turn=1, plan=[1] * 100_000),
            Refused.MALFORMED,
            id='a-plan-of-1e5-turns',
        ),
        pytest.param(
            AgentAction(agent_id=1, step=0, turn=1, expected_gain=math.nan),
            Refused.MALFORMED,
            id='a-nan-gain',
        ),
        pytest.param(
            AgentAction(agent_id=1, step=0, turn=1, plan_positions=[Point(x=math.inf)]),
            Refused.MALFORMED,
            id='an-infinite-plan-position',
        ),
    ],
)
def test_an_action_that_breaks_its_definition_does_not_take_the_genuine_ones_place(
    ros, small_mission, action, key
):
    """Published ahead of agent 1's genuine action of step 0 (turn 0), it would be the one
    applied (turn +1) if it were taken."""
    sim = _node(ros, SimNode, small_mission, monotonic=FakeClock())
    agents = [FakeAgent(ros, i) for i in (1, 2)]
    wait_for(lambda: agents[1].state.get_subscription_count(), 10, ros.spin, 'discovery')
    for a in agents:
        a.ready()
    wait_for(lambda: sim.started, 10, ros.spin, 'the start')
    agents[0].action.publish(action)
    wait_for(lambda: sim.drop_count >= 1, 10, ros.spin, 'the drop')
    assert dict(sim.dropped) == {('action', key): 1}
    x, y, h = sim.sim.x[1], sim.sim.y[1], sim.sim.h[1]
    for a in agents:
        a.act(0, 0)
    wait_for(lambda: sim.sim.step == 1, 10, ros.spin, 'step 1')
    assert sim.sim.h[1] == h and (sim.sim.x[1], sim.sim.y[1]) != (x, y)  # straight on
    rec = sim.sim.record()
    assert sim.drop_count == 1 and (rec.found_true, rec.found_false) == (0, 0)
