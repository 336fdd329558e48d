"""Properties of the belief models: order independence, conservation, monotonicity, special
cases, long missions, found targets, and every validation branch."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from coopsearch_agent.core import sensors as S
from coopsearch_agent.core.belief import base as B
from coopsearch_agent.core.belief import found
from coopsearch_agent.core.belief.factory import make_model
from coopsearch_agent.core.belief.priors import uniform_prior, virtual_target_prior
from coopsearch_agent.core.region import Region

SETTINGS = settings(max_examples=30, deadline=None)
SHAPE = (3, 4)
N = 12
CONF3 = np.array([[0.8, 0.1, 0.1], [0.2, 0.7, 0.1], [0.15, 0.15, 0.7]])
BERN = S.BernoulliSensor(0.85, 0.15)
RANGE = S.RangeBernoulliSensor(0.9, 0.1, 2.5)
CAT = S.CategoricalSensor(CONF3)


def prior_for(scenario, rng):
    if scenario in (1, 2, 3):
        return rng.uniform(0.05, 0.95, SHAPE)
    if scenario in (4, 5):
        raw = rng.uniform(0.1, 1.0, (3,) + SHAPE)
        return (raw / raw.sum(axis=0))[1:]
    if scenario in (6, 7, 8):
        raw = rng.uniform(0.1, 1.0, SHAPE)
        return raw / raw.sum() * 0.8
    raw = rng.uniform(0.1, 1.0, (2,) + SHAPE)
    return raw / raw.sum(axis=(1, 2), keepdims=True) * 0.45


def sensor_for(scenario):
    return CAT if scenario in B.CATEGORICAL else BERN


def random_reading(scenario, rng):
    size = 1 if scenario in B.SINGLE_CELL else int(rng.integers(1, 5))
    cells = rng.choice(N, size, replace=False)
    if scenario in B.WHOLE_FOOTPRINT:
        return cells, int(rng.integers(2))
    return cells, rng.integers(0, 3 if scenario in B.CATEGORICAL else 2, size)


def state_of(model):
    return {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in vars(model).items()}


def assert_same_state(model, before):
    now = vars(model)
    assert now.keys() == before.keys()
    for k, v in before.items():
        if isinstance(v, np.ndarray):
            assert np.array_equal(now[k], v), k
        else:
            assert now[k] == v, k


# -- order independence ------------------------------------------------------------------


@SETTINGS
@given(
    seed=st.integers(0, 2**32 - 1),
    scenario=st.sampled_from([1, 2, 4, 5, 6, 7, 8]),
    form=st.sampled_from(B.FORMS),
)
def test_fusing_a_set_of_readings_is_order_independent(seed, scenario, form):
    rng = np.random.default_rng(seed)
    prior = prior_for(scenario, rng)
    reads = [random_reading(scenario, rng) for _ in range(6)]
    a = make_model(scenario, SHAPE, prior, sensor_for(scenario), form)
    b = a.copy()
    for r in reads:
        a.update(*r)
    for i in rng.permutation(len(reads)):
        b.update(*reads[i])
    assert_allclose(a.probabilities(), b.probabilities(), rtol=0, atol=1e-12)
    # a reading does change the belief (the test cannot pass on a no-op update)
    fresh = make_model(scenario, SHAPE, prior, sensor_for(scenario), form)
    start = fresh.probabilities()
    fresh.update(*reads[0])
    assert np.abs(fresh.probabilities() - start).max() > 1e-6


def test_single_sensor_misses_commute():
    rng = np.random.default_rng(1)
    prior = prior_for(3, rng)
    reads = [(rng.choice(N, 3, replace=False), 0) for _ in range(5)]
    a = make_model(3, SHAPE, prior, BERN)
    b = a.copy()
    for r in reads:
        a.update(*r)
    for r in reads[::-1]:
        b.update(*r)
    assert_allclose(a.probabilities(), b.probabilities(), rtol=0, atol=1e-12)


# -- conservation --------------------------------------------------------------------------


@SETTINGS
@given(
    seed=st.integers(0, 2**32 - 1),
    scenario=st.sampled_from([6, 7, 8, 9, 10]),
    form=st.sampled_from(B.FORMS),
)
def test_known_number_maps_and_absent_sum_to_one(seed, scenario, form):
    rng = np.random.default_rng(seed)
    model = make_model(scenario, SHAPE, prior_for(scenario, rng), sensor_for(scenario), form)
    for _ in range(20):
        model.update(*random_reading(scenario, rng))
        p = model.probabilities()
        assert np.all(p >= 0.0)
        assert_allclose(p.sum(axis=(1, 2)) + model.absent_probability(), 1.0, rtol=0, atol=1e-12)


def test_unknown_number_probabilities_stay_in_range():
    rng = np.random.default_rng(2)
    for scenario in (1, 2, 3, 4, 5):
        model = make_model(scenario, SHAPE, prior_for(scenario, rng), sensor_for(scenario))
        for _ in range(50):
            model.update(*random_reading(scenario, rng))
        p = model.probabilities()
        assert np.all(p >= 0.0) and np.all(p.sum(axis=0) <= 1.0 + 1e-12)


# -- monotonicity ----------------------------------------------------------------------------


@pytest.mark.parametrize('scenario', [1, 2, 3, 6, 7, 8])
@pytest.mark.parametrize('form', B.FORMS)
def test_hit_raises_and_miss_lowers_the_observed_cell(scenario, form):
    rng = np.random.default_rng(scenario)
    prior = prior_for(scenario, rng)
    cells = np.array([5])
    for outcome, sign in ((1, 1), (0, -1)):
        model = make_model(scenario, SHAPE, prior, BERN, form)
        before = model.probabilities()
        out = outcome if scenario in B.WHOLE_FOOTPRINT else np.array([outcome])
        model.update(cells, out)
        after = model.probabilities()
        assert sign * (after[0].flat[5] - before[0].flat[5]) > 1e-6
        others = np.delete(np.arange(N), 5)
        if scenario >= 6:  # the other cells move the other way (Figure 2-2, right)
            assert np.all(sign * (after[0].flat[others] - before[0].flat[others]) < 0)
        else:  # independent cells: the others do not move
            assert np.array_equal(after[0].flat[others], before[0].flat[others])


@pytest.mark.parametrize('scenario', [4, 9])
def test_reported_type_rises_other_types_fall(scenario):
    rng = np.random.default_rng(0)
    model = make_model(scenario, SHAPE, prior_for(scenario, rng), CAT)
    before = model.probabilities()[:, 0, 1]
    model.update([1], [2])
    after = model.probabilities()[:, 0, 1]
    assert after[1] > before[1] and after[0] < before[0]


# -- special cases ---------------------------------------------------------------------------


def test_scenario_1_is_scenario_3_with_one_cell():
    rng = np.random.default_rng(3)
    prior = prior_for(1, rng)
    a = make_model(1, SHAPE, prior, BERN)
    b = make_model(3, SHAPE, prior, BERN)
    for _ in range(30):
        cell = rng.integers(N, size=1)
        out = int(rng.integers(2))
        a.update(cell, [out])
        b.update(cell, out)
    assert_allclose(a.probabilities(), b.probabilities(), rtol=0, atol=1e-12)


def test_scenario_2_with_one_cell_is_scenario_1():
    rng = np.random.default_rng(4)
    prior = prior_for(1, rng)
    a = make_model(1, SHAPE, prior, BERN)
    b = make_model(2, SHAPE, prior, BERN)
    for _ in range(30):
        r = random_reading(1, rng)
        a.update(*r)
        b.update(*r)
    assert_allclose(a.probabilities(), b.probabilities(), rtol=0, atol=1e-12)


@pytest.mark.parametrize('unknown, known', [(1, 6), (2, 7)])
def test_bernoulli_scenarios_are_categorical_with_m_1(unknown, known):
    rng = np.random.default_rng(5)
    cat = S.CategoricalSensor.from_bernoulli(BERN.gamma, BERN.epsilon)
    up = prior_for(1, rng)
    kp = prior_for(6, rng)
    pairs = [
        (make_model(unknown, SHAPE, up, BERN), make_model(unknown + 3, SHAPE, up[None], cat)),
        (make_model(known, SHAPE, kp, BERN), make_model(known + 3, SHAPE, kp[None], cat)),
    ]
    for _ in range(30):
        r = random_reading(unknown, rng)
        for a, b in pairs:
            a.update(*r)
            b.update(*r)
    for a, b in pairs:  # (2-12) with m = 1 is (2-1); (2-39) with m = 1 is (2-22)
        assert_allclose(a.probabilities(), b.probabilities(), rtol=0, atol=1e-12)


def test_scenario_7_with_one_cell_is_scenario_6_and_8_with_one_cell_too():
    rng = np.random.default_rng(6)
    prior = prior_for(6, rng)
    models = [make_model(s, SHAPE, prior, RANGE, f) for s in (6, 7, 8) for f in B.FORMS]
    for _ in range(30):
        cell = rng.integers(N, size=1)
        out = int(rng.integers(2))
        xy = rng.uniform(0, 4, 2)
        for mdl in models:
            mdl.update(cell, out if mdl.scenario == 8 else [out], xy)
    for mdl in models[1:]:
        assert_allclose(mdl.probabilities(), models[0].probabilities(), rtol=0, atol=1e-12)


def test_relative_form_without_absent_would_be_wrong():
    """ERRATA 2: at prior mass 0.5, r / sum(r) is not the posterior; r / (sum(r) + r_absent) is."""
    prior = np.full(SHAPE, 0.5 / N)
    model = make_model(6, SHAPE, prior, BERN)
    model.update([0], [0])
    p = model.probabilities()[0]
    z = prior.flat[0] * (1 - BERN.gamma) + (1 - prior.flat[0]) * (1 - BERN.epsilon)
    assert p.flat[0] == pytest.approx(prior.flat[0] * (1 - BERN.gamma) / z, abs=1e-15)
    assert abs(p.sum() - 1.0) > 0.4


def test_cells_beyond_the_range_are_unchanged():
    prior = prior_for(2, np.random.default_rng(7))
    model = make_model(2, SHAPE, prior, RANGE)
    model.update([0, 11], [1, 1], sensor_xy=(0.5, 0.5))  # cell 11 is ~3.6 away
    p = model.probabilities()[0]
    assert p.flat[11] == pytest.approx(prior.flat[11], abs=1e-15)
    assert p.flat[0] > prior.flat[0]


def test_empty_footprint_is_a_no_op():
    model = make_model(7, SHAPE, prior_for(7, np.random.default_rng(8)), BERN)
    before = state_of(model)
    model.update(np.zeros(0, dtype=int), np.zeros(0, dtype=int))
    assert_same_state(model, before)


# -- degenerate rates -------------------------------------------------------------------------


@pytest.mark.parametrize('form', B.FORMS)
def test_perfect_false_alarm_rate_collapses_the_map(form):
    sensor = S.BernoulliSensor(0.8, 0.0)
    prior = np.full(SHAPE, 0.9 / N)
    model = make_model(7, SHAPE, prior, sensor, form)
    model.update([3, 4], [1, 0])
    p = model.probabilities()[0]
    assert p.flat[3] == pytest.approx(1.0, abs=1e-15)
    assert model.absent_probability()[0] == 0.0
    model.update([3], [0])  # later readings still work
    assert model.probabilities()[0].flat[3] == pytest.approx(1.0)
    # the map is the only target and it is surely in cell 3: a certain hit elsewhere is
    # impossible (with a second map whose region holds cell 5 it would be that map's target)
    before = state_of(model)
    with pytest.raises(ValueError, match='zero probability'):
        model.update([5], [1])
    assert_same_state(model, before)
    two = make_model(
        7, SHAPE, [prior, uniform_prior(SHAPE, Region(1, 1, 1, 1), 1.0)], sensor, form
    )
    two.update([3, 4], [1, 0])
    two.update([5], [1])  # cell 5 = (row 1, col 1): the second map's only cell
    assert two.probabilities()[0].flat[3] == pytest.approx(1.0)
    assert two.probabilities()[1].flat[5] == pytest.approx(1.0)


@pytest.mark.parametrize('form', B.FORMS)
def test_single_sensor_with_zero_false_alarms_collapses_onto_the_footprint(form):
    sensor = S.BernoulliSensor(0.7, 0.0)
    prior = np.full(SHAPE, 1.0 / (N + 4))
    model = make_model(8, SHAPE, prior, sensor, form)
    model.update([0, 1], 1)
    p = model.probabilities()[0]
    assert_allclose(p.flat[[0, 1]], 0.5, atol=1e-15)
    assert p.sum() == pytest.approx(1.0)


def test_categorical_collapse_when_only_one_type_explains():
    conf = np.array([[1.0, 0.0, 0.0], [0.0, 0.9, 0.1], [0.2, 0.0, 0.8]])
    sensor = S.CategoricalSensor(conf)
    prior = np.full((2,) + SHAPE, 0.4 / N)
    for form in B.FORMS:
        model = make_model(9, SHAPE, prior, sensor, form)
        model.update([2], [1])  # only type 1 can make a '1' report
        p = model.probabilities()
        assert p[0].flat[2] == pytest.approx(1.0)
        assert model.absent_probability()[0] == 0.0


@pytest.mark.parametrize('scenario', [1, 3, 8])
def test_impossible_reading_raises_and_keeps_the_state(scenario):
    sensor = S.BernoulliSensor(0.9, 0.0)
    prior = np.zeros(SHAPE)
    model = make_model(scenario, SHAPE, prior, sensor)
    before = state_of(model)
    with pytest.raises(ValueError, match='zero probability'):
        model.update([0], 1 if scenario in B.WHOLE_FOOTPRINT else [1])
    assert_same_state(model, before)


# -- long missions ---------------------------------------------------------------------------

LONG = [
    pytest.param(s, f, n, id=f'{s}-{f}-{n}')
    for s, f, n in [(2, 'relative', 100_000), (7, 'relative', 100_000), (10, 'relative', 100_000)]
    + [(s, 'relative', 10_000) for s in (1, 3, 4, 5, 6, 8, 9)]
    + [(s, 'full', 10_000) for s in (6, 7, 8, 9, 10)]
]


@pytest.mark.parametrize('scenario, form, n_obs', LONG)
def test_long_missions_neither_underflow_nor_drift(scenario, form, n_obs):
    shape = (2, 3)
    sensor = sensor_for(scenario)
    if scenario in (1, 2, 3):
        prior = np.full(shape, 0.5)
    elif scenario in (4, 5):
        prior = np.full((2,) + shape, 0.3)
    elif scenario in (6, 7, 8):
        prior = np.full(shape, 1.0 / 6)
    else:
        prior = np.full((2,) + shape, 0.5 / 6)
    model = make_model(scenario, shape, prior, sensor, form)
    # 40 % misses everywhere drive the weights down by thousands of decades (a linear map
    # would underflow to 0 for good); the 60 % hits on cell 0 that follow must win
    half = 2 * n_obs // 5
    cells_all = np.arange(6)
    for t in range(n_obs):
        hit = t >= half
        if scenario in B.SINGLE_CELL:
            cells = np.array([t % 6]) if not hit else np.array([0])
        else:
            cells = cells_all if not hit else np.array([0])
        if scenario in B.WHOLE_FOOTPRINT:
            out = int(hit)
        else:
            out = np.full(cells.size, int(hit))
        model.update(cells, out)
    p = model.probabilities()
    assert np.all(np.isfinite(p)) and np.all(p >= 0.0)
    assert p[0].flat[0] > 0.99  # the hits won: no information was lost to underflow
    if scenario >= 6:
        assert_allclose(p.sum(axis=(1, 2)) + model.absent_probability(), 1.0, rtol=0, atol=1e-9)


# -- found targets ---------------------------------------------------------------------------


def test_found_maps_at_the_arg_max_of_maps_still_searched():
    probs = np.zeros((3,) + SHAPE)
    probs[0].flat[4] = 0.95
    probs[1].flat[7] = 0.5
    probs[2].flat[9] = 0.91
    assert found.found_maps(probs, [True, True, True]) == [(0, 4, 0.95), (2, 9, 0.91)]
    assert found.found_maps(probs, [False, True, True]) == [(2, 9, 0.91)]
    # the threshold is inclusive: a map exactly at it is found
    assert found.found_maps(probs, [True, True, True], threshold=0.5) == [
        (0, 4, 0.95),
        (1, 7, 0.5),
        (2, 9, 0.91),
    ]


def test_found_cells_skips_declared_cells():
    probs = np.zeros((2,) + SHAPE)
    probs[0].flat[3] = 0.92
    probs[1].flat[3] = 0.01
    probs[1].flat[8] = 0.97
    declared = np.zeros(N, dtype=bool)
    assert found.found_cells(probs, declared) == [(3, 0.92), (8, 0.97)]
    declared[8] = True
    assert found.found_cells(probs, declared) == [(3, 0.92)]


def test_belief_model_passes_the_threshold_after_repeated_hits():
    model = make_model(6, SHAPE, np.full(SHAPE, 1.0 / N), BERN)
    hits = []
    for _ in range(5):
        model.update([6], [1])
        hits = found.found_maps(model.probabilities(), [True])
        if hits:
            break
    assert [(k, q) for k, q, _ in hits] == [(0, 6)]


@pytest.mark.parametrize(
    'call, match',
    [
        pytest.param(lambda: found.found_maps(np.zeros((2, 2)), [True]), 'n_maps', id='shape'),
        pytest.param(
            lambda: found.found_maps(np.zeros((1, 2, 2)), [True], threshold=0.0),
            'threshold',
            id='threshold',
        ),
        pytest.param(
            lambda: found.found_maps(np.zeros((1, 2, 2)), [True, False]),
            'searching',
            id='searching',
        ),
        pytest.param(
            lambda: found.found_cells(np.zeros((1, 2, 2)), np.zeros(3, bool)),
            'declared',
            id='declared',
        ),
    ],
)
def test_found_rejects(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_copy_is_independent():
    model = make_model(7, SHAPE, prior_for(7, np.random.default_rng(9)), BERN)
    clone = model.copy()
    clone.update([0, 1], [1, 1])
    assert not np.array_equal(clone.probabilities(), model.probabilities())
    assert clone.sensor is model.sensor


def test_priors_helpers():
    p = uniform_prior((4, 5), Region(2, 1, 3, 2), mass=0.6)
    assert (
        p.sum() == pytest.approx(0.6)
        and np.count_nonzero(p) == 6
        and p[1, 2] == pytest.approx(0.1)
    )
    v = virtual_target_prior((4, 5), 0.5)
    assert v.sum() == pytest.approx(0.5) and np.all(v == v.flat[0])
    with pytest.raises(ValueError, match='region'):
        uniform_prior((4, 5), Region(0, 3, 1, 2))
    with pytest.raises(ValueError, match='mass'):
        uniform_prior((4, 5), mass=1.5)


# -- validation: every branch, state unchanged ------------------------------------------------


@pytest.mark.parametrize(
    'scenario, cells, outcomes, xy, match',
    [
        pytest.param(2, [0, 12], [0, 1], None, 'in the grid', id='cell-outside'),
        pytest.param(2, [-1], [0], None, 'in the grid', id='cell-negative'),
        pytest.param(2, [1, 1], [0, 1], None, 'repeat', id='cell-duplicate'),
        pytest.param(2, np.array([0.0]), [0], None, 'integer', id='cell-float'),
        pytest.param(2, [[0]], [[0]], None, '1-D', id='cell-2d'),
        pytest.param(2, [0, 1], [0], None, 'shape', id='outcomes-length'),
        pytest.param(2, [0], [2], None, r'\[0, 1\]', id='outcome-range'),
        pytest.param(2, [0], np.array([0.5]), None, 'integers', id='outcome-float'),
        pytest.param(1, [0, 1], [0, 1], None, 'single-cell', id='single-cell'),
        pytest.param(3, [0, 1], [1, 0], None, 'one int', id='single-sensor-array'),
        pytest.param(3, [], 1, None, 'empty', id='single-sensor-empty'),
        pytest.param(5, [0], [3], None, r'\[0, 2\]', id='class-range'),
        pytest.param(7, [0], [0], [np.nan, 0.0], 'sensor_xy', id='xy-nan'),
        pytest.param(9, [0], [-1], None, r'\[0, 2\]', id='class-negative'),
        pytest.param(10, [0, 1], [0, 1], [1.0], 'sensor_xy', id='xy-shape'),
    ],
)
def test_bad_readings_raise_and_keep_the_state(scenario, cells, outcomes, xy, match):
    model = make_model(
        scenario, SHAPE, prior_for(scenario, np.random.default_rng(0)), sensor_for(scenario)
    )
    before = state_of(model)
    with pytest.raises(ValueError, match=match):
        model.update(cells, outcomes, xy)
    assert_same_state(model, before)


def test_range_sensor_without_position_raises_and_keeps_the_state():
    model = make_model(7, SHAPE, prior_for(7, np.random.default_rng(0)), RANGE)
    before = state_of(model)
    with pytest.raises(ValueError, match='sensor_xy'):
        model.update([0], [1])
    assert_same_state(model, before)


def test_impossible_scan_keeps_the_state():
    conf = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    prior = np.zeros((2,) + SHAPE)
    prior[0].flat[0] = 0.5
    for form in B.FORMS:
        model = make_model(10, SHAPE, prior, S.CategoricalSensor(conf), form)
        before = state_of(model)
        with pytest.raises(ValueError, match='zero probability'):
            model.update([0, 1], [1, 2])  # type 2 cannot be in cell 1
        assert_same_state(model, before)


@pytest.mark.parametrize(
    'scenario, priors, sensor, match',
    [
        pytest.param(1, np.full(SHAPE, 1.2), BERN, r'\[0, 1\]', id='prob-high'),
        pytest.param(1, np.full(SHAPE, -0.1), BERN, r'\[0, 1\]', id='prob-negative'),
        pytest.param(1, np.full(SHAPE, np.nan), BERN, r'\[0, 1\]', id='prob-nan'),
        pytest.param(2, np.full((2, 2), 0.5), BERN, 'shape', id='prior-shape'),
        pytest.param(4, np.full((2,) + SHAPE, 0.6), CAT, 'sum to <= 1', id='types-per-cell'),
        pytest.param(4, np.full((3,) + SHAPE, 0.1), CAT, 'shape', id='types-count'),
        pytest.param(6, np.full(SHAPE, 0.1), BERN, 'sums to', id='map-mass'),
        pytest.param(6, np.full((2, 2), 0.1), BERN, 'shape', id='known-shape'),
        pytest.param(
            9,
            np.pad(np.full((2, 1, 1), 0.6), ((0, 0), (0, 2), (0, 3))),
            CAT,
            'sum to <= 1',
            id='known-types-per-cell',
        ),
        pytest.param(
            9, np.full((1,) + SHAPE, 0.05), CAT, 'one map per type', id='known-types-count'
        ),
        pytest.param(2, np.full(SHAPE, 0.5), CAT, 'Bernoulli', id='sensor-kind-bern'),
        pytest.param(5, np.full((2,) + SHAPE, 0.3), BERN, 'categorical', id='sensor-kind-cat'),
    ],
)
def test_bad_models_are_rejected(scenario, priors, sensor, match):
    with pytest.raises(ValueError, match=match):
        make_model(scenario, SHAPE, priors, sensor)


@pytest.mark.parametrize(
    'kwargs, match',
    [
        pytest.param(dict(scenario=0), 'scenario', id='scenario-0'),
        pytest.param(dict(scenario=11), 'scenario', id='scenario-11'),
        pytest.param(dict(scenario=2.5), 'scenario', id='scenario-float'),
        pytest.param(dict(scenario='x'), 'scenario', id='scenario-str'),
        pytest.param(dict(scenario=6, form='sparse'), 'form', id='form'),
        pytest.param(dict(scenario=6, shape=(0, 4)), 'shape', id='shape'),
    ],
)
def test_make_model_rejects(kwargs, match):
    args = dict(scenario=6, shape=SHAPE, priors=np.full(SHAPE, 0.01), sensor=BERN, form='relative')
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        make_model(**args)
