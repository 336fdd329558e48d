"""The maps of a chapter 5 agent: probability (2-1), uncertainty ageing (5-1), coverage density
(5-2) and the coverage function (5-3), on the hex grid of :mod:`coopsearch_agent.core.hex.grid`.

Cells are flat indices ``c = row * width + col``; every map here is a flat ``(n_cells,)`` array
(``reshape(grid.shape)`` gives the ``(height, width)`` picture).  Distances are Euclidean between
cell centres (:meth:`HexGrid.centres`), in centre spacings ("cells").

**Probability map** (spec 2.2, L1797, L1948): one target type, unknown number of targets,
one-cell footprint, so the per-cell Bayes rule (2-1)

    p+ = gamma p / (gamma p + epsilon (1 - p))              after a detection
    p+ = (1 - gamma) p / ((1 - gamma) p + (1 - epsilon)(1 - p))   after a miss

It is the project's belief core (:class:`~coopsearch_agent.core.belief.unknown.UnknownNumberModel`,
scenario 1, Bernoulli sensor on shape ``(height, width)``): the hex flat index equals the square
grid's.  A cell is **found** when ``p > threshold`` (strict, E47; L1964 "above 0.9") and is then
frozen: it is reported once and later readings of it are ignored (O5-12).

**Ageing (5-1)** (L1811): ``zeta(q, t+1) = mu zeta(q, t)`` if at least one agent is on ``q`` at
``t`` (once, however many), else ``eta zeta(q, t)``.  Hence ``zeta(q, t) = zeta0 mu^v eta^(t-v)``
with ``v`` the number of visited steps, and ``U(t+1) = eta U(t) - (eta - mu) sum_visited zeta``.

**Coverage density (5-2)** (L1825, ERRATA 13), one map (m = 1):

    phi(q) = sum_T p(T) kern(|q - T|),   kern(d) = exp(-d^2 / (2 sigma^2)) / (sigma sqrt(2 pi))

with the printed 1-D normalisation kept (E20, O4-8; the kernel is
:func:`coopsearch_agent.core.coverage.density.gauss_kernel_1d_norm`).  The sum is truncated at
``radius = truncate * sigma`` (:data:`TRUNCATE_SIGMAS`); :func:`truncation_bound` bounds what
the truncation drops.  Hex centres form a triangular lattice, so the kernel around a cell depends
only on the (row, column) offset and the parity of the cell's row: two stencils of offsets.  A
step's few changed probabilities update ``phi`` incrementally (``phi += dp[T] kern(., T)`` over
the stencil, O(changed x stencil)); :meth:`CoverageDensity.reset` recomputes the truncated sum
with two FFT convolutions (one per row parity), O(n log n).

**Coverage function (5-3)** (L1835): ``H = sum_i sum_{q in V_i} |q - p_i| phi(q)``, Euclidean,
not squared, no 1/2 (spec 2.2); cells owned by nobody (-1) do not count.  The DP's per-cell
coverage term (5-4) is :func:`coopsearch_agent.core.hex.planner.coverage_terms`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import fftconvolve
from scipy.special import erfc

from coopsearch_agent.core.belief.found import FOUND_THRESHOLD
from coopsearch_agent.core.belief.unknown import UnknownNumberModel
from coopsearch_agent.core.coverage.density import gauss_kernel_1d_norm
from coopsearch_agent.core.hex.grid import ROW_HEIGHT, HexGrid, check_cell_list, check_hex_grid
from coopsearch_agent.core.sensors import BernoulliSensor
from coopsearch_agent.core.types import readonly

#: "Found" is ``p > threshold * (1 + FOUND_RTOL)``.  Why a tolerance on a strict test: with
#: ``gamma = 1 - epsilon`` the posterior depends only on (positives - negatives) and net +1 gives
#: exactly the threshold 0.9 in exact arithmetic (E47); the belief core fuses in log space, where
#: a net +1 reached through other readings (e.g. +, -, +) lands within a few ulps of 0.9 (up to
#: 5 ulps below in 2000 random orders; nothing guarantees the side).  1e-9 is far above that
#: rounding (~1e-16) and far below the gap to the next posterior (net +2: 0.9878), so net +1
#: never declares and net +2 always does.
FOUND_RTOL = 1e-9

#: Default truncation radius of the coverage kernel, in units of sigma.  At 6 sigma the dropped
#: tail is at most 8.5e-8 of the interior density (sigma = 4: the bound is 9.8e-7 per unit of
#: probability, against phi = 11.56 at p = 1 everywhere), and the stencil holds 2083 cells.
TRUNCATE_SIGMAS = 6.0

#: Circumradius of a hex cell (centre spacing 1): every point of a cell is within this of its
#: centre.  The truncation bound needs ``radius >= 2 * HEX_CIRCUMRADIUS``; smaller radii are
#: raised to it (the stencil then still holds the cell itself and its six neighbours' ring).
HEX_CIRCUMRADIUS = 1.0 / math.sqrt(3.0)

#: The incremental update costs (changed cells x stencil size) additions; past this many
#: additions per grid cell a full FFT recompute (a few tens of flops per cell) is cheaper.
INCREMENTAL_WORK_PER_CELL = 64

#: The incrementally updated density is recomputed exactly after this many incremental updates,
#: so rounding cannot accumulate over long missions (it is ~1e-16 per update, so this is cheap
#: insurance, not a correction anyone should see).
RESYNC_EVERY = 1000


# ----------------------------------------------------------------------------- validation


def _check_map(values, grid: HexGrid, name: str, lo=0.0, hi=np.inf) -> np.ndarray:
    v = np.asarray(values, dtype=np.float64)
    if v.shape not in ((grid.n_cells,), grid.shape):
        raise ValueError(
            f'{name} must have shape ({grid.n_cells},) or {grid.shape}, got {v.shape}'
        )
    v = v.reshape(-1)
    if not np.all(np.isfinite(v)) or v.min() < lo or v.max() > hi:
        raise ValueError(f'{name} must be finite and in [{lo}, {hi}]')
    return v


def _check_open_unit(value, name: str, lo_open: bool = True, hi_open: bool = True) -> float:
    v = float(value)
    ok = (v > 0.0 if lo_open else v >= 0.0) and (v < 1.0 if hi_open else v <= 1.0)
    if not ok:
        lo, hi = '(' if lo_open else '[', ')' if hi_open else ']'
        raise ValueError(f'{name} must be in {lo}0, 1{hi}, got {value!r}')
    return v


def _check_positive(value, name: str) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f'{name} must be finite and > 0, got {value!r}')
    return v


# ----------------------------------------------------------------------------- probability map


class HexProbabilityMap:
    """The probability map (2-1) of one agent, with sticky, frozen "found" cells (E47, O5-12).

    Parameters
    ----------
    grid : HexGrid
    gamma : float
        True-positive rate in [0.5, 1] (L1948: 0.9).
    epsilon : float
        False-positive rate in [0, 0.5] (L1948: 0.1); ``(gamma, epsilon) = (1, 0)`` is rejected
        (a perfect sensor makes later contradicting readings impossible).
    prior : float
        Every cell's prior probability, in (0, 1) (L1948: 0.5).
    threshold : float
        "Found" threshold in (0, 1), strict ``>`` (E47; L1964: 0.9).
    """

    def __init__(self, grid, gamma, epsilon, prior=0.5, threshold=FOUND_THRESHOLD):
        self.grid = check_hex_grid(grid)
        sensor = BernoulliSensor(gamma, epsilon)
        if sensor.gamma == 1.0 and sensor.epsilon == 0.0:
            raise ValueError('gamma/epsilon: a perfect sensor (1, 0) is not supported')
        prior = _check_open_unit(prior, 'prior')
        self.threshold = _check_open_unit(threshold, 'threshold')
        self._model = UnknownNumberModel(1, grid.shape, np.full(grid.shape, prior), sensor)
        self._found = np.zeros(grid.n_cells, dtype=bool)
        self._pending: list[int] = []

    @property
    def sensor(self) -> BernoulliSensor:
        return self._model.sensor

    @property
    def n_updates(self) -> int:
        """Readings fused so far (readings of frozen cells do not count)."""
        return self._model.n_updates

    def update(self, cells, outcomes) -> None:
        """Fuse readings, one cell each, in the order given.

        Parameters
        ----------
        cells : (N,) array_like of int
            Sensed cells (the own and the teammates' readings of a step; repeats allowed, each
            is a separate look).
        outcomes : (N,) array_like of int
            1: the sensor reported a target, 0: it did not.

        A found cell is frozen: its readings are skipped.  A cell found by one of these readings
        is frozen from that reading on, and reported by the next :meth:`found`.

        Raises
        ------
        ValueError
            On bad cells or outcomes; the map is then unchanged.
        """
        cells = check_cell_list(cells, self.grid, 'cells')
        out = np.atleast_1d(np.asarray(outcomes))
        if out.shape != cells.shape:
            raise ValueError(f'outcomes must have shape {cells.shape} like cells, got {out.shape}')
        if out.size and (out.dtype.kind not in 'iub' or out.min() < 0 or out.max() > 1):
            raise ValueError(f'outcomes must be integers 0 or 1, got {out.tolist()}')
        thr = self.threshold * (1.0 + FOUND_RTOL)
        readings = list(zip(cells.tolist(), out.astype(np.int64).tolist()))
        # Rounds of distinct cells, so that a cell read twice is frozen between its readings if
        # the first one finds it.  The loop is over the step's readings (a handful: one per
        # teammate heard), not over cells: scenario 1 fuses one cell per reading.
        while readings:
            seen, later = set(), []
            for c, o in readings:
                if c in seen:
                    later.append((c, o))
                    continue
                seen.add(c)
                if not self._found[c]:
                    self._model.update(np.array([c]), np.array([o]))
            p = self._model.probabilities()[0].reshape(-1)
            new = np.array(sorted(seen), dtype=np.int64)
            new = new[(p[new] > thr) & ~self._found[new]]
            self._found[new] = True
            self._pending.extend(new.tolist())
            readings = later

    def probabilities(self) -> np.ndarray:
        """``(n_cells,)`` posterior probability of a target in each cell (read-only copy)."""
        return readonly(self._model.probabilities()[0].reshape(-1))

    def found(self) -> np.ndarray:
        """Cells found since the previous call, ascending (read-only int64); each cell once."""
        out = readonly(np.sort(np.asarray(self._pending, dtype=np.int64)))
        self._pending.clear()
        return out

    @property
    def found_mask(self) -> np.ndarray:
        """``(n_cells,)`` bool: every cell found so far (read-only copy)."""
        return readonly(self._found)


# ----------------------------------------------------------------------------- ageing (5-1)


def age(zeta, visited_cells, mu, eta) -> np.ndarray:
    """One step of the ageing law (5-1).

    Parameters
    ----------
    zeta : (n_cells,) array_like
        Uncertainty at ``t``, finite, >= 0.
    visited_cells : (k,) array_like of int
        Cells with an agent at ``t`` (repeats allowed: a cell is reduced once, however many
        agents stand on it).
    mu : float
        Factor of a visited cell, in (0, 1) (L1948: 0.5).
    eta : float
        Factor of every other cell, finite, >= 1 (L1948: 1.01).

    Returns
    -------
    (n_cells,) ndarray
        ``zeta`` at ``t + 1`` (a new array).
    """
    z = np.asarray(zeta, dtype=np.float64)
    if z.ndim != 1 or z.size == 0:
        raise ValueError(f'zeta must be a non-empty 1-d array, got shape {z.shape}')
    if not np.all(np.isfinite(z)) or z.min() < 0.0:
        raise ValueError('zeta must be finite and >= 0')
    mu = _check_open_unit(mu, 'mu')
    eta = float(eta)
    if not (math.isfinite(eta) and eta >= 1.0):
        raise ValueError(f'eta must be finite and >= 1, got {eta!r}')
    v = np.atleast_1d(np.asarray(visited_cells))
    if v.size and (v.ndim != 1 or v.dtype.kind not in 'iu' or v.min() < 0 or v.max() >= z.size):
        raise ValueError(f'visited_cells must be cells in [0, {z.size - 1}], got {v.tolist()}')
    out = z * eta
    if v.size:
        out[v] = z[v] * mu  # fancy assignment: a repeated cell is written, not multiplied, twice
    return out


# ----------------------------------------------------------------------------- density (5-2)


def truncation_bound(sigma, radius) -> float:
    """Upper bound on ``sum_{T: |q - T| > radius} kern(|q - T|)`` over the infinite hex lattice.

    Every lattice point ``x`` owns its hexagon (area ``sqrt(3)/2``, circumradius
    ``a = 1/sqrt(3)``), and ``kern`` decreases with distance, so ``kern(|x|) <= kern(|y| - a)``
    for every ``y`` of the hexagon; the hexagons of the points beyond ``radius`` are disjoint and
    lie beyond ``radius - a``.  Hence (``u0 = radius - 2a >= 0``, ``c = 1 / (sigma sqrt(2 pi))``)

        sum <= (2/sqrt 3) int_{|y| > radius - a} kern(|y| - a) dy
             = (4 pi / sqrt 3) c [sigma^2 exp(-u0^2 / (2 sigma^2))
                                  + a sigma sqrt(pi/2) erfc(u0 / (sigma sqrt 2))].

    The error of the truncated density at any cell of any grid is at most ``max(p)`` times this.

    Parameters
    ----------
    sigma : float
        Kernel width [cells], > 0.
    radius : float
        Truncation radius [cells], >= ``2 / sqrt(3)``.
    """
    sigma = _check_positive(sigma, 'sigma')
    r = float(radius)
    a = HEX_CIRCUMRADIUS
    if not (math.isfinite(r) and r >= 2.0 * a):
        raise ValueError(f'radius must be finite and >= 2/sqrt(3) = {2 * a:.6f}, got {radius!r}')
    u0 = r - 2.0 * a
    c = 1.0 / (sigma * math.sqrt(2.0 * math.pi))
    tail = sigma * sigma * math.exp(-u0 * u0 / (2.0 * sigma * sigma))
    tail += a * sigma * math.sqrt(math.pi / 2.0) * float(erfc(u0 / (sigma * math.sqrt(2.0))))
    return 4.0 * math.pi / math.sqrt(3.0) * c * tail


def _stencils(sigma: float, radius: float):
    """Per row parity: the (row, col) offsets within ``radius`` and their kernel values.

    Returns
    -------
    offsets : list of two (K_p, 2) int64 arrays ``(d_row, d_col)``
    values : list of two (K_p,) float arrays
    dense : list of two (2 D_r + 1, 2 D_c + 1) arrays (the same values, zero elsewhere)
    half : (D_r, D_c)
    """
    d_r = int(math.ceil(radius / ROW_HEIGHT))
    d_c = int(math.ceil(radius)) + 1
    dr, dc = np.meshgrid(np.arange(-d_r, d_r + 1), np.arange(-d_c, d_c + 1), indexing='ij')
    offsets, values, dense = [], [], []
    for parity in (0, 1):
        # centre offset from a cell of row parity `parity` to the cell (d_row, d_col) away
        dx = dc + 0.5 * (((parity + dr) & 1) - parity)
        dy = dr * ROW_HEIGHT
        d = np.hypot(dx, dy)
        inside = d <= radius
        k = np.where(inside, gauss_kernel_1d_norm(d, sigma), 0.0)
        offsets.append(np.column_stack([dr[inside], dc[inside]]).astype(np.int64))
        values.append(k[inside])
        dense.append(k)
    return offsets, values, dense, (d_r, d_c)


class CoverageDensity:
    """The coverage density (5-2) of one probability map, kept up to date incrementally.

    Parameters
    ----------
    grid : HexGrid
    sigma : float
        Kernel width [cells], > 0 (L1952: 4).
    p : (n_cells,) array_like, optional
        Initial probabilities in [0, 1]; default all 0 (then call :meth:`reset`).
    truncate : float
        Truncation radius in units of sigma (default :data:`TRUNCATE_SIGMAS`); the radius is at
        least ``2 / sqrt(3)`` cells.  Every value is within ``max(p) * error_bound`` of the
        untruncated sum (:func:`truncation_bound`).
    """

    def __init__(self, grid, sigma, p=None, truncate=TRUNCATE_SIGMAS):
        self.grid = check_hex_grid(grid)
        self.sigma = _check_positive(sigma, 'sigma')
        truncate = _check_positive(truncate, 'truncate')
        self.radius = max(truncate * self.sigma, 2.0 * HEX_CIRCUMRADIUS)
        self.error_bound = truncation_bound(self.sigma, self.radius)
        self._offsets, self._values, self._dense, self._half = _stencils(self.sigma, self.radius)
        rows = np.arange(grid.n_cells) // grid.width
        self._parity = rows & 1
        self._since_reset = 0
        self.reset(np.zeros(grid.n_cells) if p is None else p)

    @property
    def stencil_size(self) -> int:
        """Cells within the radius of a cell (the larger of the two row parities)."""
        return max(v.size for v in self._values)

    def reset(self, p) -> None:
        """Recompute the (truncated) density of ``p`` (n_cells,) in [0, 1] from scratch."""
        p = _check_map(p, self.grid, 'p', 0.0, 1.0)
        self._p = p.copy()
        self._phi = self._full(p)
        self._since_reset = 0

    def update(self, p) -> int:
        """Bring the density up to date with new probabilities ``p`` (n_cells,) in [0, 1].

        Only the cells whose probability changed are touched (``phi += dp[T] kern(., T)``);
        a full recompute is done when that would cost more, or every :data:`RESYNC_EVERY`
        updates.

        Returns
        -------
        int
            Number of cells whose probability changed.
        """
        p = _check_map(p, self.grid, 'p', 0.0, 1.0)
        changed = np.flatnonzero(p != self._p)
        if changed.size == 0:
            return 0
        work = changed.size * self.stencil_size
        self._since_reset += 1
        too_much = work > INCREMENTAL_WORK_PER_CELL * self.grid.n_cells
        if too_much or self._since_reset > RESYNC_EVERY:
            self.reset(p)
            return int(changed.size)
        dp = p[changed] - self._p[changed]
        self._phi += self._scatter(changed, dp)
        self._p[changed] = p[changed]
        return int(changed.size)

    @property
    def phi(self) -> np.ndarray:
        """``(n_cells,)`` density [printed kernel units, 1/cell] (read-only copy)."""
        return readonly(self._phi)

    def _scatter(self, cells: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """``sum_j weights[j] kern(., cells[j])`` over the stencil, as an (n_cells,) array."""
        g = self.grid
        out = np.zeros(g.n_cells)
        row, col = cells // g.width, cells % g.width
        for parity in (0, 1):
            sel = self._parity[cells] == parity
            if not sel.any():
                continue
            off, val = self._offsets[parity], self._values[parity]
            r2 = row[sel, None] + off[None, :, 0]
            c2 = col[sel, None] + off[None, :, 1]
            ok = (r2 >= 0) & (r2 < g.height) & (c2 >= 0) & (c2 < g.width)
            w = weights[sel, None] * val[None, :]
            out += np.bincount((r2 * g.width + c2)[ok], w[ok], minlength=g.n_cells)
        return out

    def _full(self, p: np.ndarray) -> np.ndarray:
        g = self.grid
        if not np.any(p):
            return np.zeros(g.n_cells)
        d_r, d_c = self._half
        pm = p.reshape(g.shape)
        phi = np.zeros(g.shape)
        for parity in (0, 1):
            part = np.zeros(g.shape)
            part[parity::2] = pm[parity::2]
            if not part.any():
                continue
            full = fftconvolve(part, self._dense[parity], mode='full')
            phi += full[d_r : d_r + g.height, d_c : d_c + g.width]
        # FFT rounding leaves ~1e-16 * max where the truncated sum is 0 (beyond the radius of
        # every cell with p > 0); a density is >= 0.
        return np.maximum(phi, 0.0).reshape(-1)


# ----------------------------------------------------------------------------- coverage (5-3)


def coverage_cost(grid, owner, agent_cells, phi) -> tuple[float, np.ndarray]:
    """The coverage function (5-3) ``H = sum_i sum_{q in V_i} |q - p_i| phi(q)``.

    Parameters
    ----------
    grid : HexGrid
    owner : (n_cells,) array_like of int
        Owning agent of each cell (index into ``agent_cells``), -1 for nobody.
    agent_cells : (n,) array_like of int
        Each agent's current cell ``p_i``.
    phi : (n_cells,) array_like
        Density (5-2), finite, >= 0.

    Returns
    -------
    H : float
    per_agent : (n,) ndarray
        ``H_i`` of each agent (read-only); ``H = per_agent.sum()``.
    """
    grid = check_hex_grid(grid)
    cells = check_cell_list(agent_cells, grid, 'agent_cells')
    own = np.asarray(owner)
    if own.shape not in ((grid.n_cells,), grid.shape) or own.dtype.kind not in 'iu':
        raise ValueError(
            f'owner must be an integer array of shape ({grid.n_cells},), got {own.dtype} '
            f'{own.shape}'
        )
    own = own.reshape(-1).astype(np.int64)
    if own.size and (own.min() < -1 or own.max() >= cells.size):
        raise ValueError(
            f'owner must be in [-1, {cells.size - 1}], got [{own.min()}, {own.max()}]'
        )
    phi = _check_map(phi, grid, 'phi')
    xy = grid.centres()
    q = np.flatnonzero(own >= 0)
    d = np.hypot(*(xy[q] - xy[cells[own[q]]]).T)
    per_agent = np.bincount(own[q], d * phi[q], minlength=cells.size)
    return float(per_agent.sum()), readonly(per_agent)
