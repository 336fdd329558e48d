"""Mission files: every validation branch names the key and the allowed range."""

import pytest
import yaml

from coopsearch_agent.core.mission.schema import MissionError, parse_mission, replace, to_dict
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.core.region import Region
from coopsearch_agent.mission_io import load_mission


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


@pytest.mark.parametrize(
    'phi_deg,n_headings,turn_steps',
    [
        pytest.param(45.0, 8, 1, id='45-of-8'),
        pytest.param(90.0, 8, 2, id='90-of-8'),
        pytest.param(22.5, 16, 1, id='22.5-of-16'),
        pytest.param(45.0, 16, 2, id='45-of-16'),
        pytest.param(120.0, 3, 1, id='120-of-3'),
    ],
)
def test_turn_steps_is_phi_in_heading_steps(phi_deg, n_headings, turn_steps):
    m = parse_mission({'agents': {'phi_deg': phi_deg, 'n_headings': n_headings}})
    assert m.turn_steps == turn_steps and type(m.turn_steps) is int


def test_resolve_draws_what_it_drew_before_the_pydantic_schema(root):
    # recorded with the dataclass schema (coopsearch run missions/demo.yaml, config.yaml)
    m = resolve(load_mission(root / 'missions' / 'demo.yaml'))
    assert m.targets.regions == (
        Region(30, 7, 10, 10),
        Region(17, 12, 10, 10),
        Region(4, 13, 10, 10),
    )
    assert all(type(r) is Region for r in m.targets.regions)
    assert m.agents.start == (
        (6.666666666666667, 0.5, 2),
        (20.0, 0.5, 2),
        (33.333333333333336, 0.5, 2),
    )
    # given regions and poses are kept, as Region and (float, float, int)
    given = resolve(
        parse_mission(
            {
                'targets': {'count': 1, 'regions': [[1, 2, 3, 4]]},
                'agents': {'count': 1, 'start': [[1, 2, 3]]},
            }
        )
    )
    assert given.targets.regions == (Region(1, 2, 3, 4),)
    assert given.agents.start == ((1.0, 2.0, 3),) and type(given.agents.start[0][0]) is float


CATEGORICAL = {
    'name': 'categorical',
    'seed': 4,
    'grid': {'width': 16, 'height': 12},
    'targets': {
        'count': 2,
        'regions': [[0, 0, 5, 5], [8, 4, 6, 6]],
        'positions': [[1, 2], [9, 9]],
        'types': [1, 2],
        'virtual': False,
    },
    'agents': {'count': 2, 'start': [[0.5, 0.5, 2], [3.5, 1.5, 0]]},
    'sensor': {
        'model': 'categorical',
        'footprint': 1,
        'confusion': [[0.8, 0.1, 0.1], [0.1, 0.8, 0.1], [0.2, 0.2, 0.6]],
    },
    'belief': {'scenario': 10},
    'planner': {'lambda': 0.8, 'T': 3, 'cooperation': 'intent'},
}


@pytest.mark.parametrize(
    'raw',
    [
        pytest.param({}, id='defaults'),
        pytest.param({'seed': 11, 'planner': {'lambda': 0.5}}, id='seed-lambda'),
        pytest.param(CATEGORICAL, id='every-list-key'),
    ],
)
def test_to_dict_round_trips_through_yaml(raw):
    for m in (parse_mission(raw), resolve(parse_mission(raw))):
        data = to_dict(m)
        assert parse_mission(data) == m
        assert parse_mission(yaml.safe_load(yaml.safe_dump(data))) == m
        # YAML-ready: plain types only, the file's key names
        assert 'lambda' in data['planner'] and 'lam' not in data['planner']
        assert yaml.safe_load(yaml.safe_dump(data)) == data


def test_to_dict_writes_lists_and_the_file_names():
    data = to_dict(parse_mission(CATEGORICAL))
    assert data['targets']['regions'] == [[0, 0, 5, 5], [8, 4, 6, 6]]
    assert data['targets']['positions'] == [[1, 2], [9, 9]]
    assert data['agents']['start'] == [[0.5, 0.5, 2], [3.5, 1.5, 0]]
    assert data['sensor']['confusion'][2] == [0.2, 0.2, 0.6]
    assert data['planner']['lambda'] == 0.8
    assert list(data) == [
        'name',
        'seed',
        'steps',
        'grid',
        'targets',
        'agents',
        'sensor',
        'belief',
        'planner',
        'comms',
        'record',
        'timing',
    ]


def test_explicit_defaults_equal_omitted_ones_and_missions_hash():
    a = parse_mission({})
    b = parse_mission({'grid': {'width': 40}, 'planner': {'lambda': 1.0}})
    assert a == b and hash(a) == hash(b)
    assert a != parse_mission({'grid': {'width': 41}})


def test_replace_copies_with_changes_and_validates():
    m = parse_mission({'seed': 2})
    c = replace(m, seed=9, planner={'T': 3, 'lam': 0.5}, grid={'width': 30})
    assert (c.seed, c.planner.T, c.planner.lam, c.grid.width) == (9, 3, 0.5, 30)
    assert (c.grid.height, c.planner.kind, c.sensor) == (m.grid.height, m.planner.kind, m.sensor)
    assert (m.seed, m.planner.T, m.grid.width) == (2, 1, 40)  # the original is unchanged
    assert replace(m, planner={'lambda': 0.7}).planner.lam == 0.7  # the file's name too
    assert replace(m, grid=parse_mission({'grid': {'width': 12}}).grid).grid.width == 12


@pytest.mark.parametrize(
    'changes,match',
    [
        pytest.param({'seed': -1}, r'^seed: must be in \[0, 4294967295\], got -1$', id='range'),
        pytest.param(
            {'planner': {'lam': 2}}, r'^planner\.lam: must be in \(0, 1\], got 2\.0$', id='nested'
        ),
        pytest.param({'bogus': 1}, r'^bogus: unknown key; allowed keys are \[', id='top-key'),
        pytest.param({'grid': {'depth': 1}}, r'^grid\.depth: unknown key', id='section-key'),
        pytest.param({'grid': 5}, r'^grid: expected a mapping, got int$', id='section-type'),
        pytest.param(
            {'targets': {'regions': [[0, 0, 5.5, 5]], 'count': 1}},
            r'^targets\.regions\[0\]: cells must be integers',
            id='float-cell',
        ),
        pytest.param(
            {'grid': {'width': 8}},
            r'^targets\.region_size: must be in \[1, 8\] \(the grid side\)',
            id='consistency',
        ),
    ],
)
def test_replace_refuses_what_parse_refuses(changes, match):
    m = parse_mission({})
    with pytest.raises(MissionError, match=match):
        replace(m, **changes)
