"""Every scenario against brute-force enumeration of the joint hypotheses (belief_oracle).

Scenarios 1-8 are exact Bayes rules and must match the oracle to 1e-9, in both forms.
Scenarios 9 and 10 are the thesis's marginal rules: exact only when the types' supports
are disjoint (tested), otherwise measured (``marginal_deviation``, numbers in
docs/models.md).
"""

import numpy as np
import pytest
from belief_oracle import JointOracle, marginal_deviation
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from coopsearch_agent.core import sensors as S
from coopsearch_agent.core.belief.factory import make_model

TOL = 1e-9
SETTINGS = settings(max_examples=40, deadline=None)
SHAPES = [(2, 3), (3, 2), (3, 3), (1, 4)]
SMALL_SHAPES = [(2, 2), (2, 3), (1, 4)]  # for (m+1)^cells enumerations
FORMS = ['relative', 'full']


def rate(lo, hi):
    return st.floats(lo, hi, allow_nan=False)


@st.composite
def bernoulli_sensors(draw):
    if draw(st.booleans()):
        return S.BernoulliSensor(draw(rate(0.5, 0.99)), draw(rate(0.01, 0.5)))
    return S.RangeBernoulliSensor(
        draw(rate(0.5, 0.99)), draw(rate(0.01, 0.5)), draw(rate(0.8, 3.0))
    )


@st.composite
def categorical_sensors(draw, m):
    k = m + 1
    rows = []
    for j in range(k):
        diag = draw(rate(0.5, 0.95))
        rest = np.array([draw(rate(0.05, 1.0)) for _ in range(k - 1)])
        rest = rest / rest.sum() * (1 - diag)
        rows.append(np.insert(rest, j, diag))
    conf = np.array(rows)
    if draw(st.booleans()):
        return S.CategoricalSensor(conf)
    return S.RangeCategoricalSensor(conf, draw(rate(0.8, 3.0)))


@st.composite
def readings(draw, shape, single_cell=False, single_sensor=False, n_classes=2, max_readings=4):
    h, w = shape
    n = h * w
    out = []
    for _ in range(draw(st.integers(1, max_readings))):
        size = 1 if single_cell else draw(st.integers(1, min(4, n)))
        cells = np.array(draw(st.permutations(range(n)))[:size], dtype=np.int64)
        if single_sensor:
            outcomes = draw(st.integers(0, 1))
        else:
            outcomes = np.array(
                [draw(st.integers(0, n_classes - 1)) for _ in range(size)], dtype=np.int64
            )
        xy = np.array([draw(rate(0.0, w)), draw(rate(0.0, h))])
        out.append((cells, outcomes, xy))
    return out


def probs(draw, size, lo=0.01, hi=0.99):
    return np.array([draw(rate(lo, hi)) for _ in range(size)])


def known_priors(draw, shape, n_maps, typed=False):
    """Disjoint supports: each cell belongs to at most one map's region."""
    n = shape[0] * shape[1]
    owner = np.array([draw(st.integers(-1, n_maps - 1)) for _ in range(n)])
    seats = draw(st.permutations(range(n)))[:n_maps]
    owner[seats] = np.arange(n_maps)  # every map owns at least one cell
    maps = np.zeros((n_maps, n))
    for k in range(n_maps):
        wgt = probs(draw, n, 0.05, 1.0) * (owner == k)
        mass = 1.0 if draw(st.booleans()) else draw(rate(0.2, 1.0))
        maps[k] = wgt / wgt.sum() * mass
    return maps.reshape((n_maps,) + tuple(shape))


def run(model, oracle, sensor, reads, single=False):
    for cells, outcomes, xy in reads:
        model.update(cells, outcomes, xy)
        oracle.update(sensor, cells, outcomes, xy, single=single)


# -- the oracle itself --------------------------------------------------------------------


def test_oracle_reproduces_bayes_by_hand():
    p, g, e = 0.3, 0.9, 0.2
    o = JointOracle.unknown((1, 1), [[p]])
    o.update(S.BernoulliSensor(g, e), [0], [1])
    assert o.cell_marginals(1)[0, 0, 0] == pytest.approx(p * g / (p * g + (1 - p) * e), abs=1e-15)
    o = JointOracle.known((1, 2), [[0.5, 0.3]])
    o.update(S.BernoulliSensor(g, e), [0], [0])
    maps, absent = o.map_marginals()
    z = 0.5 * (1 - g) + 0.5 * (1 - e)
    assert_allclose(maps.ravel(), [0.5 * (1 - g) / z, 0.3 * (1 - e) / z], atol=1e-15)
    assert absent[0] == pytest.approx(0.2 * (1 - e) / z, abs=1e-15)


# -- unknown number of targets --------------------------------------------------------------


@SETTINGS
@given(data=st.data(), scenario=st.sampled_from([1, 2]))
def test_unknown_bernoulli_matches_oracle(data, scenario):
    shape = data.draw(st.sampled_from(SHAPES))
    n = shape[0] * shape[1]
    prior = probs(data.draw, n)
    sensor = data.draw(bernoulli_sensors())
    reads = data.draw(readings(shape, single_cell=scenario == 1))
    model = make_model(scenario, shape, prior.reshape(shape), sensor)
    oracle = JointOracle.unknown(shape, prior[None])
    run(model, oracle, sensor, reads)
    assert_allclose(model.probabilities(), oracle.cell_marginals(1), rtol=0, atol=TOL)


@SETTINGS
@given(data=st.data())
def test_single_sensor_one_reading_matches_oracle(data):
    shape = data.draw(st.sampled_from(SHAPES))
    n = shape[0] * shape[1]
    prior = probs(data.draw, n, 0.0, 1.0)
    sensor = data.draw(bernoulli_sensors())
    reads = data.draw(readings(shape, single_sensor=True, max_readings=1))
    model = make_model(3, shape, prior.reshape(shape), sensor)
    oracle = JointOracle.unknown(shape, prior[None])
    run(model, oracle, sensor, reads, single=True)
    assert_allclose(model.probabilities(), oracle.cell_marginals(1), rtol=0, atol=TOL)


@SETTINGS
@given(data=st.data())
def test_single_sensor_sequences_match_oracle_when_detections_do_not_overlap(data):
    """Exact case of scenario 3 over several readings: each detection's footprint is
    disjoint from every other reading's (misses factorise over cells and may overlap)."""
    shape = data.draw(st.sampled_from(SHAPES))
    n = shape[0] * shape[1]
    prior = probs(data.draw, n)
    sensor = data.draw(bernoulli_sensors())
    order = list(data.draw(st.permutations(range(n))))
    reads = []
    for _ in range(data.draw(st.integers(0, 2))):
        size = data.draw(st.integers(1, 2))
        if len(order) <= size:
            break
        reads.append((np.array(order[:size]), 1))
        order = order[size:]
    for _ in range(data.draw(st.integers(1, 3))):
        size = data.draw(st.integers(1, min(3, len(order))))
        reads.append((np.array(data.draw(st.permutations(order))[:size]), 0))
    reads = [
        (c, o, np.array([data.draw(rate(0, shape[1])), data.draw(rate(0, shape[0]))]))
        for c, o in data.draw(st.permutations(reads))
    ]
    model = make_model(3, shape, prior.reshape(shape), sensor)
    oracle = JointOracle.unknown(shape, prior[None])
    run(model, oracle, sensor, reads, single=True)
    assert_allclose(model.probabilities(), oracle.cell_marginals(1), rtol=0, atol=TOL)


def test_single_sensor_overlapping_detections_are_approximate():
    """After a detection the footprint's cells are dependent; an independent-cell map
    cannot represent it, so a second overlapping reading deviates (docs/models.md)."""
    shape = (1, 3)
    prior = np.array([0.3, 0.5, 0.4])
    sensor = S.BernoulliSensor(0.9, 0.1)
    model = make_model(3, shape, prior.reshape(shape), sensor)
    oracle = JointOracle.unknown(shape, prior[None])
    for cells, out in [([0, 1], 1), ([1, 2], 0)]:
        model.update(cells, out)
        oracle.update(sensor, cells, out, single=True)
    dev = np.abs(model.probabilities() - oracle.cell_marginals(1)).max()
    assert 1e-3 < dev < 0.2


@SETTINGS
@given(data=st.data(), scenario=st.sampled_from([4, 5]), m=st.sampled_from([1, 2]))
def test_unknown_categorical_matches_oracle(data, scenario, m):
    shape = data.draw(st.sampled_from(SMALL_SHAPES))
    n = shape[0] * shape[1]
    raw = np.array([probs(data.draw, n, 0.01, 1.0) for _ in range(m + 1)])
    prior = (raw / raw.sum(axis=0))[1:]  # per cell the types sum to < 1
    sensor = data.draw(categorical_sensors(m))
    reads = data.draw(readings(shape, single_cell=scenario == 4, n_classes=m + 1))
    model = make_model(scenario, shape, prior.reshape((m,) + shape), sensor)
    oracle = JointOracle.unknown(shape, prior)
    run(model, oracle, sensor, reads)
    assert_allclose(model.probabilities(), oracle.cell_marginals(m), rtol=0, atol=TOL)


# -- known number of targets ----------------------------------------------------------------


@SETTINGS
@given(
    data=st.data(),
    scenario=st.sampled_from([6, 7]),
    form=st.sampled_from(FORMS),
    n_maps=st.sampled_from([1, 2]),
)
def test_known_multi_sensor_matches_oracle(data, scenario, form, n_maps):
    shape = data.draw(st.sampled_from(SHAPES))
    maps = known_priors(data.draw, shape, n_maps)
    sensor = data.draw(bernoulli_sensors())
    reads = data.draw(readings(shape, single_cell=scenario == 6))
    model = make_model(scenario, shape, maps, sensor, form=form)
    oracle = JointOracle.known(shape, maps)
    run(model, oracle, sensor, reads)
    want, absent = oracle.map_marginals()
    assert_allclose(model.probabilities(), want, rtol=0, atol=TOL)
    assert_allclose(model.absent_probability(), absent, rtol=0, atol=TOL)


@SETTINGS
@given(data=st.data(), form=st.sampled_from(FORMS))
def test_known_single_sensor_matches_oracle(data, form):
    shape = data.draw(st.sampled_from(SHAPES))
    maps = known_priors(data.draw, shape, 1)
    sensor = data.draw(bernoulli_sensors())
    reads = data.draw(readings(shape, single_sensor=True))
    model = make_model(8, shape, maps, sensor, form=form)
    oracle = JointOracle.known(shape, maps)
    run(model, oracle, sensor, reads, single=True)
    want, absent = oracle.map_marginals()
    assert_allclose(model.probabilities(), want, rtol=0, atol=TOL)
    assert_allclose(model.absent_probability(), absent, rtol=0, atol=TOL)


@SETTINGS
@given(data=st.data(), scenario=st.sampled_from([9, 10]), form=st.sampled_from(FORMS))
def test_known_categorical_is_exact_for_disjoint_supports(data, scenario, form):
    shape = data.draw(st.sampled_from(SHAPES))
    m = 2
    maps = known_priors(data.draw, shape, m)
    sensor = data.draw(categorical_sensors(m))
    reads = data.draw(readings(shape, single_cell=scenario == 9, n_classes=m + 1))
    model = make_model(scenario, shape, maps, sensor, form=form)
    oracle = JointOracle.known(shape, maps, typed=True)
    run(model, oracle, sensor, reads)
    want, absent = oracle.map_marginals()
    assert_allclose(model.probabilities(), want, rtol=0, atol=TOL)
    assert_allclose(model.absent_probability(), absent, rtol=0, atol=TOL)


@SETTINGS
@given(data=st.data(), scenario=st.sampled_from([9, 10]))
def test_known_categorical_full_and_relative_forms_agree(data, scenario):
    shape = data.draw(st.sampled_from(SHAPES))
    m = 2
    n = shape[0] * shape[1]
    raw = np.array([probs(data.draw, n, 0.05, 1.0) for _ in range(m)])
    maps = (raw / raw.sum(axis=1, keepdims=True) * data.draw(rate(0.3, 1.0)) / m).reshape(
        (m,) + shape
    )
    sensor = data.draw(categorical_sensors(m))
    reads = data.draw(readings(shape, single_cell=scenario == 9, n_classes=m + 1))
    rel = make_model(scenario, shape, maps, sensor, form='relative')
    full = make_model(scenario, shape, maps, sensor, form='full')
    for cells, outcomes, xy in reads:
        rel.update(cells, outcomes, xy)
        full.update(cells, outcomes, xy)
    assert_allclose(rel.probabilities(), full.probabilities(), rtol=0, atol=TOL)
    assert_allclose(rel.absent_probability(), full.absent_probability(), rtol=0, atol=TOL)


@pytest.mark.parametrize('scenario', [9, 10])
def test_marginal_deviation_is_measured_and_finite(scenario):
    res = marginal_deviation(scenario, np.random.default_rng(0), n_trials=6, n_readings=4)
    assert res['n'] == 6 * 4 * 2 * 9
    assert all(np.isfinite(v) for v in res.values())
    # overlapping supports: the marginal rule is an approximation, but not a wild one
    assert 1e-6 < res['max'] < 0.5
    assert res['median'] <= res['p95'] <= res['max']
