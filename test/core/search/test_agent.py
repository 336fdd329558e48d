"""The agent core (core/search/agent.py): the 'full' cooperation fallback."""

from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.core.search.agent import AgentCore
from coopsearch_agent.core.types import Share


def _team_mission(cooperation, n=3):
    return resolve(
        parse_mission(
            {
                'name': 'fallback',
                'seed': 5,
                'steps': 8,
                'grid': {'width': 16, 'height': 16},
                'targets': {'count': 1, 'regions': [[4, 4, 6, 6]]},
                'agents': {'count': n, 'start': [[3.0, 0.5, 2], [3.0, 0.5, 2], [12.0, 0.5, 2]]},
                'planner': {'cooperation': cooperation, 'T': 2},
            }
        )
    )


def _decision_key(d):
    return (d.step, d.turn, list(d.plan), d.expected_gain, [(x, y) for x, y in d.plan_positions])


def test_core_full_plans_as_none_while_a_teammate_is_silent():
    """'full' with agent 3 never heard from is exactly the 'none' plan, counted; with every
    teammate heard from it plans jointly."""
    both = [Share(2, 0, 3.0, 0.5, 2), Share(3, 0, 12.0, 0.5, 2)]
    alone = AgentCore(_team_mission('none'), 1).decide(1, 3.0, 1.5, 2, [], both[:1])
    full = AgentCore(_team_mission('full'), 1)
    got = full.decide(1, 3.0, 1.5, 2, [], both[:1])
    assert _decision_key(got) == _decision_key(alone)
    assert full.fallbacks == 1 and full.silent_teammates == (3,)
    joint = full.decide(2, 3.0, 1.5, 2, [], both[1:])  # agent 3's state arrives
    assert full.fallbacks == 1 and full.silent_teammates == ()
    # with agent 2 on the same pose, the joint plan is not the plan alone (the mode reaches it)
    alone2 = AgentCore(_team_mission('none'), 1).decide(2, 3.0, 1.5, 2, [], both)
    assert (joint.turn, joint.plan) != (alone2.turn, alone2.plan)
