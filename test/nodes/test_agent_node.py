"""The agent node with real rclpy, driven by a fake simulator in the same process."""

import math
import re

import numpy as np
import pytest
from agent_fakes import STEPS, TEAMMATE, FakeSim, _decision_key, _key, _reading
from nav_msgs.msg import OccupancyGrid
from rclpy.parameter import Parameter
from testing_utils import wait_for

from coopsearch_agent import conversions as conv
from coopsearch_agent import qos
from coopsearch_agent.agent_node import AgentNode, with_planner_overrides
from coopsearch_agent.core.lockstep import Why
from coopsearch_agent.core.mission.schema import MissionError
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.core.search.agent import AgentCore, Rejected
from coopsearch_agent.core.types import Share
from coopsearch_agent.mission_io import load_mission
from coopsearch_agent.readers import Refused
from coopsearch_msgs.msg import (
    AgentState,
    BeliefMap,
    MissionStatus,
)

pytestmark = pytest.mark.node


def make_agent(ros, mission_file, agent_id=1, **params):
    overrides = [
        Parameter('agent_id', value=agent_id),
        Parameter('mission_file', value=str(mission_file)),
    ] + [Parameter(k, value=v) for k, v in params.items()]
    return ros.add(
        AgentNode(
            context=ros.context, namespace=f'/agent_{agent_id}', parameter_overrides=overrides
        )
    )


def ready_pair(ros, mission_file, **params):
    mission = resolve(load_mission(mission_file))
    sim = FakeSim(ros, mission)
    agent = make_agent(ros, mission_file, **params)
    wait_for(
        lambda: any(s.mode == AgentState.MODE_READY for s in sim.states),
        10,
        ros.spin,
        'READY heartbeat',
    )
    return sim, agent


def test_agent_becomes_ready_then_decides_like_its_core(ros, small_mission):
    sim, agent = ready_pair(ros, small_mission)
    core = AgentCore(agent.mission, 1)
    x, y, h = agent.mission.agents.start[0]
    state = sim.send_state(0, x, y, h)
    r = sim.send_reading(_reading(0, 1, x, y, h, [3, 4, 19, 20], [0, 1, 0, 0]))
    sim.send_inbox(0)
    wait_for(lambda: sim.actions and sim.shares, 10, ros.spin, 'the first action')
    want = core.decide(0, *state, [r], [])
    assert _key(sim.actions[0]) == _decision_key(want)
    np.testing.assert_array_equal(agent.core.maps.probabilities(), core.maps.probabilities())
    share = sim.shares[0]
    assert share.agent_id == 1 and list(share.readings[0].cells) == [3, 4, 19, 20]


# ----------------------------------------------------------------------------- step assembly


def _step_inputs(sim, k):
    s = STEPS[k]
    return dict(
        state=lambda: sim.send_state(k, *s['pose']),
        reading=lambda: sim.send_reading(
            _reading(k, k + 1, *s['pose'], s['cells'], s['outcomes'])
        ),
        inbox=lambda: sim.send_inbox(k, [TEAMMATE] if k == 1 else []),
    )


def _in_order_decisions(mission, seen, order=(0, 1, 2)):
    core = AgentCore(mission, 1)
    return [
        core.decide(k, *seen[k]['state'], [seen[j]['reading']], seen[k]['inbox'])
        for k, j in zip((0, 1, 2), order)
    ]


# Each order sends the nine inputs so that a later step's input precedes an earlier one's on
# the same topic, and step 0 completes last.  An input of step 0 comes first: the agent's
# assembly starts at the earliest step it hears (a restarted agent first hears the step the
# simulator re-sends it), and the simulator sends step 0 before any other.
OUT_OF_ORDER = [
    pytest.param(
        [(1, 'reading'), (0, 'state'), (1, 'state'), (0, 'inbox'), (1, 'inbox'), (0, 'reading')]
        + [(2, 'state'), (2, 'reading'), (2, 'inbox')],
        id='reading-k+1-before-state-k',
    ),
    pytest.param(
        [(0, 'inbox'), (2, 'reading'), (1, 'inbox'), (2, 'state'), (1, 'reading')]
        + [(2, 'inbox'), (1, 'state'), (0, 'reading'), (0, 'state')],
        id='all-of-1-and-2-before-0-completes',
    ),
]


@pytest.mark.parametrize('order', OUT_OF_ORDER)
def test_out_of_order_inputs_give_the_in_order_decisions(ros, small_mission, order):
    sim, agent = ready_pair(ros, small_mission)
    # DDS keeps the order within a topic, not across topics: send the next input only when
    # the node has taken the last one, and record the order it took them in
    arrived = []
    add = agent._add
    agent._add = lambda kind, step, value: (arrived.append((step, kind)), add(kind, step, value))
    senders = [_step_inputs(sim, k) for k in range(3)]
    seen = [{} for _ in range(3)]
    for n, (k, kind) in enumerate(order):
        seen[k][kind] = senders[k][kind]()
        wait_for(lambda: len(arrived) > n, 10, ros.spin, f'{kind} of step {k}')
    assert arrived == order
    wait_for(lambda: len(sim.actions) == 3, 10, ros.spin, 'three actions')
    want = _in_order_decisions(agent.mission, seen)
    assert [_key(a) for a in sim.actions] == [_decision_key(d) for d in want]
    # the scenario can tell orders apart: fusing the readings in another order decides otherwise
    wrong = _in_order_decisions(agent.mission, seen, order=(2, 1, 0))
    assert [_decision_key(d) for d in wrong] != [_decision_key(d) for d in want]
    assert agent.drop_count == 0 and agent.steps.next_step == 3


def test_stale_far_future_and_duplicate_inputs_are_dropped_by_name(ros, small_mission):
    sim, agent = ready_pair(ros, small_mission)
    s0 = _step_inputs(sim, 0)
    for kind in ('state', 'reading', 'inbox'):
        s0[kind]()
    wait_for(lambda: sim.actions, 10, ros.spin, 'step 0')
    s1 = _step_inputs(sim, 1)
    s1['reading']()
    sim.send_state(0, 5.0, 5.0, 0)  # step 0 is over
    sim.send_inbox(5000)  # far beyond step 1
    sim.send_reading(_reading(1, 2, 9.0, 9.0, 0, [0, 1], [1, 1]))  # a second reading for step 1
    wait_for(lambda: agent.drop_count >= 3, 10, ros.spin, 'three drops')
    assert agent.last_drop == {
        ('state', Why.STALE): 'state for step 0 is stale (expecting step 1)',
        ('inbox', Why.AHEAD): 'inbox for step 5000 is too far ahead (expecting step 1)',
        ('reading', Why.DUPLICATE): 'reading for step 1 is a duplicate (expecting step 1)',
    }
    assert dict(agent.dropped) == dict.fromkeys(agent.last_drop, 1)
    assert agent.steps.pending_steps == (1,) and len(sim.actions) == 1
    # the first reading of step 1 is the one that is fused
    s1['state']()
    s1['inbox']()
    wait_for(lambda: len(sim.shares) == 2, 10, ros.spin, 'step 1')
    assert list(sim.shares[1].readings[0].cells) == STEPS[1]['cells']


@pytest.mark.parametrize(
    'corrupt,key,why',
    [
        pytest.param(
            lambda m: setattr(m.sensor_pose, 'x', math.nan),
            Refused.MALFORMED,
            r'sensor_pose is not finite \(nan\)',
            id='nan-pose',
        ),
        pytest.param(
            lambda m: setattr(m, 'cells', [0, 999]),
            Rejected.BAD_READING,
            r'cells outside the grid or bad outcomes \(.*999.*\) \(step 0, seq 5\)',
            id='cell-outside-grid',
        ),
        pytest.param(
            lambda m: setattr(m, 'agent_id', 2),
            Refused.WRONG_AGENT,
            r'from agent 2',
            id='other-agent',
        ),
        pytest.param(
            lambda m: setattr(m, 'outcomes', [1]),
            Refused.MALFORMED,
            r'cells \(2\) and outcomes \(1\) differ in length',
            id='length-mismatch',
        ),
        pytest.param(
            lambda m: setattr(m, 'outcomes', [7, 7]),
            Rejected.BAD_READING,
            r'cells outside the grid or bad outcomes \(.+\) \(step 0, seq 5\)',
            id='bad-outcome',
        ),
        pytest.param(
            lambda m: setattr(m, 'seq', 0),
            Rejected.STALE_SEQ,
            r'duplicate sequence number \(a reading already fused\) \(step 0, seq 0\)',
            id='duplicate-seq',
        ),
        pytest.param(
            lambda m: setattr(m, 'seq', 2**63),
            Rejected.IMPLAUSIBLE_SEQ,
            r'sequence number beyond the plausible window \(step 0, seq 9223372036854775808\)',
            id='implausible-seq',
        ),
        pytest.param(
            lambda m: setattr(m, 'kind', 9),
            Refused.MALFORMED,
            r'kind must be KIND_PER_CELL \(0\) or KIND_WHOLE_FOOTPRINT \(1\), got 9',
            id='unknown-kind',
        ),
    ],
)
def test_malformed_readings_are_dropped_not_applied(ros, small_mission, corrupt, key, why):
    sim, agent = ready_pair(ros, small_mission)
    # reading 0 was fused (a real one, as the simulator would have sent): seq 0 is now held
    first = _reading(0, 0, 3.0, 0.5, 2, [5], [0])
    assert agent.core.apply_reading(first)
    before = agent.core.maps.probabilities().copy()
    bad = conv.reading_msg(_reading(0, 5, 3.0, 0.5, 2, [0, 1], [1, 1]), sim.res, sim.dt, sim.nh)
    corrupt(bad)
    sim.reading.publish(bad)
    wait_for(lambda: agent.drop_count >= 1, 10, ros.spin, 'the drop')
    assert dict(agent.dropped) == {('reading', key): 1}  # exactly one input dropped
    assert re.fullmatch(why, agent.last_drop[('reading', key)]), agent.last_drop
    np.testing.assert_array_equal(agent.core.maps.probabilities(), before)
    # step 0 still waits for its reading: a good one now decides as if the bad one never came
    state = sim.send_state(0, 3.0, 0.5, 2)
    sim.send_inbox(0)
    good = sim.send_reading(_reading(0, 6, 3.0, 0.5, 2, [16, 17], [1, 0]))
    wait_for(lambda: sim.actions, 10, ros.spin, 'step 0')
    ref = AgentCore(agent.mission, 1)
    assert ref.apply_reading(first)
    want = ref.decide(0, *state, [good], [])
    assert _key(sim.actions[0]) == _decision_key(want) and agent.drop_count == 1


def test_a_status_with_an_unknown_state_is_dropped_and_the_agent_goes_on(ros, small_mission):
    sim, agent = ready_pair(ros, small_mission)
    sim.status.publish(MissionStatus(step=2, state=9))
    wait_for(lambda: agent.drop_count >= 1, 10, ros.spin, 'the drop')
    assert agent.last_drop == {
        ('status', Refused.MALFORMED): 'state must be WAITING (0), RUNNING (1), FINISHED (2), '
        'TIMED_OUT (3), ABORTED (4), RETURNING (5) or RECALLED (6), got 9'
    }
    assert dict(agent.dropped) == {('status', Refused.MALFORMED): 1}
    assert agent.mode == AgentState.MODE_READY and not agent.done.done()


# ----------------------------------------------------------------------------- hostile input
# Each test publishes the offending message the way it would meet a live mission: on the
# node's own input topic, and ahead of the genuine input of its step where that matters.


def _send_all(sim, k):
    return {kind: send() for kind, send in _step_inputs(sim, k).items()}


def test_a_state_outside_the_grid_is_dropped_and_the_planner_goes_on(ros, small_mission):
    sim, agent = ready_pair(ros, small_mission)
    sim.send_state(0, 40.0, 0.5, 2)  # finite, 24 cells beyond the 16-cell grid
    wait_for(lambda: agent.drop_count >= 1, 10, ros.spin, 'the drop')
    assert dict(agent.dropped) == {('state', Rejected.OUTSIDE_GRID): 1}
    assert agent.last_drop[('state', Rejected.OUTSIDE_GRID)] == (
        'pose outside the grid: (40.0, 0.5) heading 2 [cells]'
    )
    seen = [_send_all(sim, 0)]  # the genuine inputs of step 0 still decide it
    wait_for(lambda: sim.actions, 10, ros.spin, 'step 0')
    want = AgentCore(agent.mission, 1).decide(
        0, *seen[0]['state'], [seen[0]['reading']], seen[0]['inbox']
    )
    assert _key(sim.actions[0]) == _decision_key(want)


def test_an_inbox_with_a_teammate_outside_the_grid_is_refused_whole(ros, small_mission):
    sim, agent = ready_pair(ros, small_mission)
    seen = [_send_all(sim, 0)]
    wait_for(lambda: sim.actions, 10, ros.spin, 'step 0')
    far = Share(2, 0, 12.0, -7.5, 2)  # finite, below the grid: the planner would raise
    sim.send_inbox(1, [far])
    wait_for(lambda: agent.drop_count >= 1, 10, ros.spin, 'the drop')
    assert dict(agent.dropped) == {('inbox', Rejected.OUTSIDE_GRID): 1}
    seen.append(_send_all(sim, 1))  # the genuine inbox of step 1 takes its place
    wait_for(lambda: len(sim.actions) == 2, 10, ros.spin, 'step 1')
    want = _in_order_decisions(agent.mission, seen + [seen[1]])[:2]
    assert [_key(a) for a in sim.actions] == [_decision_key(d) for d in want]
    assert agent.drop_count == 1


@pytest.mark.parametrize(
    'intent,plan',
    [
        pytest.param(((1e9, -1e9), (1e9, -1e9 + 3.0)), (0, 0), id='a-plan-1e9-cells-away'),
        pytest.param(((12.0, 3.5),) * 11, (0,) * 11, id='more-steps-than-any-horizon'),
        pytest.param(((12.0, 3.5), (12.0, 9.5)), (0, 0), id='two-steps-in-one'),
    ],
)
def test_an_inbox_with_a_plan_no_teammate_can_fly_is_refused_whole(
    ros, small_mission, intent, plan
):
    """With cooperation 'intent' the planner sweeps every segment of a teammate's shared plan:
    one to a point 1e9 cells away (finite, a pose in the grid) asked for 7.45 GiB and killed
    the agent."""
    sim, agent = ready_pair(ros, small_mission, cooperation='intent')
    seen = [_send_all(sim, 0)]
    wait_for(lambda: sim.actions, 10, ros.spin, 'step 0')
    sim.send_inbox(1, [Share(2, 0, 12.0, 0.5, 2, intent=intent, plan=plan)])
    wait_for(lambda: agent.drop_count >= 1, 10, ros.spin, 'the drop')
    assert dict(agent.dropped) == {('inbox', Rejected.BAD_PLAN): 1}
    seen.append(_send_all(sim, 1))  # the genuine inbox of step 1 takes its place
    wait_for(lambda: len(sim.actions) == 2, 10, ros.spin, 'step 1')
    want = _in_order_decisions(agent.mission, seen + [seen[1]])[:2]
    assert [_key(a) for a in sim.actions] == [_decision_key(d) for d in want]
    assert agent.core.coop.mode == 'intent' and agent.drop_count == 1


def test_a_share_with_a_nan_pose_does_not_displace_the_real_inbox(ros, small_mission):
    sim, agent = ready_pair(ros, small_mission)
    seen = [_send_all(sim, 0)]
    wait_for(lambda: sim.actions, 10, ros.spin, 'step 0')
    bad = conv.share_msg(TEAMMATE, sim.res, sim.dt, sim.nh, 3.0, 2)
    bad.state.pose.x = math.nan
    sim.inbox.publish(conv.inbox_msg(1, 1, [bad], sim.dt))  # ahead of the genuine inbox of 1
    wait_for(lambda: agent.drop_count >= 1, 10, ros.spin, 'the drop')
    assert dict(agent.dropped) == {('inbox', Refused.MALFORMED): 1}
    assert agent.last_drop[('inbox', Refused.MALFORMED)] == 'for step 1: pose is not finite (nan)'
    seen.append(_send_all(sim, 1))
    wait_for(lambda: len(sim.actions) == 2, 10, ros.spin, 'step 1')
    want = _in_order_decisions(agent.mission, seen + [seen[1]])[:2]
    assert [_key(a) for a in sim.actions] == [_decision_key(d) for d in want]
    assert agent.drop_count == 1


def test_a_reading_with_seq_two_to_the_63_does_not_stall_the_agent(ros, small_mission):
    sim, agent = ready_pair(ros, small_mission)
    s = STEPS[0]
    sim.send_reading(_reading(0, 2**63, *s['pose'], s['cells'], s['outcomes']))  # well-formed
    wait_for(lambda: agent.drop_count >= 1, 10, ros.spin, 'the drop')
    assert dict(agent.dropped) == {('reading', Rejected.IMPLAUSIBLE_SEQ): 1}
    seen = [_send_all(sim, k) for k in range(3)]  # readings seq 1, 2, 3: every step goes on
    wait_for(lambda: len(sim.actions) == 3, 10, ros.spin, 'three actions')
    want = _in_order_decisions(agent.mission, seen)
    assert [_key(a) for a in sim.actions] == [_decision_key(d) for d in want]
    assert agent.drop_count == 1


def test_drop_counters_are_keyed_by_reason_not_by_the_values_that_came(ros, small_mission):
    """Forty inboxes for forty other agents and forty readings with forty bad kinds: two keys,
    however many distinct values a peer sends (the last detail of each is kept, one per key)."""
    sim, agent = ready_pair(ros, small_mission)
    for k in range(40):
        sim.inbox.publish(conv.inbox_msg(100 + k, 0, [], sim.dt))
        bad = conv.reading_msg(_reading(0, 1, 3.0, 0.5, 2, [0], [1]), sim.res, sim.dt, sim.nh)
        bad.kind = 10 + k
        sim.reading.publish(bad)
    wait_for(lambda: agent.drop_count >= 80, 10, ros.spin, 'eighty drops')
    assert dict(agent.dropped) == {
        ('inbox', Refused.WRONG_AGENT): 40,
        ('reading', Refused.MALFORMED): 40,
    }
    assert agent.last_drop == {
        ('inbox', Refused.WRONG_AGENT): 'addressed to agent 139',
        ('reading', Refused.MALFORMED): 'kind must be KIND_PER_CELL (0) or KIND_WHOLE_FOOTPRINT '
        '(1), got 49',
    }


def _status(step, state=MissionStatus.STATE_FINISHED, **kw):
    """A final status of the small mission, but for ``kw``."""
    msg = MissionStatus(step=step, state=state, n_targets=1, live_agents=2)
    msg.agent_ids, msg.x, msg.y, msg.heading_index = [1, 2], [3.0, 12.0], [0.5, 0.5], [2, 2]
    for k, v in kw.items():
        setattr(msg, k, v)
    return msg


@pytest.mark.parametrize(
    'status,key',
    [
        pytest.param(_status(0), Refused.STALE_STATUS, id='a-step-before-the-last-decided'),
        pytest.param(_status(10**6), Refused.NOT_THIS_MISSION, id='beyond-any-step-it-reaches'),
        pytest.param(_status(2**32 - 1), Refused.NOT_THIS_MISSION, id='the-last-uint32-step'),
        pytest.param(_status(2, n_targets=3), Refused.NOT_THIS_MISSION, id='three-targets'),
        pytest.param(_status(2, agent_ids=[1, 99]), Refused.NOT_THIS_MISSION, id='agent-99'),
        pytest.param(_status(2, x=[3.0, 99.0]), Refused.NOT_THIS_MISSION, id='off-the-grid'),
        pytest.param(_status(2, heading_index=[2, 8]), Refused.NOT_THIS_MISSION, id='heading-8'),
        pytest.param(_status(2, x=[3.0]), Refused.MALFORMED, id='arrays-of-two-lengths'),
        pytest.param(_status(2, y=[0.5, math.nan]), Refused.MALFORMED, id='a-nan-position'),
    ],
)
def test_a_final_status_the_simulator_cannot_have_sent_does_not_end_the_agent(
    ros, small_mission, status, key
):
    """Any process can publish a status: one that says the mission is over but cannot be this
    mission's simulator's (the agent has decided steps 0 and 1: the simulator is at step 2 at
    least) is refused, and the agent goes on; a plausible one ends it.  (A far-future step
    once made the final belief's stamp overflow, and the agent died.)"""
    sim, agent = ready_pair(ros, small_mission)
    for k in (0, 1):
        _send_all(sim, k)
    wait_for(lambda: len(sim.actions) == 2, 10, ros.spin, 'steps 0 and 1')
    sim.status.publish(status)
    wait_for(lambda: agent.drop_count >= 1, 10, ros.spin, 'the drop')
    assert dict(agent.dropped) == {('status', key): 1}
    assert agent.mode == AgentState.MODE_SEARCHING and not agent.done.done()
    sim.status.publish(_status(1, MissionStatus.STATE_ABORTED))  # the last decided: plausible
    wait_for(lambda: agent.mode == AgentState.MODE_DONE, 10, ros.spin, 'the end')
    assert agent.drop_count == 1


def test_a_reading_whose_cells_are_not_ascending_is_refused(ros, small_mission):
    """The message defines cells as sorted and distinct: a reading with a repeated cell is not
    the simulator's, and refused it does not take the genuine reading's place."""
    sim, agent = ready_pair(ros, small_mission)
    s = STEPS[0]
    bad = conv.reading_msg(
        _reading(0, 1, *s['pose'], [3, 3, 4, 19], [1, 1, 1, 1]), sim.res, sim.dt, sim.nh
    )
    sim.reading.publish(bad)
    wait_for(lambda: agent.drop_count >= 1, 10, ros.spin, 'the drop')
    assert dict(agent.dropped) == {('reading', Refused.MALFORMED): 1}
    assert agent.last_drop[('reading', Refused.MALFORMED)] == (
        'cells must be sorted ascending without duplicates'
    )
    seen = _send_all(sim, 0)
    wait_for(lambda: sim.actions, 10, ros.spin, 'step 0')
    want = AgentCore(agent.mission, 1).decide(0, *seen['state'], [seen['reading']], seen['inbox'])
    assert _key(sim.actions[0]) == _decision_key(want)


def test_mission_over_publishes_final_belief_and_exits(ros, small_mission):
    sim, agent = ready_pair(ros, small_mission)
    beliefs, grids = [], []
    sim.node.create_subscription(BeliefMap, 'belief', beliefs.append, qos.LATCHED)
    sim.node.create_subscription(OccupancyGrid, 'belief_grid', grids.append, qos.LATCHED)
    sim.status.publish(MissionStatus(step=4, state=MissionStatus.STATE_FINISHED, n_targets=1))
    wait_for(lambda: agent.done.done(), 10, ros.spin, 'the node to finish')
    assert agent.mode == AgentState.MODE_DONE
    wait_for(lambda: beliefs and grids, 10, ros.spin, 'the final belief')
    assert beliefs[-1].step == 4
    layers = conv.belief_layers(beliefs[-1])
    assert layers.shape == (2, 16, 16) and list(beliefs[-1].layer_names) == ['target_1', 'virtual']
    np.testing.assert_allclose(layers.sum(axis=(1, 2)), [1.0, 1.0], rtol=1e-5)
    grid = np.asarray(grids[-1].data).reshape(16, 16)
    assert grid.max() == 100 and grid.min() >= 0  # the most valuable cell is 100
    assert (grids[-1].info.width, grids[-1].info.height) == (16, 16)


# ----------------------------------------------------------------------------- full -> none


def test_node_warns_when_full_falls_back_naming_the_silent_teammate(ros, small_mission, capfd):
    sim, agent = ready_pair(ros, small_mission, cooperation='full')
    none_core = AgentCore(with_planner_overrides(agent.mission, {'cooperation': 'none'}), 1)
    for k in (0, 1):  # agent 2 never shares
        s = STEPS[k]
        state = sim.send_state(k, *s['pose'])
        r = sim.send_reading(_reading(k, k + 1, *s['pose'], s['cells'], s['outcomes']))
        sim.send_inbox(k)
        wait_for(lambda: len(sim.actions) == k + 1, 10, ros.spin, f'step {k}')
        assert _key(sim.actions[k]) == _decision_key(none_core.decide(k, *state, [r], []))
    assert agent.core.fallbacks == 2 and agent.core.silent_teammates == (2,)
    err = capfd.readouterr().err
    # step 0 is expected to plan alone (no share can have arrived); step 1 is not
    assert "step 1: no state from teammate(s) [2], cooperation 'full' fell back to 'none' " in err
    assert '(2 times so far)' in err and 'step 0: no state' not in err


# ----------------------------------------------------------------------------- parameters


def test_planner_parameters_override_the_mission(ros, small_mission):
    node = make_agent(ros, small_mission, agent_id=2, cooperation='intent', horizon=3)
    assert node.core.coop.mode == 'intent' and node.core.horizon == 3
    assert node.mission.planner.delay_compensation == 'none'  # not overridden


def test_a_bad_planner_parameter_is_refused_with_its_range(ros, small_mission):
    with pytest.raises(MissionError, match=r'planner\.cooperation: must be one of'):
        AgentNode(
            context=ros.context,
            namespace='/agent_1',
            parameter_overrides=[
                Parameter('agent_id', value=1),
                Parameter('mission_file', value=str(small_mission)),
                Parameter('cooperation', value='telepathy'),
            ],
        )
