"""Messages <-> core dataclasses, both ways, for the agent and the simulator conversions.

Expected values are written from the message definitions (metres = cells * resolution, theta =
index * 2 pi / n, stamps = step * dt), not read back from the functions under test.
"""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from hypothesis import given, settings
from hypothesis import strategies as st

from coopsearch_agent import conversions as conv
from coopsearch_agent.core.types import Decision, Found, Reading, Share
from coopsearch_msgs.msg import (
    AgentAction,
    AgentState,
    FoundTarget,
    MissionStatus,
    SensorReading,
    TeamShare,
)
from coopsearch_sim import conversions as simconv
from coopsearch_sim.core.world import MissionState, StepRecord

RES, DT, NH = 0.5, 0.25, 8  # binary fractions: metres <-> cells is exact


def _reading(**kw):
    base = dict(
        agent_id=2,
        step=4,
        seq=9,
        x=3.5,
        y=1.25,
        heading_index=3,
        cells=np.array([5, 6, 21], np.int64),
        outcomes=np.array([0, 1, 0], np.int64),
    )
    return Reading(**{**base, **kw})


FOUND = Found(target_id=1, cell=37, probability=0.96875, step=4, agent_id=2)


# ----------------------------------------------------------------------------- agent


@pytest.mark.parametrize(
    'step,dt,sec,nanosec',
    [(0, 1.0, 0, 0), (3, 0.25, 0, 750_000_000), (7, 1.5, 10, 500_000_000)],
)
def test_stamp_is_step_times_dt(step, dt, sec, nanosec):
    assert conv.stamp(step, dt) == Time(sec=sec, nanosec=nanosec)


def test_state_round_trip_and_fields():
    msg = conv.state_msg(2, 5, 3.5, 1.25, 3, NH, 2.0, AgentState.MODE_SEARCHING, RES, DT)
    assert (msg.agent_id, msg.step, msg.heading_index, msg.mode) == (2, 5, 3, 2)
    assert (msg.pose.x, msg.pose.y, msg.pose.theta) == (1.75, 0.625, 3 * 2 * math.pi / NH)
    assert msg.speed == 1.0 and msg.header.frame_id == 'map'
    assert msg.header.stamp == Time(sec=1, nanosec=250_000_000)
    assert conv.state_from_msg(msg, RES) == (2, 5, 3.5, 1.25, 3)


def test_state_at_an_inexact_resolution_comes_back_within_rounding():
    msg = conv.state_msg(1, 0, 3.7, 2.9, 0, NH, 1.0, AgentState.MODE_READY, 0.3, DT)
    _, _, x, y, _ = conv.state_from_msg(msg, 0.3)
    assert x == pytest.approx(3.7, rel=1e-15) and y == pytest.approx(2.9, rel=1e-15)


@pytest.mark.parametrize('field', ['x', 'y'])
def test_a_non_finite_state_is_refused(field):
    msg = conv.state_msg(1, 0, 1.0, 1.0, 0, NH, 1.0, 0, RES, DT)
    setattr(msg.pose, field, math.inf)
    with pytest.raises(conv.ConversionError, match=r'pose is not finite \(inf\)'):
        conv.state_from_msg(msg, RES)


@pytest.mark.parametrize(
    'reading',
    [
        pytest.param(_reading(), id='per-cell'),
        pytest.param(_reading(outcomes=np.array([1], np.int64), whole=True), id='whole-footprint'),
        pytest.param(
            _reading(cells=np.array([], np.int64), outcomes=np.array([], np.int64)), id='empty'
        ),
    ],
)
def test_reading_round_trip(reading):
    msg = conv.reading_msg(reading, RES, DT, NH)
    want_kind = (
        SensorReading.KIND_WHOLE_FOOTPRINT if reading.whole else SensorReading.KIND_PER_CELL
    )
    assert msg.kind == want_kind and list(msg.cells) == reading.cells.tolist()
    assert (msg.sensor_pose.x, msg.sensor_pose.y) == (1.75, 0.625)
    back = conv.reading_from_msg(msg, RES, NH)
    assert back == reading
    assert back.cells.dtype == np.int64 and back.outcomes.dtype == np.int64


@settings(max_examples=60)
@given(st.sampled_from([4, 8, 16, 32]), st.data())
def test_every_heading_survives_the_theta_encoding(n_headings, data):
    h = data.draw(st.integers(0, n_headings - 1))
    msg = conv.reading_msg(_reading(heading_index=h), RES, DT, n_headings)
    assert msg.sensor_pose.theta == pytest.approx(h * 2 * math.pi / n_headings, abs=1e-12)
    assert conv.reading_from_msg(msg, RES, n_headings).heading_index == h


@pytest.mark.parametrize(
    'corrupt,match',
    [
        pytest.param(
            lambda m: setattr(m, 'kind', 7),
            r'kind must be KIND_PER_CELL \(0\) or KIND_WHOLE_FOOTPRINT \(1\), got 7',
            id='unknown-kind',
        ),
        pytest.param(
            lambda m: setattr(m, 'outcomes', [1, 0, 0, 1]),
            r'cells \(3\) and outcomes \(4\) differ in length',
            id='length',
        ),
        pytest.param(
            lambda m: (setattr(m, 'kind', 1), setattr(m, 'outcomes', [1, 0])),
            r'a whole-footprint reading has one outcome, got 2',
            id='whole-two-outcomes',
        ),
        pytest.param(
            lambda m: setattr(m.sensor_pose, 'theta', math.nan),
            r'sensor_pose is not finite \(nan\)',
            id='nan-theta',
        ),
    ],
)
def test_a_malformed_reading_is_refused_naming_the_field(corrupt, match):
    msg = conv.reading_msg(_reading(), RES, DT, NH)
    corrupt(msg)
    with pytest.raises(conv.ConversionError, match=match):
        conv.reading_from_msg(msg, RES, NH)


def test_found_round_trip_and_a_nan_probability():
    msg = conv.found_msg(FOUND)
    assert (msg.target_id, msg.cell, msg.probability, msg.step, msg.agent_id) == (
        1,
        37,
        0.96875,
        4,
        2,
    )
    assert conv.found_from_msg(msg) == FOUND
    with pytest.raises(conv.ConversionError, match=r'found\.probability is not finite'):
        conv.found_from_msg(FoundTarget(probability=math.nan))


SHARE = Share(
    agent_id=2,
    step=4,
    x=3.5,
    y=1.25,
    heading_index=3,
    readings=(_reading(), _reading(seq=10, step=3)),
    found=(FOUND,),
    intent=((4.0, 1.25), (4.5, 1.75)),
    plan=(0, 1),
    digest=((1, ((1, 4), (7, 9))), (2, ((1, 11),)), (3, ((2**40, 2**40 + 3),))),
)


def test_share_round_trip():
    msg = conv.share_msg(SHARE, RES, DT, NH, 2.0, AgentState.MODE_SEARCHING)
    assert msg.state.mode == AgentState.MODE_SEARCHING and msg.state.speed == 1.0
    assert [(p.x, p.y) for p in msg.intent] == [(2.0, 0.625), (2.25, 0.875)]
    assert conv.share_from_msg(msg, RES, NH) == SHARE
    # the digest travels as one (agent, lo, hi) triple per range
    assert list(msg.digest_agent) == [1, 1, 2, 3]
    assert list(msg.digest_lo) == [1, 7, 1, 2**40] and list(msg.digest_hi)[-1] == 2**40 + 3


@pytest.mark.parametrize(
    'corrupt,match',
    [
        pytest.param(
            lambda m: setattr(m, 'plan', [0, 2]),
            r'plan turns must be -1, 0 or \+1, got \[0, 2\]',
            id='turn',
        ),
        pytest.param(
            lambda m: setattr(m.intent[0], 'x', math.nan), r'intent is not finite', id='intent'
        ),
        pytest.param(
            lambda m: setattr(m.readings[1], 'kind', 3), r'kind must be .*got 3', id='reading'
        ),
        pytest.param(
            lambda m: setattr(m.found[0], 'probability', math.inf),
            r'found\.probability is not finite',
            id='found',
        ),
        pytest.param(
            lambda m: m.digest_hi.pop(),
            r'digest arrays differ in length: 4 agents, 4 lo, 3 hi',
            id='digest',
        ),
    ],
)
def test_a_malformed_share_is_refused(corrupt, match):
    msg = conv.share_msg(SHARE, RES, DT, NH, 2.0, AgentState.MODE_SEARCHING)
    corrupt(msg)
    with pytest.raises(conv.ConversionError, match=match):
        conv.share_from_msg(msg, RES, NH)


def test_inbox_carries_the_shares_in_order():
    shares = [TeamShare(agent_id=3, step=2), TeamShare(agent_id=2, step=3)]
    msg = conv.inbox_msg(1, 4, shares, DT)
    assert (msg.agent_id, msg.step) == (1, 4) and msg.header.stamp == Time(sec=1, nanosec=0)
    assert [(m.agent_id, m.step) for m in msg.messages] == [(3, 2), (2, 3)]


DECISION = Decision(
    step=4,
    turn=-1,
    plan=(-1, 0),
    plan_positions=((3.0, 1.25), (2.5, 1.25)),
    expected_gain=0.375,
    newly_found=(FOUND,),
    share=SHARE,
    decision_time_s=0.125,
)


def test_action_round_trip_and_fields():
    msg = conv.action_msg(2, DECISION, RES, DT)
    assert list(msg.plan) == [-1, 0] and msg.expected_gain == 0.375
    assert [(p.x, p.y) for p in msg.plan_positions] == [(1.5, 0.625), (1.25, 0.625)]
    assert msg.decision_time_s == 0.125 and msg.header.stamp == Time(sec=1, nanosec=0)
    assert conv.action_from_msg(msg) == (2, 4, -1, (FOUND,))


@pytest.mark.parametrize('turn', [2, -2, 127])
def test_an_action_with_an_unknown_turn_is_refused(turn):
    with pytest.raises(conv.ConversionError, match=rf'turn must be -1, 0 or \+1, got {turn}'):
        conv.action_from_msg(AgentAction(agent_id=1, step=0, turn=turn))


def test_an_action_with_a_bad_found_target_is_refused():
    msg = AgentAction(agent_id=1, turn=0, newly_found=[FoundTarget(probability=math.nan)])
    with pytest.raises(conv.ConversionError, match='found.probability is not finite'):
        conv.action_from_msg(msg)


@pytest.mark.parametrize(
    'state,over',
    [
        pytest.param(MissionStatus.STATE_WAITING, False, id='waiting'),
        pytest.param(MissionStatus.STATE_RUNNING, False, id='running'),
        pytest.param(MissionStatus.STATE_FINISHED, True, id='finished'),
        pytest.param(MissionStatus.STATE_TIMED_OUT, True, id='timed-out'),
        pytest.param(MissionStatus.STATE_ABORTED, True, id='aborted'),
        pytest.param(MissionStatus.STATE_RETURNING, False, id='returning'),
        pytest.param(MissionStatus.STATE_RECALLED, True, id='recalled'),
    ],
)
def test_mission_over_for_every_known_state(state, over):
    assert conv.mission_over(MissionStatus(state=state)) is over


@pytest.mark.parametrize('state', [7, 255])
def test_mission_over_refuses_an_unknown_state(state):
    with pytest.raises(
        conv.ConversionError,
        match=rf'state must be WAITING \(0\), RUNNING \(1\), FINISHED \(2\), TIMED_OUT \(3\), '
        rf'ABORTED \(4\), RETURNING \(5\) or RECALLED \(6\), got {state}',
    ):
        conv.mission_over(MissionStatus(state=state))


def test_belief_round_trip_is_float32_exact():
    layers = np.random.default_rng(3).random((3, 4, 5))
    msg = conv.belief_msg(2, 6, 11, layers, ['a', 'b', 'c'], RES, DT)
    assert (msg.width, msg.height, msg.resolution, msg.version) == (5, 4, RES, 11)
    back = conv.belief_layers(msg)
    assert back.shape == (3, 4, 5) and back.dtype == np.float32
    np.testing.assert_array_equal(back, layers.astype(np.float32))
    assert back[1, 2, 3] == np.float32(layers[1, 2, 3])  # row-major (layer, row, column)


def test_occupancy_grid_scales_to_the_largest_value():
    values = np.array([[0.0, 0.25], [0.5, 2.0]])
    msg = conv.occupancy_grid(3, values, RES, DT)
    assert list(msg.data) == [0, 12, 25, 100]  # round(v / 2 * 100), half to even
    assert (msg.info.width, msg.info.height, msg.info.resolution) == (2, 2, RES)
    assert list(conv.occupancy_grid(3, np.zeros((2, 2)), RES, DT).data) == [0, 0, 0, 0]


def test_plan_path_starts_at_the_agent_and_stamps_each_pose():
    path = conv.plan_path(DECISION, 3.5, 1.25, RES, DT)
    assert [(p.pose.position.x, p.pose.position.y) for p in path.poses] == [
        (1.75, 0.625),
        (1.5, 0.625),
        (1.25, 0.625),
    ]
    assert [p.header.stamp for p in path.poses] == [
        Time(sec=1, nanosec=0),
        Time(sec=1, nanosec=250_000_000),
        Time(sec=1, nanosec=500_000_000),
    ]


# ----------------------------------------------------------------------------- simulator


def _record(state):
    return StepRecord(
        step=6,
        state=state,
        n_targets=2,
        found_true=1,
        found_false=0,
        live_agents=2,
        positives=3,
        cells_sensed=18,
        agent_ids=(1, 3),
        x_m=(1.75, 0.1),
        y_m=(0.625, 7.3),
        heading_index=(3, 0),
    )


@pytest.mark.parametrize('state', list(MissionState), ids=lambda s: s.name)
def test_status_round_trip_for_every_state(state):
    msg = simconv.status_msg(_record(state), DT)
    assert msg.state == state.value and msg.header.stamp == Time(sec=1, nanosec=500_000_000)
    back = simconv.status_from_msg(msg)
    assert back == _record(state) and back.state is state


def test_status_from_a_bag_message_needs_only_its_attributes():
    fields = simconv.status_msg(_record(MissionState.RUNNING), DT).get_fields_and_field_types()
    msg = simconv.status_msg(_record(MissionState.RUNNING), DT)
    plain = SimpleNamespace(**{k: getattr(msg, k) for k in fields})
    assert simconv.status_from_msg(plain) == _record(MissionState.RUNNING)


@pytest.mark.parametrize('state', [7, 200])
def test_status_with_an_unknown_state_is_refused_naming_the_known_ones(state):
    msg = simconv.status_msg(_record(MissionState.RUNNING), DT)
    msg.state = state
    with pytest.raises(
        conv.ConversionError,
        match=rf'state must be one of WAITING \(0\), RUNNING \(1\), FINISHED \(2\), '
        rf'TIMED_OUT \(3\), ABORTED \(4\), RETURNING \(5\), RECALLED \(6\), got {state}',
    ):
        simconv.status_from_msg(msg)


def test_targets_round_trip_at_cell_centres():
    cells = [0, 17, 255]  # (col, row) = (0, 0), (1, 1), (15, 15) on a 16-wide grid
    msg = simconv.targets_msg(cells, 16, RES)
    assert [(p.position.x, p.position.y) for p in msg.poses] == [
        (0.25, 0.25),
        (0.75, 0.75),
        (7.75, 7.75),
    ]
    assert all(p.orientation.w == 1.0 for p in msg.poses) and msg.header.frame_id == 'map'
    assert simconv.targets_from_msg(msg, 16, RES) == cells


@pytest.mark.parametrize(
    'x,y', [(math.nan, 1.0), (1.0, math.inf), (-0.1, 1.0), (8.0, 1.0)], ids=str
)
def test_a_target_off_the_grid_is_refused(x, y):
    msg = simconv.targets_msg([0], 16, RES)
    msg.poses[0].position.x, msg.poses[0].position.y = x, y
    with pytest.raises(conv.ConversionError, match=r'target position must be finite, in \[0, 8'):
        simconv.targets_from_msg(msg, 16, RES)
