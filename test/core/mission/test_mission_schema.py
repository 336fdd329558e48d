"""Mission files: every validation branch names the key and the allowed range."""

import pytest

from coopsearch_agent.core.mission.schema import MissionError, parse_mission, to_dict
from coopsearch_agent.core.mission.world import resolve


@pytest.mark.parametrize(
    'raw,match',
    [
        pytest.param(
            {'bogus': 1}, r"bogus: unknown key; allowed keys are \[", id='unknown-top-key'
        ),
        pytest.param(
            {'sensor': {'gama': 0.9}}, r'sensor\.gama: unknown key', id='unknown-section-key'
        ),
        pytest.param(
            {'sensor': {'gamma': 0.3}}, r'sensor\.gamma: must be in \[0\.5, 1\]', id='gamma-low'
        ),
        pytest.param(
            {'sensor': {'gamma': 1.2}}, r'sensor\.gamma: must be in \[0\.5, 1\]', id='gamma-high'
        ),
        pytest.param(
            {'sensor': {'epsilon': 0.7}},
            r'sensor\.epsilon: must be in \[0, 0\.5\]',
            id='epsilon-high',
        ),
        pytest.param(
            {'sensor': {'epsilon': -0.1}},
            r'sensor\.epsilon: must be in \[0, 0\.5\]',
            id='epsilon-low',
        ),
        pytest.param(
            {'sensor': {'gamma': 'high'}}, r'sensor\.gamma: expected a number', id='gamma-type'
        ),
        pytest.param(
            {'sensor': {'gamma': float('nan')}},
            r'sensor\.gamma: expected a finite number',
            id='gamma-nan',
        ),
        pytest.param({'grid': {'width': 0}}, r'grid\.width: must be in \[1, ', id='width-zero'),
        pytest.param(
            {'grid': {'height': -3}}, r'grid\.height: must be in \[1, ', id='height-negative'
        ),
        pytest.param(
            {'grid': {'width': 2.5}}, r'grid\.width: expected an integer', id='width-float'
        ),
        pytest.param({'grid': 5}, r'grid: expected a mapping', id='section-type'),
        pytest.param({'steps': 0}, r'steps: must be in \[1, ', id='steps'),
        pytest.param({'seed': -1}, r'seed: must be in \[0, ', id='seed'),
        pytest.param(
            {'targets': {'count': 2, 'regions': [[0, 0, 5, 5]]}},
            r'targets\.regions: 1 regions given',
            id='regions-count',
        ),
        pytest.param(
            {'targets': {'count': 1, 'regions': [[38, 0, 5, 5]]}},
            r'targets\.regions\[0\]: region \[38, 0, 5, 5\] must lie inside the 40x40 grid',
            id='region-outside',
        ),
        pytest.param(
            {'targets': {'count': 1, 'regions': [[0, 0, 5]]}},
            r'targets\.regions\[0\]: expected a list of 4',
            id='region-shape',
        ),
        pytest.param(
            {'targets': {'count': 1, 'regions': [[0, 0, 5, 5]], 'positions': [[7, 7]]}},
            r'targets\.positions\[0\]: \[7, 7\] lies outside its region',
            id='position-outside',
        ),
        pytest.param(
            {'targets': {'region_size': 50}},
            r'targets\.region_size: must be in \[1, 40\]',
            id='region-size',
        ),
        pytest.param(
            {'targets': {'prior_mass': 0}},
            r'targets\.prior_mass: must be in \(0, 1\]',
            id='prior-mass',
        ),
        pytest.param(
            {'agents': {'phi_deg': 30}},
            r'agents\.phi_deg: must be a positive multiple of 360 / agents',
            id='phi',
        ),
        pytest.param(
            {'agents': {'count': 2, 'start': [[1, 1, 0]]}},
            r'agents\.start: 1 start poses',
            id='start-count',
        ),
        pytest.param(
            {'agents': {'count': 1, 'start': [[41, 1, 0]]}},
            r'agents\.start\[0\]: position \[41, 1\]',
            id='start-outside',
        ),
        pytest.param(
            {'agents': {'count': 1, 'start': [[1, 1, 9]]}},
            r'agents\.start\[0\]: heading index must be',
            id='start-heading',
        ),
        pytest.param(
            {'agents': {'speed': 0}}, r'agents\.speed: must be in \(0, inf\)', id='speed'
        ),
        pytest.param(
            {'planner': {'kind': 'astar'}},
            r"planner\.kind: must be one of \['greedy', 'dp'\]",
            id='kind',
        ),
        pytest.param(
            {'planner': {'lam': 0.5}}, r'planner\.lam: unknown key', id='lambda-python-name'
        ),
        pytest.param({'planner': {'T': 0}}, r'planner\.T: must be in \[1, 10\]', id='horizon'),
        pytest.param({'comms': {'drop': 1.0}}, r'comms\.drop: must be in \[0, 1\)', id='drop'),
        pytest.param({'comms': {'delay': -1}}, r'comms\.delay: must be in \[0, ', id='delay'),
        pytest.param({'timing': {'mode': 'fast'}}, r"timing\.mode: must be one of", id='mode'),
        pytest.param(
            {'targets': {'virtual': 'yes'}}, r'targets\.virtual: expected true or false', id='bool'
        ),
        pytest.param(
            {'sensor': {'gamma': 1.0, 'epsilon': 0.0}}, r'perfect sensor', id='perfect-sensor'
        ),
        pytest.param([1, 2], r'expected a mapping at the top level', id='top-type'),
    ],
)
def test_invalid_missions_are_named(raw, match):
    with pytest.raises(MissionError, match=match):
        parse_mission(raw)


def test_defaults_and_thesis_names():
    m = parse_mission(
        {'planner': {'lambda': 0.9, 'T': 4, 'K': 0.25}, 'sensor': {'gamma': 0.9, 'epsilon': 0.05}}
    )
    assert (m.planner.lam, m.planner.T, m.planner.K) == (0.9, 4, 0.25)
    assert m.turn_steps == 1 and m.n_maps == 4


def test_resolve_is_deterministic_and_round_trips():
    m = parse_mission({'seed': 11})
    a, b = resolve(m), resolve(m)
    assert a == b
    assert len(a.targets.regions) == 3 and len(a.agents.start) == 3
    assert parse_mission(to_dict(a)) == a
    assert resolve(parse_mission({'seed': 12})).targets.regions != a.targets.regions
