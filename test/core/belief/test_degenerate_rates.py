"""Every scenario at the degenerate rates, against the brute-force oracle.

epsilon = 0 (no false alarms: a hit is certain), gamma = 1 (no missed detections: a miss is
certain), epsilon = gamma = 0.5 (a sensor without information), the perfect sensor (1, 0),
and the categorical analogues (exact zeros in the confusion matrix).  For every scenario:

* a reading that has positive probability under the exact joint model is accepted, and where
  the rule is exact (docs/models.md) the posterior is the oracle's;
* where the rule is exact, a reading of probability 0 raises ``ValueError`` and leaves the
  model bit for bit as it was;
* where the rule approximates the joint (scenario 3 after a detection, several maps in
  scenario 8 after the first reading, the virtual-target map), a possible reading is still
  never refused, and a refused one changes nothing.  Scenarios 9 and 10 are tested with the
  disjoint supports of a mission; with shared supports the thesis's marginal rule can refuse
  a possible reading (the last test documents it).
"""

import numpy as np
import pytest
from belief_strategies import (
    SHAPES,
    SMALL_SHAPES,
    degenerate_bernoulli_sensors,
    degenerate_categorical_sensors,
    known_priors,
    readings,
    unknown_priors,
    with_virtual_map,
)
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from coopsearch_agent.core import sensors as S
from coopsearch_agent.core.belief.base import FORMS, KNOWN_NUMBER
from coopsearch_agent.core.belief.factory import make_model
from coopsearch_tools.oracle import JointOracle

TOL = 1e-9
SETTINGS = settings(max_examples=60, deadline=None)


def snapshot(model):
    """Everything a caller can see of the model, as bytes (bit-for-bit comparison)."""
    out = [model.probabilities().tobytes(), model.n_updates]
    if model.scenario in KNOWN_NUMBER:
        out.append(model.absent_probability().tobytes())
    return out


def marginals(oracle, model):
    if model.scenario in KNOWN_NUMBER:
        return oracle.map_marginals()
    return oracle.cell_marginals(model.n_maps), None


def fuse(model, oracle, sensor, reads, *, exact, single=False):
    """Feed ``reads`` to both; check acceptance, refusal and (``exact``) the posterior.

    ``exact`` is the number of leading readings for which the rule is exact (``None``: all).
    Stops at the first impossible reading that an approximate rule accepts: the model has
    then left the oracle's support, which approximate rules are allowed to do.
    """
    for i, (cells, outcomes, xy) in enumerate(reads):
        is_exact = exact is None or i < exact
        possible = oracle.probability(sensor, cells, outcomes, xy, single) > 0.0
        before = snapshot(model)
        if possible:
            model.update(cells, outcomes, xy)  # must not raise
            oracle.update(sensor, cells, outcomes, xy, single)
            if is_exact:
                want, absent = marginals(oracle, model)
                assert_allclose(model.probabilities(), want, rtol=0, atol=TOL)
                if absent is not None:
                    assert_allclose(model.absent_probability(), absent, rtol=0, atol=TOL)
            continue
        if is_exact:
            with pytest.raises(ValueError, match='zero probability'):
                model.update(cells, outcomes, xy)
            assert snapshot(model) == before
            continue
        try:
            model.update(cells, outcomes, xy)
        except ValueError:
            assert snapshot(model) == before
            continue
        return


# -- unknown number of targets (1-5) -----------------------------------------------------------


@SETTINGS
@given(data=st.data(), scenario=st.sampled_from([1, 2]))
def test_unknown_bernoulli_at_degenerate_rates(data, scenario):
    shape = data.draw(st.sampled_from(SHAPES))
    prior = unknown_priors(data.draw, shape[0] * shape[1], degenerate=True)
    sensor = data.draw(degenerate_bernoulli_sensors())
    reads = data.draw(readings(shape, single_cell=scenario == 1))
    model = make_model(scenario, shape, prior[0].reshape(shape), sensor)
    fuse(model, JointOracle.unknown(shape, prior), sensor, reads, exact=None)


@SETTINGS
@given(data=st.data(), scenario=st.sampled_from([4, 5]), m=st.sampled_from([1, 2]))
def test_unknown_categorical_at_degenerate_rates(data, scenario, m):
    shape = data.draw(st.sampled_from(SMALL_SHAPES))
    prior = unknown_priors(data.draw, shape[0] * shape[1], m, degenerate=True)
    sensor = data.draw(degenerate_categorical_sensors(m))
    reads = data.draw(readings(shape, single_cell=scenario == 4, n_classes=m + 1))
    model = make_model(scenario, shape, prior.reshape((m,) + shape), sensor)
    fuse(model, JointOracle.unknown(shape, prior), sensor, reads, exact=None)


@SETTINGS
@given(data=st.data())
def test_single_sensor_unknown_at_degenerate_rates(data):
    """Scenario 3: exact for the first reading; after a detection the cells are dependent."""
    shape = data.draw(st.sampled_from(SHAPES))
    prior = unknown_priors(data.draw, shape[0] * shape[1], degenerate=True)
    sensor = data.draw(degenerate_bernoulli_sensors())
    reads = data.draw(readings(shape, single_sensor=True))
    model = make_model(3, shape, prior[0].reshape(shape), sensor)
    fuse(model, JointOracle.unknown(shape, prior), sensor, reads, exact=1, single=True)


# -- known number of targets (6-10) ------------------------------------------------------------


@SETTINGS
@given(
    data=st.data(),
    scenario=st.sampled_from([6, 7]),
    form=st.sampled_from(FORMS),
    n_maps=st.sampled_from([1, 2, 3]),
)
def test_known_multi_sensor_at_degenerate_rates(data, scenario, form, n_maps):
    """Disjoint regions: exact for every sequence, impossible readings refused."""
    shape = data.draw(st.sampled_from(SHAPES))
    maps = known_priors(data.draw, shape, n_maps)
    sensor = data.draw(degenerate_bernoulli_sensors())
    reads = data.draw(readings(shape, single_cell=scenario == 6))
    model = make_model(scenario, shape, maps, sensor, form=form)
    fuse(model, JointOracle.known(shape, maps), sensor, reads, exact=None)


@SETTINGS
@given(data=st.data(), form=st.sampled_from(FORMS), n_maps=st.sampled_from([1, 2]))
def test_known_single_sensor_at_degenerate_rates(data, form, n_maps):
    """Scenario 8: exact for every sequence with one map; with several (disjoint) maps exact
    for the first reading, after which a detection couples them."""
    shape = data.draw(st.sampled_from(SHAPES))
    maps = known_priors(data.draw, shape, n_maps)
    sensor = data.draw(degenerate_bernoulli_sensors())
    reads = data.draw(readings(shape, single_sensor=True))
    model = make_model(8, shape, maps, sensor, form=form)
    exact = None if n_maps == 1 else 1
    fuse(model, JointOracle.known(shape, maps), sensor, reads, exact=exact, single=True)


@SETTINGS
@given(data=st.data(), scenario=st.sampled_from([6, 7, 8]), form=st.sampled_from(FORMS))
def test_known_with_the_virtual_map_never_refuses_a_possible_reading(data, scenario, form):
    """The virtual target overlaps every region: an approximation, but a reading that the
    joint model (at most one target per cell) allows is always accepted."""
    shape = data.draw(st.sampled_from(SHAPES))
    maps = with_virtual_map(
        data.draw, known_priors(data.draw, shape, data.draw(st.integers(1, 2)))
    )
    sensor = data.draw(degenerate_bernoulli_sensors())
    single = scenario == 8
    reads = data.draw(readings(shape, single_cell=scenario == 6, single_sensor=single))
    model = make_model(scenario, shape, maps, sensor, form=form)
    fuse(model, JointOracle.known(shape, maps), sensor, reads, exact=0, single=single)


@SETTINGS
@given(data=st.data(), scenario=st.sampled_from([9, 10]), form=st.sampled_from(FORMS))
def test_known_categorical_at_degenerate_rates_disjoint_supports(data, scenario, form):
    shape = data.draw(st.sampled_from(SHAPES))
    maps = known_priors(data.draw, shape, 2)
    sensor = data.draw(degenerate_categorical_sensors(2))
    reads = data.draw(readings(shape, single_cell=scenario == 9, n_classes=3))
    model = make_model(scenario, shape, maps, sensor, form=form)
    fuse(model, JointOracle.known(shape, maps, typed=True), sensor, reads, exact=None)


def test_marginal_rule_with_shared_supports_can_refuse_a_possible_reading():
    """The limit of the thesis's marginal rule (ERRATA 4), kept as stated: with shared supports
    its type maps can sum above 1 in a cell, and a later reading there then has "zero
    probability" although the joint model allows it.  A mission that draws its regions
    cannot get there: they are disjoint, where the rule is exact (tested above).

    1 x 4 grid, type 1 in {0, 1}, type 2 in {0, 2}, both present, at most one per cell: the
    joint is (t1, t2) in {(0, 2), (1, 0), (1, 2)}, marginals 1/3, 2/3 and 1/3, 2/3.  A classifier
    at cell 0 never reports a target as "none"; at cell 1 (range 2) it sometimes does.  The
    reading "none" at 1 then "none" at 0 is explained by (1, 2)."""
    c0 = np.array([[0.5, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    sensor = S.RangeCategoricalSensor(c0, 2.0)
    raw = np.array([[0.5, 0.5, 0.0, 0.0], [0.5, 0.0, 0.5, 0.0]])
    oracle = JointOracle.known((1, 4), raw, typed=True)
    start, _ = oracle.map_marginals()
    assert_allclose(start[:, 0], [[1 / 3, 2 / 3, 0, 0], [1 / 3, 0, 2 / 3, 0]], atol=1e-15)
    xy = np.array([0.5, 0.5])
    assert oracle.probability(sensor, [1, 0], [0, 0], xy) > 0.0
    model = make_model(10, (1, 4), start, sensor)
    before = snapshot(model)
    with pytest.raises(ValueError, match='zero probability'):
        model.update([1, 0], [0, 0], xy)
    assert snapshot(model) == before
    model.update([1], [0], xy)
    assert model.probabilities()[:, 0, 0].sum() > 1.0  # the inconsistent marginals


# -- the two defects of issue 7, by hand -------------------------------------------------------


@pytest.mark.parametrize('form', FORMS)
def test_single_sensor_detection_without_false_alarms_is_another_maps_business(form):
    """Scenario 8, epsilon = 0, two maps: a detection in a footprint that only map A's region
    meets is A's target (B is unchanged); the per-map rule used to refuse it because B alone
    cannot explain it."""
    sensor = S.BernoulliSensor(0.8, 0.0)
    maps = np.array([[[0.2, 0.3, 0.0, 0.0]], [[0.0, 0.0, 0.5, 0.5]]])  # A may be absent (0.5)
    model = make_model(8, (1, 4), maps, sensor, form)
    model.update([0], 1)
    assert_allclose(model.probabilities(), [[[1.0, 0, 0, 0]], [[0, 0, 0.5, 0.5]]], atol=1e-15)
    assert_allclose(model.absent_probability(), [0.0, 0.0], atol=1e-15)


@pytest.mark.parametrize('form', FORMS)
def test_single_sensor_detection_shared_by_two_regions_is_exact(form):
    """Footprint {1, 2} meets A = {0, 1} and B = {2, 3} (each 1/2 per cell), gamma 0.8,
    epsilon 0.  P(D | A, B) is 1 - 0.2 * 0.2 = 0.96 for (1, 2), 0.8 for (1, 3) and (0, 2), 0 for
    (0, 3); each pair has prior 1/4, so P(A = 1 | D) = (0.96 + 0.8) / (0.96 + 0.8 + 0.8) =
    0.6875, and B by symmetry."""
    sensor = S.BernoulliSensor(0.8, 0.0)
    maps = np.array([[[0.5, 0.5, 0.0, 0.0]], [[0.0, 0.0, 0.5, 0.5]]])
    model = make_model(8, (1, 4), maps, sensor, form)
    model.update([1, 2], 1)
    want = [[[0.3125, 0.6875, 0, 0]], [[0, 0, 0.6875, 0.3125]]]
    assert_allclose(model.probabilities(), want, rtol=0, atol=1e-12)


@pytest.mark.parametrize('form', FORMS)
def test_two_certain_detections_in_one_region_are_impossible(form):
    """Scenario 7, epsilon = 0: one map holds at most one target, so two certain hits in its
    region cannot happen; the model used to spread the map over both cells."""
    sensor = S.BernoulliSensor(0.8, 0.0)
    model = make_model(7, (1, 4), np.full((1, 4), 0.25), sensor, form)
    before = snapshot(model)
    with pytest.raises(ValueError, match='zero probability'):
        model.update([0, 1], [1, 1])
    assert snapshot(model) == before


@pytest.mark.parametrize('form', FORMS)
def test_certain_detections_need_one_map_each(form):
    """With the virtual target (a map over the whole grid) two certain hits in A's region
    are possible (A's target and the virtual one), three are not."""
    sensor = S.BernoulliSensor(0.8, 0.0)
    maps = np.array([[[0.25, 0.25, 0.25, 0.25, 0, 0]], [[1 / 6] * 6]])
    model = make_model(7, (1, 6), maps, sensor, form)
    before = snapshot(model)
    with pytest.raises(ValueError, match='zero probability'):
        model.update([0, 1, 2], [1, 1, 1])
    assert snapshot(model) == before
    model.update([0, 1], [1, 1])
    p = model.probabilities()
    assert np.all(np.isfinite(p)) and p[0, 0, :2].sum() > 0.5 and p[1, 0, :2].sum() > 0.5


@pytest.mark.parametrize('form', FORMS)
def test_one_certain_detection_shared_with_the_virtual_map(form):
    """A = {0, 1} (1/2 each), virtual V uniform over {0, 1, 2}, at most one target per cell,
    a certain hit at 0.  The pairs (A, V) that explain it: (0, 1), (0, 2) with weight
    1/2 * 1/3 each, (1, 0) with 1/2 * 1/3; so P(A = 0) = 2/3 and V stays uniform."""
    sensor = S.BernoulliSensor(0.9, 0.0)
    maps = np.array([[[0.5, 0.5, 0.0]], [[1 / 3, 1 / 3, 1 / 3]]])
    model = make_model(7, (1, 3), maps, sensor, form)
    model.update([0], [1])
    assert_allclose(model.probabilities(), [[[2 / 3, 1 / 3, 0]], [[1 / 3] * 3]], atol=1e-12)
