"""The agent core against a teammate's plan no planner makes: refused whole (share_problem,
which the simulator applies before it relays a share too), and every plan a planner of the
mission does make, forced moves at the walls included, still taken."""

import numpy as np
import pytest

from coopsearch_agent.core.belief.base import KNOWN_NUMBER
from coopsearch_agent.core.belief.scenario import Belief
from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.core.search.agent import AgentCore, Rejected, action_problem, share_problem
from coopsearch_agent.core.types import Found, Reading, Share
from coopsearch_tools.runner import advance_all, decide_all, start_mission


def _pair(cooperation, T=2, **agents):
    """Two agents on a 16 x 16 grid (speed 3 cells a step), agent 2 at (12, 0.5) heading 2."""
    raw = {
        'name': 'hostile-plan',
        'seed': 5,
        'steps': 8,
        'grid': {'width': 16, 'height': 16},
        'targets': {'count': 1, 'regions': [[4, 4, 6, 6]]},
        'agents': {'count': 2, 'start': [[3.0, 0.5, 2], [12.0, 0.5, 2]], **agents},
        'planner': {'cooperation': cooperation, 'T': T},
    }
    return resolve(parse_mission(raw))


def _key(d):
    return (d.turn, d.plan, d.plan_positions, d.expected_gain)


#: 12 + 3 = 15 and 0.5 + 3 = 3.5: one step of 3 cells each
ONE_STEP = ((12.0, 3.5), (12.0, 6.5))


@pytest.mark.parametrize(
    'intent,plan',
    [
        pytest.param(((1e9, -1e9), (1e9, -1e9 + 3.0)), (0, 0), id='1e9-cells-away'),
        pytest.param(((12.0, 3.5), (12.0, 9.5)), (0, 0), id='a-second-step-of-6-cells'),
        pytest.param(((12.0, 3.5 + 1e-5),), (0,), id='just-beyond-one-step'),
        pytest.param(((12.0, 3.5),) * 11, (0,) * 11, id='11-positions'),
        pytest.param(ONE_STEP, (0,) * 11, id='11-turns'),
    ],
)
@pytest.mark.parametrize('cooperation', ['none', 'geometric', 'intent', 'full'])
def test_a_plan_no_planner_makes_is_refused_and_the_decision_unchanged(cooperation, intent, plan):
    """With 'intent' the first one asked for 7.45 GiB (the segment to 1e9 swept cell by cell):
    a MemoryError, or the agent killed."""
    mission = _pair(cooperation)
    share = Share(2, 0, 12.0, 0.5, 2, intent=intent, plan=plan)
    assert share_problem(mission, share, 1) is Rejected.BAD_PLAN
    core = AgentCore(mission, 1)
    got = core.decide(1, 3.0, 1.5, 2, [], [share])
    assert dict(core.dropped) == {Rejected.BAD_PLAN: 1} and core.teammates == {}
    assert _key(got) == _key(AgentCore(mission, 1).decide(1, 3.0, 1.5, 2, [], []))


@pytest.mark.parametrize(
    'intent,plan',
    [
        pytest.param(ONE_STEP, (0, 0), id='two-steps-of-3-cells'),
        pytest.param(((12.0, 3.5 + 1e-7),), (0,), id='one-step-within-the-rounding-slack'),
        pytest.param((), (), id='no-plan-shared'),
        pytest.param(((12.0, 3.5),) * 10, (0,) * 10, id='the-longest-horizon'),
    ],
)
def test_a_plan_one_step_at_a_time_is_taken(intent, plan):
    share = Share(2, 0, 12.0, 0.5, 2, intent=intent, plan=plan)
    assert share_problem(_pair('intent'), share, 1) is None


@pytest.mark.parametrize('cooperation', ['geometric', 'intent', 'full'])
def test_every_share_of_a_mission_at_the_walls_passes_its_teammates_checks(cooperation):
    """Agents start in the corners heading into the walls at speed 3.5 on a 16 x 16 grid, so
    their plans hold forced moves off the grid (clipped when used); the team of each mode runs
    to its end and no share is refused (the same check as the simulator's relay)."""
    mission = _pair(cooperation, T=3, start=[[0.2, 0.2, 5], [15.9, 15.9, 1]], speed=3.5, count=2)
    sim, agents = start_mission(mission)
    shared, off_grid = 0, 0
    while not sim.done:
        decisions = decide_all(sim, agents)
        for d in decisions.values():
            assert share_problem(sim.mission, d.share, d.step + 1) is None, d.share
            xy = np.asarray(d.share.intent).reshape(-1, 2)
            off_grid += int(np.any((xy < 0) | (xy >= 16)))
            shared += 1
        advance_all(sim, decisions)
    assert shared >= 8 and off_grid >= 1  # the walls were met
    assert all(Rejected.BAD_PLAN not in core.dropped for core in agents.values())


# ---------------------------------------------------------------- readings and declarations
# A share or an action is refused whole for what it carries: accepted, a forged one would take
# the place of the genuine one of its step (its receivers, or the simulator, take the first).


def _reading(**kw):
    args = dict(agent_id=2, step=0, seq=1, x=12.0, y=0.5, heading_index=2, cells=np.array([0, 1]))
    args.update(kw)
    return Reading(outcomes=np.zeros(len(args['cells']), np.int64), **args)


@pytest.mark.parametrize(
    'reading,why',
    [
        pytest.param(_reading(cells=np.array([256])), Rejected.BAD_READING, id='cell-off-grid'),
        pytest.param(_reading(agent_id=3), Rejected.BAD_READING, id='unknown-agent'),
        pytest.param(_reading(step=1), Rejected.BAD_READING, id='after-the-share'),
        pytest.param(_reading(x=np.nan), Rejected.BAD_READING, id='nan-pose'),
        pytest.param(_reading(seq=0), Rejected.IMPLAUSIBLE_SEQ, id='seq-0'),
        pytest.param(_reading(seq=2**63), Rejected.IMPLAUSIBLE_SEQ, id='seq-2-to-the-63'),
        # MAX_READINGS_PER_STEP = 16 a step, from step 0: 16 is the last plausible at step 0
        pytest.param(_reading(seq=17), Rejected.IMPLAUSIBLE_SEQ, id='seq-17-at-step-0'),
    ],
)
def test_a_share_with_a_reading_no_agent_took_is_refused_whole(reading, why):
    mission = _pair('geometric')
    belief = Belief(mission)
    good = Share(2, 0, 12.0, 0.5, 2, readings=(_reading(seq=16),))
    assert share_problem(mission, good, 1, belief) is None
    bad = Share(2, 0, 12.0, 0.5, 2, readings=(_reading(seq=16), reading))
    assert share_problem(mission, bad, 1, belief) is why
    core = AgentCore(mission, 1)
    assert core.check_share(bad, 1) is why  # the agent applies it with its own maps


def _found(**kw):
    args = dict(target_id=1, cell=5, probability=0.95, step=3, agent_id=2)
    args.update(kw)
    return Found(**args)


@pytest.mark.parametrize(
    'found',
    [
        pytest.param(_found(target_id=0), id='target-0-when-their-number-is-known'),
        pytest.param(_found(target_id=2), id='a-target-the-mission-has-not'),
        pytest.param(_found(cell=256), id='cell-off-grid'),
        pytest.param(_found(probability=1.5), id='probability-above-1'),
    ],
)
def test_a_declaration_the_mission_cannot_have_is_refused(found):
    mission = _pair('geometric')  # scenario 7: one target, its number known
    share = Share(2, 3, 12.0, 0.5, 2, found=(_found(), found))
    assert share_problem(mission, share, 4) is Rejected.BAD_FOUND
    assert action_problem(mission, 2, 3, (_found(), found)) is Rejected.BAD_FOUND
    assert share_problem(mission, Share(2, 3, 12.0, 0.5, 2, found=(_found(),)), 4) is None
    assert action_problem(mission, 2, 3, (_found(),)) is None


def test_an_action_declares_for_its_own_agent_and_step_only():
    mission = _pair('geometric')
    assert action_problem(mission, 2, 3, (_found(agent_id=1),)) is Rejected.BAD_FOUND
    assert action_problem(mission, 2, 3, (_found(step=2),)) is Rejected.BAD_FOUND
    assert action_problem(mission, 2, 3, ()) is None


def test_target_0_is_the_declaration_when_their_number_is_unknown():
    raw = {
        'name': 'unknown-number',
        'seed': 5,
        'steps': 8,
        'grid': {'width': 16, 'height': 16},
        'targets': {'count': 1, 'regions': [[4, 4, 6, 6]]},
        'agents': {'count': 2, 'start': [[3.0, 0.5, 2], [12.0, 0.5, 2]]},
        'belief': {'scenario': 2},
    }
    mission = resolve(parse_mission(raw))
    assert mission.belief.scenario not in KNOWN_NUMBER
    assert action_problem(mission, 2, 3, (_found(target_id=0),)) is None
    assert action_problem(mission, 2, 3, (_found(target_id=1),)) is Rejected.BAD_FOUND
