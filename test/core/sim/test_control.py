"""Mission control's decisions (core/control.py): which request is taken in which state, the
messages, and the clock that stands still while paused."""

import math

import pytest

from coopsearch_sim.core.control import SERVICES, MissionControl, Reply, Request
from coopsearch_sim.core.world import MissionState

RUNNING, RETURNING = MissionState.RUNNING, MissionState.RETURNING


def test_every_request_is_a_service_under_mission():
    assert {r.value: name for r, name in SERVICES.items()} == {
        'pause': '/mission/pause',
        'resume': '/mission/resume',
        'abort': '/mission/abort',
        'recall': '/mission/recall',
    }


def paused_control() -> MissionControl:
    c = MissionControl(now_s=0.0)
    assert c.request(Request.PAUSE, 1.0, True, RUNNING, 4) == Reply(True, 'paused at step 4')
    return c


@pytest.mark.parametrize(
    'paused,state,request_,reply',
    [
        pytest.param(False, RUNNING, Request.RESUME, (False, 'not paused (running at step 4)'),
                     id='resume-running'),
        pytest.param(True, RUNNING, Request.PAUSE, (False, 'already paused at step 4'),
                     id='pause-paused'),
        pytest.param(True, RUNNING, Request.RESUME, (True, 'resumed at step 4 after 2.5 s paused'),
                     id='resume-paused'),
        pytest.param(False, RUNNING, Request.ABORT,
                     (True, 'aborted at step 4: the agents stay where they are'),
                     id='abort-running'),
        pytest.param(True, RUNNING, Request.ABORT,
                     (True, 'aborted at step 4: the agents stay where they are'),
                     id='abort-paused'),
        pytest.param(False, RUNNING, Request.RECALL,
                     (True, 'recalled at step 4: the agents fly back to their starts'),
                     id='recall-running'),
        pytest.param(True, RUNNING, Request.RECALL,
                     (True, 'recalled at step 4: the agents fly back to their starts'),
                     id='recall-paused'),
        pytest.param(False, RETURNING, Request.RECALL,
                     (False, 'already returning to base (step 4)'), id='recall-returning'),
        pytest.param(False, RETURNING, Request.PAUSE,
                     (False, 'the team is returning to base (step 4): only abort stops it'),
                     id='pause-returning'),
        pytest.param(False, RETURNING, Request.RESUME,
                     (False, 'not paused (returning to base at step 4)'), id='resume-returning'),
        pytest.param(False, RETURNING, Request.ABORT,
                     (True, 'aborted at step 4: the agents stay where they are'),
                     id='abort-returning'),
    ],
)  # fmt: skip
def test_requests_by_state(paused, state, request_, reply):
    c = paused_control() if paused else MissionControl(now_s=0.0)
    got = c.request(request_, 3.5, True, state, 4)
    assert (got.success, got.message) == reply
    # a taken request other than pause ends any pause; a refused one changes nothing
    want_paused = paused if not got.success else request_ is Request.PAUSE
    assert c.paused is want_paused


@pytest.mark.parametrize('state', [s for s in MissionState if s.final], ids=lambda s: s.name)
@pytest.mark.parametrize('request_', list(Request), ids=lambda r: r.value)
def test_every_request_is_refused_after_the_end(state, request_):
    c = MissionControl(now_s=0.0)
    assert c.request(request_, 1.0, True, state, 17) == Reply(
        False, f'the mission is over ({state.name} at step 17)'
    )
    assert not c.paused


@pytest.mark.parametrize('request_', list(Request), ids=lambda r: r.value)
def test_every_request_is_refused_before_the_start(request_):
    c = MissionControl(now_s=0.0)
    got = c.request(request_, 1.0, False, RUNNING, 0)
    assert got == Reply(False, 'the mission has not started (the team is still coming up)')
    assert not c.paused


def test_the_mission_clock_stands_still_while_paused():
    c = MissionControl(now_s=100.0)
    assert c.mission_time(103.0) == 103.0
    c.request(Request.PAUSE, 103.0, True, RUNNING, 2)
    assert c.mission_time(103.0) == c.mission_time(150.0) == 103.0
    c.request(Request.RESUME, 200.0, True, RUNNING, 2)  # 97 s paused
    assert c.mission_time(200.0) == 103.0 and c.mission_time(201.5) == 104.5
    c.request(Request.PAUSE, 202.0, True, RUNNING, 2)
    c.request(Request.ABORT, 210.0, True, RUNNING, 2)  # an abort ends the pause: 8 s more
    assert c.mission_time(210.0) == 105.0 and c.paused_total_s == 105.0 and c.pauses == 2


def test_a_refused_request_leaves_the_clock_alone():
    c = paused_control()  # paused at 1.0
    c.request(Request.PAUSE, 5.0, True, RUNNING, 4)
    assert c.paused_at_s == 1.0 and c.pauses == 1 and c.mission_time(9.0) == 1.0


@pytest.mark.parametrize(
    'now', [math.nan, math.inf, '3', None, True], ids=['nan', 'inf', 'text', 'none', 'bool']
)
def test_a_bad_time_is_refused_naming_now_s(now):
    with pytest.raises(ValueError, match=r'now_s must be a finite number \[s\]'):
        MissionControl(now_s=now)
    c = MissionControl(now_s=0.0)
    with pytest.raises(ValueError, match='now_s must be a finite number'):
        c.request(Request.PAUSE, now, True, RUNNING, 0)
    with pytest.raises(ValueError, match='now_s must be a finite number'):
        c.mission_time(now)
    assert not c.paused


def test_an_unknown_request_is_refused():
    with pytest.raises(ValueError, match="'land' is not a valid Request"):
        MissionControl(now_s=0.0).request('land', 1.0, True, RUNNING, 0)


def test_a_mission_that_cannot_be_recalled_refuses_the_recall_and_nothing_else():
    c = MissionControl(now_s=0.0, recall_refusal='no way home here')
    assert c.request(Request.PAUSE, 1.0, True, RUNNING, 3) == Reply(True, 'paused at step 3')
    assert c.request(Request.RECALL, 2.0, True, RUNNING, 3) == Reply(
        False, 'this mission cannot be recalled: no way home here'
    )
    assert c.paused  # the refused recall did not end the pause
    assert c.request(Request.ABORT, 3.0, True, RUNNING, 3).success
    # before the start and after the end, the usual replies
    assert c.request(Request.RECALL, 4.0, False, RUNNING, 0).message.startswith('the mission has')
    assert c.request(Request.RECALL, 4.0, True, MissionState.ABORTED, 3).message.startswith(
        'the mission is over'
    )


@pytest.mark.parametrize('reason', ['', '  ', 3], ids=['empty', 'blank', 'not-text'])
def test_a_bad_recall_refusal_is_refused_naming_it(reason):
    with pytest.raises(ValueError, match='recall_refusal must be None or a non-empty reason'):
        MissionControl(now_s=0.0, recall_refusal=reason)
