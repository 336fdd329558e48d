"""Brute-force oracle for the probability maps: enumerate every joint hypothesis.

Independent of ``coopsearch_agent.core.belief``: the rates are recomputed here from the
sensor parameters with plain scalar formulas, the hypotheses (target placements, the
absent hypothesis, and for single-sensor footprints the virtual sensors' outcomes) are
enumerated explicitly and the posterior is Bayes' rule on the joint.

Only for small grids (a few cells): the number of hypotheses is exponential.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from coopsearch_agent.core import sensors as S
from coopsearch_sim.core import emulation


def centre(q, shape):
    """Centre (x, y) of flat cell q: (j + 0.5, i + 0.5)."""
    i, j = divmod(int(q), shape[1])
    return j + 0.5, i + 0.5


def confusion_at(sensor, q, shape, sensor_xy):
    """Per-cell confusion matrix C[true, reported] from the sensor's parameters."""
    if isinstance(sensor, (S.BernoulliSensor, S.RangeBernoulliSensor)):
        if isinstance(sensor, S.BernoulliSensor):
            g, e = sensor.gamma, sensor.epsilon
        else:
            x, y = centre(q, shape)
            r = math.hypot(x - sensor_xy[0], y - sensor_xy[1])
            big_r = sensor.sensing_range
            if r <= big_r:
                g = (sensor.gamma0 - 0.5) / big_r**2 * (big_r**2 - r**2) + 0.5
                e = (sensor.epsilon0 - 0.5) / big_r**2 * (big_r**2 - r**2) + 0.5
            else:
                g = e = 0.5
        return np.array([[1 - e, e], [1 - g, g]])
    if isinstance(sensor, S.CategoricalSensor):
        return np.array(sensor.confusion)
    x, y = centre(q, shape)
    r = math.hypot(x - sensor_xy[0], y - sensor_xy[1])
    c0 = np.array(sensor.confusion0)
    k = c0.shape[0]
    if r > sensor.sensing_range:
        return np.full((k, k), 1.0 / k)
    w = 1 - r**2 / sensor.sensing_range**2
    return w * c0 + (1 - w) / k


class JointOracle:
    """Posterior over joint hypotheses.

    ``labels[h, c]`` is the class in cell c under hypothesis h (0 = none); for known-number
    models ``place[h, k]`` is where map k's target is (``n_cells`` = absent).
    """

    def __init__(self, shape, labels, weights, place=None):
        self.shape = shape
        self.labels = np.asarray(labels)
        self.weights = np.asarray(weights, dtype=float)
        self.weights = self.weights / self.weights.sum()
        self.place = place

    # -- builders ---------------------------------------------------------------------

    @classmethod
    def unknown(cls, shape, priors):
        """Independent cells; ``priors`` (m, n_cells) type probabilities per cell."""
        priors = np.asarray(priors, dtype=float).reshape(len(priors), -1)
        m, n = priors.shape
        cls_p = np.vstack([1 - priors.sum(axis=0), priors])  # (m+1, n)
        labels, weights = [], []
        for combo in itertools.product(range(m + 1), repeat=n):
            w = 1.0
            for c, lab in enumerate(combo):
                w *= cls_p[lab, c]
            labels.append(combo)
            weights.append(w)
        return cls(shape, labels, weights)

    @classmethod
    def known(cls, shape, maps, typed=False):
        """One target per map; hypotheses = product of placements (or absent).

        ``typed``: map k's target has class k+1 (categorical); otherwise every target has
        class 1 (a detector sees targets, not identities).  Hypotheses putting two targets
        in one cell are excluded (at most one target per cell) and the rest renormalised.
        """
        maps = np.asarray(maps, dtype=float).reshape(len(maps), -1)
        k, n = maps.shape
        options = [list(range(n)) + [n]] * k
        labels, weights, place = [], [], []
        for combo in itertools.product(*options):
            cells = [c for c in combo if c < n]
            if len(set(cells)) < len(cells):
                continue
            w = 1.0
            lab = [0] * n
            for j, c in enumerate(combo):
                w *= maps[j, c] if c < n else max(1 - maps[j].sum(), 0.0)
                if c < n:
                    lab[c] = j + 1 if typed else 1
            if w == 0:
                continue
            labels.append(lab)
            weights.append(w)
            place.append(combo)
        return cls(shape, labels, weights, np.asarray(place))

    # -- Bayes ------------------------------------------------------------------------

    def likelihood(self, sensor, cells, outcomes, sensor_xy=None, single=False):
        """P(reading | hypothesis) for every hypothesis, (n_hyp,)."""
        confs = [confusion_at(sensor, q, self.shape, sensor_xy) for q in cells]
        if not single:
            lik = np.ones(len(self.weights))
            for conf, q, t in zip(confs, cells, np.atleast_1d(outcomes)):
                lik *= conf[self.labels[:, q], int(t)]
            return lik
        # single sensor: sum over the virtual sensors' outcomes whose OR is the reading
        lik = np.zeros(len(self.weights))
        for virt in itertools.product((0, 1), repeat=len(cells)):
            if int(any(virt)) != int(outcomes):
                continue
            term = np.ones(len(self.weights))
            for conf, q, v in zip(confs, cells, virt):
                term *= conf[(self.labels[:, q] > 0).astype(int), v]
            lik += term
        return lik

    def update(self, sensor, cells, outcomes, sensor_xy=None, single=False):
        post = self.weights * self.likelihood(sensor, cells, outcomes, sensor_xy, single)
        total = post.sum()
        if total <= 0:
            raise ZeroDivisionError('impossible reading')
        self.weights = post / total

    # -- marginals --------------------------------------------------------------------

    def cell_marginals(self, m):
        """P(class j in cell c) for j = 1..m, (m, H, W)."""
        out = np.array(
            [(self.weights[:, None] * (self.labels == j)).sum(axis=0) for j in range(1, m + 1)]
        )
        return out.reshape((m,) + tuple(self.shape))

    def map_marginals(self):
        """P(target k in cell c), (n_maps, H, W), and P(absent), (n_maps,)."""
        n = self.labels.shape[1]
        k = self.place.shape[1]
        out = np.zeros((k, n + 1))
        for j in range(k):
            np.add.at(out[j], self.place[:, j], self.weights)
        return out[:, :n].reshape((k,) + tuple(self.shape)), out[:, n]


def marginal_deviation(
    scenario,
    rng,
    *,
    shape=(3, 3),
    n_types=2,
    n_readings=5,
    n_trials=50,
    correct=0.85,
    mass=1.0,
    form='relative',
):
    """Deviation of the marginal rules of scenarios 9 and 10 from the exact joint posterior.

    Each trial draws random priors for ``n_types`` targets that all share the whole grid,
    builds the exact joint prior (at most one target per cell) and feeds the model its
    marginals; then draws a true placement from the joint, emulates ``n_readings``
    readings (random single cell for 9, random 2x2 block for 10) from a classifier with
    ``correct`` on the diagonal and the rest spread evenly, and compares the model's maps
    with the joint posterior's marginals after every reading.

    Returns
    -------
    dict with ``max`` and ``median`` of the absolute error over every cell, map, reading
    and trial, the ``p95`` quantile and the number of comparisons.
    """
    from coopsearch_agent.core.belief.factory import make_model

    h, w = shape
    n = h * w
    k = n_types + 1
    conf = np.full((k, k), (1 - correct) / (k - 1))
    np.fill_diagonal(conf, correct)
    sensor = S.CategoricalSensor(conf)
    errors = []
    for _ in range(n_trials):
        raw = rng.random((n_types, n)) + 0.2
        raw = raw / raw.sum(axis=1, keepdims=True) * mass
        oracle = JointOracle.known(shape, raw, typed=True)
        start, _ = oracle.map_marginals()
        model = make_model(scenario, shape, start, sensor, form=form)
        truth_h = rng.choice(len(oracle.weights), p=oracle.weights)
        truth = np.asarray(oracle.labels[truth_h]).reshape(shape)
        for _ in range(n_readings):
            if scenario == 9:
                cells = np.array([rng.integers(n)])
            else:
                i0, j0 = rng.integers(h - 1), rng.integers(w - 1)
                cells = np.array(
                    [i0 * w + j0, i0 * w + j0 + 1, (i0 + 1) * w + j0, (i0 + 1) * w + j0 + 1]
                )
            outcomes = emulation.emulate_cell_outcomes(sensor, truth, cells, rng)
            model.update(cells, outcomes)
            oracle.update(sensor, cells, outcomes)
            exact, _ = oracle.map_marginals()
            errors.append(np.abs(model.probabilities() - exact).ravel())
    err = np.concatenate(errors)
    return {
        'max': float(err.max()),
        'median': float(np.median(err)),
        'p95': float(np.quantile(err, 0.95)),
        'n': int(err.size),
    }
