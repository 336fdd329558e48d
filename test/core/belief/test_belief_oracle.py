"""Every scenario against brute-force enumeration of the joint hypotheses
(:mod:`coopsearch_tools.oracle`).

Scenarios 1, 2, 4-7 are exact Bayes rules and must match the oracle to 1e-9, in both forms; so
must scenario 3 for one reading (and for sequences whose detections do not overlap) and
scenario 8 for one map (and for the first reading with several).  Scenarios 9 and 10 are the
thesis's marginal rules: exact only when the types' supports are disjoint (tested), otherwise
measured by ``coopsearch deviations`` (:mod:`coopsearch_tools.model_deviations`, numbers in
docs/models.md).  The degenerate rates are in test_degenerate_rates.py.
"""

import numpy as np
import pytest
from belief_strategies import (
    SHAPES,
    SMALL_SHAPES,
    bernoulli_sensors,
    categorical_sensors,
    known_priors,
    probs,
    rate,
    readings,
)
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from coopsearch_agent.core import sensors as S
from coopsearch_agent.core.belief.factory import make_model
from coopsearch_tools.oracle import JointOracle

TOL = 1e-9
SETTINGS = settings(max_examples=40, deadline=None)
FORMS = ['relative', 'full']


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
    # P(reading) of an impossible reading is 0, and updating with it raises, unchanged
    o = JointOracle.unknown((1, 2), [[0.0, 0.4]])
    sensor = S.BernoulliSensor(g, 0.0)
    assert o.probability(sensor, [0], [1]) == 0.0
    assert o.probability(sensor, [1], [1]) == pytest.approx(0.4 * g, abs=1e-15)
    with pytest.raises(ValueError, match='impossible'):
        o.update(sensor, [0], [1])
    assert_allclose(o.cell_marginals(1).ravel(), [0.0, 0.4], atol=1e-15)
    # a mass within SURE_MASS_TOL of 1 has no absent hypothesis; a mass below it has one
    maps, absent = JointOracle.known((1, 2), [[0.7, 0.3 - 1e-12]]).map_marginals()
    assert absent[0] == 0.0
    maps, absent = JointOracle.known((1, 2), [[0.7, 0.2]]).map_marginals()
    assert absent[0] == pytest.approx(0.1, abs=1e-15)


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


@SETTINGS
@given(data=st.data(), form=st.sampled_from(FORMS), n_maps=st.sampled_from([2, 3]))
def test_known_single_sensor_with_several_maps_is_exact_for_one_reading(data, form, n_maps):
    """Disjoint regions are independent a priori: the first reading's marginals are exact
    even when the footprint meets several regions (after a detection the maps are coupled,
    measured by ``coopsearch deviations``)."""
    shape = data.draw(st.sampled_from(SHAPES))
    maps = known_priors(data.draw, shape, n_maps)
    sensor = data.draw(bernoulli_sensors())
    reads = data.draw(readings(shape, single_sensor=True, max_readings=1))
    model = make_model(8, shape, maps, sensor, form=form)
    oracle = JointOracle.known(shape, maps)
    run(model, oracle, sensor, reads, single=True)
    want, absent = oracle.map_marginals()
    assert_allclose(model.probabilities(), want, rtol=0, atol=TOL)
    assert_allclose(model.absent_probability(), absent, rtol=0, atol=TOL)
