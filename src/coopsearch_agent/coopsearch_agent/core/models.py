"""Probability-map ("belief") models of thesis chapter 2: the ten scenarios.

=========  ===========  ======  =========================  ==================  ===========
scenario   targets      types   footprint                  rule                class
=========  ===========  ======  =========================  ==================  ===========
1          unknown      1       single cell                (2-1)               UnknownNumberModel
2          unknown      1       multi-cell, per cell       (2-2)               UnknownNumberModel
3          unknown      1       multi-cell, one outcome    (2-11), ERRATA 1    UnknownSingleSensorModel
4          unknown      m       single cell                (2-12)              UnknownNumberModel
5          unknown      m       multi-cell, per cell       (2-16)              UnknownNumberModel
6          known        1       single cell                (2-20)/(2-22)       KnownBernoulliModel
7          known        1       multi-cell, per cell       (2-24)/(2-25)       KnownBernoulliModel
8          known        1       multi-cell, one outcome    (2-27)/(2-28)       KnownBernoulliModel
9          known        m       single cell                (2-37)/(2-39)       KnownCategoricalModel
10         known        m       multi-cell, per cell       (2-41)/(2-42)       KnownCategoricalModel
=========  ===========  ======  =========================  ==================  ===========

Grid conventions: a grid of ``H`` rows by ``W`` columns, maps of shape ``(H, W)``, cell
``(i, j)`` with flat index ``q = i * W + j`` and centre ``(x, y) = (j + 0.5, i + 0.5)``.

A reading is ``(cells, outcomes, sensor_xy)``: ``cells`` the ``(N,)`` distinct flat indices
of the footprint, ``outcomes`` an ``(N,)`` int array (multi-sensor models) or one int
(single-sensor models), ``sensor_xy`` the sensor position for range-dependent rates.
Every model validates a reading completely and computes the posterior before touching its
state: on ``ValueError`` the state is unchanged.  An observation that has probability 0
under the current belief (e.g. a detection by a sensor with ``epsilon = 0`` where every
prior is 0) raises ``ValueError`` too.

Unknown number of targets (scenarios 1-5): cells are independent and hold at most one
target.  The state is the log-probability of each class per cell (class 0 = no target),
so that arbitrarily long missions neither underflow nor drift; every update is O(footprint).

Known number (scenarios 6-10): at most one target per map.  A map's hypotheses are "the
target is in cell q" for every q plus "the target is absent" (ERRATA 2), whose weight is
the prior mass missing from 1 and which behaves like a cell outside every footprint.
Several targets with disjoint uncertainty regions get one map each; the "virtual target"
of the whole terrain is one more map (:func:`virtual_target_prior`).  Two forms:

* ``form='full'``: probabilities of every cell are updated (O(grid) per reading);
* ``form='relative'``: relative weights ``r`` and their sum ``delta`` are stored, an update
  touches only the footprint cells (O(footprint)) and ``p_q = r_q / (delta + r_absent)``.
  The weights are kept as logs with a per-map scale offset, so none ever underflows; the
  incremental ``delta`` is re-summed exactly (O(grid), rare) when a reading removes most
  of a map's mass (cancellation guard, :data:`RESYNC_DROP`).

Both forms give the same numbers.  Exactness against brute-force enumeration, the
approximations (scenario 3 after overlapping detections, several maps in scenario 8, the
virtual target, scenarios 9 and 10) and their measured size are in docs/models.md.
"""
from __future__ import annotations

import copy as _copy
import math
from dataclasses import dataclass

import numpy as np

from . import sensors as _sensors

#: A map is declared found when its largest probability reaches this (thesis 0.9, ERRATA 5).
FOUND_THRESHOLD = 0.9
#: A map's scale offset absorbs its total when the total leaves [RESCALE_LOW, RESCALE_HIGH]
#: (O(1) above; an exact O(grid) resum below, which the drop rule normally pre-empts).
RESCALE_LOW = 1e-100
RESCALE_HIGH = 1e100
#: The incremental total of a map is recomputed exactly when it falls below this fraction
#: of its largest value since the last exact sum (cancellation guard).
RESYNC_DROP = 1e-4
#: Tolerance on probability sums that must not exceed 1 (prior masses, per-cell sums).
MASS_TOL = 1e-9
#: The full form renormalises each map exactly (an O(grid) sum) every this many updates,
#: so rounding cannot accumulate over long missions.
FULL_RENORMALISE_EVERY = 1000

SINGLE_CELL_SCENARIOS = frozenset({1, 4, 6, 9})
SINGLE_SENSOR_SCENARIOS = frozenset({3, 8})
KNOWN_NUMBER_SCENARIOS = frozenset({6, 7, 8, 9, 10})
CATEGORICAL_SCENARIOS = frozenset({4, 5, 9, 10})
FORMS = ('relative', 'full')

_IMPOSSIBLE = 'outcomes: the reading has zero probability under the current belief and sensor model'


def _log(x) -> np.ndarray:
    """Natural log with log(0) = -inf and no warning."""
    x = np.asarray(x, dtype=np.float64)
    return np.log(x, out=np.full(x.shape, -np.inf), where=x > 0.0)


def _check_probabilities(priors, name='priors') -> np.ndarray:
    p = np.array(priors, dtype=np.float64)
    if p.size == 0 or not np.all(np.isfinite(p)) or p.min() < 0.0 or p.max() > 1.0:
        raise ValueError(f'{name} must be finite probabilities in [0, 1]')
    return p


#: Footprints up to this size are validated with plain Python (faster than numpy there).
_SMALL = 16


def _check_cells_fast(cells, n_cells) -> np.ndarray:
    arr = np.asarray(cells)
    if arr.ndim != 1:
        raise ValueError(f'cells must be a 1-D array of flat indices, got shape {arr.shape}')
    n = arr.size
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    if arr.dtype.kind not in 'iu':
        raise ValueError(f'cells must be integer flat indices, got dtype {arr.dtype}')
    if n > _SMALL:
        return _sensors.check_cells(arr, (1, n_cells))
    vals = arr.tolist()
    lo, hi = min(vals), max(vals)
    if lo < 0 or hi >= n_cells:
        raise ValueError(f'cells must lie in the grid, flat indices in [0, {n_cells - 1}]; got [{lo}, {hi}]')
    if len(set(vals)) != n:
        raise ValueError('cells must not repeat within one reading')
    return arr.astype(np.int64, copy=False)


# ----------------------------------------------------------------------------------------
# common base
# ----------------------------------------------------------------------------------------

class BeliefModel:
    """Common interface of the ten scenario models.

    Attributes
    ----------
    scenario : int
        Thesis scenario number, 1..10.
    shape : (H, W)
    sensor : sensor model of :mod:`coopsearch_agent.core.sensors`
    n_updates : int
        Number of readings fused so far.
    """

    scenario: int
    single_sensor = False

    def __init__(self, scenario: int, shape, sensor):
        self.scenario = int(scenario)
        self.shape = _sensors.check_shape(shape)
        self.sensor = sensor
        self.n_updates = 0

    @property
    def n_cells(self) -> int:
        """Number of cells ``H * W``."""
        return self.shape[0] * self.shape[1]

    @property
    def n_maps(self) -> int:
        """Number of probability maps (types, or targets for known-number models)."""
        raise NotImplementedError

    def copy(self) -> 'BeliefModel':
        """An independent deep copy (the sensor, immutable, is shared)."""
        memo = {id(self.sensor): self.sensor}
        return _copy.deepcopy(self, memo)

    def probabilities(self) -> np.ndarray:
        """Posterior probability of each map's target in each cell, ``(n_maps, H, W)`` float64."""
        raise NotImplementedError

    # -- readings --------------------------------------------------------------------

    def check_reading(self, cells, outcomes, sensor_xy=None):
        """Validate and coerce one reading without applying it.

        Returns
        -------
        cells : (N,) int64 ndarray
        outcomes : (N,) int64 ndarray, or int for a single-sensor model
        sensor_xy : (2,) float64 ndarray or None
        """
        cells = _check_cells_fast(cells, self.n_cells)
        n = cells.size
        if n != 1 and self.scenario in SINGLE_CELL_SCENARIOS:
            raise ValueError(f'cells: scenario {self.scenario} has a single-cell footprint, got {n} cells')
        n_classes = self.sensor.n_types + 1
        out = np.asarray(outcomes)
        if self.single_sensor:
            if out.size != 1 or out.ndim > 1:
                raise ValueError(f'outcomes must be one int (0 or 1) for a single-sensor footprint, '
                                 f'got shape {out.shape}')
            if n == 0:
                raise ValueError('cells must not be empty for a single-sensor reading')
        elif out.shape != (n,):
            raise ValueError(f'outcomes must have shape ({n},) like cells, got {out.shape}')
        if out.size:
            if out.dtype.kind not in 'iub':
                raise ValueError(f'outcomes must be integers in [0, {n_classes - 1}], got dtype {out.dtype}')
            vals = out.ravel().tolist() if out.size <= _SMALL else None
            lo, hi = (min(vals), max(vals)) if vals is not None else (out.min(), out.max())
            if lo < 0 or hi >= n_classes:
                raise ValueError(f'outcomes must be integers in [0, {n_classes - 1}], got [{lo}, {hi}]')
        if self.single_sensor:
            out = int(out.ravel()[0])
        else:
            out = out.astype(np.int64, copy=False)
        if sensor_xy is not None:
            sensor_xy = _sensors.check_xy(sensor_xy)
        elif self.sensor.range_dependent:
            raise ValueError('sensor_xy is required by a range-dependent sensor')
        return cells, out, sensor_xy

    def update(self, cells, outcomes, sensor_xy=None) -> None:
        """Fuse one reading.

        Parameters
        ----------
        cells : (N,) array_like of int
            Distinct flat indices of the footprint (N = 1 for scenarios 1, 4, 6, 9).
        outcomes : (N,) array_like of int, or int
            Per-cell outcomes (0/1, or the reported class 0..m); one int 0/1 for the
            single-sensor scenarios 3 and 8.
        sensor_xy : (2,) array_like, optional
            Sensor position in grid units; required by range-dependent sensors.

        Raises
        ------
        ValueError
            On invalid input or an impossible reading; the state is then unchanged.
        """
        cells, outcomes, sensor_xy = self.check_reading(cells, outcomes, sensor_xy)
        if cells.size == 0:
            return
        self._update(cells, outcomes, sensor_xy)
        self.n_updates += 1

    def _update(self, cells, outcomes, sensor_xy):
        raise NotImplementedError


def _check_sensor(scenario, sensor):
    if scenario in CATEGORICAL_SCENARIOS:
        if not _sensors.is_categorical(sensor):
            raise ValueError(f'sensor: scenario {scenario} needs a categorical sensor '
                             f'(CategoricalSensor or RangeCategoricalSensor), got {type(sensor).__name__}')
    elif not _sensors.is_bernoulli(sensor):
        raise ValueError(f'sensor: scenario {scenario} needs a Bernoulli sensor '
                         f'(BernoulliSensor or RangeBernoulliSensor), got {type(sensor).__name__}')


# ----------------------------------------------------------------------------------------
# unknown number of targets (scenarios 1-5)
# ----------------------------------------------------------------------------------------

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

    def log_probabilities(self) -> np.ndarray:
        """Natural log of every class probability, ``(m+1, H, W)``; row 0 = no target."""
        return self._logp.reshape((self.n_maps + 1,) + self.shape).copy()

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
            raise ValueError(f'scenario must be 1, 2, 4 or 5 for UnknownNumberModel, got {scenario!r}')
        super().__init__(scenario, shape, priors, sensor)

    def _update(self, cells, outcomes, sensor_xy):
        self._fuse(cells, _sensors.cell_likelihoods(self.sensor, cells, self.shape, outcomes, sensor_xy))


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
            log_miss = _log((1.0 - gamma) * p[1] + (1.0 - epsilon) * p[0])   # log(1 - P(D_j))
            log_x = _exclusive_sum(log_miss)
            lik = np.stack([-np.expm1(_log(1.0 - epsilon) + log_x),
                            -np.expm1(_log(1.0 - gamma) + log_x)])
        self._fuse(cells, lik)


def _exclusive_sum(v) -> np.ndarray:
    """``s_i = sum_{j != i} v_j`` for ``v <= 0`` (may hold -inf) without inf - inf."""
    prefix = np.concatenate([[0.0], np.cumsum(v)[:-1]])
    suffix = np.concatenate([np.cumsum(v[::-1])[::-1][1:], [0.0]])
    return prefix + suffix


# ----------------------------------------------------------------------------------------
# known number of targets (scenarios 6-10)
# ----------------------------------------------------------------------------------------

class _KnownBase(BeliefModel):
    """One map per target; ``relative`` or ``full`` form with an explicit absent weight.

    State, per map k (log domain, so that no weight ever underflows or overflows):

    * ``_logw[k]`` (H*W,) log of the relative weights ``r`` (relative form) or of the
      probabilities (full form);
    * ``_log_absent[k]`` log weight of the absent hypothesis (ERRATA 2);
    * ``_c[k]`` a scale offset and ``_delta[k] = sum_q exp(_logw[k, q] - _c[k])``, the
      thesis's ``Delta`` kept incrementally (2-23, 2-26, 2-29, 2-40, 2-43) in O(footprint).

    Cancellation can make the incremental ``Delta`` inaccurate when most of a map's weight
    leaves the footprint in one reading; whenever the total falls below
    :data:`RESYNC_DROP` times its largest value since the last exact sum, it is recomputed
    exactly (O(grid), rare).
    """

    def __init__(self, scenario, shape, priors, sensor, form):
        super().__init__(scenario, shape, sensor)
        _check_sensor(self.scenario, sensor)
        if form not in FORMS:
            raise ValueError(f'form must be one of {FORMS}, got {form!r}')
        self.form = form
        self._relative = form == 'relative'
        p = _check_probabilities(priors)
        if p.ndim == 2:
            p = p[None]
        if p.ndim != 3 or p.shape[1:] != self.shape:
            raise ValueError(f'priors must have shape (n_maps, {self.shape[0]}, {self.shape[1]}), got {p.shape}')
        mass = p.sum(axis=(1, 2))
        if np.any(mass > 1.0 + MASS_TOL):
            bad = int(np.argmax(mass))
            raise ValueError(f'priors: map {bad} sums to {mass[bad]:.12g}; each map must sum to <= 1')
        # a mass within MASS_TOL of 1 means "the target surely exists": a rounding
        # residue as absent weight would otherwise dominate after long runs of misses
        absent = np.where(mass >= 1.0 - MASS_TOL, 0.0, 1.0 - mass)
        self._logw = _log(p.reshape(p.shape[0], -1))
        self._log_absent = _log(absent)
        self._c = np.zeros(p.shape[0])
        self._delta = mass.copy()
        self._ref = self._delta + absent

    @property
    def n_maps(self) -> int:
        return self._logw.shape[0]

    def _absent_scaled(self) -> np.ndarray:
        return np.exp(self._log_absent - self._c)

    def _totals(self) -> np.ndarray:
        return self._delta + self._absent_scaled()

    def _log_norm(self) -> np.ndarray:
        return self._c + np.log(self._totals())

    def probabilities(self) -> np.ndarray:
        p = np.exp(self._logw - self._log_norm()[:, None])
        return p.reshape((self.n_maps,) + self.shape)

    def target_mass(self) -> np.ndarray:
        """Probability that each map's target is in the grid, ``(n_maps,)``."""
        return self._delta / self._totals()

    def absent_probability(self) -> np.ndarray:
        """Probability that each map's target is absent, ``(n_maps,)``; ``target_mass + this = 1``."""
        return self._absent_scaled() / self._totals()

    def cell_probabilities(self, cells) -> np.ndarray:
        """Posterior at some cells, ``(n_maps, N)``; O(N)."""
        cells = _sensors.check_cells(cells, self.shape, unique=False)
        return np.exp(self._logw[:, cells] - self._log_norm()[:, None])

    def argmax(self) -> tuple[np.ndarray, np.ndarray]:
        """Most likely cell of each map and its probability, two ``(n_maps,)`` arrays (O(grid))."""
        q = np.argmax(self._logw, axis=1)
        return q, np.exp(self._logw[np.arange(self.n_maps), q] - self._log_norm())

    def renormalise(self) -> None:
        """Recompute every map's total exactly and rescale it to 1 (O(grid))."""
        for k in range(self.n_maps):
            self._resync(k)

    def _resync(self, k):
        top = max(self._logw[k].max(), self._log_absent[k])
        delta = np.exp(self._logw[k] - top).sum()
        total = delta + np.exp(self._log_absent[k] - top)
        log_total = top + np.log(total)
        self._logw[k] -= log_total
        self._log_absent[k] -= log_total
        self._c[k] = 0.0
        self._delta[k] = delta / total
        self._ref[k] = 1.0

    def _exact_delta(self, k, cells, new_log_in):
        """``sum exp(logw - c)`` with the footprint replaced by ``new_log_in`` (O(grid))."""
        e = np.exp(self._logw[k] - self._c[k])
        e[cells] = np.exp(new_log_in - self._c[k])
        return e.sum()

    def _commit(self, cells, new_log_in, collapse=None, old_log_in=None):
        """Write new footprint log-weights; every other weight (and absent) is unchanged,
        except for ``collapse`` maps whose weights outside the footprint drop to zero.

        Parameters
        ----------
        cells : (N,) int64
        new_log_in : (n_maps, N) float64
            New log relative weights of the footprint cells (may hold -inf).
        collapse : (n_maps,) bool, optional
            Maps for which every hypothesis outside the footprint has zero likelihood (a
            hit by a sensor with epsilon = 0, ...): rare, so an O(grid) reset is fine.
        old_log_in : (n_maps, N) float64, optional
            ``_logw[:, cells]`` if the caller already has it.

        Raises
        ------
        ValueError
            If a map's posterior mass is zero (impossible reading); nothing is written.
        """
        if old_log_in is None:
            old_log_in = self._logw[:, cells]
        c_old = self._c
        c = np.maximum(c_old, new_log_in.max(axis=1))      # keeps every exp() below <= 1
        moved = not np.array_equal(c, c_old)
        shift = np.exp(c_old - c) if moved else 1.0
        cc = c[:, None]
        e_new = np.exp(new_log_in - cc)
        sum_new = e_new.sum(axis=1)
        delta = self._delta * shift + (sum_new - np.exp(old_log_in - cc).sum(axis=1))
        absent = self._absent_scaled() if not moved else np.exp(self._log_absent - c)
        if collapse is not None:
            delta = np.where(collapse, sum_new, delta)
            absent = np.where(collapse, 0.0, absent)
        totals = delta + absent
        ref = self._ref * shift
        suspect = totals < RESYNC_DROP * ref
        if collapse is not None:
            suspect &= ~collapse
        if suspect.any():                      # rare: most of the map's mass just vanished
            for k in np.flatnonzero(suspect):
                e = np.exp(self._logw[k] - c[k])
                e[cells] = e_new[k]
                delta[k] = e.sum()
            totals = delta + absent
            ref = np.where(suspect, totals, ref)
        if not (totals > 0.0).all():
            raise ValueError(_IMPOSSIBLE)
        if collapse is not None:
            for k in np.flatnonzero(collapse):
                self._logw[k] = -np.inf
                self._log_absent[k] = -np.inf
            ref = np.where(collapse, totals, ref)
        self._logw[:, cells] = new_log_in
        self._c = c
        self._delta = delta
        self._ref = np.maximum(ref, totals)
        self._after_update(totals)

    def _after_update(self, totals):
        if self._relative:
            if totals.max() > RESCALE_HIGH:    # O(1): move the scale into the offset
                big = totals > RESCALE_HIGH
                self._c = np.where(big, self._c + np.log(totals), self._c)
                self._delta = np.where(big, self._delta / totals, self._delta)
                self._ref = np.where(big, self._ref / totals, self._ref)
            if totals.min() < RESCALE_LOW:
                for k in np.flatnonzero(totals < RESCALE_LOW):
                    self._resync(k)
            return
        # full form: divide every cell of the map by the new total, (2-20), (2-24), (2-27),
        # (2-37), (2-41), so that the stored values are the probabilities themselves
        log_norm = self._c + np.log(totals)
        for k in np.flatnonzero(log_norm != 0.0):
            self._logw[k] -= log_norm[k]
        self._log_absent = self._log_absent - log_norm
        self._c = np.zeros(self.n_maps)
        self._delta = self._delta / totals
        self._ref = self._ref / totals
        if self.n_updates % FULL_RENORMALISE_EVERY == FULL_RENORMALISE_EVERY - 1:
            self.renormalise()

    def _apply_ratios(self, cells, ratio, lik_in=None, collapse=None):
        """Posterior ``r_q * ratio_q`` on the footprint, unchanged elsewhere.

        Parameters
        ----------
        ratio : (n_maps, N) or (N,) float64, >= 0
            Likelihood of "target in q" over that of "target outside the footprint".
        lik_in : (n_maps, N), optional
            For ``collapse`` maps: unnormalised likelihood of "target in q" (the outside
            likelihood is zero).
        collapse : (n_maps,) bool, optional
        """
        old = self._logw[:, cells]
        new = old + _log(ratio)
        if collapse is not None:
            new = np.where(collapse[:, None], old + _log(lik_in), new)
        self._commit(cells, new, collapse, old)


class KnownBernoulliModel(_KnownBase):
    """Scenarios 6, 7, 8: at most one target per map, Bernoulli detector.

    * 6, 7 (2-20, 2-22; 2-24, 2-25): the likelihood ratio of "target in cell q" against
      "target outside the footprint" is ``gamma_q / epsilon_q`` after a hit and
      ``(1 - gamma_q) / (1 - epsilon_q)`` after a miss, on cell q only.  Fusing the per-cell
      outcomes of a footprint in any order gives the same, exact, joint posterior.
    * 8 (2-27, 2-28): a single OR outcome of independent virtual detectors (ERRATA 1).
      ``P(D | target at i) = 1 - (1 - g_i) prod_{j != i} (1 - e_j)`` and
      ``P(D | target not in footprint) = 1 - prod_j (1 - e_j)``; after a miss the ratio is
      ``(1 - g_i) / (1 - e_i)``.

    Several maps (targets with disjoint regions) are updated independently; this is exact
    for 6 and 7 (a cell outside a map's support does not change its posterior) and for 8
    as long as the footprint meets a single map's region.  The virtual-target map, whose
    region overlaps the others, is an approximation in every scenario.

    Parameters
    ----------
    scenario : {6, 7, 8}
    shape : (H, W)
    priors : (H, W) or (n_maps, H, W) array_like
        Each map sums to at most 1; the rest is the absent hypothesis.
    sensor : BernoulliSensor or RangeBernoulliSensor
    form : {'relative', 'full'}
    """

    def __init__(self, scenario, shape, priors, sensor, form='relative'):
        if scenario not in (6, 7, 8):
            raise ValueError(f'scenario must be 6, 7 or 8 for KnownBernoulliModel, got {scenario!r}')
        self.single_sensor = scenario == 8
        super().__init__(scenario, shape, priors, sensor, form)

    def _update(self, cells, outcomes, sensor_xy):
        if self.single_sensor:
            self._update_single(cells, outcomes, sensor_xy)
            return
        lik = _sensors.cell_likelihoods(self.sensor, cells, self.shape, outcomes, sensor_xy)
        l0, l1 = lik[0], lik[1]         # outcome | no target / target in the cell
        if l0.min() > 0.0:
            self._apply_ratios(cells, l1 / l0)
            return
        # A hit with epsilon = 0: only "target in that cell" explains it.  Footprint cells
        # outside a map's support are a common factor of all its hypotheses: ignored.
        zero0 = l0 == 0.0
        z = zero0[None, :] & np.isfinite(self._logw[:, cells])
        n_zero = z.sum(axis=1)
        safe = np.divide(l1, l0, out=np.ones_like(l1), where=~zero0)
        ratio = np.broadcast_to(safe, z.shape)
        self._apply_ratios(cells, ratio, np.where(z, l1[None, :], 0.0), n_zero > 0)

    def _update_single(self, cells, outcome, sensor_xy):
        gamma, epsilon = _sensors.cell_rates(self.sensor, cells, self.shape, sensor_xy)
        if outcome == 0:
            self._apply_ratios(cells, (1.0 - gamma) / (1.0 - epsilon))
            return
        log_keep = np.log1p(-epsilon)                       # log(1 - e_j), e_j <= 0.5
        l_in = -np.expm1(_log(1.0 - gamma) + _exclusive_sum(log_keep))
        l_out = -np.expm1(log_keep.sum())
        if l_out > 0.0:
            self._apply_ratios(cells, l_in / l_out)
        else:                                               # every e_j = 0
            collapse = np.ones(self.n_maps, dtype=bool)
            self._apply_ratios(cells, np.ones_like(l_in), np.broadcast_to(l_in, (self.n_maps, cells.size)),
                               collapse)


class KnownCategoricalModel(_KnownBase):
    """Scenarios 9 and 10: at most one target of each of ``m`` types; the thesis's marginal rule.

    For a footprint cell q with reported class ``T``, ``eta_k = C[k, T]`` and current
    marginals ``p^k`` at q (``p^0 = 1 - sum_k p^k``), with ``Z = sum_{k=0}^m eta_k p^k``
    (2-30), map j is multiplied by ``eta_j / Z`` at q and by
    ``sum_{k != j} eta_k p^k / ((1 - p^j) Z)`` everywhere else, absent hypothesis included
    (2-37); the relative form (2-39, 2-40) multiplies ``r^j_q`` by the ratio of the two,
    ``eta_j (1 - p^j) / sum_{k != j} eta_k p^k``, with ``p^k = r^k_q / (delta^k + r^k_absent)``
    (ERRATA 2).  A multi-cell footprint (scenario 10, 2-41..2-43) applies its virtual
    sensors one after the other in the order of ``cells``.

    The types share cells (at most one target per cell), so this rule only approximates
    the joint posterior (ERRATA 4); it is exact when the maps' supports are disjoint.

    Parameters
    ----------
    scenario : {9, 10}
    shape : (H, W)
    priors : (m, H, W) array_like
        Map j is type j+1; each map sums to at most 1 and, per cell, the types sum to <= 1.
    sensor : CategoricalSensor or RangeCategoricalSensor with ``m`` types
    form : {'relative', 'full'}
    """

    def __init__(self, scenario, shape, priors, sensor, form='relative'):
        if scenario not in (9, 10):
            raise ValueError(f'scenario must be 9 or 10 for KnownCategoricalModel, got {scenario!r}')
        super().__init__(scenario, shape, priors, sensor, form)
        if self.n_maps != sensor.n_types:
            raise ValueError(f'priors must hold one map per type: {sensor.n_types} maps, got {self.n_maps}')
        if np.any(np.exp(self._logw).sum(axis=0) > 1.0 + MASS_TOL):
            raise ValueError('priors: the type probabilities of a cell must sum to <= 1')

    def _update(self, cells, outcomes, sensor_xy):
        eta = _sensors.cell_likelihoods(self.sensor, cells, self.shape, outcomes, sensor_xy)
        old = self._logw[:, cells]
        vals = np.exp(old - self._c[:, None])
        ratios, collapse_at = _marginal_scan(eta.tolist(), vals.tolist(), self._totals().tolist())
        new = old + _log(ratios)
        if max(collapse_at) < 0:
            self._commit(cells, new, None, old)
            return
        collapse = np.array(collapse_at) >= 0
        for k in np.flatnonzero(collapse):
            new[k] = -np.inf
            new[k, collapse_at[k]] = self._c[k]
        self._commit(cells, new, collapse, old)


def _marginal_scan(eta, vals, totals):
    """Likelihood ratios of (2-39)/(2-42) for each footprint cell in turn, on Python lists.

    The per-cell work is O(m) scalar arithmetic in a sequential recurrence over the
    footprint (each virtual sensor sees the marginals left by the previous one): plain
    Python floats are much faster than numpy on these few numbers.  A map's total is kept
    as ``rest + sum(footprint weights)``, where ``rest`` (the weight outside the footprint,
    absent included) does not change during the scan: no cancellation.  The caller applies
    the ratios in the log domain, so a weight that is negligible here (and may underflow
    in ``vals``) is still updated exactly.

    Parameters
    ----------
    eta : list (m+1) of list (N)
        ``eta[k][s] = P(outcome of cell s | class k in cell s)``.
    vals : list (m) of list (N)
        Scaled relative weights of the footprint cells per map (modified in place).
    totals : list (m)
        Scaled total weight of each map, absent included.

    Returns
    -------
    ratios : list (m) of list (N)
        Factor of each footprint weight (``math.inf`` never appears: see ``collapse_at``).
    collapse_at : list (m) of int
        For each map, the footprint position that absorbed all of its mass, or -1.
    """
    m, n = len(vals), len(eta[0])
    ratios = [[1.0] * n for _ in range(m)]
    collapse_at = [-1] * m
    inside = [math.fsum(row) for row in vals]
    rest = [max(totals[j] - inside[j], 0.0) for j in range(m)]
    for s in range(n):
        p = [vals[j][s] / (rest[j] + inside[j]) for j in range(m)]
        e = [eta[j + 1][s] for j in range(m)]
        ep = [e[j] * p[j] for j in range(m)]
        z = eta[0][s] * max(1.0 - sum(p), 0.0) + sum(ep)           # (2-30)
        if not z > 0.0:
            raise ValueError(_IMPOSSIBLE)
        for j in range(m):
            rest_j = 1.0 - p[j]
            if rest_j <= 0.0:
                continue        # the map is a point mass at this cell: unchanged
            others = max(z - ep[j], 0.0)                              # sum_{k != j} eta_k p^k
            ratio = e[j] * rest_j / others if others > 0.0 else math.inf
            if math.isfinite(ratio):
                ratios[j][s] = ratio
                old = vals[j][s]
                vals[j][s] = old * ratio
                before = inside[j]
                inside[j] += vals[j][s] - old
                if inside[j] < RESYNC_DROP * before:      # cancellation guard
                    inside[j] = math.fsum(vals[j])
            else:
                # only "type j in this cell" explains the outcome: every other hypothesis
                # of map j vanishes
                row = vals[j]
                for t in range(n):
                    row[t] = 0.0
                row[s] = 1.0
                rest[j] = 0.0
                inside[j] = 1.0
                collapse_at[j] = s
    return ratios, collapse_at


# ----------------------------------------------------------------------------------------
# factory, priors, found targets
# ----------------------------------------------------------------------------------------

def make_model(scenario: int, shape, priors, sensor, form: str = 'relative') -> BeliefModel:
    """Build the model of a thesis scenario.

    Parameters
    ----------
    scenario : int
        1..10 (see the module table).
    shape : (H, W)
    priors : array_like
        ``(H, W)`` for scenarios 1-3, ``(m, H, W)`` for 4, 5, 9, 10, ``(H, W)`` or
        ``(n_maps, H, W)`` for 6-8.
    sensor : sensor model
        Bernoulli for 1-3 and 6-8, categorical for 4, 5, 9, 10.
    form : {'relative', 'full'}
        Storage of the known-number models (6-10); the unknown-number models (1-5) have a
        single O(footprint) form and accept either value.

    Returns
    -------
    BeliefModel
    """
    try:
        s = int(scenario)
    except (TypeError, ValueError):
        raise ValueError(f'scenario must be an integer in [1, 10], got {scenario!r}') from None
    if not 1 <= s <= 10 or s != scenario:
        raise ValueError(f'scenario must be an integer in [1, 10], got {scenario!r}')
    if form not in FORMS:
        raise ValueError(f'form must be one of {FORMS}, got {form!r}')
    if s in (1, 2, 4, 5):
        return UnknownNumberModel(s, shape, priors, sensor)
    if s == 3:
        return UnknownSingleSensorModel(shape, priors, sensor)
    if s in (6, 7, 8):
        return KnownBernoulliModel(s, shape, priors, sensor, form)
    return KnownCategoricalModel(s, shape, priors, sensor, form)


def uniform_prior(shape, region=None, mass: float = 1.0) -> np.ndarray:
    """Prior of total ``mass`` spread uniformly over a rectangle of the grid.

    Parameters
    ----------
    shape : (H, W)
    region : (row0, col0, n_rows, n_cols), optional
        Default the whole grid (the virtual target).
    mass : float
        Total probability in [0, 1].

    Returns
    -------
    (H, W) float64 ndarray
    """
    h, w = _sensors.check_shape(shape)
    if not 0.0 <= float(mass) <= 1.0:
        raise ValueError(f'mass must be in [0, 1], got {mass!r}')
    r0, c0, nr, nc = (0, 0, h, w) if region is None else (int(v) for v in region)
    if nr < 1 or nc < 1 or r0 < 0 or c0 < 0 or r0 + nr > h or c0 + nc > w:
        raise ValueError(f'region {region!r} must lie inside the {h}x{w} grid with a positive size')
    prior = np.zeros((h, w))
    prior[r0:r0 + nr, c0:c0 + nc] = float(mass) / (nr * nc)
    return prior


def virtual_target_prior(shape, mass: float = 1.0) -> np.ndarray:
    """The thesis's virtual target: ``mass`` spread over the whole terrain, ``(H, W)``."""
    return uniform_prior(shape, None, mass)


@dataclass(frozen=True)
class FoundTarget:
    """A target declared found: map (type or target) index, flat cell, probability."""

    map_index: int
    cell: int
    probability: float


def detect_found(probabilities, searching=None, threshold: float = FOUND_THRESHOLD) -> list[FoundTarget]:
    """Maps whose largest probability reached ``threshold``, found at their arg-max cell.

    Parameters
    ----------
    probabilities : (n_maps, H, W) array_like
    searching : (n_maps,) bool array_like, optional
        Maps still on the search list (default all).
    threshold : float
        In (0, 1]; the thesis uses 0.9.

    Returns
    -------
    list of FoundTarget
        In map order.
    """
    p = np.asarray(probabilities, dtype=np.float64)
    if p.ndim != 3:
        raise ValueError(f'probabilities must have shape (n_maps, H, W), got {p.shape}')
    if not 0.0 < float(threshold) <= 1.0:
        raise ValueError(f'threshold must be in (0, 1], got {threshold!r}')
    active = np.ones(p.shape[0], dtype=bool) if searching is None else np.asarray(searching, dtype=bool)
    if active.shape != (p.shape[0],):
        raise ValueError(f'searching must have shape ({p.shape[0]},), got {active.shape}')
    flat = p.reshape(p.shape[0], -1)
    q = np.argmax(flat, axis=1)
    best = flat[np.arange(p.shape[0]), q]
    return [FoundTarget(int(k), int(q[k]), float(best[k]))
            for k in np.flatnonzero(active & (best >= threshold))]


class SearchList:
    """Which maps are still searched for; records found targets (ERRATA 5).

    Parameters
    ----------
    n_maps : int
    threshold : float
        Found threshold (default :data:`FOUND_THRESHOLD`).
    """

    def __init__(self, n_maps: int, threshold: float = FOUND_THRESHOLD):
        if int(n_maps) < 1:
            raise ValueError(f'n_maps must be >= 1, got {n_maps!r}')
        if not 0.0 < float(threshold) <= 1.0:
            raise ValueError(f'threshold must be in (0, 1], got {threshold!r}')
        self.searching = np.ones(int(n_maps), dtype=bool)
        self.threshold = float(threshold)
        self.found: list[FoundTarget] = []

    def check(self, model_or_probabilities) -> list[FoundTarget]:
        """Detect newly found targets, remove them from the list and return them."""
        p = model_or_probabilities
        if isinstance(p, BeliefModel):
            p = p.probabilities()
        new = detect_found(p, self.searching, self.threshold)
        for f in new:
            self.searching[f.map_index] = False
        self.found.extend(new)
        return new

    @property
    def done(self) -> bool:
        """True when every map has been found."""
        return not self.searching.any()


def score_found(found, truth_cells) -> tuple[int, int]:
    """Count truly and falsely found targets given the ground truth.

    Parameters
    ----------
    found : iterable of FoundTarget
    truth_cells : (n_maps,) array_like of int
        True flat cell of each map's target, or -1 when it is absent.

    Returns
    -------
    (n_true, n_false) : tuple of int
    """
    truth = np.asarray(truth_cells, dtype=np.int64).reshape(-1)
    n_true = n_false = 0
    for f in found:
        if not 0 <= f.map_index < truth.size:
            raise ValueError(f'found map index {f.map_index} is not in truth_cells (size {truth.size})')
        if truth[f.map_index] == f.cell:
            n_true += 1
        else:
            n_false += 1
    return n_true, n_false
