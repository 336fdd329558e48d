"""The chapter 4 section of the mission file (coverage): every key's bad value and message,
the checks across keys, and that a search mission's files do not change."""

import pytest

from coopsearch_agent.core.mission.schema import (
    MissionError,
    coverage_decisions,
    parse_mission,
    to_dict,
)

BASE = {'coverage': {'service_count': 2}, 'belief': {'scenario': 7}, 'record': {'belief_every': 1}}


def _with(**coverage) -> dict:
    return {**BASE, 'coverage': {**BASE['coverage'], **coverage}}


def _message(raw) -> str:
    with pytest.raises(MissionError) as info:
        parse_mission(raw)
    return str(info.value)


BAD_VALUES = [
    ('service_count', -1, 'coverage.service_count: must be in [0, 256], got -1'),
    (
        'kinds',
        ['car'],
        "coverage.kinds: expected a list of 'double_integrator' or 'unicycle', got ['car']",
    ),
    ('bases', [[1.0]], 'coverage.bases[0]: expected finite [x_m, y_m], got [1.0]'),
    ('k1', 0, 'coverage.k1: must be in (0, inf), got 0.0'),
    ('k2', -1, 'coverage.k2: must be in (0, inf), got -1.0'),
    ('normalised', 'yes', "coverage.normalised: expected true or false, got 'yes'"),
    ('sigma_m', 0, 'coverage.sigma_m: must be in (0, inf), got 0.0'),
    ('range_m', -5, 'coverage.range_m: must be in [0, inf), got -5.0'),
    ('range_min_m', -1, 'coverage.range_min_m: must be in [0, inf), got -1.0'),
    ('range_max_m', -1, 'coverage.range_max_m: must be in [0, inf), got -1.0'),
    ('search_start_s', -1, 'coverage.search_start_s: must be in [0, inf), got -1.0'),
    ('decision_period_s', 0, 'coverage.decision_period_s: must be in (0, inf), got 0.0'),
    ('dt_s', 0, 'coverage.dt_s: must be in (0, inf), got 0.0'),
    ('duration_s', 0, 'coverage.duration_s: must be in (0, inf), got 0.0'),
    ('metrics_period_s', 0, 'coverage.metrics_period_s: must be in (0, inf), got 0.0'),
    ('wmr', {'xi0': 0}, 'coverage.wmr.xi0: must be in (0, inf), got 0.0'),
    ('wmr', {'xi_min': -1}, 'coverage.wmr.xi_min: must be in (0, inf), got -1.0'),
    ('wmr', {'v_max': 0}, 'coverage.wmr.v_max: must be in (0, inf), got 0.0'),
    ('wmr', {'w_max': 0}, 'coverage.wmr.w_max: must be in (0, inf), got 0.0'),
    ('wmr', {'cmd_timeout_s': 0}, 'coverage.wmr.cmd_timeout_s: must be in (0, inf), got 0.0'),
    ('wmr', {'substeps': 0}, 'coverage.wmr.substeps: must be in [1, 1000], got 0'),
]


@pytest.mark.parametrize(
    'key,value,expected',
    [
        pytest.param(*row, id=row[0] if row[0] != 'wmr' else f'wmr.{next(iter(row[1]))}')
        for row in BAD_VALUES
    ],
)
def test_one_bad_value_per_key(key, value, expected):
    assert _message(_with(**{key: value})) == expected


def test_the_table_covers_every_key():
    section = to_dict(parse_mission(BASE))['coverage']
    keys = {k for k in section if k != 'wmr'} | {f'wmr.{k}' for k in section['wmr']}
    rows = {k if k != 'wmr' else f'wmr.{next(iter(v))}' for k, v, _ in BAD_VALUES}
    assert keys == rows


@pytest.mark.parametrize(
    'raw,expected',
    [
        pytest.param(
            {**_with(), 'belief': {'scenario': 2}},
            'belief.scenario: a coverage mission knows its number of targets (L1532); '
            'must be one of [6, 7, 8, 9, 10], got 2',
            id='unknown-number',
        ),
        pytest.param(
            {**_with(), 'record': {'belief_every': 5}},
            "record.belief_every: the service team gets the search team's maps at every "
            'decision (L1719); must be 1 in a coverage mission, got 5',
            id='belief-every',
        ),
        pytest.param(
            _with(kinds=['unicycle']),
            'coverage.kinds: 1 given for coverage.service_count = 2',
            id='kinds-count',
        ),
        pytest.param(
            _with(bases=[[0, 0], [41, 0]]),
            'coverage.bases[1]: [41.0, 0.0] must lie in the terrain, x in [0, 40], '
            'y in [0, 40] [m]',
            id='base-outside',
        ),
        pytest.param(
            _with(range_max_m=200, range_min_m=300),
            'coverage.range_min_m: heterogeneous ranges need 0 < range_min_m <= '
            'range_max_m = 200, got 300.0',
            id='hetero-order',
        ),
        pytest.param(
            _with(range_max_m=200, range_min_m=75, range_m=100),
            'coverage.range_m: give one common range or heterogeneous ranges '
            '(range_min_m, range_max_m), not both',
            id='range-both',
        ),
        pytest.param(
            _with(decision_period_s=5.05),
            'coverage.decision_period_s: must be a whole number of coverage.dt_s = '
            '0.1 s, got 5.05',
            id='period-ticks',
        ),
        pytest.param(
            _with(search_start_s=300),
            'coverage.search_start_s: must be in [0, coverage.duration_s = 240], got 300.0',
            id='start-after-end',
        ),
        pytest.param(
            _with(wmr={'xi0': 1.0}),
            'coverage.wmr.xi0: must be in (0, coverage.wmr.v_max = 0.5], got 1.0',
            id='xi0-above-vmax',
        ),
        pytest.param(
            {**_with(), 'steps': 10},
            'steps: the search team decides 29 times between coverage.search_start_s '
            'and coverage.duration_s; steps must be >= 29, got 10',
            id='steps',
        ),
    ],
)
def test_checks_across_keys(raw, expected):
    assert _message(raw) == expected


def test_decisions_at_start_and_every_period_up_to_the_end():
    # 100, 105, ..., 240 s: 29 decisions (thesis 4.3.3 timeline, O4-3)
    assert coverage_decisions(parse_mission(_with())) == 29
    assert coverage_decisions(parse_mission(_with(search_start_s=0, duration_s=4.9))) == 1


def test_search_missions_leave_the_section_out_and_round_trip():
    assert 'coverage' not in to_dict(parse_mission({}))
    m = parse_mission(_with(kinds=['unicycle', 'double_integrator'], bases=[[0, 0], [40, 40]]))
    assert parse_mission(to_dict(m)) == m
    assert m.coverage.kinds == ('unicycle', 'double_integrator')
