"""Brute-force oracle for the probability maps of thesis chapter 2: every joint hypothesis.

The exact posterior that the ten scenario models (:mod:`coopsearch_agent.core.belief`)
implement or approximate, by enumeration: the hypotheses (target placements, the absent
hypothesis, and for single-sensor footprints the virtual sensors' outcomes) are listed
explicitly and the posterior is Bayes' rule on the joint.

Independent of the models it checks: it never imports :mod:`coopsearch_agent.core.belief`,
and the per-cell rates are recomputed here from the sensors' parameters with plain scalar
formulas ((2-3), (2-4) and the range-dependent confusion), not with the sensors' methods.

Only for small grids (a few cells): the number of hypotheses is exponential.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from coopsearch_agent.core import sensors as S

#: A map whose prior mass is within this of 1 holds a target surely (no absent hypothesis):
#: the convention of the models (docs/models.md, ERRATA 2), so that the rounding residue of a
#: sum of floats is not an absent hypothesis of its own.
SURE_MASS_TOL = 1e-9


def centre(q, shape):
    """Centre (x, y) of flat cell q in grid units: (j + 0.5, i + 0.5)."""
    i, j = divmod(int(q), shape[1])
    return j + 0.5, i + 0.5


def confusion_at(sensor, q, shape, sensor_xy):
    """Confusion matrix ``C[true, reported]`` of cell q, from the sensor's parameters."""
    if isinstance(sensor, (S.BernoulliSensor, S.RangeBernoulliSensor)):
        if isinstance(sensor, S.BernoulliSensor):
            g, e = sensor.gamma, sensor.epsilon
        else:
            x, y = centre(q, shape)
            r = math.hypot(x - sensor_xy[0], y - sensor_xy[1])
            big_r = sensor.sensing_range
            if r <= big_r:  # (2-3), (2-4); the fraction first, so r = 0 gives the peak exactly
                frac = (big_r**2 - r**2) / big_r**2
                g = (sensor.gamma0 - 0.5) * frac + 0.5
                e = (sensor.epsilon0 - 0.5) * frac + 0.5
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
        self.shape = tuple(shape)
        self.labels = np.asarray(labels)
        self.weights = np.asarray(weights, dtype=float)
        total = self.weights.sum()
        if not total > 0:
            raise ValueError('weights: the prior gives every hypothesis probability 0')
        self.weights = self.weights / total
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
        """One target per map; hypotheses = product of placements (or absent, with weight
        ``1 - mass``, none when the mass is within :data:`SURE_MASS_TOL` of 1).

        ``typed``: map k's target has class k+1 (categorical); otherwise every target has
        class 1 (a detector sees targets, not identities).  Hypotheses putting two targets
        in one cell are excluded (at most one target per cell) and the rest renormalised.
        """
        maps = np.asarray(maps, dtype=float).reshape(len(maps), -1)
        k, n = maps.shape
        mass = maps.sum(axis=1)
        absent = np.where(mass >= 1.0 - SURE_MASS_TOL, 0.0, np.maximum(1.0 - mass, 0.0))
        options = [list(range(n)) + [n]] * k
        labels, weights, place = [], [], []
        for combo in itertools.product(*options):
            cells = [c for c in combo if c < n]
            if len(set(cells)) < len(cells):
                continue
            w = 1.0
            lab = [0] * n
            for j, c in enumerate(combo):
                w *= maps[j, c] if c < n else absent[j]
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

    def probability(self, sensor, cells, outcomes, sensor_xy=None, single=False) -> float:
        """P(reading) under the current posterior: 0 for an impossible reading."""
        return float(self.weights @ self.likelihood(sensor, cells, outcomes, sensor_xy, single))

    def update(self, sensor, cells, outcomes, sensor_xy=None, single=False):
        """Bayes' rule on the joint; ``ValueError`` (and no change) for an impossible reading."""
        post = self.weights * self.likelihood(sensor, cells, outcomes, sensor_xy, single)
        total = post.sum()
        if not total > 0:
            raise ValueError('outcomes: the reading is impossible under the joint posterior')
        self.weights = post / total

    # -- marginals --------------------------------------------------------------------

    def cell_marginals(self, m):
        """P(class j in cell c) for j = 1..m, (m, H, W)."""
        out = np.array(
            [(self.weights[:, None] * (self.labels == j)).sum(axis=0) for j in range(1, m + 1)]
        )
        return out.reshape((m,) + self.shape)

    def map_marginals(self):
        """P(target k in cell c), (n_maps, H, W), and P(absent), (n_maps,)."""
        n = self.labels.shape[1]
        k = self.place.shape[1]
        out = np.zeros((k, n + 1))
        for j in range(k):
            np.add.at(out[j], self.place[:, j], self.weights)
        return out[:, :n].reshape((k,) + self.shape), out[:, n]
