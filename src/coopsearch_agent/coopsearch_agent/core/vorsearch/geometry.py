"""Limited-range Voronoi cells of chapter 6 on a grid: owners, V'_i, V''_i, masses, centroids,
the error integrals and the perturbation target q*_i (thesis 6.2-6.3, spec 3.1 and 3.3).

The environment ``Q = [0, cols h] x [0, rows h]`` is a regular grid of square cells
(:class:`~coopsearch_agent.core.coverage.voronoi.GridSpec`: cell ``(r, c)`` has flat index
``r * cols + c`` and centre ``((c + 0.5) h, (r + 0.5) h)`` [m], frame ``map``); every integral
is the cell sum ``int_V f dq := sum_{c in V} f(q_c) A_c`` with cells assigned by their centres
(L2309).  With agent positions ``p_i`` [m], listed in id order:

    V_i   = { c : |q_c - p_i| <= |q_c - p_j| for all j }        (L2050; ties: the LOWEST index)
    V'_i  = { c in V_i : |q_c - p_i| <= r_gamma }               (L2052, limited range)
    V''_i = V_i \\ V'_i                                          (L2150)
    M'_i  = mass_scale * sum_{V'_i} phi A_c                      (6-15) with O6-1 (E44)
    C'_i  = sum_{V'_i} phi A_c q_c / sum_{V'_i} phi A_c          (6-16); p_i where the mass is 0
    e'_i  = sum_{V'_i} e A_c,  e''_i = sum_{V''_i} e A_c,  e_i = e'_i + e''_i   (6-24)-(6-27)
    q*_i  = argmax_{c in V''_i} phi(c)                           (6-28)

with ``e = max(0, phi - phi*)`` (6-23).  ``mass_scale`` multiplies the area-weighted mass only
(the centroid does not depend on it): 10 is the only value found to reproduce the thesis's
claims (O6-1, E44; 1 is the m^2 mass, 100 the plain cell sum).

**Distances and ties.**  Every squared distance is computed as ``dx*dx + dy*dy`` from the
grid's own column and row centres (:meth:`GridSpec.x_m`, :meth:`GridSpec.y_m`), so the owner
test and the sensing update (:mod:`.sensing`) see bit-identical numbers: the owner of a cell is
an agent at the smallest computed distance, the lowest index among exact ties.  That is what
makes (6-5) and (6-6) agree exactly (the min over agents of ``1 - mu`` is the owner's, since
``1 - mu`` is monotone in the computed ``d^2``).  This rule is exact-tie, unlike the relative
tie band of :mod:`coopsearch_agent.core.coverage.voronoi`: there a cell within 1e-12 of a
bisector goes to the lowest index, which would make the owner's ``mu`` differ from the best
one by rounding.

**Cost.**  ``V'_i`` is found in the window of rows and columns around ``p_i`` that holds its
disc (one cell of slack each side, the disc test decides), and only against the agents within
``2 r_gamma`` (plus two cells; an agent can own a cell within ``r_gamma`` of ``p_i`` only from
within ``2 r_gamma``): ``O(n (r_gamma / h)^2)`` per agent, independent of the grid size.
What needs all of ``V_i`` (``e_i``, ``e''_i``, ``q*_i``) is computed on first read, over
the cells that still have error only (``e > 0``; the whole grid early on, a few patches
later), by one running minimum over the agents: ``O(D n)`` for ``D`` such cells.  Restricting
``V''_i`` to cells with ``e > 0`` changes nothing the laws use: ``e_i`` only sums ``e``, and
whenever the perturbation is entered (``e'_i <= e_tol < e_i``) the maximum of ``phi`` over
``V''_i`` is above ``phi*``; the random redraw of O6-6 draws from exactly these cells.

Owners are computed by direct squared-distance comparisons, not a ``cKDTree`` query: the tree
computes its own distances (with its own rounding) and does not order exact ties, while the
windows above need only the few agents near a disc, and the comparison is exact.

**Tie-break of q*** (spec 3.1, (6-28) "unique, or a deterministic tie-break"): the highest
``phi``; among equal values (scenario 1 starts with ``phi = 1`` everywhere) the cell NEAREST to
``p_i``, then the lowest flat index.  Nearest rather than lowest index because the thesis's
agent goes to the most uncertain point to search it, and a far corner of its cell is as
uncertain as the frontier next to it but costs a crossing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property, lru_cache

import numpy as np

from coopsearch_agent.core.coverage.voronoi import GridSpec
from coopsearch_agent.core.types import readonly

# ----------------------------------------------------------------------------- validation


def check_grid(grid) -> GridSpec:
    """``grid`` if it is a :class:`GridSpec`, else ValueError."""
    if not isinstance(grid, GridSpec):
        raise ValueError(f'grid must be a GridSpec, got {type(grid).__name__}')
    return grid


def check_points(points, name: str = 'points') -> np.ndarray:
    """(n, 2) finite float positions [m], n >= 1."""
    out = np.asarray(points, dtype=float)
    if out.ndim != 2 or out.shape[1] != 2 or len(out) < 1:
        raise ValueError(f'{name} must be an (n, 2) array with n >= 1, got shape {out.shape}')
    if not np.all(np.isfinite(out)):
        raise ValueError(f'{name} must be finite')
    return out


def check_phi(phi, grid: GridSpec, name: str = 'phi') -> np.ndarray:
    """The density as a (rows, cols) float array (a (rows * cols,) one is reshaped); finite
    and >= 0."""
    out = np.asarray(phi, dtype=float)
    shape = (grid.rows, grid.cols)
    if out.shape not in (shape, (grid.n_cells,)):
        raise ValueError(f'{name} must have shape {shape} or ({grid.n_cells},), got {out.shape}')
    out = out.reshape(shape)
    if not np.all(np.isfinite(out)) or out.min() < 0.0:
        raise ValueError(f'{name} must be finite and >= 0')
    return out


def check_positive(value, name: str) -> float:
    v = float(value)
    if not (np.isfinite(v) and v > 0.0):
        raise ValueError(f'{name} must be finite and > 0, got {value!r}')
    return v


def check_nonnegative(value, name: str) -> float:
    v = float(value)
    if not (np.isfinite(v) and v >= 0.0):
        raise ValueError(f'{name} must be finite and >= 0, got {value!r}')
    return v


def _check_index(k, n: int) -> int:
    if isinstance(k, (bool, np.bool_)) or not isinstance(k, (int, np.integer)) or not 0 <= k < n:
        raise ValueError(f'agent must be an index in [0, {n}), got {k!r}')
    return int(k)


# ----------------------------------------------------------------------------- windows


@dataclass(frozen=True)
class Window:
    """The rows ``[r0, r1)`` and columns ``[c0, c1)`` of the grid around a disc (possibly
    empty when the disc lies outside the grid)."""

    r0: int
    r1: int
    c0: int
    c1: int

    @property
    def empty(self) -> bool:
        return self.r1 <= self.r0 or self.c1 <= self.c0

    def overlaps(self, other: Window) -> bool:
        return (
            self.r0 < other.r1 and other.r0 < self.r1 and self.c0 < other.c1 and other.c0 < self.c1
        )

    def slice(self) -> tuple[slice, slice]:
        return slice(self.r0, self.r1), slice(self.c0, self.c1)


@lru_cache(maxsize=16)
def axes(grid: GridSpec) -> tuple[np.ndarray, np.ndarray]:
    """``(x, y)``: the column and row centres of ``grid`` [m] (read-only, cached: every
    distance of this package is taken from these two arrays)."""
    return readonly(grid.x_m()), readonly(grid.y_m())


def window(grid: GridSpec, p: np.ndarray, radius_m: float) -> Window:
    """The grid window that holds every centre within ``radius_m`` of ``p`` (one cell of slack
    each side; the caller's distance test decides)."""
    h = grid.h_m
    px, py = float(p[0]), float(p[1])
    # centre of cell c is (c + 0.5) h: |x_c - p_x| <= R  <=>  c in [(p_x - R)/h - 0.5, ...]
    c0 = math.floor((px - radius_m) / h - 0.5) - 1
    c1 = math.ceil((px + radius_m) / h - 0.5) + 2
    r0 = math.floor((py - radius_m) / h - 0.5) - 1
    r1 = math.ceil((py + radius_m) / h - 0.5) + 2
    return Window(
        max(0, min(r0, grid.rows)),
        max(0, min(r1, grid.rows)),
        max(0, min(c0, grid.cols)),
        max(0, min(c1, grid.cols)),
    )


def window_d2(grid: GridSpec, p: np.ndarray, win: Window) -> np.ndarray:
    """(r1 - r0, c1 - c0) squared distances [m^2] from ``p`` to the window's centres, as
    ``dx*dx + dy*dy`` (the arithmetic of every distance in this package)."""
    x, y = axes(grid)
    dx = x[win.c0 : win.c1] - p[0]
    dy = y[win.r0 : win.r1] - p[1]
    return (dx * dx)[None, :] + (dy * dy)[:, None]


def squared_distances(grid: GridSpec, cells: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(K,) squared distances [m^2] from ``p`` to the centres of flat ``cells``, in the same
    arithmetic as :func:`window_d2`."""
    r, c = np.divmod(cells, grid.cols)
    x, y = axes(grid)
    dx = x[c] - p[0]
    dy = y[r] - p[1]
    return dx * dx + dy * dy


# ----------------------------------------------------------------------------- owners


def _owned_by(k: int, d2k: np.ndarray, d2_of, others) -> np.ndarray:
    """Bool mask: cells (of ``d2k``) whose owner is agent ``k``: nearer than every agent of
    lower index, no farther than every agent of higher index.  ``d2_of(j)`` gives agent j's
    squared distances to the same cells; ``others`` lists the agents to test."""
    mine = np.ones(d2k.shape, dtype=bool)
    for j in others:
        if j == k:
            continue
        d2j = d2_of(j)
        mine &= (d2j > d2k) if j < k else (d2j >= d2k)
    return mine


def owners(points, grid) -> np.ndarray:
    """Owner of every cell: the agent at the smallest squared distance, lowest index on exact
    ties.

    Parameters
    ----------
    points : (n, 2) array_like
        Agent positions [m] in id order (index 0 is the lowest id), n >= 1.
    grid : GridSpec

    Returns
    -------
    (rows * cols,) ndarray of int64
        Agent index in ``[0, n)`` of every cell, row-major.
    """
    pts = check_points(points)
    grid = check_grid(grid)
    return _owners_of(grid, np.arange(grid.n_cells), pts)


#: Up to this many cells x agents, :func:`_owners_of` takes one broadcast argmin (fewer numpy
#: calls); beyond it, one pass per agent (no (cells, agents) temporaries).
BROADCAST_FLOATS = 1 << 14


def _owners_of(grid: GridSpec, cells: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Owner index of each flat cell of ``cells``: the agent at the smallest squared distance,
    the lowest index on exact ties (a broadcast argmin, whose first minimum is the lowest
    index, or one pass per agent keeping the running minimum, where a later agent takes a cell
    only when strictly nearer: the same owners, from the same ``dx*dx + dy*dy``)."""
    r, c = np.divmod(cells, grid.cols)
    x, y = axes(grid)
    xs, ys = x[c], y[r]
    if len(cells) * len(pts) <= BROADCAST_FLOATS:
        dx = xs[:, None] - pts[None, :, 0]
        dy = ys[:, None] - pts[None, :, 1]
        return np.argmin(dx * dx + dy * dy, axis=1)
    out = np.zeros(len(cells), dtype=np.int64)
    best = None
    for j, p in enumerate(pts):
        dx = xs - p[0]
        dy = ys - p[1]
        d2 = dx * dx + dy * dy
        if best is None:
            best = d2
            continue
        nearer = d2 < best
        out[nearer] = j
        np.minimum(best, d2, out=best)
    return out


# ----------------------------------------------------------------------------- cells


class _TeamOuter:
    """The cells with ``e > 0`` and their owners, computed once on first read and shared by the
    cells of one team step (:func:`limited_cells`): one argmin over the agents for the team
    instead of one per agent."""

    def __init__(self, grid: GridSpec, pts: np.ndarray, phi: np.ndarray, phi_star: float):
        self._grid, self._pts, self._phi, self._phi_star = grid, readonly(pts), phi, phi_star

    @cached_property
    def parts(self) -> tuple[np.ndarray, np.ndarray]:
        """``(dirty, owner)``: the flat cells with ``phi > phi*``, ascending, and the index of
        the agent that owns each (nearest, lowest index on exact ties; all 0 for one agent)."""
        dirty = np.flatnonzero(self._phi.reshape(-1) > self._phi_star)
        if len(self._pts) == 1 or not len(dirty):
            return dirty, np.zeros(len(dirty), dtype=np.int64)
        return dirty, _owners_of(self._grid, dirty, self._pts)


@dataclass(frozen=True, eq=False)
class LimitedCell:
    """Agent ``agent``'s limited-range cell and the aggregates of (6-15)-(6-28).

    Attributes
    ----------
    agent : int
        Index of the agent among the positions given (id order).
    position : (2,) ndarray
        ``p_i`` [m] (read-only).
    inner : (K,) ndarray of int64
        Flat indices of ``V'_i``, ascending (read-only).
    mass : float
        ``M'_i`` = mass_scale * sum phi A_c over ``V'_i`` [phi m^2] (6-15), O6-1.
    centroid : (2,) ndarray
        ``C'_i`` [m] (6-16); ``p_i`` when the unscaled mass is 0 (read-only).
    error_inner : float
        ``e'_i`` [phi m^2] (6-26).
    error_outer, error_total : float
        ``e''_i`` (6-27) and ``e_i`` (6-24) [phi m^2]; computed on first read.
    outer : (L,) ndarray of int64
        Cells of ``V''_i`` with ``e > 0``, ascending (read-only); on first read.
    ranked : (L,) ndarray of int64
        ``outer`` by decreasing ``phi``, then increasing distance to ``p_i``, then index: the
        phi-ordered list of the priority rule (L2283); ``ranked[0]`` is q*'s cell.
    q_star : (2,) ndarray or None
        Centre of ``ranked[0]`` [m] (6-28), None when ``V''_i`` has no cell with ``e > 0``.
    """

    agent: int
    position: np.ndarray
    inner: np.ndarray
    mass: float
    centroid: np.ndarray
    error_inner: float
    _grid: GridSpec = field(repr=False)
    _phi: np.ndarray = field(repr=False)  # (rows, cols), read-only
    _points: np.ndarray = field(repr=False)
    _r_gamma: float = field(repr=False)
    _phi_star: float = field(repr=False)
    _team: _TeamOuter = field(repr=False)

    @cached_property
    def _outer_parts(self) -> tuple[np.ndarray, np.ndarray, float]:
        """``(cells, d2, e'')``: the cells of ``V''_i`` with ``e > 0`` (ascending), their squared
        distances to ``p_i``, and ``e''_i``."""
        dirty, owner = self._team.parts
        cells = dirty[owner == self.agent] if len(self._points) > 1 else dirty
        d2k = squared_distances(self._grid, cells, self._points[self.agent])
        far = d2k > self._r_gamma * self._r_gamma
        cells, d2k = cells[far], d2k[far]
        if not len(cells):
            return readonly([], dtype=np.int64), np.zeros(0), 0.0
        h = self._grid.h_m
        err = float(np.sum(self._phi.reshape(-1)[cells] - self._phi_star)) * h * h
        return readonly(cells, dtype=np.int64), d2k, err

    @property
    def outer(self) -> np.ndarray:
        return self._outer_parts[0]

    @property
    def error_outer(self) -> float:
        return self._outer_parts[2]

    @property
    def error_total(self) -> float:
        return self.error_inner + self.error_outer

    @cached_property
    def ranked(self) -> np.ndarray:
        cells, d2k, _ = self._outer_parts
        order = np.lexsort((cells, d2k, -self._phi.reshape(-1)[cells]))
        return readonly(cells[order])

    @cached_property
    def q_star(self) -> np.ndarray | None:
        cells, d2k, _ = self._outer_parts
        if not len(cells):
            return None
        vals = self._phi.reshape(-1)[cells]
        top = np.flatnonzero(vals == vals.max())
        best = top[np.argmin(d2k[top])]  # nearest among the maxima; cells ascend: lowest index
        return self.centre(int(cells[best]))

    def centre(self, cell: int) -> np.ndarray:
        """Centre [m] of flat ``cell`` (read-only (2,) array)."""
        r, c = divmod(int(cell), self._grid.cols)
        return readonly([(c + 0.5) * self._grid.h_m, (r + 0.5) * self._grid.h_m])


def limited_cell(agent, points, phi, grid, r_gamma_m, phi_star, mass_scale=1.0) -> LimitedCell:
    """Agent ``agent``'s limited-range cell ``V'_i``, ``M'_i``, ``C'_i`` and ``e'_i``; ``V''_i``
    and the errors over it on first read.

    Parameters
    ----------
    agent : int
        Index into ``points``.
    points : (n, 2) array_like
        Positions of the agents known [m], in id order (ties go to the lower index).
    phi : (rows, cols) or (rows * cols,) array_like
        Uncertainty density at the cell centres, finite, >= 0 (copied, so a later change of the
        caller's array does not reach the lazily computed parts).
    grid : GridSpec
    r_gamma_m : float
        Sensing radius ``r_gamma`` [m], > 0.
    phi_star : float
        Accepted uncertainty ``phi*`` (6-23), >= 0.
    mass_scale : float
        Multiplier of the area-weighted mass (O6-1), > 0; 1 for the m^2 mass of the Lyapunov
        and gradient statements.

    Returns
    -------
    LimitedCell
    """
    grid = check_grid(grid)
    pts = check_points(points)
    k = _check_index(agent, len(pts))
    phi = readonly(check_phi(phi, grid))
    rg = check_positive(r_gamma_m, 'r_gamma_m')
    return _limited_cell(
        k,
        pts,
        phi,
        grid,
        rg,
        check_nonnegative(phi_star, 'phi_star'),
        check_positive(mass_scale, 'mass_scale'),
    )


def _limited_cell(k, pts, phi, grid, rg, phi_star, mass_scale, team=None) -> LimitedCell:
    """The maths of :func:`limited_cell` on checked input (``phi`` read-only, (rows, cols));
    ``team``: a :class:`_TeamOuter` of the same ``pts`` and ``phi`` shared with teammates'
    cells (a private one when None)."""
    p = pts[k]
    win = window(grid, p, rg)
    if win.empty:
        inner = np.zeros(0, dtype=np.int64)
        raw, first, err = 0.0, np.zeros(2), 0.0
    else:
        d2k = window_d2(grid, p, win)
        inside = d2k <= rg * rg
        # only an agent within 2 r_gamma of p_i can own a cell of its disc (a superset is
        # harmless: the others cannot win a cell there, not even on a tie)
        gap = pts - p
        reach = 2.0 * rg + 2.0 * grid.h_m
        near = gap[:, 0] * gap[:, 0] + gap[:, 1] * gap[:, 1] <= reach * reach
        others = [j for j in np.flatnonzero(near).tolist() if j != k]
        if others:
            inside &= _owned_by(k, d2k, lambda j: window_d2(grid, pts[j], win), others)
        rows, cols = np.nonzero(inside)
        vals = phi[win.slice()][rows, cols]
        area = grid.h_m * grid.h_m
        w = vals * area
        raw = float(w.sum())
        x, y = axes(grid)
        # plain sums, not np.dot: above its threading threshold (a 1 cm grid's disc) OpenBLAS's
        # threads cost milliseconds on a busy machine (docs/performance.md)
        first = np.array(
            [float((w * x[win.c0 + cols]).sum()), float((w * y[win.r0 + rows]).sum())]
        )
        err = float(np.sum(np.maximum(vals - phi_star, 0.0))) * area
        inner = (win.r0 + rows) * grid.cols + (win.c0 + cols)  # ascending: row-major nonzero
    centroid = first / raw if raw > 0.0 else p
    return LimitedCell(
        agent=k,
        position=readonly(p),
        inner=readonly(inner, dtype=np.int64),
        mass=mass_scale * raw,
        centroid=readonly(centroid),
        error_inner=err,
        _grid=grid,
        _phi=phi,
        _points=readonly(pts),
        _r_gamma=rg,
        _phi_star=phi_star,
        _team=_TeamOuter(grid, pts, phi, phi_star) if team is None else team,
    )


def limited_cells(points, phi, grid, r_gamma_m, phi_star, mass_scale=1.0) -> tuple:
    """:func:`limited_cell` of every agent (one shared copy of ``phi``).

    Returns
    -------
    tuple of LimitedCell
        One per row of ``points``.
    """
    grid = check_grid(grid)
    pts = check_points(points)
    phi = readonly(check_phi(phi, grid))
    rg = check_positive(r_gamma_m, 'r_gamma_m')
    phi_star = check_nonnegative(phi_star, 'phi_star')
    mass_scale = check_positive(mass_scale, 'mass_scale')
    team = _TeamOuter(grid, pts, phi, phi_star)
    return tuple(
        _limited_cell(k, pts, phi, grid, rg, phi_star, mass_scale, team) for k in range(len(pts))
    )
