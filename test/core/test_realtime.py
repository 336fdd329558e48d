"""Realtime mode's cores: an agent decides its newest complete step, the simulator flies a late
action's plan (core/realtime.py)."""

import pytest

from coopsearch_agent.core.lockstep import StepAssembler, StepInputs
from coopsearch_agent.core.realtime import HeldActions, newest


def _complete(assembler, steps):
    for k in steps:
        assembler.add('state', k, (k, 0, 0))
        assembler.add('reading', k, f'reading {k}')
        assembler.add('inbox', k, (f'share {k}a', f'share {k}b'))
    return assembler.pop_complete()


def test_the_newest_step_is_decided_with_every_reading_and_share_of_the_backlog():
    ready = _complete(StepAssembler(first_step=3), [3, 4, 5])
    b = newest(ready)
    assert (b.step, b.state, b.skipped) == (5, (5, 0, 0), 2)
    assert b.readings == ('reading 3', 'reading 4', 'reading 5')
    assert b.inbox == ('share 3a', 'share 3b', 'share 4a', 'share 4b', 'share 5a', 'share 5b')


def test_one_complete_step_is_decided_as_it_is():
    (only,) = _complete(StepAssembler(), [0])
    b = newest([only])
    assert (b.step, b.state, b.readings, b.inbox, b.skipped) == (
        0,
        (0, 0, 0),
        ('reading 0',),
        ('share 0a', 'share 0b'),
        0,
    )


@pytest.mark.parametrize(
    'steps,match',
    [([], 'at least one complete step'), ([2, 1], 'ascending'), ([1, 1], 'without repeats')],
)
def test_a_backlog_out_of_order_is_refused(steps, match):
    ready = [StepInputs(k, (k, 0, 0), None, ()) for k in steps]
    with pytest.raises(ValueError, match=match):
        newest(ready)


def test_a_late_action_is_flown_along_its_plan_then_straight():
    held = HeldActions()
    assert held.take(1, 5) == (None, ())  # nothing held
    assert held.hold(1, 3, (1, -1, 0, 1), ('found',))
    # at step 4 the plan made at 3 has its second turn; the found target is declared once
    assert held.take(1, 4) == (-1, ('found',))
    assert held.take(1, 5) == (0, ())
    assert held.take(1, 6) == (1, ())
    assert held.take(1, 7) == (None, ())  # the plan ran out: straight (the caller's default)
    assert held.applied == {1: 3}


def test_only_a_newer_late_action_replaces_the_held_one():
    held = HeldActions()
    assert held.hold(2, 6, (1, 1), ())
    assert not held.hold(2, 6, (-1, -1), ())
    assert not held.hold(2, 5, (-1, -1), ())
    assert held.take(2, 7) == (1, ())
    assert held.hold(2, 7, (-1,), ())
    assert held.take(2, 7) == (-1, ())


def test_an_answer_in_time_supersedes_what_is_held_and_what_comes_later_for_older_steps():
    held = HeldActions()
    held.hold(1, 2, (1, 1, 1), ())
    held.on_time(1, 4)
    assert held.take(1, 5) == (None, ())
    assert not held.hold(1, 3, (1, 1, 1), ())  # late, and older than the step answered
    assert held.hold(1, 5, (-1, 0), ())


@pytest.mark.parametrize(
    'step,plan,match',
    [(-1, (0,), 'step must be an int >= 0'), (True, (0,), 'step must be an int'),
     (1, (0, 2), 'plan must hold turns -1, 0 or \\+1')],
)  # fmt: skip
def test_a_bad_late_action_is_refused(step, plan, match):
    with pytest.raises(ValueError, match=match):
        HeldActions().hold(1, step, plan, ())
