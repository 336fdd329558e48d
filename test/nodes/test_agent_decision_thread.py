"""The agent node decides on a thread of its own: a slow decision does not hold up its inputs,
and in realtime it decides the newest complete step with everything the older ones brought."""

import pytest
import yaml
from agent_fakes import STEPS, TEAMMATE, FakeSim, _decision_key, _key, _reading
from rclpy.parameter import Parameter
from testing_utils import wait_for

from coopsearch_agent.agent_node import AgentNode
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.core.search.agent import AgentCore
from coopsearch_agent.mission_io import load_mission
from coopsearch_msgs.msg import AgentState

pytestmark = pytest.mark.node

DECISION_S = 1.5  # each decision lasts this long (min_decision_s): the backlog forms meanwhile


@pytest.fixture
def spun_agent(ros, tmp_path, small_mission):
    """``start(mode)``: an agent node of the small mission in timing mode ``mode``, spun by
    the test's executor (its decisions run on the node's own thread), with its fake
    simulator."""

    def start(mode):
        raw = yaml.safe_load(small_mission.read_text())
        raw['timing'] = {'mode': mode}
        path = tmp_path / f'{mode}.yaml'
        path.write_text(yaml.safe_dump(raw))
        sim = FakeSim(ros, resolve(load_mission(path)))
        agent = ros.add(
            AgentNode(
                context=ros.context,
                namespace='/agent_1',
                parameter_overrides=[
                    Parameter('agent_id', value=1),
                    Parameter('mission_file', value=str(path)),
                    Parameter('min_decision_s', value=DECISION_S),
                ],
            )
        )
        wait_for(
            lambda: any(s.mode == AgentState.MODE_READY for s in sim.states),
            10,
            ros.spin,
            'READY heartbeat',
        )
        return sim, agent

    return start


def _send_step(sim, k):
    s = STEPS[k]
    state = sim.send_state(k, *s['pose'])
    reading = sim.send_reading(_reading(k, k + 1, *s['pose'], s['cells'], s['outcomes']))
    inbox = sim.send_inbox(k, [TEAMMATE] if k == 1 else [])
    return state, reading, inbox


def test_realtime_decides_the_newest_complete_step_with_the_backlogs_readings(ros, spun_agent):
    sim, agent = spun_agent('realtime')
    sent = [_send_step(sim, 0)]
    wait_for(lambda: agent.core.step == 0, 10, ros.spin, 'the decision of step 0 to begin')
    # while it decides step 0 (DECISION_S), steps 1 and 2 come in complete
    sent += [_send_step(sim, 1), _send_step(sim, 2)]
    wait_for(lambda: len(sim.actions) >= 2, 10 + 3 * DECISION_S, ros.spin, 'two actions')
    assert [a.step for a in sim.actions] == [0, 2]
    assert agent.skipped == 1
    # the same as a core that decided 0, then 2 with the readings and inboxes of 1 and 2
    core = AgentCore(agent.mission, 1)
    core.decide(0, *sent[0][0], [sent[0][1]], sent[0][2])
    want = core.decide(2, *sent[2][0], [sent[1][1], sent[2][1]], sent[1][2] + sent[2][2])
    assert _key(sim.actions[1]) == _decision_key(want)
    assert agent.core.applied == core.applied == 4  # three own readings and the teammate's


def test_lockstep_decides_every_step_of_a_backlog_in_order(ros, spun_agent):
    sim, agent = spun_agent('lockstep')
    sent = [_send_step(sim, 0)]
    wait_for(lambda: agent.core.step == 0, 10, ros.spin, 'the decision of step 0 to begin')
    sent += [_send_step(sim, 1), _send_step(sim, 2)]
    wait_for(lambda: len(sim.actions) >= 3, 10 + 4 * DECISION_S, ros.spin, 'three actions')
    assert [a.step for a in sim.actions] == [0, 1, 2] and agent.skipped == 0
    core = AgentCore(agent.mission, 1)
    want = [core.decide(k, *sent[k][0], [sent[k][1]], sent[k][2]) for k in range(3)]
    assert [_key(a) for a in sim.actions] == [_decision_key(d) for d in want]


def test_an_error_on_the_decision_thread_ends_the_node_with_it(ros, spun_agent):
    sim, agent = spun_agent('lockstep')

    def broken(*args, **kwargs):
        raise RuntimeError('the planner broke')

    agent.core.decide = broken
    _send_step(sim, 0)
    wait_for(agent.done.done, 10, ros.spin, 'the node to end')
    with pytest.raises(RuntimeError, match='the planner broke'):
        agent.done.result()  # node_main.run re-raises it: the process exits non-zero
