"""Sensor models of thesis chapter 2: their rates and the likelihood of a reading.

Four models, all ROS-free (numpy only):

* :class:`BernoulliSensor` -- constant true-positive rate ``gamma`` in [0.5, 1] and
  false-positive rate ``epsilon`` in [0, 0.5] (2.1.1.1).
* :class:`RangeBernoulliSensor` -- the second-order polynomial rates (2-3), (2-4) with
  equal ranges ``r_gamma = r_epsilon`` (the thesis's Remark); both rates tend to the
  uninformative 0.5 at the range and stay there beyond it.
* :class:`CategoricalSensor` -- ``m`` target types and an ``(m+1, m+1)`` confusion matrix
  ``C[true, reported] = eta_true^reported`` (2-12, 2-13); class 0 is "no target".
* :class:`RangeCategoricalSensor` -- ``C(r) = w(r) C0 + (1 - w(r)) U`` with
  ``w(r) = max(0, 1 - r^2 / r_eta^2)`` and ``U = 1/(m+1)`` everywhere: the categorical
  analogue of (2-3), uninformative beyond the range (2.1.2.2.1).

Cells follow :mod:`coopsearch_agent.core.grid`; distances and ranges are in grid units.
Drawing readings from the ground truth is the simulator's job
(:mod:`coopsearch_sim.core.emulation`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coopsearch_agent.core import grid as _grid

#: Lower bound of a true-positive rate (a detector no better than a coin is useless).
MIN_TRUE_POSITIVE = 0.5


#: Upper bound of a false-positive rate.
MAX_FALSE_POSITIVE = 0.5


#: Bernoulli rate of a sensor that carries no information (beyond its range).
UNINFORMATIVE_RATE = 0.5


#: Tolerance on the row sums of a confusion matrix.
ROW_SUM_TOL = 1e-9


#: Lower bound of the diagonal of a confusion matrix: the thesis expects
#: ``eta_j^j > 0.5`` for every class; with m = 1 this is exactly gamma >= 0.5, epsilon <= 0.5.
MIN_CORRECT_RATE = 0.5


def _check_centres(centres_xy) -> np.ndarray:
    c = np.asarray(centres_xy, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] != 2 or not np.all(np.isfinite(c)):
        raise ValueError(f'centres_xy must be a finite (N, 2) array, got shape {c.shape}')
    return c


def _range_weight(centres_xy, sensor_xy, sensing_range) -> np.ndarray:
    """``max(0, 1 - r^2 / R^2)`` per centre: 1 at the sensor, 0 at and beyond the range."""
    if sensor_xy is None:
        raise ValueError('sensor_xy is required by a range-dependent sensor')
    xy = _grid.check_xy(sensor_xy)
    d = _check_centres(centres_xy) - xy
    r2 = d[:, 0] ** 2 + d[:, 1] ** 2
    return np.maximum(0.0, 1.0 - r2 / (sensing_range * sensing_range))


def _check_rate(value, name, lo, hi) -> float:
    v = float(value)
    if not (lo <= v <= hi):  # also rejects NaN
        raise ValueError(f'{name} must be in [{lo}, {hi}], got {value!r}')
    return v


def _check_range(value) -> float:
    v = float(value)
    if not (np.isfinite(v) and v > 0.0):
        raise ValueError(
            f'sensing_range must be a positive finite distance in grid units, got {value!r}'
        )
    return v


def check_confusion(confusion, name: str = 'confusion') -> np.ndarray:
    """Validate a confusion matrix ``C[true, reported]`` of shape ``(m+1, m+1)``, m >= 1.

    Entries in [0, 1], rows summing to 1 (within :data:`ROW_SUM_TOL`), diagonal at least
    :data:`MIN_CORRECT_RATE`.  Returns a read-only float64 copy.
    """
    c = np.array(confusion, dtype=np.float64)
    if c.ndim != 2 or c.shape[0] != c.shape[1] or c.shape[0] < 2:
        raise ValueError(
            f'{name} must be a square (m+1, m+1) matrix with m >= 1, got shape {c.shape}'
        )
    if not np.all(np.isfinite(c)) or c.min() < 0.0 or c.max() > 1.0:
        raise ValueError(f'{name} entries must be probabilities in [0, 1]')
    rows = c.sum(axis=1)
    if np.any(np.abs(rows - 1.0) > ROW_SUM_TOL):
        bad = int(np.argmax(np.abs(rows - 1.0)))
        raise ValueError(
            f'{name} rows (true class) must sum to 1; row {bad} sums to {rows[bad]:.12g}'
        )
    if np.any(np.diag(c) < MIN_CORRECT_RATE):
        raise ValueError(f'{name} diagonal (correct classification) must be >= {MIN_CORRECT_RATE}')
    c.setflags(write=False)
    return c


@dataclass(frozen=True)
class BernoulliSensor:
    """Detector with constant rates (2.1.1.1).

    Parameters
    ----------
    gamma : float
        True-positive rate ``P(D | E)`` in [0.5, 1].
    epsilon : float
        False-positive rate ``P(D | not E)`` in [0, 0.5].
    """

    gamma: float
    epsilon: float

    range_dependent = False
    n_types = 1

    def __post_init__(self):
        object.__setattr__(self, 'gamma', _check_rate(self.gamma, 'gamma', MIN_TRUE_POSITIVE, 1.0))
        object.__setattr__(
            self, 'epsilon', _check_rate(self.epsilon, 'epsilon', 0.0, MAX_FALSE_POSITIVE)
        )
        table = np.array([[1.0 - self.epsilon, self.epsilon], [1.0 - self.gamma, self.gamma]])
        table.setflags(write=False)
        object.__setattr__(self, 'likelihood_table', table)

    @property
    def confusion(self) -> np.ndarray:
        """The equivalent 2x2 confusion matrix ``C[true, reported]``."""
        return self.likelihood_table

    def rates(self, centres_xy, sensor_xy=None) -> tuple[np.ndarray, np.ndarray]:
        """Per-cell ``(gamma, epsilon)``, each ``(N,)`` float64; ``sensor_xy`` is ignored."""
        n = _check_centres(centres_xy).shape[0]
        return np.full(n, self.gamma), np.full(n, self.epsilon)


@dataclass(frozen=True)
class RangeBernoulliSensor:
    """Detector whose rates fall off with distance, (2-3) and (2-4), ``r_gamma = r_epsilon``.

    ``gamma(r) = (gamma0 - 0.5) (R^2 - r^2) / R^2 + 0.5`` for ``r <= R`` and 0.5 beyond;
    ``epsilon(r)`` likewise from ``epsilon0``.

    Parameters
    ----------
    gamma0 : float
        Peak true-positive rate at the sensor, in [0.5, 1].
    epsilon0 : float
        Lowest false-positive rate at the sensor, in [0, 0.5].
    sensing_range : float
        ``R`` in grid units (> 0).
    """

    gamma0: float
    epsilon0: float
    sensing_range: float

    range_dependent = True
    n_types = 1

    def __post_init__(self):
        object.__setattr__(
            self, 'gamma0', _check_rate(self.gamma0, 'gamma0', MIN_TRUE_POSITIVE, 1.0)
        )
        object.__setattr__(
            self, 'epsilon0', _check_rate(self.epsilon0, 'epsilon0', 0.0, MAX_FALSE_POSITIVE)
        )
        object.__setattr__(self, 'sensing_range', _check_range(self.sensing_range))

    def rates(self, centres_xy, sensor_xy=None) -> tuple[np.ndarray, np.ndarray]:
        """Per-cell ``(gamma, epsilon)``, each ``(N,)`` float64, for a sensor at ``sensor_xy``."""
        wgt = _range_weight(centres_xy, sensor_xy, self.sensing_range)
        gamma = (self.gamma0 - UNINFORMATIVE_RATE) * wgt + UNINFORMATIVE_RATE
        epsilon = (self.epsilon0 - UNINFORMATIVE_RATE) * wgt + UNINFORMATIVE_RATE
        return gamma, epsilon


@dataclass(frozen=True, eq=False)
class CategoricalSensor:
    """Classifier of ``m`` target types with a constant confusion matrix (2-12, 2-13).

    Parameters
    ----------
    confusion : (m+1, m+1) array_like
        ``confusion[j, i] = eta_j^i = P(report i | true class j)``; class 0 = no target.
        Rows sum to 1; the diagonal is at least :data:`MIN_CORRECT_RATE`.
    """

    confusion: np.ndarray

    range_dependent = False

    def __post_init__(self):
        object.__setattr__(self, 'confusion', check_confusion(self.confusion))

    @property
    def n_types(self) -> int:
        """Number ``m`` of target types."""
        return self.confusion.shape[0] - 1

    @classmethod
    def from_bernoulli(cls, gamma: float, epsilon: float) -> CategoricalSensor:
        """The m = 1 classifier equivalent to :class:`BernoulliSensor` (Remark 1 of 2.1.2.1)."""
        b = BernoulliSensor(gamma, epsilon)
        return cls(np.array([[1.0 - b.epsilon, b.epsilon], [1.0 - b.gamma, b.gamma]]))

    @classmethod
    def from_detection(cls, gamma: float, epsilon: float, classification) -> CategoricalSensor:
        """Build ``eta`` from detection rates and a classification matrix, (2-13).

        ``eta_j^i = mu_j^i gamma_j`` for a reported type ``i >= 1``, and
        ``eta_j^0 = 1 - gamma_j``, with ``gamma_j = gamma`` for every type and
        ``gamma_0 = epsilon`` (the thesis's equal-detection case).

        Parameters
        ----------
        gamma, epsilon : float
            Detection and false-detection rates.
        classification : (m+1, m) array_like
            ``mu[j, i-1] = P(classified as i | true j, detected)``; rows sum to 1.
        """
        b = BernoulliSensor(gamma, epsilon)
        mu = np.asarray(classification, dtype=np.float64)
        if mu.ndim != 2 or mu.shape[0] != mu.shape[1] + 1:
            raise ValueError(f'classification must have shape (m+1, m), got {mu.shape}')
        if (
            not np.all(np.isfinite(mu))
            or mu.min() < 0.0
            or np.any(np.abs(mu.sum(axis=1) - 1.0) > ROW_SUM_TOL)
        ):
            raise ValueError('classification rows must be probabilities summing to 1')
        det = np.full(mu.shape[0], b.gamma)
        det[0] = b.epsilon
        c = np.concatenate([(1.0 - det)[:, None], mu * det[:, None]], axis=1)
        return cls(c)

    def confusions(self, centres_xy, sensor_xy=None) -> np.ndarray:
        """Per-cell confusion matrices, ``(N, m+1, m+1)``; ``sensor_xy`` is ignored."""
        n = _check_centres(centres_xy).shape[0]
        return np.broadcast_to(self.confusion, (n,) + self.confusion.shape)


@dataclass(frozen=True, eq=False)
class RangeCategoricalSensor:
    """Classifier whose confusion matrix tends to uniform ``1/(m+1)`` at its range.

    ``C(r) = w C0 + (1 - w) U`` with ``w = max(0, 1 - r^2 / R^2)`` (the polynomial of
    (2-3)).  Row sums stay 1; the diagonal falls monotonically to ``1/(m+1)``.

    Parameters
    ----------
    confusion0 : (m+1, m+1) array_like
        Confusion matrix at the sensor position (validated as in :class:`CategoricalSensor`).
    sensing_range : float
        ``r_eta`` in grid units (> 0).
    """

    confusion0: np.ndarray
    sensing_range: float

    range_dependent = True

    def __post_init__(self):
        object.__setattr__(self, 'confusion0', check_confusion(self.confusion0, 'confusion0'))
        object.__setattr__(self, 'sensing_range', _check_range(self.sensing_range))

    @property
    def n_types(self) -> int:
        """Number ``m`` of target types."""
        return self.confusion0.shape[0] - 1

    def confusions(self, centres_xy, sensor_xy=None) -> np.ndarray:
        """Per-cell confusion matrices ``(N, m+1, m+1)`` for a sensor at ``sensor_xy``."""
        wgt = _range_weight(centres_xy, sensor_xy, self.sensing_range)[:, None, None]
        uniform = 1.0 / self.confusion0.shape[0]
        return wgt * self.confusion0[None] + (1.0 - wgt) * uniform


BERNOULLI_SENSORS = (BernoulliSensor, RangeBernoulliSensor)


CATEGORICAL_SENSORS = (CategoricalSensor, RangeCategoricalSensor)


def is_bernoulli(sensor) -> bool:
    """True for the two detector models (one target type, binary outcome)."""
    return isinstance(sensor, BERNOULLI_SENSORS)


def is_categorical(sensor) -> bool:
    """True for the two classifier models (``m`` types, outcome in ``0..m``)."""
    return isinstance(sensor, CATEGORICAL_SENSORS)


def cell_rates(sensor, cells, shape, sensor_xy=None) -> tuple[np.ndarray, np.ndarray]:
    """Per-cell ``(gamma, epsilon)`` of a Bernoulli sensor over footprint cells.

    Parameters
    ----------
    sensor : BernoulliSensor or RangeBernoulliSensor
    cells : (N,) int64 ndarray
        Validated flat indices (see :func:`coopsearch_agent.core.grid.check_cells`).
    shape : (H, W)
    sensor_xy : (2,) ndarray, optional
        Validated sensor position; required by a range-dependent sensor.

    Returns
    -------
    gamma, epsilon : two (N,) float64 ndarrays
    """
    if isinstance(sensor, BernoulliSensor):
        n = len(cells)
        return np.full(n, sensor.gamma), np.full(n, sensor.epsilon)
    if isinstance(sensor, RangeBernoulliSensor):
        return sensor.rates(_grid.flat_centres(cells, shape[1]), sensor_xy)
    raise ValueError(f'sensor must be a Bernoulli sensor, got {type(sensor).__name__}')


def cell_likelihoods(sensor, cells, shape, outcomes, sensor_xy=None) -> np.ndarray:
    """``P(outcome_n | class k in cell n)`` for every footprint cell n and class k.

    Parameters
    ----------
    sensor : sensor model
    cells : (N,) int64 ndarray
        Validated flat indices.
    shape : (H, W)
    outcomes : (N,) int64 ndarray
        Validated per-cell outcomes (0/1 for a detector, ``0..m`` for a classifier).
    sensor_xy : (2,) ndarray, optional
        Validated sensor position; required by range-dependent sensors.

    Returns
    -------
    (m+1, N) float64 ndarray
        Row 0 is "no target", row k is "a target of type k" (k = 1 for a detector).
    """
    if isinstance(sensor, BernoulliSensor):
        return sensor.likelihood_table[:, outcomes]
    if isinstance(sensor, CategoricalSensor):
        return sensor.confusion[:, outcomes]
    if isinstance(sensor, RangeBernoulliSensor):
        gamma, epsilon = sensor.rates(_grid.flat_centres(cells, shape[1]), sensor_xy)
        hit = outcomes == 1
        return np.stack([np.where(hit, epsilon, 1.0 - epsilon), np.where(hit, gamma, 1.0 - gamma)])
    if isinstance(sensor, RangeCategoricalSensor):
        conf = sensor.confusions(_grid.flat_centres(cells, shape[1]), sensor_xy)
        return conf[np.arange(conf.shape[0]), :, outcomes].T
    raise ValueError(
        f'sensor must be one of the sensor models of this module, got {type(sensor).__name__}'
    )
