"""Known number of targets (thesis scenarios 6-10, rules 2-20 to 2-42).

At most one target per map.  A map's hypotheses are "the target is in cell q" for every q
plus "the target is absent" (ERRATA 2), whose weight is the prior mass missing from 1 and
which behaves like a cell outside every footprint.  Several targets with disjoint
uncertainty regions get one map each; the "virtual target" of the whole terrain is one more
map (:func:`coopsearch_agent.core.belief.priors.virtual_target_prior`).  Two forms:

* ``form='full'``: probabilities of every cell are updated (O(grid) per reading);
* ``form='relative'``: relative weights ``r`` and their sum ``delta`` are stored, an update
  touches only the footprint cells (O(footprint)) and ``p_q = r_q / (delta + r_absent)``.
  The weights are kept as logs with a per-map scale offset, so none ever underflows; the
  incremental ``delta`` is re-summed exactly (O(grid), rare) when a reading removes most
  of a map's mass (cancellation guard, :data:`RESYNC_DROP`).

Both forms give the same numbers.  Scenarios 9 and 10 update each type's marginal map and
approximate the joint posterior (ERRATA 4); ``coopsearch deviations``
(:mod:`coopsearch_tools.model_deviations`) measures by how much, docs/models.md quotes it.
"""

from __future__ import annotations

import math

import numpy as np

from coopsearch_agent.core import sensors as _sensors
from coopsearch_agent.core.belief.base import (
    _IMPOSSIBLE,
    FORMS,
    FULL_RENORMALISE_EVERY,
    MASS_TOL,
    RESCALE_HIGH,
    RESCALE_LOW,
    RESYNC_DROP,
    BeliefModel,
    _check_probabilities,
    _check_sensor,
    _exclusive_sum,
    _log,
)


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
            raise ValueError(
                f'priors must have shape (n_maps, {self.shape[0]}, {self.shape[1]}), got {p.shape}'
            )
        mass = p.sum(axis=(1, 2))
        if np.any(mass > 1.0 + MASS_TOL):
            bad = int(np.argmax(mass))
            raise ValueError(
                f'priors: map {bad} sums to {mass[bad]:.12g}; each map must sum to <= 1'
            )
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

    def absent_probability(self) -> np.ndarray:
        """Probability that each map's target is absent, ``(n_maps,)``."""
        return self._absent_scaled() / self._totals()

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
        c = np.maximum(c_old, new_log_in.max(axis=1))  # keeps every exp() below <= 1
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
        if suspect.any():  # rare: most of the map's mass just vanished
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
            if totals.max() > RESCALE_HIGH:  # O(1): move the scale into the offset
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
      outcomes of a footprint in any order gives the same, exact, joint posterior.  A hit
      where ``epsilon_q = 0`` is certain (the ratio is infinite): see :meth:`_update_certain`.
    * 8 (2-27, 2-28): a single OR outcome of independent virtual detectors (ERRATA 1).
      With one map ``P(D | target at i) = 1 - (1 - g_i) prod_{j != i} (1 - e_j)`` and
      ``P(D | target not in footprint) = 1 - prod_j (1 - e_j)``; after a miss the ratio is
      ``(1 - g_i) / (1 - e_i)``.  With several maps a detection is explained by any target in
      the footprint, so each map's likelihoods include the others' chance of being there
      (:meth:`_log_other_misses`); a miss factorises over the maps.

    Several maps (targets with disjoint regions) are updated one by one.  This is exact for
    6 and 7 (a cell outside a map's support does not change its posterior), and for 8 for
    one reading (a detection couples the maps it may come from, which separate maps cannot
    store: measured by ``coopsearch deviations``).  The virtual-target map, whose region
    overlaps the others, is an approximation in every scenario; it never refuses a reading
    that the joint model allows.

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
            raise ValueError(
                f'scenario must be 6, 7 or 8 for KnownBernoulliModel, got {scenario!r}'
            )
        self.single_sensor = scenario == 8
        super().__init__(scenario, shape, priors, sensor, form)

    def _update(self, cells, outcomes, sensor_xy):
        if self.single_sensor:
            self._update_single(cells, outcomes, sensor_xy)
            return
        lik = _sensors.cell_likelihoods(self.sensor, cells, self.shape, outcomes, sensor_xy)
        l0, l1 = lik[0], lik[1]  # outcome | no target / target in the cell
        if l0.min() > 0.0:
            self._apply_ratios(cells, l1 / l0)
            return
        self._update_certain(cells, l0, l1)

    def _update_certain(self, cells, l0, l1):
        """Scenarios 6, 7 with certain detections: hits where ``epsilon = 0`` (``l0 = 0``).

        Only a target explains such a hit, and a map holds at most one target, so every
        certain cell needs a map of its own.  The reading is possible iff some assignment of
        the certain cells to distinct maps that may hold them exists, in which every map
        whose weight lies only on certain cells gets one (:func:`_can_cover`); otherwise it
        raises.  The other footprint cells use the thesis's ratio ``l1 / l0``.  Then each
        certain cell s is fused in the order of ``cells``: with the current marginals
        ``pi_l = P(map l at s)``, at most one target in s, and the other maps independent,

            P(k at s | hit) / P(k elsewhere | hit) = (pi_k / (1 - pi_k)) / sum_{l != k} o_l,
            o_l = pi_l / (1 - pi_l),

        i.e. map k's weight at s is multiplied by ``1 / sum_{l != k} o_l``: by 0 when another
        map is surely at s, and a map that alone can hold s collapses onto it (its weight
        elsewhere, absent included, drops to 0).  Exact when the maps' supports are
        disjoint (a certain cell has a single holder).  With overlapping maps (the virtual
        target) it is, for one certain cell, the exact marginal of independent maps, and
        fusing several one after the other approximates; it never refuses a reading that the
        joint model allows.
        """
        certain = l0 == 0.0
        old = self._logw[:, cells]
        ratio = np.divide(l1, l0, out=np.ones_like(l1), where=~certain)
        new = old + _log(ratio)[None, :]
        hold = np.isfinite(new[:, certain])  # (n_maps, n_certain): map k may hold the cell
        # weight outside the footprint (O(grid), but certain hits are rare)
        outside = np.isfinite(self._logw).sum(axis=1) > np.isfinite(old).sum(axis=1)
        free = outside | np.isfinite(self._log_absent) | np.isfinite(new[:, ~certain]).any(axis=1)
        if not _can_cover(hold, ~free):
            raise ValueError(_IMPOSSIBLE)
        # log of each map's weight outside the footprint, absent included (fixed below
        # except for maps that collapse)
        rest = self._logw.copy()
        rest[:, cells] = -np.inf
        log_rest = np.logaddexp(_logsumexp(rest, axis=1), self._log_absent)
        collapse = np.zeros(self.n_maps, dtype=bool)
        others = ~np.eye(self.n_maps, dtype=bool)
        for s in np.flatnonzero(certain):
            at = new[:, s]
            elsewhere = new.copy()
            elsewhere[:, s] = -np.inf
            not_at = np.logaddexp(log_rest, _logsumexp(elsewhere, axis=1))
            holder = np.isfinite(at)
            # log odds of "map l at s", from the weights themselves (1 - pi would round)
            log_odds = np.where(holder, at - np.where(holder, not_at, 0.0), -np.inf)
            sure = (np.isposinf(log_odds)[None, :] & others).any(axis=1)
            finite = np.where(np.isposinf(log_odds), -np.inf, log_odds)
            log_sum = _logsumexp(np.where(others, finite[None, :], -np.inf), axis=1)
            sole = holder & ~sure & np.isneginf(log_sum)
            shift = holder & ~sole
            new[shift, s] -= np.where(sure, np.inf, log_sum)[shift]
            for k in np.flatnonzero(sole):
                keep = new[k, s]
                new[k] = -np.inf
                new[k, s] = keep
                log_rest[k] = -np.inf
                collapse[k] = True
        self._commit(cells, new, collapse if collapse.any() else None, old)

    def _update_single(self, cells, outcome, sensor_xy):
        gamma, epsilon = _sensors.cell_rates(self.sensor, cells, self.shape, sensor_xy)
        if outcome == 0:  # exact for any number of maps: the miss factorises over them
            self._apply_ratios(cells, (1.0 - gamma) / (1.0 - epsilon))
            return
        log_keep = np.log1p(-epsilon)  # log(1 - e_j), e_j <= 0.5
        log_in = _log(1.0 - gamma) + _exclusive_sum(log_keep)  # (N,)
        if self.n_maps == 1:  # (2-27), (2-28): no other map (the hot path, kept scalar)
            l_in = -np.expm1(log_in)
            l_out = -np.expm1(log_keep.sum())
            if l_out > 0.0:
                self._apply_ratios(cells, l_in / l_out)
            else:  # every e_j = 0: the target is in the footprint
                self._apply_ratios(cells, np.ones_like(l_in), l_in[None, :], np.ones(1, bool))
            return
        log_b = self._log_other_misses(cells, gamma, epsilon)  # (n_maps,)
        l_in = -np.expm1(log_in[None, :] + log_b[:, None])  # (n_maps, N)
        l_out = -np.expm1(log_keep.sum() + log_b)  # (n_maps,)
        collapse = l_out == 0.0  # nothing but map k's target in the footprint can explain it
        if not collapse.any():
            self._apply_ratios(cells, l_in / l_out[:, None])
            return
        ratio = np.divide(l_in, l_out[:, None], out=np.ones_like(l_in), where=~collapse[:, None])
        self._apply_ratios(cells, ratio, l_in, collapse)

    def _log_other_misses(self, cells, gamma, epsilon) -> np.ndarray:
        """``log prod_{l != k} B_l`` for each map k, where ``B_l`` is the factor by which map
        l's target changes the footprint's miss probability ``prod_j (1 - e_j)``:

            B_l = 1 - sum_{j in footprint} p^l_j (g_j - e_j) / (1 - e_j)

        (``(1 - g_j) / (1 - e_j)`` with probability ``p^l_j``, 1 if l's target is elsewhere
        or absent).  With the maps independent, the probability of the OR detection given
        map k's target in cell i or outside the footprint is then

            P(D | i) = 1 - (1 - g_i) prod_{j != i} (1 - e_j) prod_{l != k} B_l,
            P(D | out) = 1 - prod_j (1 - e_j) prod_{l != k} B_l,

        the exact marginal update of one reading for maps with disjoint regions.  With one
        map (empty product) this is the thesis's (2-27), (2-28) as corrected in ERRATA 1.
        Without the other maps, a sensor with ``epsilon = 0`` would put every map's target
        in the footprint, and find a detection impossible for a map whose region misses it.
        """
        p = np.exp(self._logw[:, cells] - self._log_norm()[:, None])  # (n_maps, N)
        lift = (p * ((gamma - epsilon) / (1.0 - epsilon))[None, :]).sum(axis=1)
        lift = np.minimum(lift, 1.0)  # a rounding excess would give log of a negative
        log_b = np.log1p(-lift, out=np.full(lift.shape, -np.inf), where=lift < 1.0)
        return _exclusive_sum(log_b)


def _logsumexp(a, axis) -> np.ndarray:
    """``log(sum(exp(a)))`` along ``axis``; -inf for an all--inf row, no warning."""
    top = a.max(axis=axis, keepdims=True)
    top = np.where(np.isfinite(top), top, 0.0)
    return _log(np.exp(a - top).sum(axis=axis)) + np.squeeze(top, axis=axis)


def _can_cover(hold, forced) -> bool:
    """Whether certain cells can each get a distinct map, with every forced map used.

    Parameters
    ----------
    hold : (n_maps, n_cells) bool
        Map k may hold cell s.
    forced : (n_maps,) bool
        Maps with weight on certain cells only: each must hold one of them.

    A matching that covers every cell and one that covers every forced map exist iff one
    covers both (Mendelsohn-Dulmage), so two augmenting-path searches decide it.
    """
    return _saturates(hold.T) and _saturates(hold[forced])


def _saturates(adj) -> bool:
    """Whether the bipartite graph ``adj`` (rows x columns) matches every row (Kuhn)."""
    n_rows, n_cols = adj.shape
    if n_rows > n_cols:
        return False
    owner = [-1] * n_cols
    nbrs = [np.flatnonzero(row).tolist() for row in adj]

    def augment(r, seen):
        for c in nbrs[r]:
            if not seen[c]:
                seen[c] = True
                if owner[c] < 0 or augment(owner[c], seen):
                    owner[c] = r
                    return True
        return False

    return all(augment(r, [False] * n_cols) for r in range(n_rows))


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
            raise ValueError(
                f'scenario must be 9 or 10 for KnownCategoricalModel, got {scenario!r}'
            )
        super().__init__(scenario, shape, priors, sensor, form)
        if self.n_maps != sensor.n_types:
            raise ValueError(
                f'priors must hold one map per type: {sensor.n_types} maps, got {self.n_maps}'
            )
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
        z = eta[0][s] * max(1.0 - sum(p), 0.0) + sum(ep)  # (2-30)
        if not z > 0.0:
            raise ValueError(_IMPOSSIBLE)
        for j in range(m):
            rest_j = 1.0 - p[j]
            if rest_j <= 0.0:
                continue  # the map is a point mass at this cell: unchanged
            others = max(z - ep[j], 0.0)  # sum_{k != j} eta_k p^k
            ratio = e[j] * rest_j / others if others > 0.0 else math.inf
            if math.isfinite(ratio):
                ratios[j][s] = ratio
                old = vals[j][s]
                vals[j][s] = old * ratio
                before = inside[j]
                inside[j] += vals[j][s] - old
                if inside[j] < RESYNC_DROP * before:  # cancellation guard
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
