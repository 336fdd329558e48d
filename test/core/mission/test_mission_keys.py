"""Every key of the mission file: one bad value each and the exact message it must give.

The expected messages are written out by hand from the documented ranges (README.md, the
schema's comments), not read back from the schema, so a changed bound or a pydantic message
leaking through fails here.
"""

import numpy as np
import pytest
from pydantic import BaseModel

from coopsearch_agent.core.mission.schema import (
    Mission,
    MissionError,
    Section,
    parse_mission,
    to_dict,
)
from coopsearch_agent.core.region import Region


def _message(raw) -> str:
    with pytest.raises(MissionError) as info:
        parse_mission(raw)
    return str(info.value)


# (section or '' for the top level, key, bad value, expected message)
BAD_VALUES = [
    ('', 'name', 5, 'name: expected a string, got 5'),
    ('', 'seed', -1, 'seed: must be in [0, 4294967295], got -1'),
    ('', 'steps', 0, 'steps: must be in [1, 100000], got 0'),
    ('grid', 'width', 0, 'grid.width: must be in [1, 100000], got 0'),
    ('grid', 'height', 100001, 'grid.height: must be in [1, 100000], got 100001'),
    ('grid', 'resolution_m', 0, 'grid.resolution_m: must be in (0, inf), got 0.0'),
    ('targets', 'count', 65, 'targets.count: must be in [0, 64], got 65'),
    ('targets', 'region_size', 0, 'targets.region_size: must be in [1, 100000], got 0'),
    (
        'targets',
        'regions',
        5,
        'targets.regions: expected a list of [col0, row0, n_cols, n_rows] entries, got 5',
    ),
    (
        'targets',
        'positions',
        [[1]],
        'targets.positions[0]: expected a list of 2 integers [col, row], got [1]',
    ),
    ('targets', 'types', [1.0], 'targets.types: expected a list of integers, got [1.0]'),
    ('targets', 'prior_mass', 1.5, 'targets.prior_mass: must be in (0, 1], got 1.5'),
    ('targets', 'virtual', 1, 'targets.virtual: expected true or false, got 1'),
    ('targets', 'virtual_mass', 0, 'targets.virtual_mass: must be in (0, 1], got 0.0'),
    ('agents', 'count', 0, 'agents.count: must be in [1, 64], got 0'),
    (
        'agents',
        'start',
        [[1, 1]],
        'agents.start[0]: expected a list of 3 numbers [x, y, heading_index], got [1, 1]',
    ),
    ('agents', 'speed', -1, 'agents.speed: must be in (0, inf), got -1.0'),
    ('agents', 'phi_deg', 180, 'agents.phi_deg: must be in (0, 180), got 180.0'),
    ('agents', 'n_headings', 2, 'agents.n_headings: must be in [3, 360], got 2'),
    ('agents', 'join_steps', 'x', "agents.join_steps: expected a list of integers, got 'x'"),
    (
        'sensor',
        'model',
        'sonar',
        "sensor.model: must be one of ['bernoulli', 'range', 'categorical'], got 'sonar'",
    ),
    ('sensor', 'gamma', 0.2, 'sensor.gamma: must be in [0.5, 1], got 0.2'),
    ('sensor', 'epsilon', 0.6, 'sensor.epsilon: must be in [0, 0.5], got 0.6'),
    ('sensor', 'range_m', -1, 'sensor.range_m: must be in [0, inf), got -1.0'),
    (
        'sensor',
        'confusion',
        [[0.5, 0.5], [0.5]],
        'sensor.confusion[1]: expected 2 probabilities in [0, 1], got [0.5]',
    ),
    ('sensor', 'footprint', 65, 'sensor.footprint: must be in [1, 64], got 65'),
    (
        'belief',
        'scenario',
        0,
        'belief.scenario: must be one of [1, 2, 3, 4, 5, 6, 7, 8, 9, 10], got 0',
    ),
    ('belief', 'form', 'half', "belief.form: must be one of ['relative', 'full'], got 'half'"),
    ('belief', 'threshold', 0.5, 'belief.threshold: must be in (0.5, 1), got 0.5'),
    (
        'belief',
        'objective',
        'fun',
        "belief.objective: must be one of ['targets', 'uncertainty'], got 'fun'",
    ),
    ('belief', 'mu', 1, 'belief.mu: must be in (0, 1), got 1.0'),
    ('belief', 'zeta_region', 1.1, 'belief.zeta_region: must be in [0, 1], got 1.1'),
    ('belief', 'zeta_outside', -0.1, 'belief.zeta_outside: must be in [0, 1], got -0.1'),
    ('planner', 'kind', 'astar', "planner.kind: must be one of ['greedy', 'dp'], got 'astar'"),
    ('planner', 'T', 11, 'planner.T: must be in [1, 10], got 11'),
    (
        'planner',
        'cooperation',
        'all',
        "planner.cooperation: must be one of ['none', 'geometric', 'probabilistic', 'full', "
        "'intent', 'joint'], got 'all'",
    ),
    ('planner', 'lambda', 0, 'planner.lambda: must be in (0, 1], got 0.0'),
    ('planner', 'K', -0.1, 'planner.K: must be in [0, inf), got -0.1'),
    ('planner', 'alpha', -1, 'planner.alpha: must be in [0, inf), got -1.0'),
    ('planner', 'beta', 0, 'planner.beta: must be in (0, inf), got 0.0'),
    ('planner', 'K_intent', -1, 'planner.K_intent: must be in [0, inf), got -1.0'),
    ('planner', 'kernel_samples', 0, 'planner.kernel_samples: must be in [1, 10000000], got 0'),
    ('planner', 'kernel_file', 3, 'planner.kernel_file: expected a string, got 3'),
    (
        'planner',
        'delay_compensation',
        'guess',
        "planner.delay_compensation: must be one of ['none', 'known', 'estimated'], got 'guess'",
    ),
    (
        'planner',
        'decision_order',
        'random',
        "planner.decision_order: must be one of ['simultaneous', 'sequential'], got 'random'",
    ),
    ('comms', 'delay', 1001, 'comms.delay: must be in [0, 1000], got 1001'),
    ('comms', 'drop', 1, 'comms.drop: must be in [0, 1), got 1.0'),
    ('comms', 'range_m', -1, 'comms.range_m: must be in [0, inf), got -1.0'),
    ('comms', 'resync', 'maybe', "comms.resync: expected true or false, got 'maybe'"),
    ('comms', 'resync_batch', 0, 'comms.resync_batch: must be in [1, 100000], got 0'),
    (
        'comms',
        'resync_window',
        -1,
        'comms.resync_window: must be in [0, 1000000000], got -1',
    ),
    (
        'comms',
        'outages',
        [[1]],
        'comms.outages[0]: expected [first_step, last_step, [agent ids]], got [1]',
    ),
    ('record', 'belief_every', -1, 'record.belief_every: must be in [0, 100000], got -1'),
    (
        'record',
        'belief_precision',
        'half',
        "record.belief_precision: must be one of ['single', 'double'], got 'half'",
    ),
    ('timing', 'mode', 'fast', "timing.mode: must be one of ['lockstep', 'realtime'], got 'fast'"),
    ('timing', 'rate_hz', 1001, 'timing.rate_hz: must be in (0, 1000], got 1001.0'),
    ('timing', 'dt_s', 0, 'timing.dt_s: must be in (0, inf), got 0.0'),
    ('timing', 'agent_timeout_s', 0, 'timing.agent_timeout_s: must be in (0, inf), got 0.0'),
    (
        'timing',
        'failure',
        'never',
        "timing.failure: must be one of ['liveliness', 'silence'], got 'never'",
    ),
    (
        'timing',
        'liveliness_lease_s',
        0,
        'timing.liveliness_lease_s: must be in (0, 3600], got 0.0',
    ),
    ('timing', 'start_timeout_s', -1, 'timing.start_timeout_s: must be in (0, inf), got -1.0'),
]


def _raw(section: str, key: str, value) -> dict:
    return {key: value} if not section else {section: {key: value}}


@pytest.mark.parametrize(
    'section,key,value,expected',
    [pytest.param(*row, id=f'{row[0]}.{row[1]}'.lstrip('.')) for row in BAD_VALUES],
)
def test_one_bad_value_per_key(section, key, value, expected):
    assert _message(_raw(section, key, value)) == expected


def test_the_table_covers_every_key_of_the_file():
    # a section or key added without a row above fails here
    keys = {
        (sec, k) if isinstance(v, dict) else ('', sec)
        for sec, v in to_dict(parse_mission({})).items()
        for k in (v if isinstance(v, dict) else [None])
    }
    assert keys == {(section, key) for section, key, _, _ in BAD_VALUES}


# ---- the type checks: strict where the file means something else ----


@pytest.mark.parametrize(
    'raw,expected',
    [
        pytest.param(
            {'grid': {'width': 2.5}}, 'grid.width: expected an integer, got 2.5', id='int'
        ),
        pytest.param(
            {'grid': {'width': True}}, 'grid.width: expected an integer, got True', id='int-bool'
        ),
        pytest.param(
            {'grid': {'width': '40'}}, "grid.width: expected an integer, got '40'", id='int-str'
        ),
        pytest.param({'steps': float('inf')}, 'steps: expected an integer, got inf', id='int-inf'),
        pytest.param(
            {'belief': {'scenario': True}},
            'belief.scenario: expected an integer, got True',
            id='choice-bool',
        ),
        pytest.param(
            {'sensor': {'gamma': True}}, 'sensor.gamma: expected a number, got True', id='num-bool'
        ),
        pytest.param(
            {'sensor': {'gamma': '0.9'}},
            "sensor.gamma: expected a number, got '0.9'",
            id='num-str',
        ),
        pytest.param(
            {'sensor': {'gamma': {'a': 1}}},
            "sensor.gamma: expected a number, got {'a': 1}",
            id='num-dict',
        ),
        pytest.param(
            {'sensor': {'gamma': float('nan')}},
            'sensor.gamma: expected a finite number, got nan',
            id='num-nan',
        ),
        pytest.param(
            {'agents': {'speed': float('inf')}},
            'agents.speed: expected a finite number, got inf',
            id='num-inf',
        ),
        pytest.param(
            {'targets': {'virtual': 'yes'}},
            "targets.virtual: expected true or false, got 'yes'",
            id='bool-str',
        ),
        pytest.param(
            {'sensor': {'model': 5}}, 'sensor.model: expected a string, got 5', id='choice-int'
        ),
        pytest.param({'name': None}, 'name: expected a string, got None', id='str-none'),
        pytest.param({'grid': 5}, 'grid: expected a mapping, got int', id='section-int'),
        pytest.param({'timing': [1]}, 'timing: expected a mapping, got list', id='section-list'),
        pytest.param(
            [1, 2], 'mission: expected a mapping at the top level, got list', id='top-list'
        ),
        pytest.param(
            {'agents': {'count': 1, 'start': [[1, 1, 2.5]]}},
            'agents.start[0]: heading index must be an integer, got 2.5',
            id='heading-float',
        ),
        pytest.param(
            {'agents': {'count': 1, 'start': [[1, float('nan'), 2]]}},
            'agents.start[0]: expected finite numbers [x, y, heading_index], got [1, nan, 2]',
            id='pose-nan',
        ),
        pytest.param(
            {'agents': {'count': 1, 'start': [[1, True, 2]]}},
            'agents.start[0]: expected finite numbers [x, y, heading_index], got [1, True, 2]',
            id='pose-bool',
        ),
        pytest.param(
            {'sensor': {'confusion': 'x'}},
            "sensor.confusion: expected a square list of lists of probabilities, got 'x'",
            id='confusion-type',
        ),
        pytest.param(
            {'targets': {'types': [1, True]}},
            'targets.types: expected a list of integers, got [1, True]',
            id='types-bool',
        ),
    ],
)
def test_type_errors_name_the_key(raw, expected):
    assert _message(raw) == expected


def test_lax_where_the_file_is_unambiguous():
    m = parse_mission(
        {
            'seed': np.int64(5),
            'grid': {'width': 30.0},
            'belief': {'scenario': 7.0},
            'sensor': {'gamma': np.float64(0.8), 'epsilon': 0},
            'agents': {'count': 1, 'start': [[1, 2, 2.0]]},
        }
    )
    assert (m.seed, m.grid.width, m.belief.scenario) == (5, 30, 7)
    assert all(type(v) is int for v in (m.seed, m.grid.width, m.belief.scenario))
    assert type(m.sensor.epsilon) is float and m.sensor.gamma == 0.8
    assert m.agents.start == ((1.0, 2.0, 2),) and type(m.agents.start[0][2]) is int


def test_a_null_section_takes_its_defaults():
    assert parse_mission({'grid': None, 'planner': None}) == parse_mission({})


# ---- grid cells are integers ----


@pytest.mark.parametrize(
    'targets,expected',
    [
        pytest.param(
            {'regions': [[4.5, 4, 6, 6]]},
            'targets.regions[0]: cells must be integers [col0, row0, n_cols, n_rows], '
            'got [4.5, 4, 6, 6]',
            id='region-fraction',
        ),
        pytest.param(
            {'regions': [[4, 4, 6.0, 6]]},
            'targets.regions[0]: cells must be integers [col0, row0, n_cols, n_rows], '
            'got [4, 4, 6.0, 6]',
            id='region-whole-float',
        ),
        pytest.param(
            {'regions': [[0, 0, 5, 5], [True, 0, 5, 5]]},
            'targets.regions[1]: cells must be integers [col0, row0, n_cols, n_rows], '
            'got [True, 0, 5, 5]',
            id='region-bool',
        ),
        pytest.param(
            {'regions': [[0, 0, 5, 5]], 'positions': [[1.5, 2]]},
            'targets.positions[0]: cells must be integers [col, row], got [1.5, 2]',
            id='position-fraction',
        ),
        pytest.param(
            {'positions': [[2, 2.0]]},
            'targets.positions[0]: cells must be integers [col, row], got [2, 2.0]',
            id='position-whole-float',
        ),
    ],
)
def test_float_cells_are_refused(targets, expected):
    assert (
        _message({'targets': {'count': len(targets.get('regions', [0])), **targets}}) == expected
    )


def test_regions_are_region_tuples_of_ints():
    m = parse_mission(
        {'targets': {'count': 1, 'regions': [[4, 5, 6, 7]], 'positions': [[np.int64(6), 8]]}}
    )
    (region,) = m.targets.regions
    assert type(region) is Region and region == Region(col0=4, row0=5, n_cols=6, n_rows=7)
    assert m.targets.positions == ((6, 8),) and type(m.targets.positions[0][0]) is int


# ---- unknown keys, at every level ----

ALLOWED = {
    '': "['agents', 'belief', 'comms', 'coverage', 'grid', 'hex', 'name', 'planner', 'record', "
    "'seed', 'sensor', 'steps', 'targets', 'timing', 'vorsearch']",
    'grid': "['height', 'resolution_m', 'width']",
    'targets': "['count', 'positions', 'prior_mass', 'region_size', 'regions', 'types', "
    "'virtual', 'virtual_mass']",
    'agents': "['count', 'join_steps', 'n_headings', 'phi_deg', 'speed', 'start']",
    'sensor': "['confusion', 'epsilon', 'footprint', 'gamma', 'model', 'range_m']",
    'belief': "['form', 'mu', 'objective', 'scenario', 'threshold', 'zeta_outside', "
    "'zeta_region']",
    'planner': "['K', 'K_intent', 'T', 'alpha', 'beta', 'cooperation', 'decision_order', "
    "'delay_compensation', 'kernel_file', 'kernel_samples', 'kind', 'lambda']",
    'comms': "['delay', 'drop', 'outages', 'range_m', 'resync', 'resync_batch', 'resync_window']",
    'record': "['belief_every', 'belief_precision']",
    'timing': "['agent_timeout_s', 'dt_s', 'failure', 'liveliness_lease_s', 'mode', 'rate_hz', "
    "'start_timeout_s']",
}


#: A valid key of each level, to put beside the unknown one.
VALID = {
    '': ('seed', 1),
    'grid': ('width', 20),
    'targets': ('count', 2),
    'agents': ('count', 2),
    'sensor': ('gamma', 0.8),
    'belief': ('threshold', 0.8),
    'planner': ('T', 2),
    'comms': ('delay', 1),
    'record': ('belief_every', 2),
    'timing': ('dt_s', 0.5),
}


@pytest.mark.parametrize('section', [pytest.param(s, id=s or 'top') for s in ALLOWED])
def test_unknown_keys_at_every_level(section):
    path = f'{section}.bogus' if section else 'bogus'
    expected = f'{path}: unknown key; allowed keys are {ALLOWED[section]}'
    assert _message(_raw(section, 'bogus', 1)) == expected
    key, value = VALID[section]
    beside = {key: value, 'bogus': 1}
    assert _message(beside if not section else {section: beside}) == expected


def test_a_non_string_key_is_an_unknown_key():
    assert _message({'grid': {1: 5}}) == f'grid.1: unknown key; allowed keys are {ALLOWED["grid"]}'


def test_the_python_name_of_lambda_is_not_a_file_key():
    assert _message({'planner': {'lam': 0.5}}) == (
        f'planner.lam: unknown key; allowed keys are {ALLOWED["planner"]}'
    )


def _section_models():
    return [
        f.annotation
        for f in Mission.model_fields.values()
        if isinstance(f.annotation, type) and issubclass(f.annotation, BaseModel)
    ]


@pytest.mark.parametrize('model', [pytest.param(m, id=m.__name__) for m in _section_models()])
def test_every_section_is_a_frozen_section_that_forbids_extra_keys(model):
    # a chapter's new section inherits the rules by subclassing Section
    assert issubclass(model, Section)
    assert model.model_config['extra'] == 'forbid' and model.model_config['frozen'] is True
    with pytest.raises(ValueError):
        model.model_validate({'bogus': 1})
    section = model()
    name = next(iter(type(section).model_fields))
    with pytest.raises(ValueError):
        setattr(section, name, getattr(section, name))


def test_mission_itself_is_frozen_and_forbids_extra_keys():
    assert Mission.model_config['extra'] == 'forbid' and Mission.model_config['frozen'] is True
    m = parse_mission({})
    with pytest.raises(ValueError):
        m.seed = 3
    assert m.seed == 0


def test_no_pydantic_words_reach_the_user():
    # one line, our words, and no pydantic error chained onto the traceback
    for raw in ({'grid': {'width': 0}}, {'grid': {1: 5}}, {'sensor': 3}, {'steps': 'x'}):
        with pytest.raises(MissionError) as info:
            parse_mission(raw)
        text = str(info.value)
        assert '\n' not in text and 'Input should' not in text and 'pydantic' not in text
        assert info.value.__cause__ is None and info.value.__suppress_context__
