"""planner.decision_order: sequential in the in-process runner (the launch is compared with
it in test/system/test_launch_and_run.py): agents decide in id order, each hearing its
predecessors' decisions of the step through the channel."""

import pytest

from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_tools.runner import run_mission

RAW = {
    'name': 'order',
    'seed': 3,
    'steps': 12,
    'grid': {'width': 24, 'height': 24},
    'targets': {'count': 2, 'region_size': 8},
    'agents': {'count': 3, 'speed': 2.0, 'start': [[12.0, 0.5, 4]] * 3},
    'sensor': {'gamma': 0.9, 'epsilon': 0.05, 'footprint': 2},
}


def _apart(result, steps=10):
    """How many distinct poses the team has at each of the first ``steps`` steps."""
    return [
        len({(round(x, 9), round(y, 9)) for x, y in zip(r.x_m, r.y_m)})
        for r in result.records[:steps]
    ]


@pytest.mark.parametrize('cooperation', ['intent', 'geometric', 'probabilistic'])
def test_three_agents_in_one_pose_part_only_in_sequence(cooperation):
    """Simultaneous: identical agents take identical decisions and stay stacked (their
    discounts are symmetric).  Sequential: agent 2 hears agent 1's decision of the step, agent
    3 both; shared plans part the three for good from step 2, the geometric and probabilistic
    estimates (the teammate's next pose, not its plan) only now and then."""
    modes = {
        order: run_mission(
            parse_mission(
                {**RAW, 'planner': {'T': 3, 'cooperation': cooperation, 'decision_order': order}}
            )
        )
        for order in ('simultaneous', 'sequential')
    }
    assert _apart(modes['simultaneous']) == [1] * 10
    apart = _apart(modes['sequential'])
    if cooperation == 'intent':
        assert apart == [1, 2] + [3] * 8
    else:
        assert max(apart) >= 2


def test_a_successor_holds_its_predecessors_decisions_of_the_step():
    """Lossless: after deciding step k, agent 3 holds agents 1 and 2 at step k (their
    decisions), agent 2 holds agent 1 at k and agent 3 at k - 1 (its regular share), agent 1
    holds both at k - 1."""
    held = []
    result = run_mission(
        parse_mission(
            {**RAW, 'planner': {'T': 3, 'cooperation': 'intent', 'decision_order': 'sequential'}}
        ),
        observer=lambda sim, agents: held.append(
            (sim.step, {i: {j: s.step for j, s in a.teammates.items()} for i, a in agents.items()})
        ),
    )
    assert result.records[-1].step >= 4
    for step, h in held[2:5]:
        k = step - 1  # the step just decided
        assert h[3] == {1: k, 2: k}
        assert h[2] == {1: k, 3: k - 1}
        assert h[1] == {2: k - 1, 3: k - 1}


def test_relays_are_lost_as_the_channel_draws():
    """With comms.drop the same-step relays draw losses from the channel's stream: the
    channel counts one send per (relay, receiver) more than a simultaneous run's, and some of
    them are lost."""
    seq = run_mission(
        parse_mission(
            {
                **RAW,
                'steps': 10,
                'planner': {'T': 3, 'cooperation': 'intent', 'decision_order': 'sequential'},
                'comms': {'drop': 0.3},
            }
        ),
        observer=lambda sim, agents: setattr(_relays, 'channel', sim.channel),
    )
    steps = seq.records[-1].step
    regular = steps * 3 * 2  # every agent's share to both teammates, every step
    relays = steps * (2 + 1)  # agent 1 -> 2, 3; agent 2 -> 3
    assert _relays.channel.sent == regular + relays
    assert 0 < _relays.channel.dropped < _relays.channel.sent


class _relays:
    channel = None
