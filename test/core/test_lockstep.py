"""The lockstep protocol without DDS: step assembly, start gate, barrier and watchdog.

Time is a number the tests choose (the core never reads a clock), so every timeout case is
exact: at ``t0 + timeout`` nothing has happened yet, just after it the silent agent is named.
"""

import itertools
import math

import pytest

from coopsearch_agent.core.lockstep import (
    AGENT_INPUTS,
    MAX_STEPS_AHEAD,
    Drop,
    Liveliness,
    Start,
    StartGate,
    StepAssembler,
    StepBarrier,
    StepInputs,
    Why,
)

# ----------------------------------------------------------------------------- StepAssembler


def _value(kind, step):
    return f'{kind}@{step}'  # a payload that says where it came from


def _fill(asm, step, kinds=AGENT_INPUTS):
    for kind in kinds:
        assert asm.add(kind, step, _value(kind, step)) is None


def _released(step):
    return StepInputs(step, _value('state', step), _value('reading', step), _value('inbox', step))


def test_a_step_is_released_once_all_three_inputs_are_in():
    asm = StepAssembler()
    _fill(asm, 0, ('state', 'reading'))
    assert asm.pop_complete() == [] and asm.next_step == 0 and asm.pending_steps == (0,)
    assert asm.add('inbox', 0, _value('inbox', 0)) is None
    assert asm.pop_complete() == [_released(0)]
    assert asm.next_step == 1 and asm.pending_steps == ()
    assert asm.pop_complete() == []  # released once


def test_every_arrival_order_of_two_steps_releases_them_in_step_order():
    """Oracle: after any prefix of arrivals, step 0 is out iff its three inputs are in, and
    step 1 is out iff step 0 is and its three inputs are in."""
    arrivals = [(kind, step) for step in (0, 1) for kind in AGENT_INPUTS]
    for order in itertools.permutations(arrivals):
        asm, out, seen = StepAssembler(), [], set()
        for kind, step in order:
            assert asm.add(kind, step, _value(kind, step)) is None
            seen.add((kind, step))
            out += asm.pop_complete()
            done0 = all((k, 0) in seen for k in AGENT_INPUTS)
            done1 = done0 and all((k, 1) in seen for k in AGENT_INPUTS)
            assert out == [_released(s) for s, d in ((0, done0), (1, done1)) if d], order
        assert asm.next_step == 2 and asm.pending_steps == ()


def test_a_late_input_releases_the_backlog_in_order():
    asm = StepAssembler()
    _fill(asm, 2)
    _fill(asm, 1)
    _fill(asm, 0, ('state', 'reading'))
    assert asm.pop_complete() == []  # 1 and 2 are complete but wait for 0
    assert asm.pending_steps == (0, 1, 2)
    asm.add('inbox', 0, _value('inbox', 0))
    assert asm.pop_complete() == [_released(0), _released(1), _released(2)]
    assert asm.next_step == 3


def test_a_stale_input_is_refused_by_name_and_changes_nothing():
    asm = StepAssembler()
    _fill(asm, 0)
    asm.pop_complete()
    _fill(asm, 1, ('reading',))
    drop = asm.add('state', 0, 'late')
    assert drop == Drop('state', 0, Why.STALE, expecting=1)
    assert str(drop) == 'state for step 0 is stale (expecting step 1)'
    assert asm.next_step == 1 and asm.pending_steps == (1,)
    _fill(asm, 1, ('state', 'inbox'))
    assert asm.pop_complete() == [_released(1)]  # 'late' went nowhere


def test_a_step_too_far_ahead_is_refused_and_the_edge_is_accepted():
    asm = StepAssembler(first_step=3, max_ahead=5)
    assert asm.add('inbox', 8, 'edge') is None  # 3 + 5: still buffered
    drop = asm.add('inbox', 9, 'far')
    assert drop == Drop('inbox', 9, Why.AHEAD, expecting=3)
    assert str(drop) == 'inbox for step 9 is too far ahead (expecting step 3)'
    assert asm.pending_steps == (8,)


def test_the_default_bound_is_max_steps_ahead():
    asm = StepAssembler()
    assert asm.add('state', MAX_STEPS_AHEAD, 's') is None
    assert asm.add('state', MAX_STEPS_AHEAD + 1, 's').why is Why.AHEAD


@pytest.mark.parametrize('kind', AGENT_INPUTS)
def test_a_duplicate_is_refused_and_the_first_copy_kept(kind):
    asm = StepAssembler()
    assert asm.add(kind, 0, _value(kind, 0)) is None
    drop = asm.add(kind, 0, 'second copy')
    assert drop == Drop(kind, 0, Why.DUPLICATE, expecting=0)
    assert str(drop) == f'{kind} for step 0 is a duplicate (expecting step 0)'
    _fill(asm, 0, [k for k in AGENT_INPUTS if k != kind])
    assert asm.pop_complete() == [_released(0)]


@pytest.mark.parametrize(
    'kwargs,match',
    [
        pytest.param(
            dict(kind='pose', step=0), 'kind must be one of state, reading, inbox', id='kind'
        ),
        pytest.param(
            dict(kind='state', step=-1), r'step must be an int >= 0, got -1', id='negative'
        ),
        pytest.param(
            dict(kind='state', step=1.0), r'step must be an int >= 0, got 1.0', id='float'
        ),
        pytest.param(
            dict(kind='state', step=True), r'step must be an int >= 0, got True', id='bool'
        ),
    ],
)
def test_add_validates_kind_and_step_and_leaves_the_assembler_unchanged(kwargs, match):
    asm = StepAssembler()
    _fill(asm, 0, ('state',))
    with pytest.raises(ValueError, match=match):
        asm.add(value='x', **kwargs)
    assert asm.pending_steps == (0,) and asm.next_step == 0
    _fill(asm, 0, ('reading', 'inbox'))
    assert asm.pop_complete() == [_released(0)]


@pytest.mark.parametrize(
    'kwargs,match',
    [
        pytest.param(dict(first_step=-2), 'step must be an int >= 0, got -2', id='first-step'),
        pytest.param(dict(max_ahead=0), 'max_ahead must be an int >= 1, got 0', id='max-ahead-0'),
        pytest.param(dict(max_ahead=2.5), 'max_ahead must be an int >= 1, got 2.5', id='float'),
        pytest.param(dict(floating=1), 'floating must be a bool, got 1', id='floating'),
    ],
)
def test_assembler_arguments_are_validated(kwargs, match):
    with pytest.raises(ValueError, match=match):
        StepAssembler(**kwargs)


def test_a_floating_assembler_starts_at_the_step_it_hears_far_beyond_max_ahead():
    """A restarted agent first hears the step the simulator re-sends it (here 5000, far
    beyond ``max_ahead`` of step 0); from then on the assembly is in order as usual."""
    asm = StepAssembler(max_ahead=10, floating=True)
    _fill(asm, 5000, ('state', 'reading'))
    assert asm.pop_complete() == [] and asm.floating
    _fill(asm, 5000, ('inbox',))
    assert asm.pop_complete() == [_released(5000)]
    assert not asm.floating and asm.next_step == 5001 and asm.pending_steps == ()
    assert asm.add('state', 5000, 'again').why is Why.STALE
    assert asm.add('state', 5012, 'far').why is Why.AHEAD  # max_ahead is back
    _fill(asm, 5002)
    assert asm.pop_complete() == []  # 5001 first
    _fill(asm, 5001)
    assert asm.pop_complete() == [_released(5001), _released(5002)]


def test_a_floating_assembler_waits_for_the_earliest_step_and_keeps_its_floor():
    """A later step complete first does not start the assembly while an earlier one is
    buffered (a publisher may send out of order across steps); the join step is a floor."""
    asm = StepAssembler(first_step=3, floating=True)
    assert asm.add('state', 2, 'before the join step').why is Why.STALE
    _fill(asm, 4)
    _fill(asm, 3, ('reading',))
    assert asm.pop_complete() == [] and asm.floating
    _fill(asm, 3, ('state', 'inbox'))
    assert asm.pop_complete() == [_released(3), _released(4)]


def test_a_floating_assembler_buffers_at_most_max_ahead_steps():
    asm = StepAssembler(max_ahead=2, floating=True)
    _fill(asm, 7, ('state',))
    _fill(asm, 9, ('state',))
    assert asm.add('state', 8, 'a third step').why is Why.AHEAD
    assert asm.add('reading', 9, _value('reading', 9)) is None  # a step it holds: taken
    assert asm.pending_steps == (7, 9)


# ----------------------------------------------------------------------------- StartGate


def test_the_gate_opens_only_when_every_agent_is_ready_and_matched():
    gate = StartGate((1, 2, 3), start_timeout_s=10.0, now_s=0.0)
    assert gate.ready(2) is True and gate.ready(2) is False  # the second READY is no news
    assert gate.ready(1) is True
    assert gate.poll(1.0, matched=True) is Start.WAITING  # agent 3 not ready
    assert gate.ready(3) is True and gate.ready_ids == (1, 2, 3) and gate.all_ready
    assert gate.poll(2.0, matched=False) is Start.WAITING  # publishers not matched yet
    assert gate.poll(3.0, matched=True) is Start.OPEN
    assert gate.poll(100.0, matched=False) is Start.OPEN  # once open, open


def test_the_gate_times_out_strictly_after_start_timeout_s():
    gate = StartGate((1, 2), start_timeout_s=2.5, now_s=100.0)
    gate.ready(1)
    assert gate.poll(102.5, matched=True) is Start.WAITING  # exactly the timeout: not yet
    assert gate.poll(math.nextafter(102.5, math.inf), matched=True) is Start.TIMED_OUT
    gate.ready(2)
    assert gate.poll(103.0, matched=True) is Start.TIMED_OUT  # too late: stays failed
    assert gate.ready_ids == (1, 2)


def test_an_open_gate_wins_over_the_timeout_at_the_same_poll():
    gate = StartGate((1,), start_timeout_s=1.0, now_s=0.0)
    gate.ready(1)
    assert gate.poll(50.0, matched=True) is Start.OPEN


@pytest.mark.parametrize(
    'args,match',
    [
        pytest.param(((), 1.0, 0.0), 'ids must name at least one agent', id='no-agents'),
        pytest.param(((1,), 0.0, 0.0), r'start_timeout_s must be > 0, got 0.0', id='timeout-0'),
        pytest.param(((1,), math.nan, 0.0), r'start_timeout_s must be > 0, got nan', id='nan'),
        pytest.param(((1,), 1.0, math.inf), r'now_s must be finite, got inf', id='now-inf'),
    ],
)
def test_gate_arguments_are_validated(args, match):
    with pytest.raises(ValueError, match=match):
        StartGate(*args)


def test_ready_from_an_unknown_agent_is_an_error_and_changes_nothing():
    gate = StartGate((1, 2), start_timeout_s=1.0, now_s=0.0)
    with pytest.raises(ValueError, match=r'agent_id must be one of \[1, 2\], got 3'):
        gate.ready(3)
    assert gate.ready_ids == ()


# ----------------------------------------------------------------------------- StepBarrier


def _barrier(step=0, ids=(1, 2), t0=10.0, timeout=0.5):
    b = StepBarrier(timeout)
    b.begin(step, ids, now_s=t0)
    return b


def test_nothing_is_taken_before_the_start():
    b = StepBarrier(1.0)
    drop = b.add('action', 1, 0, 'a')
    assert drop == Drop('action from agent 1', 0, Why.NOT_STARTED)
    assert str(drop) == 'action from agent 1 for step 0 arrived before the start'
    assert not b.complete and b.silent(1e9) == ()


def test_the_step_is_complete_when_every_live_agent_sent_both_in_any_order():
    b = _barrier(ids=(1, 2))
    deliveries = [('share', 2), ('action', 1), ('action', 2), ('share', 1)]
    for n, (kind, i) in enumerate(deliveries):
        assert not b.complete, n
        assert b.add(kind, i, 0, f'{kind}{i}') is None
    assert b.complete
    actions, shares = b.take()
    assert list(actions.items()) == [(1, 'action1'), (2, 'action2')]  # ascending ids
    assert list(shares.items()) == [(1, 'share1'), (2, 'share2')]
    assert not b.complete  # emptied


@pytest.mark.parametrize(
    'step,why,text',
    [
        pytest.param(3, Why.STALE, 'action from agent 2 for step 3 is stale (expecting step 4)'),
        pytest.param(
            5, Why.AHEAD, 'action from agent 2 for step 5 is too far ahead (expecting step 4)'
        ),
    ],
    ids=['stale', 'ahead'],
)
def test_an_action_for_another_step_is_refused_by_name(step, why, text):
    b = _barrier(step=4)
    drop = b.add('action', 2, step, 'x')
    assert drop == Drop('action from agent 2', step, why, expecting=4) and str(drop) == text
    b.add('action', 1, 4, 'a1')
    b.add('share', 1, 4, 's1')
    b.add('share', 2, 4, 's2')
    assert not b.complete  # agent 2's action of step 4 is still missing


def test_a_duplicate_share_is_refused_and_the_first_kept():
    b = _barrier()
    assert b.add('share', 1, 0, 'first') is None
    drop = b.add('share', 1, 0, 'second')
    assert drop == Drop('share from agent 1', 0, Why.DUPLICATE, expecting=0)
    assert b.take()[1] == {1: 'first'}


def test_silent_is_empty_until_the_timeout_then_names_who_is_missing_what():
    b = _barrier(ids=(1, 2, 3), t0=10.0, timeout=0.5)
    b.add('action', 1, 0, 'a1')
    b.add('share', 1, 0, 's1')  # agent 1: both
    b.add('action', 2, 0, 'a2')  # agent 2: no share; agent 3: nothing
    assert b.silent(10.25) == ()
    assert b.silent(10.5) == ()  # exactly the timeout: not yet
    assert b.silent(math.nextafter(10.5, math.inf)) == (2, 3)
    assert b.silent(1e6) == (2, 3)


def test_the_timeout_counts_from_the_start_of_each_step():
    b = _barrier(ids=(1,), t0=10.0, timeout=0.5)
    b.add('action', 1, 0, 'a')
    b.add('share', 1, 0, 's')
    b.take()
    b.begin(1, (1,), now_s=20.0)
    assert b.silent(20.5) == ()  # 10.5 s after step 0 began, but 0.5 s into step 1
    assert b.silent(20.6) == (1,)


def test_retired_agents_no_longer_hold_the_step_and_are_refused():
    b = _barrier(ids=(1, 2, 3), t0=0.0, timeout=1.0)
    b.add('action', 1, 0, 'a1')
    b.add('share', 1, 0, 's1')
    b.add('action', 3, 0, 'a3')  # 3 sent its action but never its share
    for i in b.silent(2.0):
        b.retire(i)
    assert b.live_ids == (1,) and b.complete
    actions, shares = b.take()
    assert actions == {1: 'a1'} and shares == {1: 's1'}  # 3's action is not applied
    b.begin(1, (1,), now_s=3.0)
    drop = b.add('share', 3, 1, 's3')
    assert drop == Drop('share from agent 3', 1, Why.FAILED, expecting=1)
    assert (
        str(drop)
        == 'share from agent 3 for step 1 comes from an agent declared failed (expecting step 1)'
    )


def test_a_team_with_every_agent_retired_is_complete():
    b = _barrier(ids=(1,))
    b.retire(1)
    assert b.complete and b.take() == ({}, {})


def test_after_the_end_everything_is_refused():
    b = _barrier()
    b.end()
    drop = b.add('action', 1, 0, 'a')
    assert drop == Drop('action from agent 1', 0, Why.OVER)
    assert str(drop) == 'action from agent 1 for step 0 arrived after the end'
    assert not b.complete and b.silent(1e9) == ()


def test_an_infinite_timeout_never_declares_anyone_silent():
    b = _barrier(timeout=math.inf)
    assert b.silent(1e300) == ()


@pytest.mark.parametrize('timeout', [0.0, -1.0, math.nan], ids=['zero', 'negative', 'nan'])
def test_barrier_timeout_is_validated(timeout):
    with pytest.raises(ValueError, match=r'agent_timeout_s must be > 0, got'):
        StepBarrier(timeout)


@pytest.mark.parametrize(
    'args,match',
    [
        pytest.param(('reading', 1, 0), 'kind must be one of action, share', id='kind'),
        pytest.param(('action', 1, -1), 'step must be an int >= 0', id='step'),
        pytest.param(('action', 9, 0), r'agent_id must be one of \[1, 2\], got 9', id='agent'),
    ],
)
def test_barrier_add_is_validated_and_changes_nothing(args, match):
    b = _barrier()
    b.add('action', 1, 0, 'a1')
    with pytest.raises(ValueError, match=match):
        b.add(*args, 'x')
    assert b.take() == ({1: 'a1'}, {})


def test_begin_is_validated():
    b = StepBarrier(1.0)
    with pytest.raises(ValueError, match='now_s must be finite, got nan'):
        b.begin(0, (1,), now_s=math.nan)
    with pytest.raises(ValueError, match='step must be an int >= 0, got -1'):
        b.begin(-1, (1,), now_s=0.0)
    assert b.step is None


def test_an_agent_whose_inputs_were_held_back_waits_from_its_own_clock():
    """The sequential decision order holds agent 2's inbox until agent 1 has shared: held
    (math.inf) it is never silent; once its clock starts it has the whole timeout from then,
    while agent 1 is timed from the step's start."""
    b = StepBarrier(5.0)
    b.begin(0, (1, 2), now_s=100.0)
    b.start_clock(2, math.inf)
    assert b.silent(1e9) == (1,)  # agent 2 is held
    b.add('action', 1, 0, 0)
    b.add('share', 1, 0, None)
    b.start_clock(2, 104.0)  # agent 1 decided at 104: agent 2's inbox goes out
    assert b.silent(105.5) == ()  # 5.5 s after the step began, 1.5 s after agent 2's start
    assert b.silent(109.001) == (2,)
    b.begin(1, (1, 2), now_s=200.0)  # a new step: every clock from the step again
    assert b.silent(205.001) == (1, 2)
    with pytest.raises(ValueError, match='agent_id must be one of'):
        b.start_clock(7, 200.0)
    with pytest.raises(ValueError, match='now_s must be a number'):
        b.start_clock(1, float('nan'))


# ---- Liveliness: failed when the process is gone, never for being slow ----------------------


def test_an_agent_is_gone_only_after_its_writers_stayed_dead_past_the_grace():
    live = Liveliness(grace_s=2.0)
    live.update(1, 1, now_s=0.0)
    live.update(2, 1, now_s=0.0)
    assert live.gone((1, 2), now_s=1000.0) == ()  # alive, however long it takes to answer
    live.update(2, 0, now_s=10.0)
    assert live.gone((1, 2), now_s=12.0) == ()  # within the grace
    assert live.gone((1, 2), now_s=12.5) == (2,)
    assert live.gone((1,), now_s=12.5) == ()  # only among the ids asked for
    assert live.seen == {1, 2}


def test_a_restarted_process_within_the_grace_keeps_the_agent():
    live = Liveliness(grace_s=2.0)
    live.update(3, 1, now_s=0.0)
    live.update(3, 0, now_s=5.0)
    live.update(3, 1, now_s=6.5)  # the new process's writer is discovered
    assert live.gone((3,), now_s=100.0) == ()
    live.update(3, 0, now_s=100.0)  # a second loss counts from its own start
    assert live.gone((3,), now_s=101.0) == () and live.gone((3,), now_s=102.5) == (3,)


def test_an_agent_never_seen_alive_is_never_gone():
    live = Liveliness(grace_s=1.0)
    live.update(4, 0, now_s=0.0)  # a node that offers no liveliness: the silence rule's
    assert live.gone((4,), now_s=1e9) == () and live.seen == frozenset()


@pytest.mark.parametrize(
    'args,match',
    [((0.0,), 'grace_s must be finite and > 0'), ((math.inf,), 'grace_s must be finite')],
)
def test_a_bad_grace_is_refused(args, match):
    with pytest.raises(ValueError, match=match):
        Liveliness(*args)


@pytest.mark.parametrize(
    'count,now,match',
    [(-1, 0.0, 'alive_count must be an int >= 0'), (True, 0.0, 'alive_count must be an int'),
     (1, math.nan, 'now_s must be a number')],
)  # fmt: skip
def test_a_bad_liveliness_report_is_refused(count, now, match):
    with pytest.raises(ValueError, match=match):
        Liveliness(1.0).update(1, count, now)
