"""The chapter 6 section of the mission file (vorsearch): its defaults (the thesis's values and
the spec's O6 choices, written out by hand), every branch of _check_vorsearch with its message,
a few of the keys' own ranges, to_dict, the corner layouts, and the wheeled robots' keys
(kinds, wmr: chapter 4's DFL section)."""

import pytest

from coopsearch_agent.core.mission.schema import (
    MissionError,
    corner_layout,
    parse_mission,
    to_dict,
)

ON = {'vorsearch': {'enabled': True}}


def _with(**keys) -> dict:
    return {'vorsearch': {'enabled': True, **keys}}


def _message(raw) -> str:
    with pytest.raises(MissionError) as info:
        parse_mission(raw)
    return str(info.value)


def test_defaults_are_the_thesis_and_the_spec():
    x = parse_mission(ON).vorsearch
    assert (x.width_m, x.height_m, x.cell_m) == (10.0, 10.0, 0.1)  # L2311
    assert (x.r_o_m, x.r_gamma_m, x.r_gamma_prime_m) == (0.5, 1.0, 0.0)  # L2311, L2266
    assert (x.gamma0, x.phi_star) == (0.9, 0.1)  # L2313
    assert (x.k_c, x.k_p, x.k_u) == (0.5, 2.5, 0.5)  # L2313
    assert (x.k_c_prime, x.k_p_prime, x.k_u_prime) == (0.5, 2.5, 0.5)
    assert x.u_max == 0.5 and x.mass_scale == 10.0  # L2361; O6-1 (E44)
    assert (x.u_tol, x.v_tol, x.e_tol, x.latch) == (0.01, 0.01, 0.0, True)  # O6-4
    assert x.conflict == 'random'  # O6-6
    # beyond the thesis, off by default: the braking governor, a = 3 u_max / 8, 5 cm margin
    assert (x.safety, x.brake_mps2, x.brake_margin_m) == ('none', 0.0, 0.05)
    assert (x.scenario, x.sigma_m, x.n_centres, x.total) == ('uniform', 1.5, 3, 10000.0)
    assert (x.starts, x.corner_m, x.corner_spacing_m, x.spaced_spacing_m) == (
        'random',
        0.5,
        1.1,
        2.2,
    )  # O6-5
    assert (x.cap_s, x.dt_s) == (400.0, 0.1)  # O6-8, L2309
    assert x.kinds == ()  # every agent a double integrator
    w = x.wmr  # chapter 4's DFL defaults (O4-10)
    assert (w.xi0, w.xi_min, w.v_max, w.w_max, w.cmd_timeout_s, w.substeps) == (
        0.05,
        0.02,
        0.5,
        3.0,
        0.3,
        10,
    )
    assert parse_mission({}).vorsearch.enabled is False


def test_wheeled_robots_take_kinds_and_the_dfl_limits():
    m = parse_mission(
        {
            'agents': {'count': 3},
            **_with(kinds=['unicycle', 'double_integrator', 'unicycle'], wmr={'substeps': 4}),
        }
    )
    assert m.vorsearch.kinds == ('unicycle', 'double_integrator', 'unicycle')
    assert m.vorsearch.wmr.substeps == 4 and m.vorsearch.wmr.v_max == 0.5
    d = to_dict(m)
    assert d['vorsearch']['kinds'] == ['unicycle', 'double_integrator', 'unicycle']
    assert d['vorsearch']['wmr']['substeps'] == 4
    assert parse_mission(d) == m
    assert 'vorsearch' not in to_dict(parse_mission({'vorsearch': {'kinds': ['unicycle']}}))


def test_to_dict_leaves_the_section_out_unless_enabled():
    assert 'vorsearch' not in to_dict(parse_mission({}))
    m = parse_mission(_with(mass_scale=1.0, conflict='priority'))
    d = to_dict(m)
    assert d['vorsearch']['mass_scale'] == 1.0 and d['vorsearch']['conflict'] == 'priority'
    assert parse_mission(d) == m


REFUSED = [
    pytest.param(
        {
            **_with(),
            'hex': {'enabled': True},
            'sensor': {'footprint': 1},
            'belief': {'scenario': 1},
        },
        'vorsearch.enabled: a chapter 6 mission is one continuous team; hex.enabled must be '
        'false and coverage.service_count 0',
        id='with-hex',
    ),
    pytest.param(
        _with(width_m=10.05),
        'vorsearch.width_m: must be a whole number of vorsearch.cell_m = 0.1 m, got 10.05',
        id='width-cells',
    ),
    pytest.param(
        _with(height_m=0.05),
        'vorsearch.height_m: must be a whole number of vorsearch.cell_m = 0.1 m, got 0.05',
        id='height-below-a-cell',
    ),
    pytest.param(
        _with(cell_m=0.0005),
        'vorsearch.cell_m: the grid must have at most 100000000 cells, got 400000000',
        id='too-many-cells',
    ),
    pytest.param(
        _with(r_gamma_m=0.5),
        'vorsearch.r_gamma_m: the potential (6-32) needs r_gamma > r_o; must be in '
        '(vorsearch.r_o_m = 0.5, inf) [m], got 0.5',
        id='r-gamma-not-above-r-o',
    ),
    pytest.param(
        _with(r_o_m=0.02, r_gamma_m=0.05),
        'vorsearch.r_gamma_m: a sensing disc must hold a cell centre; must be >= '
        'vorsearch.cell_m = 0.1 [m], got 0.05',
        id='r-gamma-below-a-cell',
    ),
    pytest.param(
        _with(r_gamma_prime_m=0.4),
        'vorsearch.r_gamma_prime_m: must be 0 (= r_gamma) or in (vorsearch.r_o_m = 0.5, '
        'vorsearch.r_gamma_m = 1] [m] (L2266), got 0.4',
        id='r-gamma-prime-low',
    ),
    pytest.param(
        _with(r_gamma_prime_m=1.2),
        'vorsearch.r_gamma_prime_m: must be 0 (= r_gamma) or in (vorsearch.r_o_m = 0.5, '
        'vorsearch.r_gamma_m = 1] [m] (L2266), got 1.2',
        id='r-gamma-prime-high',
    ),
    pytest.param(
        _with(safety='brake', brake_mps2=0.2),
        'vorsearch.brake_mps2: the governor is always feasible only up to 3/8 of the bound; '
        'must be 0 (= 3 u_max / 8) or in (0, 3 vorsearch.u_max / 8 = 0.1875] [m/s^2], got 0.2',
        id='brake-too-hard',
    ),
    pytest.param(
        _with(u_tol=0.5),
        'vorsearch.u_tol: a saturated command must not count as u = 0; must be in '
        '(0, vorsearch.u_max = 0.5) [m/s^2], got 0.5',
        id='u-tol',
    ),
    pytest.param(
        _with(cap_s=10.05),
        'vorsearch.cap_s: must be a whole number of vorsearch.dt_s = 0.1 s, got 10.05',
        id='cap',
    ),
    pytest.param(
        _with(starts='corner', corner_spacing_m=1.0),
        "vorsearch.corner_spacing_m: 'corner' starts must be safe; must be in "
        '(2 vorsearch.r_o_m = 1, inf) [m], got 1.0',
        id='corner-unsafe',
    ),
    pytest.param(
        _with(starts='corner_spaced', spaced_spacing_m=1.9),
        "vorsearch.spaced_spacing_m: 'corner_spaced' starts are outside the potential's "
        'reach; must be in [2 vorsearch.r_gamma_m = 2, inf) [m], got 1.9',
        id='spaced-in-the-band',
    ),
    pytest.param(
        {**_with(starts='corner_spaced', width_m=4.0, height_m=4.0), 'agents': {'count': 4}},
        "agents.count: 4 'corner_spaced' starts reach 4.9 m, outside the 4 x 4 m domain",
        id='corner-does-not-fit',
    ),
    pytest.param(
        {**_with(kinds=['unicycle', 'unicycle']), 'agents': {'count': 3}},
        'vorsearch.kinds: 2 given for agents.count = 3',
        id='kinds-count',
    ),
    pytest.param(
        _with(wmr={'xi0': 0.6}),
        'vorsearch.wmr.xi0: must be in (0, vorsearch.wmr.v_max = 0.5], got 0.6',
        id='wmr-xi0-above-v-max',
    ),
    pytest.param(
        _with(wmr={'cmd_timeout_s': 0.05}),
        'vorsearch.wmr.cmd_timeout_s: every command would time out; must be in '
        '[vorsearch.dt_s = 0.1, inf) [s], got 0.05',
        id='wmr-timeout-below-dt',
    ),
    pytest.param(
        _with(wmr={'substeps': 101}),
        "vorsearch.wmr.substeps: a lockstep batch must fit the wmr_node's command queue; must "
        'be in [1, 100], got 101',
        id='wmr-substeps-queue',
    ),
]


@pytest.mark.parametrize('raw, message', REFUSED)
def test_inconsistent_sections_are_refused(raw, message):
    assert _message(raw) == message


def test_a_disabled_section_is_not_checked():
    parse_mission({'vorsearch': {'r_gamma_m': 0.1}})  # r_gamma < r_o, but not a ch. 6 mission


@pytest.mark.parametrize(
    'key, value, message',
    [
        pytest.param('gamma0', 0.5, 'vorsearch.gamma0: must be in (0.5, 1], got 0.5', id='g0'),
        pytest.param('u_max', 0, 'vorsearch.u_max: must be in (0, inf), got 0.0', id='u-max'),
        pytest.param('k_u', -1, 'vorsearch.k_u: must be in [0, inf), got -1.0', id='k-u'),
        pytest.param(
            'conflict',
            'vote',
            "vorsearch.conflict: must be one of ['random', 'priority'], got 'vote'",
            id='conflict',
        ),
        pytest.param(
            'starts',
            'line',
            "vorsearch.starts: must be one of ['random', 'corner', 'corner_spaced'], got 'line'",
            id='starts',
        ),
        pytest.param('latch', 1, 'vorsearch.latch: expected true or false, got 1', id='latch'),
        pytest.param(
            'safety',
            'cbf',
            "vorsearch.safety: must be one of ['none', 'brake'], got 'cbf'",
            id='safety',
        ),
        pytest.param(
            'brake_margin_m',
            -0.1,
            'vorsearch.brake_margin_m: must be in [0, inf), got -0.1',
            id='brake-margin',
        ),
        pytest.param('n_centres', 0, 'vorsearch.n_centres: must be in [1, 1000], got 0', id='n-c'),
        pytest.param(
            'kinds',
            ['unicycle', 'quadrotor'],
            "vorsearch.kinds: expected a list of 'double_integrator' or 'unicycle', got "
            "['unicycle', 'quadrotor']",
            id='kinds',
        ),
        pytest.param(
            'wmr',
            {'substeps': 0},
            'vorsearch.wmr.substeps: must be in [1, 1000], got 0',
            id='wmr-substeps',
        ),
        pytest.param(
            'wmr',
            {'w_max': 0},
            'vorsearch.wmr.w_max: must be in (0, inf), got 0.0',
            id='wmr-w-max',
        ),
    ],
)
def test_key_ranges(key, value, message):
    assert _message(_with(**{key: value})) == message


def test_the_corner_layouts_by_hand():
    assert corner_layout('corner', 3, 0.5, 1.1) == [(0.5, 0.5), (1.6, 0.5), (0.5, 1.6)]
    spaced = corner_layout('corner_spaced', 4, 0.5, 2.2)
    assert spaced == [(0.5, 0.5), (2.7, 0.5), (0.5, 2.7), (4.9, 0.5)]
