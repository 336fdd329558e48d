"""Sensor models (2-3, 2-4, 2-12, 2-13) and reading emulation."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from coopsearch_agent.core import grid
from coopsearch_agent.core import sensors as S
from coopsearch_sim.core import emulation

CONF3 = np.array([[0.8, 0.1, 0.1], [0.2, 0.7, 0.1], [0.15, 0.15, 0.7]])


# -- grid conventions ---------------------------------------------------------------------


def test_cell_centres_follow_the_grid_convention():
    shape = (3, 4)
    q = np.array([0, 3, 4, 11])  # (0,0) (0,3) (1,0) (2,3)
    assert_allclose(grid.cell_centres(q, shape), [[0.5, 0.5], [3.5, 0.5], [0.5, 1.5], [3.5, 2.5]])


@pytest.mark.parametrize(
    'cells, match',
    [
        pytest.param([[0, 1]], '1-D', id='2d'),
        pytest.param([0.0, 1.0], 'integer', id='float'),
        pytest.param([0, 12], r'in the grid.*\[0, 11\]', id='too-big'),
        pytest.param([-1], 'in the grid', id='negative'),
        pytest.param([2, 2], 'repeat', id='duplicate'),
    ],
)
def test_check_cells_rejects(cells, match):
    with pytest.raises(ValueError, match=match):
        grid.check_cells(cells, (3, 4))


def test_check_shape_and_xy():
    with pytest.raises(ValueError, match='shape'):
        grid.check_shape((0, 3))
    with pytest.raises(ValueError, match='shape'):
        grid.check_shape(5)
    with pytest.raises(ValueError, match='sensor_xy'):
        grid.check_xy([1.0, np.nan])
    with pytest.raises(ValueError, match='sensor_xy'):
        grid.check_xy([1.0, 2.0, 3.0])


# -- Bernoulli ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    'kwargs, match',
    [
        pytest.param(dict(gamma=0.49, epsilon=0.1), 'gamma', id='gamma-low'),
        pytest.param(dict(gamma=1.01, epsilon=0.1), 'gamma', id='gamma-high'),
        pytest.param(dict(gamma=np.nan, epsilon=0.1), 'gamma', id='gamma-nan'),
        pytest.param(dict(gamma=0.9, epsilon=-0.01), 'epsilon', id='eps-low'),
        pytest.param(dict(gamma=0.9, epsilon=0.51), 'epsilon', id='eps-high'),
    ],
)
def test_bernoulli_rejects_rates(kwargs, match):
    with pytest.raises(ValueError, match=match):
        S.BernoulliSensor(**kwargs)


@pytest.mark.parametrize(
    'kwargs, match',
    [
        pytest.param(dict(gamma0=0.4, epsilon0=0.1, sensing_range=2), 'gamma0', id='gamma0'),
        pytest.param(dict(gamma0=0.9, epsilon0=0.6, sensing_range=2), 'epsilon0', id='epsilon0'),
        pytest.param(
            dict(gamma0=0.9, epsilon0=0.1, sensing_range=0), 'sensing_range', id='range-zero'
        ),
        pytest.param(
            dict(gamma0=0.9, epsilon0=0.1, sensing_range=np.inf), 'sensing_range', id='range-inf'
        ),
    ],
)
def test_range_bernoulli_rejects(kwargs, match):
    with pytest.raises(ValueError, match=match):
        S.RangeBernoulliSensor(**kwargs)


def test_constant_rates_ignore_position():
    g, e = S.BernoulliSensor(0.8, 0.2).rates(np.zeros((3, 2)))
    assert_allclose(g, 0.8)
    assert_allclose(e, 0.2)


def test_range_rates_are_the_polynomial_of_2_3_and_2_4():
    sensor = S.RangeBernoulliSensor(0.95, 0.05, 2.0)
    r = np.array([0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 10.0])
    centres = np.stack([r + 3.0, np.full_like(r, 1.0)], axis=1)
    g, e = sensor.rates(centres, (3.0, 1.0))
    inside = r <= 2.0
    want_g = np.where(inside, (0.95 - 0.5) / 4.0 * (4.0 - r**2) + 0.5, 0.5)
    want_e = np.where(inside, (0.05 - 0.5) / 4.0 * (4.0 - r**2) + 0.5, 0.5)
    assert_allclose(g, want_g, rtol=0, atol=1e-15)
    assert_allclose(e, want_e, rtol=0, atol=1e-15)
    assert g[0] == pytest.approx(0.95) and e[0] == pytest.approx(0.05)
    assert np.all(np.diff(g) <= 0) and np.all(np.diff(e) >= 0)
    assert np.all(g[r >= 2.0] == 0.5) and np.all(e[r >= 2.0] == 0.5)


def test_range_sensor_needs_position():
    with pytest.raises(ValueError, match='sensor_xy'):
        S.RangeBernoulliSensor(0.9, 0.1, 2.0).rates(np.zeros((1, 2)))


# -- categorical --------------------------------------------------------------------------


@pytest.mark.parametrize(
    'conf, match',
    [
        pytest.param([[0.9, 0.1], [0.2, 0.7]], 'sum to 1', id='row-sum'),
        pytest.param([[1.1, -0.1], [0.2, 0.8]], r'\[0, 1\]', id='range'),
        pytest.param([[0.9, 0.1, 0.0], [0.2, 0.8, 0.0]], 'square', id='not-square'),
        pytest.param([[1.0]], 'square', id='m0'),
        pytest.param([[0.4, 0.6], [0.2, 0.8]], 'diagonal', id='weak-diagonal'),
        pytest.param([[np.nan, 0.1], [0.2, 0.8]], r'\[0, 1\]', id='nan'),
    ],
)
def test_categorical_rejects(conf, match):
    with pytest.raises(ValueError, match=match):
        S.CategoricalSensor(np.array(conf))
    with pytest.raises(ValueError, match=match):
        S.RangeCategoricalSensor(np.array(conf), 2.0)


def test_categorical_from_bernoulli_is_the_detector():
    c = S.CategoricalSensor.from_bernoulli(0.9, 0.2)
    assert_allclose(c.confusion, [[0.8, 0.2], [0.1, 0.9]])
    assert c.n_types == 1
    assert_allclose(c.confusion, S.BernoulliSensor(0.9, 0.2).confusion)


def test_from_detection_is_2_13():
    mu = np.array([[0.5, 0.5], [0.9, 0.1], [0.2, 0.8]])
    c = S.CategoricalSensor.from_detection(0.9, 0.1, mu)
    assert_allclose(c.confusion.sum(axis=1), 1.0)
    assert_allclose(c.confusion[1:, 1:], mu[1:] * 0.9)
    assert_allclose(c.confusion[0, 1:], mu[0] * 0.1)
    assert_allclose(c.confusion[:, 0], [0.9, 0.1, 0.1])
    with pytest.raises(ValueError, match='classification'):
        S.CategoricalSensor.from_detection(0.9, 0.1, np.ones((2, 2)))


def test_range_categorical_tends_to_uniform():
    sensor = S.RangeCategoricalSensor(CONF3, 3.0)
    centres = np.array([[0.0, 0.0], [1.5, 0.0], [3.0, 0.0], [7.0, 0.0]])
    c = sensor.confusions(centres, (0.0, 0.0))
    assert c.shape == (4, 3, 3)
    assert_allclose(c[0], CONF3)
    assert_allclose(c[1], 0.75 * CONF3 + 0.25 / 3)
    assert_allclose(c[2:], 1.0 / 3)
    assert_allclose(c.sum(axis=2), 1.0)
    diag = np.diagonal(c, axis1=1, axis2=2)
    assert np.all(np.diff(diag, axis=0) <= 1e-15)


def test_cell_likelihoods_pick_the_outcome_column():
    shape = (2, 2)
    cells = np.array([0, 3])
    out = np.array([2, 0])
    lik = S.cell_likelihoods(S.CategoricalSensor(CONF3), cells, shape, out)
    assert_allclose(lik, [[0.1, 0.8], [0.1, 0.2], [0.7, 0.15]])
    lik = S.cell_likelihoods(S.BernoulliSensor(0.9, 0.2), cells, shape, np.array([1, 0]))
    assert_allclose(lik, [[0.2, 0.8], [0.9, 0.1]])
    rs = S.RangeBernoulliSensor(0.9, 0.2, 1.0)
    lik = S.cell_likelihoods(rs, cells, shape, np.array([1, 0]), np.array([0.5, 0.5]))
    assert_allclose(lik, [[0.2, 0.5], [0.9, 0.5]])  # cell 3 is beyond the range


# -- emulation ----------------------------------------------------------------------------


def _block_truth(shape, label):
    truth = np.zeros(shape, dtype=np.int64)
    truth[:, : shape[1] // 2] = label
    return truth


def test_emulated_detector_frequencies_match_the_rates():
    shape = (200, 200)
    truth = _block_truth(shape, 1)
    cells = np.arange(shape[0] * shape[1])
    out = emulation.emulate_cell_outcomes(
        S.BernoulliSensor(0.8, 0.1), truth, cells, np.random.default_rng(3)
    )
    has = truth.ravel() > 0
    n = has.sum()
    assert out.dtype == np.int64 and set(np.unique(out)) <= {0, 1}
    assert abs(out[has].mean() - 0.8) < 5 * np.sqrt(0.8 * 0.2 / n)
    assert abs(out[~has].mean() - 0.1) < 5 * np.sqrt(0.1 * 0.9 / n)


def test_emulation_is_reproducible_and_uses_the_passed_rng():
    truth = _block_truth((10, 10), 1)
    sensor = S.BernoulliSensor(0.7, 0.3)
    a = emulation.emulate_cell_outcomes(sensor, truth, np.arange(100), np.random.default_rng(5))
    b = emulation.emulate_cell_outcomes(sensor, truth, np.arange(100), np.random.default_rng(5))
    c = emulation.emulate_cell_outcomes(sensor, truth, np.arange(100), np.random.default_rng(6))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    with pytest.raises(ValueError, match='rng'):
        emulation.emulate_cell_outcomes(sensor, truth, np.arange(3), np.random.RandomState(0))


def test_emulated_classifier_frequencies_match_the_confusion_rows():
    shape = (150, 150)
    truth = np.zeros(shape, dtype=np.int64)
    truth[:50] = 1
    truth[50:100] = 2
    cells = np.arange(truth.size)
    out = emulation.emulate_cell_outcomes(
        S.CategoricalSensor(CONF3), truth, cells, np.random.default_rng(11)
    )
    labels = truth.ravel()
    for true in range(3):
        sel = out[labels == true]
        freq = np.bincount(sel, minlength=3) / sel.size
        tol = 5 * np.sqrt(CONF3[true] * (1 - CONF3[true]) / sel.size)
        assert np.all(np.abs(freq - CONF3[true]) < tol)


def test_emulated_range_sensor_is_uninformative_beyond_range():
    shape = (1, 400)
    truth = np.zeros(shape, dtype=np.int64)
    cells = np.arange(400)
    sensor = S.RangeBernoulliSensor(0.99, 0.0, 1.0)
    out = emulation.emulate_cell_outcomes(
        sensor, truth, cells, np.random.default_rng(2), sensor_xy=(0.5, 0.5)
    )
    assert out[0] == 0  # epsilon(0) = 0: never a false alarm at the sensor
    far = out[2:]
    assert abs(far.mean() - 0.5) < 5 * np.sqrt(0.25 / far.size)


def test_single_sensor_outcome_is_the_or_of_virtual_sensors():
    rng = np.random.default_rng(4)
    truth = np.zeros((2, 2), dtype=np.int64)
    truth[0, 0] = 1
    sensor = S.BernoulliSensor(0.6, 0.2)
    cells = np.array([0, 1, 2])
    draws = np.array(
        [emulation.emulate_footprint_outcome(sensor, truth, cells, rng) for _ in range(20000)]
    )
    want = 1 - (1 - 0.6) * (1 - 0.2) ** 2
    assert abs(draws.mean() - want) < 5 * np.sqrt(want * (1 - want) / draws.size)
    with pytest.raises(ValueError, match='Bernoulli'):
        emulation.emulate_footprint_outcome(S.CategoricalSensor(CONF3), truth, cells, rng)


def test_emulation_rejects_bad_truth():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match='truth'):
        emulation.emulate_cell_outcomes(S.CategoricalSensor(CONF3), np.full((2, 2), 3), [0], rng)
    with pytest.raises(ValueError, match='truth'):
        emulation.emulate_cell_outcomes(
            S.BernoulliSensor(0.9, 0.1), np.zeros(4, dtype=int), [0], rng
        )
    with pytest.raises(ValueError, match='cells'):
        emulation.emulate_cell_outcomes(
            S.BernoulliSensor(0.9, 0.1), np.zeros((2, 2), dtype=int), [4], rng
        )
