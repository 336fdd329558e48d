"""Unknown number of targets (thesis scenarios 1-5, rules 2-1, 2-2, 2-11, 2-12, 2-16).

Cells are independent and hold at most one target.  The state is the log-probability of each
class per cell (class 0 = no target), so that arbitrarily long missions neither underflow
nor drift; every update is O(footprint).  Scenario 3 (one outcome for the whole footprint)
uses the closed forms of ERRATA 1.
"""

from __future__ import annotations

import numpy as np

from coopsearch_agent.core import sensors as _sensors
from coopsearch_agent.core.belief.base import (
    _IMPOSSIBLE,
    MASS_TOL,
    BeliefModel,
    _check_probabilities,
    _check_sensor,
    _exclusive_sum,
    _log,
)


class _UnknownBase(BeliefModel):
    """Independent cells; state: log-probabilities ``(m+1, H*W)``, row 0 = no target."""

    def __init__(self, scenario, shape, priors, sensor):
        super().__init__(scenario, shape, sensor)
        _check_sensor(self.scenario, sensor)
        m = sensor.n_types
        p = _check_probabilities(priors)
        want = self.shape if m == 1 and p.ndim == 2 else (m,) + self.shape
        if p.shape != want:
            raise ValueError(f'priors must have shape {want}, got {p.shape}')
        p = p.reshape(m, -1)
        absent = 1.0 - p.sum(axis=0)
        if np.any(absent < -MASS_TOL):
            raise ValueError('priors: the type probabilities of a cell must sum to <= 1')
        self._logp = _log(np.vstack([np.clip(absent, 0.0, 1.0), p]))

    @property
    def n_maps(self) -> int:
        return self._logp.shape[0] - 1

    def probabilities(self) -> np.ndarray:
        return np.exp(self._logp[1:]).reshape((self.n_maps,) + self.shape)

    def _fuse(self, cells, lik):
        """Multiply each footprint cell's class probabilities by ``lik`` (m+1, N), normalise."""
        new = self._logp[:, cells] + _log(lik)
        norm = np.logaddexp.reduce(new, axis=0)
        if not np.isfinite(norm).all():
            raise ValueError(_IMPOSSIBLE)
        self._logp[:, cells] = new - norm


class UnknownNumberModel(_UnknownBase):
    """Scenarios 1, 2, 4 and 5: per-cell Bayes rule (2-1), (2-2), (2-12), (2-16).

    Parameters
    ----------
    scenario : {1, 2, 4, 5}
    shape : (H, W)
    priors : (H, W) array_like (one type) or (m, H, W) array_like
        Prior probability of a target of each type in each cell; per cell the types sum to
        at most 1.
    sensor : Bernoulli sensor (1, 2) or categorical sensor (4, 5)
    """

    def __init__(self, scenario, shape, priors, sensor):
        if scenario not in (1, 2, 4, 5):
            raise ValueError(
                f'scenario must be 1, 2, 4 or 5 for UnknownNumberModel, got {scenario!r}'
            )
        super().__init__(scenario, shape, priors, sensor)

    def _update(self, cells, outcomes, sensor_xy):
        self._fuse(
            cells, _sensors.cell_likelihoods(self.sensor, cells, self.shape, outcomes, sensor_xy)
        )


class UnknownSingleSensorModel(_UnknownBase):
    """Scenario 3: one detection for the whole footprint, closed O(N) form of ERRATA 1.

    With ``P(D_j) = g_j p_j + e_j (1 - p_j)`` and ``X_i = prod_{j != i} (1 - P(D_j))``, the
    cell-i likelihoods are ``1 - (1 - g_i) X_i`` (target) and ``1 - (1 - e_i) X_i`` (none)
    after a detection, and ``1 - g_i``, ``1 - e_i`` (common factor ``X_i`` dropped) after
    none.  This is the exact posterior marginal of one reading given independent cells.
    A detection makes the footprint's cells dependent, which an independent-cell map
    cannot hold: a later reading that overlaps the footprint of an earlier detection is
    then fused approximately (see docs/models.md).

    Parameters
    ----------
    shape : (H, W)
    priors : (H, W) array_like
    sensor : BernoulliSensor or RangeBernoulliSensor
    """

    single_sensor = True

    def __init__(self, shape, priors, sensor):
        super().__init__(3, shape, priors, sensor)

    def _update(self, cells, outcome, sensor_xy):
        gamma, epsilon = _sensors.cell_rates(self.sensor, cells, self.shape, sensor_xy)
        if outcome == 0:
            lik = np.stack([1.0 - epsilon, 1.0 - gamma])
        else:
            p = np.exp(self._logp[:, cells])
            log_miss = _log((1.0 - gamma) * p[1] + (1.0 - epsilon) * p[0])  # log(1 - P(D_j))
            log_x = _exclusive_sum(log_miss)
            lik = np.stack(
                [-np.expm1(_log(1.0 - epsilon) + log_x), -np.expm1(_log(1.0 - gamma) + log_x)]
            )
        self._fuse(cells, lik)
