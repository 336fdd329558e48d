"""The chapter 4 control-step barrier (core/lockstep.py, CommandBarrier)."""

import pytest

from coopsearch_agent.core.lockstep import CommandBarrier, Why

DT = 100_000_000  # 0.1 s [ns]


def _barrier(now=0.0):
    b = CommandBarrier(agent_timeout_s=2.0)
    b.begin(3, 3 * DT, DT, {4: 1, 5: 3}, now_s=now)
    return b


def test_complete_when_every_agent_sent_its_count_and_values_come_in_stamp_order():
    b = _barrier()
    assert b.add(5, 3 * DT + 2 * DT // 3, 'c') is None
    assert b.add(4, 3 * DT, 'u') is None
    assert not b.complete
    assert b.add(5, 3 * DT, 'a') is None
    assert b.add(5, 3 * DT + DT // 3, 'b') is None
    assert b.complete
    assert b.take() == {4: ['u'], 5: ['a', 'b', 'c']}


@pytest.mark.parametrize(
    'agent, stamp, why',
    [
        pytest.param(4, 2 * DT, Why.STALE, id='previous-step'),
        pytest.param(4, 4 * DT, Why.AHEAD, id='next-step'),
    ],
)
def test_stamps_outside_the_step_are_refused(agent, stamp, why):
    b = _barrier()
    drop = b.add(agent, stamp, 'x')
    assert drop.why is why and drop.expecting == 3
    assert not b.complete and b.take() == {4: [], 5: []}


def test_duplicates_and_extra_messages_are_refused_keeping_the_first():
    b = _barrier()
    assert b.add(4, 3 * DT, 'first') is None
    assert b.add(4, 3 * DT, 'again').why is Why.DUPLICATE
    assert b.add(4, 3 * DT + 1, 'extra').why is Why.DUPLICATE  # only one accel per step
    assert b.take()[4] == ['first']


def test_silent_agents_after_the_timeout_and_retired_ones_are_refused():
    b = _barrier(now=10.0)
    b.add(4, 3 * DT, 'u')
    assert b.silent(12.0) == ()  # exactly at the limit: not yet
    assert b.silent(12.001) == (5,)
    b.retire(5)
    assert b.complete and b.add(5, 3 * DT, 'late').why is Why.FAILED
    b.begin(4, 4 * DT, DT, {4: 1, 5: 3}, now_s=13.0)  # a retired agent stays out
    assert b.add(4, 4 * DT, 'v') is None and b.complete


def test_before_begin_and_after_end_nothing_is_taken():
    b = CommandBarrier(1.0)
    assert b.add(4, 0, 'x').why is Why.NOT_STARTED
    b.begin(0, 0, DT, {4: 1}, now_s=0.0)
    b.end()
    assert b.add(4, 0, 'x').why is Why.OVER and not b.complete


@pytest.mark.parametrize(
    'kwargs, match',
    [
        pytest.param(dict(dt_ns=0), 'dt_ns', id='dt'),
        pytest.param(dict(expected={4: 0}), 'count', id='count'),
    ],
)
def test_begin_rejects(kwargs, match):
    args = dict(tick=0, start_ns=0, dt_ns=DT, expected={4: 1}, now_s=0.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        CommandBarrier(1.0).begin(**args)
