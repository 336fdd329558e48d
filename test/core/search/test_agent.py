"""The agent core (core/search/agent.py): the team modes' fallback, and input a hostile
or broken peer sends (dropped whole, counted by a fixed reason, the plan unchanged)."""

import numpy as np
import pytest

from coopsearch_agent.core.mission.schema import MissionError, parse_mission, to_dict
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.core.search.agent import AgentCore, Rejected, decision_share
from coopsearch_agent.core.types import Found, Reading, Share


def _team_mission(cooperation, n=3, horizon=2):
    return resolve(
        parse_mission(
            {
                'name': 'fallback',
                'seed': 5,
                'steps': 8,
                'grid': {'width': 16, 'height': 16},
                'targets': {'count': 1, 'regions': [[4, 4, 6, 6]]},
                'agents': {'count': n, 'start': [[3.0, 0.5, 2], [3.0, 0.5, 2], [12.0, 0.5, 2]]},
                'planner': {'cooperation': cooperation, 'T': horizon},
            }
        )
    )


def _decision_key(d):
    return (d.step, d.turn, list(d.plan), d.expected_gain, [(x, y) for x, y in d.plan_positions])


@pytest.mark.parametrize('mode', ['full', 'joint'])
def test_core_team_modes_plan_as_none_while_a_teammate_is_silent(mode):
    """'full' and 'joint' with agent 3 never heard from are exactly the 'none' plan, counted;
    with every teammate heard from they plan as a team.  Agent 1 flies one cell behind agent 2
    on the same heading, towards the same target region, so the team's plan for agent 2 is
    not its plan alone (the mode reaches it)."""
    both = [Share(1, 0, 3.0, 0.5, 2), Share(3, 0, 12.0, 0.5, 2)]
    alone = AgentCore(_team_mission('none', horizon=4), 2).decide(1, 3.0, 1.5, 2, [], both[:1])
    team = AgentCore(_team_mission(mode, horizon=4), 2)
    got = team.decide(1, 3.0, 1.5, 2, [], both[:1])
    assert _decision_key(got) == _decision_key(alone)
    assert team.fallbacks == 1 and team.silent_teammates == (3,)
    joint = team.decide(2, 3.0, 1.5, 2, [], both[1:])  # agent 3's state arrives
    assert team.fallbacks == 1 and team.silent_teammates == ()
    alone2 = AgentCore(_team_mission('none', horizon=4), 2).decide(2, 3.0, 1.5, 2, [], both)
    assert (joint.turn, joint.plan) != (alone2.turn, alone2.plan)


# ---------------------------------------------------------------------------- hostile input
def _pair(cooperation):
    """Two agents on a 16 x 16 grid, agent 2 starting at (12, 0.5) heading 2."""
    raw = {
        'name': 'hostile',
        'seed': 5,
        'steps': 8,
        'grid': {'width': 16, 'height': 16},
        'targets': {'count': 1, 'regions': [[4, 4, 6, 6]]},
        'agents': {'count': 2, 'start': [[3.0, 0.5, 2], [12.0, 0.5, 2]]},
        'planner': {'cooperation': cooperation, 'T': 2},
    }
    return resolve(parse_mission(raw))


def _reading(agent_id, step, seq, cells, outcomes):
    return Reading(agent_id, step, seq, 12.0, 0.5, 2, np.array(cells), np.array(outcomes))


@pytest.mark.parametrize(
    'share,why',
    [
        pytest.param(Share(2, 0, 1e6, -50.0, 2), Rejected.OUTSIDE_GRID, id='outside-grid'),
        pytest.param(Share(2, 0, 16.0, 0.5, 2), Rejected.OUTSIDE_GRID, id='on-the-far-edge'),
        pytest.param(Share(2, 0, 12.0, 0.5, 8), Rejected.BAD_HEADING, id='heading-8-of-8'),
        pytest.param(Share(2, 1, 12.0, 0.5, 2), Rejected.FUTURE_STEP, id='sent-at-delivery'),
        pytest.param(Share(1, 0, 12.0, 0.5, 2), Rejected.OWN_AGENT, id='own-id'),
        pytest.param(Share(7, 0, 12.0, 0.5, 2), Rejected.UNKNOWN_AGENT, id='unknown-id'),
        pytest.param(
            Share(2, 0, 12.0, 0.5, 2, found=(Found(1, 256, 0.9, 0, 2),)),
            Rejected.BAD_FOUND,
            id='found-cell-outside-grid',
        ),
        pytest.param(
            Share(2, 0, 12.0, 0.5, 2, digest=((5, ((1, 3),)),)),
            Rejected.BAD_DIGEST,
            id='digest-of-an-unknown-agent',
        ),
        pytest.param(
            Share(2, 0, 12.0, 0.5, 2, digest=((2, ((4, 9), (1, 2))),)),
            Rejected.BAD_DIGEST,
            id='digest-out-of-order',
        ),
        pytest.param(
            Share(2, 0, 12.0, 0.5, 2, digest='garbage'),
            Rejected.BAD_DIGEST,
            id='digest-not-ranges',
        ),
    ],
)
@pytest.mark.parametrize('cooperation', ['none', 'probabilistic', 'full', 'intent'])
def test_a_share_the_planner_cannot_take_is_dropped_whole(cooperation, share, why):
    """Every agent of the team decides as if the share had not come, and counts it."""
    mission = _pair(cooperation)
    core = AgentCore(mission, 1)
    got = core.decide(1, 3.0, 1.5, 2, [], [share])
    assert dict(core.dropped) == {why: 1}
    want = AgentCore(mission, 1).decide(1, 3.0, 1.5, 2, [], [])
    assert _decision_key(got) == _decision_key(want)
    assert core.teammates == {} and core.delay_estimates == {}


def test_a_teammate_reading_with_seq_two_to_the_63_does_not_silence_the_teammate():
    mission = _pair('none')
    core, clean = AgentCore(mission, 1), AgentCore(mission, 1)
    forged = Share(2, 0, 12.0, 0.5, 2, readings=(_reading(2, 0, 2**63, [28], [1]),))
    core.decide(1, 3.0, 1.5, 2, [], [forged])
    assert dict(core.dropped) == {Rejected.IMPLAUSIBLE_SEQ: 1}
    for k, seq in ((1, 2), (2, 3)):  # the genuine readings of agent 2 go on being fused
        share = Share(2, k, 12.0, 0.5, 2, readings=(_reading(2, k, seq, [44 + k], [1]),))
        core.decide(k + 1, 3.0, 1.5, 2, [], [share])
        clean.decide(k + 1, 3.0, 1.5, 2, [], [share])
    assert core.last_seq(2) == 3 and core.applied == clean.applied == 2
    np.testing.assert_array_equal(core.maps.probabilities(), clean.maps.probabilities())


@pytest.mark.parametrize(
    'seq,step,last,why',
    [
        pytest.param(16, 0, None, None, id='first-at-the-window-edge'),
        pytest.param(17, 0, None, Rejected.IMPLAUSIBLE_SEQ, id='first-beyond-the-window'),
        pytest.param(5 + 16 * 3, 5, (5, 2), None, id='three-steps-later-at-the-edge'),
        pytest.param(5 + 16 * 3 + 1, 5, (5, 2), Rejected.IMPLAUSIBLE_SEQ, id='just-beyond'),
        pytest.param(5, 5, (5, 2), Rejected.STALE_SEQ, id='the-same-seq'),
    ],
)
def test_sequence_numbers_must_fall_in_the_window_after_the_last(seq, step, last, why):
    """Within MAX_READINGS_PER_STEP (16) per step since the sender's last reading."""
    core = AgentCore(_pair('none'), 1)
    if last is not None:  # the sender's reading of seq last[0] at step last[1] was fused
        seq0, step0 = last
        assert core.apply_reading(_reading(2, step0, seq0, [27], [0]))
    assert core.check_reading(_reading(2, step, seq, [28], [1])) is why


def test_a_reading_of_a_later_step_than_the_one_decided_is_not_fused():
    core = AgentCore(_pair('none'), 1)
    later = Reading(1, 5, 1, 3.0, 1.5, 2, np.array([28]), np.array([1]))  # its own, of step 5
    core.decide(1, 3.0, 1.5, 2, [later], [])
    assert dict(core.dropped) == {Rejected.FUTURE_STEP: 1} and core.applied == 0


def test_a_share_with_a_reading_of_a_later_step_than_its_own_is_refused_whole():
    """No sender takes a reading after the step it shares: such a share is not a teammate's,
    and refused whole it cannot take the place of the genuine one."""
    core = AgentCore(_pair('none'), 1)
    share = Share(2, 0, 12.0, 0.5, 2, readings=(_reading(2, 5, 1, [28], [1]),))
    assert core.check_share(share, 1) is Rejected.BAD_READING
    core.decide(1, 3.0, 1.5, 2, [], [share])
    assert dict(core.dropped) == {Rejected.BAD_READING: 1} and core.applied == 0


# --------------------------------------------------------------------------- decision order
def _sequential(cooperation='geometric', n=3):
    raw = {
        'name': 'sequential',
        'seed': 5,
        'steps': 8,
        'grid': {'width': 16, 'height': 16},
        'targets': {'count': 1, 'regions': [[4, 4, 6, 6]]},
        'agents': {'count': n, 'start': [[3.0, 0.5, 2]] * n},
        'planner': {'cooperation': cooperation, 'T': 3, 'decision_order': 'sequential'},
    }
    return resolve(parse_mission(raw))


def test_sequential_takes_a_predecessors_decision_of_this_step():
    """Agent 2 deciding at step 1 takes agent 1's decision of step 1 (its pose, turn and plan):
    its discount then sits on agent 1's next cells, so two agents in one state part ways."""
    mission = _sequential()
    first = AgentCore(mission, 1).decide(1, 3.0, 0.5, 2, [], [])
    told = decision_share(first.share)
    assert told.readings == () and told.found == () and told.plan == first.share.plan
    second = AgentCore(mission, 2)
    got = second.decide(1, 3.0, 0.5, 2, [], [told])
    assert dict(second.dropped) == {} and second.teammates[1] is told
    assert second.delay_estimates == {}  # a decision of this step says nothing of the delay
    alone = AgentCore(mission, 2).decide(1, 3.0, 0.5, 2, [], [])
    assert alone.plan == first.plan  # identical agents, identical plans ...
    assert got.plan != first.plan  # ... unless the second hears the first's decision


@pytest.mark.parametrize(
    'receiver,sender,strip,order',
    [
        pytest.param(1, 2, True, 'sequential', id='from-a-successor'),
        pytest.param(2, 1, False, 'sequential', id='with-readings'),
        pytest.param(2, 1, True, 'simultaneous', id='simultaneous-order'),
    ],
)
def test_a_share_of_this_step_is_refused_unless_a_predecessors_decision(
    receiver, sender, strip, order
):
    mission = _sequential()
    if order == 'simultaneous':
        mission = resolve(
            parse_mission(
                {
                    **to_dict(mission),
                    'planner': {**to_dict(mission)['planner'], 'decision_order': order},
                }
            )
        )
    other = AgentCore(mission, sender).decide(
        1, 3.0, 0.5, 2, [_reading(sender, 1, 1, [3], [0])], []
    )
    share = decision_share(other.share) if strip else other.share
    core = AgentCore(mission, receiver)
    core.decide(1, 3.0, 0.5, 2, [], [share])
    assert dict(core.dropped) == {Rejected.FUTURE_STEP: 1} and core.teammates == {}


@pytest.mark.parametrize('cooperation', ['full', 'joint'])
def test_team_plans_refuse_the_sequential_order(cooperation):
    with pytest.raises(
        MissionError, match="planner.decision_order: .* needs decision_order = 'simultaneous'"
    ):
        _sequential(cooperation)
