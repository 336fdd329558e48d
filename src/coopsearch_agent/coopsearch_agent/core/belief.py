"""Known-number probability maps with a multi-cell, per-cell footprint (scenario 7).

One map per target (disjoint uncertainty regions, Remark 2 of thesis 2.2.1.2)
plus the thesis's virtual target whose region is the whole terrain.  Each map is
held in the relative-probability form (2-25, 2-26): ``r`` per cell and
``delta = sum(r) + r_absent``.  The weight ``r_absent = 1 - prior mass`` of the
"target absent" hypothesis is never multiplied by a likelihood ratio (ERRATA 2),
so a map whose prior mass is below one stays exact.

For every footprint cell q with outcome I_q and rates gamma, epsilon the exact
posterior of "target at c" is proportional to its prior times the likelihood of
all outcomes; dividing by the likelihood under "target elsewhere" (common to
every hypothesis) leaves the ratio ``(gamma/epsilon)^I (1-gamma)/(1-epsilon))^(1-I)``
on the cell q alone: an O(footprint) update.
"""
from __future__ import annotations

import numpy as np

#: Rescale a map's relative weights when their total leaves [1/RESCALE_AT, RESCALE_AT]:
#: long missions multiply the same cells many times and would under/overflow.
RESCALE_AT = 1e100


def check_rates(gamma: float, epsilon: float) -> tuple[float, float]:
    """Validate a Bernoulli sensor's true- and false-positive rates."""
    gamma = float(gamma)
    epsilon = float(epsilon)
    if not 0.5 <= gamma <= 1.0:
        raise ValueError(f'gamma (true-positive rate) must be in [0.5, 1], got {gamma!r}')
    if not 0.0 <= epsilon <= 0.5:
        raise ValueError(f'epsilon (false-positive rate) must be in [0, 0.5], got {epsilon!r}')
    if gamma == 1.0 and epsilon == 0.0:
        # allowed by the ranges, but the ratios below are then 0 and inf
        raise ValueError('gamma = 1 with epsilon = 0 is a perfect sensor; use gamma < 1 or epsilon > 0')
    return gamma, epsilon


class KnownTargetMaps:
    """Relative-probability maps of ``n_maps`` targets (the last one may be virtual).

    Parameters
    ----------
    priors : (n_maps, H, W) array_like
        Prior probability of each target being in each cell; each map sums to <= 1.
    gamma, epsilon : float
        True-positive rate in [0.5, 1] and false-positive rate in [0, 0.5].
    """

    def __init__(self, priors, gamma: float, epsilon: float):
        priors = np.asarray(priors, dtype=float)
        if priors.ndim != 3 or min(priors.shape) < 1:
            raise ValueError(f'priors must have shape (n_maps, H, W) with all sizes >= 1, got {priors.shape}')
        if not np.all(np.isfinite(priors)) or priors.min() < 0.0 or priors.max() > 1.0:
            raise ValueError('priors must be finite probabilities in [0, 1]')
        mass = priors.sum(axis=(1, 2))
        if np.any(mass > 1.0 + 1e-9):
            bad = int(np.argmax(mass))
            raise ValueError(f'priors[{bad}] sums to {mass[bad]:.6g}; each map must sum to <= 1')
        self.gamma, self.epsilon = check_rates(gamma, epsilon)
        self.shape = priors.shape[1:]
        n = priors.shape[0]
        self._r = priors.reshape(n, -1).copy()
        self._absent = np.clip(1.0 - mass, 0.0, 1.0)
        self._delta = self._r.sum(axis=1) + self._absent
        self._log_ratio = np.array([np.log((1 - self.gamma) / (1 - self.epsilon)) if self.epsilon < 1 else 0.0,
                                    np.log(self.gamma / self.epsilon) if self.epsilon > 0 else np.inf])
        self._ratio = np.exp(self._log_ratio)
        self.version = 0

    @property
    def n_maps(self) -> int:
        return self._r.shape[0]

    @property
    def n_cells(self) -> int:
        return self._r.shape[1]

    def copy(self) -> 'KnownTargetMaps':
        other = object.__new__(KnownTargetMaps)
        other.__dict__.update(self.__dict__)
        other._r = self._r.copy()
        other._absent = self._absent.copy()
        other._delta = self._delta.copy()
        return other

    def validate(self, cells, outcomes):
        """Coerce and check one reading; returns ``(cells, outcomes)`` as int arrays."""
        cells = np.asarray(cells)
        outcomes = np.asarray(outcomes)
        if cells.ndim != 1 or outcomes.shape != cells.shape:
            raise ValueError(f'cells and outcomes must be 1-D of equal length, got {cells.shape} and {outcomes.shape}')
        if cells.size and (not np.issubdtype(cells.dtype, np.integer)
                           or cells.min() < 0 or cells.max() >= self.n_cells):
            raise ValueError(f'cells must be integer flat indices in [0, {self.n_cells - 1}]')
        if cells.size and (not np.issubdtype(outcomes.dtype, np.integer) or not np.isin(outcomes, (0, 1)).all()):
            raise ValueError('outcomes must be 0 (no detection) or 1 (detection)')
        if np.unique(cells).size != cells.size:
            raise ValueError('cells must not repeat within one reading')
        return cells.astype(np.int64), outcomes.astype(np.int64)

    def update(self, cells, outcomes, active=None) -> None:
        """Apply one per-cell reading (2-25, 2-26) to every active map.

        Parameters
        ----------
        cells : (N,) int
            Flat indices of the footprint cells, distinct.
        outcomes : (N,) int
            0 = no detection, 1 = detection, per cell.
        active : (n_maps,) bool, optional
            Maps to update (found targets are left alone); default all.
        """
        cells, outcomes = self.validate(cells, outcomes)
        if cells.size == 0:
            return
        rows = np.arange(self.n_maps) if active is None else np.flatnonzero(active)
        ratio = self._ratio[outcomes]
        old = self._r[np.ix_(rows, cells)]
        new = old * ratio[None, :]
        self._r[np.ix_(rows, cells)] = new
        self._delta[rows] += new.sum(axis=1) - old.sum(axis=1)
        self.version += 1
        self._rescale(rows)

    def _rescale(self, rows):
        delta = self._delta[rows]
        bad = rows[(delta > RESCALE_AT) | (delta < 1.0 / RESCALE_AT)]
        for m in bad:  # rare; O(grid) but only once per ~200 decades of drift
            scale = 1.0 / self._delta[m]
            self._r[m] *= scale
            self._absent[m] *= scale
            self._delta[m] = self._r[m].sum() + self._absent[m]

    def probabilities(self) -> np.ndarray:
        """Posterior maps, ``(n_maps, H, W)`` float64 (O(grid))."""
        return (self._r / self._delta[:, None]).reshape((self.n_maps,) + self.shape)

    def cell_probability(self, m: int, cells) -> np.ndarray:
        """Posterior of map ``m`` at some cells (O(len(cells)))."""
        return self._r[m, np.asarray(cells)] / self._delta[m]

    def absent_probability(self) -> np.ndarray:
        """Posterior probability that each target is absent, ``(n_maps,)``."""
        return self._absent / self._delta

    def argmax(self, m: int) -> tuple[int, float]:
        """Most likely cell of map ``m`` and its posterior."""
        q = int(np.argmax(self._r[m]))
        return q, float(self._r[m, q] / self._delta[m])


def uniform_region_prior(shape, region, mass: float = 1.0) -> np.ndarray:
    """A prior of total ``mass`` spread uniformly over a rectangular region.

    ``region = (col0, row0, n_cols, n_rows)`` in cells; it must lie in the grid.
    """
    h, w = shape
    c0, r0, nc, nr = (int(v) for v in region)
    if nc < 1 or nr < 1 or c0 < 0 or r0 < 0 or c0 + nc > w or r0 + nr > h:
        raise ValueError(f'region {region} must lie inside the {w}x{h} grid with positive size')
    prior = np.zeros(shape)
    prior[r0:r0 + nr, c0:c0 + nc] = mass / (nc * nr)
    return prior


def found_targets(maps: KnownTargetMaps, threshold: float, searching) -> list[tuple[int, int, float]]:
    """Targets whose map passed ``threshold`` (ERRATA 5): ``[(map, cell, p), ...]``.

    ``searching`` is a bool mask of the maps still on the search list.
    """
    out = []
    for m in np.flatnonzero(searching):
        q, p = maps.argmax(int(m))
        if p >= threshold:
            out.append((int(m), q, p))
    return out
