"""Discrete (grid) Voronoi partition, masses, centroids and the coverage cost (thesis 4.2).

The environment ``Q`` is a set of cells, each represented by its centre ``q_c`` and area
``A_c``; every integral of chapter 4 is the cell sum ``int_V f dq := sum_{c in V} f(q_c) A_c``
with cells assigned by their centres (L1717).  With agent positions ``p_i`` [m]:

    V_i = { c : ||q_c - p_i|| <= ||q_c - p_j||  for all j }                  (L1502)
    M_i = sum_{c in V_i} phi_c A_c                                           (4-4)
    C_i = (1 / M_i) sum_{c in V_i} q_c phi_c A_c                             (4-5)
    H   = sum_i sum_{c in V_i} 1/2 ||q_c - p_i||^2 phi_c A_c                 (4-3)
    dH/dp_i = -M_i (C_i - p_i)                                               (4-6)

(4-6) holds exactly for the cell sum wherever no cell centre is equidistant from two agents
(H is then a quadratic in every ``p_i``); on such ties the partition switches and H has a kink.

Tie rule: a cell equidistant from several agents goes to the LOWEST agent index.  Distances
are compared as ``dx*dx + dy*dy`` in float64, and two agents count as equidistant when their
squared distances agree within :data:`TIE_RTOL` (relative), so that ties which are exact in
real arithmetic but rounded differently (a cell centre at 0.3 m between agents at 0.2 m and
0.4 m) still go to the lowest index.  For arbitrary centres, :func:`owners` finds the two
nearest agents of every cell with ``scipy.spatial.cKDTree`` and resolves the cells whose two
nearest are tied by a vectorised brute-force pass over all agents (a tie may involve more
than two agents).

Regular grids (every caller's case) take an exact fast path.  Cell ``(r, c)`` of a
``(rows, cols)`` grid of spacing ``h`` has flat index ``r * cols + c`` and centre
``((c + 0.5) h, (r + 0.5) h)`` (:class:`GridSpec`, the layout of ``density.grid_centres_m``;
an array of centres in exactly that layout is recognised).  Along row ``y`` the squared
distance to agent ``i`` is ``x^2 - 2 p_ix x + b_i`` with ``b_i = p_ix^2 + (y - p_iy)^2``, so

    d_j - d_i = a_ij x + c_ij,   a_ij = 2 (p_ix - p_jx),   c_ij = b_j - b_i

is linear in ``x``: agent ``i`` owns one interval of every row, between the bisectors
``x = (|p_i|^2 - |p_j|^2 + 2 y (p_jy - p_iy)) / a_ij``.  Per row and agent the fast path
computes the SURE interval where ``d_j - d_i > band`` for every ``j``, with
``band = (TIE_RTOL + GRID_SLACK) S`` and ``S`` a bound on every squared magnitude involved:
there the tie rule picks ``i`` whatever the rounding, since the band exceeds TIE_RTOL plus
the float error of the rule (13 eps of S) and of the bounds (40 eps).  Every cell outside all
sure intervals (a centre on, or within ~1e-12 S of, a bisector: exact ties, coincident
agents, agents mirrored about a row) is decided by the tie rule itself over all agents.  So
the owners equal the rule bit for bit, with no per-cell distance work elsewhere.  Only
constraints that can matter are evaluated: each agent starts with its :data:`NEAREST_PAIRS`
nearest agents, and any other agent ``j`` must be proven irrelevant on the bounding box of
``i``'s sure cells (``d_j - d_i`` is linear, so it exceeds the band on the box if it does at
the four corners), else it is added; once is enough, since more constraints only shrink the
sure cells, inside the box already checked.  A local cell needs one agent's intervals only:
its sure cells, plus the cells of its POSSIBLE interval (``d_j - d_i >= -band`` for every
``j``, a superset of what the rule can give it) that the rule gives it.

Moments on the fast path are direct sums over each interval (``np.add.reduceat``), not
differences of row prefix sums: a difference of prefix sums loses all relative precision
where a cell's mass is tiny beside its row's (a Gaussian tail, where the centroid must still
point up the density), and the empty-cell rule below needs exact zeros.  ``M`` and ``C``
therefore agree with the cell-by-cell sums to rounding (~1e-14 relative at 1e6 cells), as
does ``H``, which takes one pass over the cells and is computed only when first read, like
the per-cell ``owner`` array.

Empty cells: an agent that owns no cell, or only cells of zero density, has mass 0 and its
centroid is DEFINED as its own position, so that the control law (4-10) exerts no pull on it
(only damping).  Positions are in the ``map`` frame [m], like the cell centres.

Communication (O4-6): agents ``i`` and ``j`` hear each other when
``||p_i - p_j|| <= min(R_i, R_j)``; one common range ``R`` is the symmetric disc, ``R = inf``
the thesis's "no limit".  An agent computes its LOCAL cell from itself and the agents it hears
(spec 1.3 step 4), with the same tie rule on the agents' ids: :func:`local_cell`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.spatial import cKDTree

#: Squared distances within this relative distance of the nearest count as tied (the cell
#: goes to the lowest index).  Far above the ~1e-16 rounding of ``dx*dx + dy*dy``, far below
#: any real difference on a grid (a 1 um offset at 1 km is 1e-9).
TIE_RTOL = 1e-12

#: Extra relative width (of the magnitude bound S) of the grid path's band beyond TIE_RTOL.
#: It must cover the float error of the tie rule (13 eps) plus that of the interval bounds
#: and their conversion to columns (~40 eps); 1e-13 is ~450 eps.  Cells inside the band
#: (within ~1e-12 S of a bisector) are decided by the rule itself, so a wider band only costs
#: time, a narrower one could change an owner.
GRID_SLACK = 1e-13

#: Constraints per agent in the first pass of the grid bounds: its nearest agents.  Every
#: other agent is proven irrelevant or added, so this only trades the cost of the two passes
#: (a Voronoi cell has about six neighbours; of 3..10, six evaluated about the fewest
#: constraints at 10-64 agents, random or centroidal).
NEAREST_PAIRS = 6

#: Pairs x rows of the bounds above which that first pass is worth its fixed cost (measured:
#: break-even near 24 agents on 1024 rows; all pairs win at 32 agents on 100 rows).
PRUNE_ABOVE = 1 << 19

#: Size of the temporary arrays of the grid path, in floats (256 KiB, within a core's L2):
#: (constraints x rows) and (cells x agents) arrays are built in blocks of about this size,
#: which is several times faster than whole arrays of megabytes (page faults, cache misses).
BLOCK_FLOATS = 1 << 15


# ----------------------------------------------------------------------------- results


class _Known:
    """Owner array and cost computed up front (the general path)."""

    def __init__(self, owner: np.ndarray, cost: float):
        self._owner, self._cost = owner, cost

    def owner(self) -> np.ndarray:
        return self._owner

    def cost(self) -> float:
        return self._cost


@dataclass(frozen=True, eq=False)
class Partition:
    """The discrete Voronoi partition of the cells and its moments.

    Attributes
    ----------
    mass : (N,) ndarray
        ``M_i`` (4-4) [phi units * m^2] (read-only).
    centroid : (N, 2) ndarray
        ``C_i`` (4-5) [m]; the agent's own position where ``M_i == 0`` (read-only).
    owner : (C,) ndarray of int64
        Index of the agent owning each cell (read-only); on a grid built on first access.
    cost : float
        ``H`` (4-3) [phi units * m^4]; on a grid computed on first access (one pass over
        the cells).
    """

    mass: np.ndarray
    centroid: np.ndarray
    _source: object = field(repr=False)

    @cached_property
    def owner(self) -> np.ndarray:
        return _readonly(self._source.owner())

    @cached_property
    def cost(self) -> float:
        return float(self._source.cost())


@dataclass(frozen=True, eq=False)
class LocalCell:
    """One agent's Voronoi cell computed from the agents it hears.

    Attributes
    ----------
    cells : (K,) ndarray of int64
        Indices (into ``centres``) of the cells the agent owns, ascending (read-only).
    mass : float
        ``M_i`` (4-4) [phi units * m^2].
    centroid : (2,) ndarray
        ``C_i`` (4-5) [m]; the agent's own position where ``mass == 0`` (read-only).
    """

    cells: np.ndarray
    mass: float
    centroid: np.ndarray


def _readonly(a) -> np.ndarray:
    a = np.array(a)
    a.setflags(write=False)
    return a


# ----------------------------------------------------------------------------- grids


@dataclass(frozen=True)
class GridSpec:
    """A regular grid of square cells, row-major from the south-west corner at the origin.

    Cell ``(r, c)`` has flat index ``r * cols + c`` and centre ``((c + 0.5) h, (r + 0.5) h)``
    [m] in the ``map`` frame, as ``density.grid_centres_m((rows, cols), h)``.

    Attributes
    ----------
    rows, cols : int
        Grid shape, >= 1.
    h_m : float
        Cell side [m], finite and > 0.
    """

    rows: int
    cols: int
    h_m: float

    def __post_init__(self):
        for name in ('rows', 'cols'):
            value = getattr(self, name)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
                raise ValueError(f'{name} must be an integer >= 1, got {value!r}')
            if value < 1:
                raise ValueError(f'{name} must be an integer >= 1, got {value!r}')
            object.__setattr__(self, name, int(value))
        try:
            h = float(self.h_m)
        except (TypeError, ValueError):
            raise ValueError(f'h_m must be finite and > 0 [m], got {self.h_m!r}') from None
        if not (np.isfinite(h) and h > 0.0):
            raise ValueError(f'h_m must be finite and > 0 [m], got {self.h_m!r}')
        object.__setattr__(self, 'h_m', h)

    @property
    def n_cells(self) -> int:
        return self.rows * self.cols

    def x_m(self) -> np.ndarray:
        """(cols,) ndarray: the x of every column's centres [m]."""
        return (np.arange(self.cols) + 0.5) * self.h_m

    def y_m(self) -> np.ndarray:
        """(rows,) ndarray: the y of every row's centres [m]."""
        return (np.arange(self.rows) + 0.5) * self.h_m

    def centres(self) -> np.ndarray:
        """(rows * cols, 2) ndarray: every cell centre [m], row-major."""
        r, c = np.divmod(np.arange(self.n_cells), self.cols)
        return np.stack([(c + 0.5) * self.h_m, (r + 0.5) * self.h_m], axis=1)

    @classmethod
    def of(cls, centres) -> GridSpec | None:
        """The grid whose :meth:`centres` equal ``centres`` exactly, or None.

        Parameters
        ----------
        centres : (C, 2) array_like
            Cell centres [m].
        """
        pts = np.asarray(centres, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0:
            return None
        x0, y0 = float(pts[0, 0]), float(pts[0, 1])
        h = 2.0 * x0
        if not (np.isfinite(h) and h > 0.0 and y0 == x0 and 0.5 * h == x0):
            return None
        off_row = np.flatnonzero(pts[:, 1] != y0)
        cols = int(off_row[0]) if len(off_row) else len(pts)
        if len(pts) % cols:
            return None
        grid = cls(len(pts) // cols, cols, h)
        view = pts.reshape(grid.rows, grid.cols, 2)
        if np.array_equal(view[:, :, 0], np.broadcast_to(grid.x_m(), view.shape[:2])) and (
            np.array_equal(view[:, :, 1], np.broadcast_to(grid.y_m()[:, None], view.shape[:2]))
        ):
            return grid
        return None


@dataclass(frozen=True, eq=False)
class GridDensity:
    """A density on a :class:`GridSpec`, weighted by the cell area, for the grid functions.

    Build it once per density (a service agent's map density changes every 5 s, the exact
    density never) and pass it to :func:`grid_partition` and :func:`grid_local_cell`.

    Parameters / attributes
    -----------------------
    grid : GridSpec
    phi : (rows * cols,) or (rows, cols) array_like
        Density at the cell centres, finite and >= 0; stored as (rows, cols), read-only.
    cell_area : float
        ``A_c`` [m^2], finite and > 0.
    weights : (rows, cols) ndarray
        ``phi * A_c`` (read-only).
    """

    grid: GridSpec
    phi: np.ndarray
    cell_area: float
    weights: np.ndarray = field(init=False, repr=False)
    _w: np.ndarray = field(init=False, repr=False)
    _wx: np.ndarray = field(init=False, repr=False)
    _wy: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        grid = self.grid
        if not isinstance(grid, GridSpec):
            raise ValueError(f'grid must be a GridSpec, got {type(grid).__name__}')
        phi = np.asarray(self.phi, dtype=float)
        shape = (grid.rows, grid.cols)
        if phi.shape not in ((grid.n_cells,), shape):
            raise ValueError(
                f'phi must have shape ({grid.n_cells},) (one value per centre) or {shape}, '
                f'got {phi.shape}'
            )
        flat = _check_weights(phi.ravel(), grid.n_cells, self.cell_area)  # phi * A_c
        # Flat copies with a trailing zero, so that an interval may end at the last cell
        # (np.add.reduceat takes only indices < len).  The products are the general path's,
        # cell for cell (weights * centres[:, d]).
        w = np.zeros(grid.n_cells + 1)
        w[:-1] = flat
        wx = np.zeros(grid.n_cells + 1)
        np.multiply(flat.reshape(shape), grid.x_m()[None, :], out=wx[:-1].reshape(shape))
        wy = (flat.reshape(shape) * grid.y_m()[:, None]).ravel()
        for arr in (w, wx, wy):
            arr.setflags(write=False)
        object.__setattr__(self, 'phi', _readonly(phi.reshape(shape)))
        object.__setattr__(self, 'cell_area', float(self.cell_area))
        object.__setattr__(self, 'weights', w[:-1].reshape(shape))
        object.__setattr__(self, '_w', w)
        object.__setattr__(self, '_wx', wx)
        object.__setattr__(self, '_wy', wy)


# ----------------------------------------------------------------------------- validation


def _check_xy(arr, name: str, min_rows: int) -> np.ndarray:
    out = np.asarray(arr, dtype=float)
    if out.ndim != 2 or out.shape[1] != 2 or out.shape[0] < min_rows:
        raise ValueError(
            f'{name} must be an (n, 2) array with n >= {min_rows}, got shape {np.shape(arr)}'
        )
    if not np.all(np.isfinite(out)):
        raise ValueError(f'{name} must be finite')
    return out


def _check_points(points) -> np.ndarray:
    return _check_xy(points, 'points', 1)


def _check_centres(centres) -> tuple[np.ndarray | None, GridSpec | None]:
    """``(array, grid)``: the grid when the centres are one, the array otherwise."""
    if isinstance(centres, GridSpec):
        return None, centres
    arr = _check_xy(centres, 'centres', 0)
    grid = GridSpec.of(arr)
    return (None, grid) if grid is not None else (arr, None)


def _check_density(density) -> GridDensity:
    if not isinstance(density, GridDensity):
        raise ValueError(f'density must be a GridDensity, got {type(density).__name__}')
    return density


def _check_weights(phi, n_cells: int, cell_area) -> np.ndarray:
    """``phi * A_c`` as a (C,) array, after checking both factors."""
    phi = np.asarray(phi, dtype=float)
    if phi.shape != (n_cells,):
        raise ValueError(
            f'phi must have shape ({n_cells},) (one value per centre), got {phi.shape}'
        )
    if not np.all(np.isfinite(phi)) or np.any(phi < 0.0):
        raise ValueError('phi must be finite and >= 0')
    area = float(cell_area)
    if not (np.isfinite(area) and area > 0.0):
        raise ValueError(f'cell_area must be finite and > 0 [m^2], got {cell_area!r}')
    return phi * area


def _check_ranges(range_m, n: int) -> np.ndarray:
    r = np.asarray(range_m, dtype=float)
    if r.ndim == 0:
        r = np.full(n, float(r))
    if r.shape != (n,):
        raise ValueError(
            f'range_m must be a scalar or have shape ({n},) (one per agent), got {r.shape}'
        )
    if np.any(np.isnan(r)) or np.any(r < 0.0):
        raise ValueError(f'range_m must be >= 0 [m] (inf for no limit), got {r.tolist()}')
    return r


def _check_ids(ids, n: int) -> np.ndarray:
    arr = np.asarray(ids)
    if arr.shape != (n,) or (n and arr.dtype.kind not in 'iu'):
        raise ValueError(
            f'ids must be ({n},) integers (one per point), got shape {arr.shape} '
            f'and dtype {arr.dtype}'
        )
    arr = arr.astype(np.int64)
    if len(np.unique(arr)) != n:
        raise ValueError(f'ids must be distinct, got {arr.tolist()}')
    return arr


def _check_agent(agent_id, ids: np.ndarray) -> int:
    """Row of ``agent_id`` in ``ids``."""
    hits = np.flatnonzero(ids == agent_id)
    if isinstance(agent_id, (bool, np.bool_)) or len(hits) != 1:
        raise ValueError(f'agent_id must be one of ids {ids.tolist()}, got {agent_id!r}')
    return int(hits[0])


# ----------------------------------------------------------------------------- maths


def _pair_d2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise squared distances of two ``(K, 2)`` arrays, as ``dx*dx + dy*dy``."""
    dx = a[..., 0] - b[..., 0]
    dy = a[..., 1] - b[..., 1]
    return dx * dx + dy * dy


def _squared_distances(centres: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``(C, N)`` squared distances, in the same arithmetic as :func:`_pair_d2`."""
    return _pair_d2(centres[:, None, :], points[None, :, :])


def _tie_rule(centres: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The rule itself, over all agents: the lowest index within TIE_RTOL of the nearest."""
    out = np.empty(len(centres), dtype=np.int64)
    step = max(1, BLOCK_FLOATS // len(points))
    for s in range(0, len(centres), step):
        full = _squared_distances(centres[s : s + step], points)
        least = full.min(axis=1, keepdims=True)
        out[s : s + step] = np.argmax(full <= least + TIE_RTOL * least, axis=1)
    return out


def _owners(points: np.ndarray, centres: np.ndarray) -> np.ndarray:
    n, n_cells = len(points), len(centres)
    if n == 1 or n_cells == 0:
        return np.zeros(n_cells, dtype=np.int64)
    _, idx = cKDTree(points).query(centres, k=2)
    # The tree reports index n for a neighbour it cannot place (distances overflowing to
    # inf): such cells go to the rule below.
    lost = (idx >= n).any(axis=1)
    idx = np.minimum(idx, n - 1)
    d2 = np.stack([_pair_d2(centres, points[idx[:, k]]) for k in (0, 1)], axis=1)
    owner = idx[:, 0].astype(np.int64)
    nearest = d2.min(axis=1)
    # The tree's two nearest, in our own arithmetic: if the second is within the tie band of
    # the first (or rounding swapped them), other agents may be tied too -> brute force.
    tied = (d2.max(axis=1) <= nearest + TIE_RTOL * nearest) | lost
    if np.any(tied):
        owner[tied] = _tie_rule(centres[tied], points)
    return owner


def _partition(points: np.ndarray, centres: np.ndarray, weights: np.ndarray) -> Partition:
    """The general path: any centres."""
    n = len(points)
    owner = _owners(points, centres)
    mass = np.bincount(owner, weights, minlength=n)
    first = np.stack(
        [np.bincount(owner, weights * centres[:, d], minlength=n) for d in (0, 1)], axis=1
    )
    cost = 0.5 * float(np.sum(_pair_d2(centres, points[owner]) * weights))
    return Partition(
        _readonly(mass), _readonly(_centroid(mass, first, points)), _Known(owner, cost)
    )


def _centroid(mass: np.ndarray, first: np.ndarray, points: np.ndarray) -> np.ndarray:
    # Empty cell (zero mass): centroid := own position, so (4-10) exerts no pull.
    safe = np.where(mass > 0.0, mass, 1.0)
    return np.where((mass > 0.0)[:, None], first / safe[:, None], points)


# ----------------------------------------------------------------------------- grid path


def _band(points: np.ndarray, grid: GridSpec) -> float | None:
    """``(TIE_RTOL + GRID_SLACK) S``, S >= every squared magnitude of the bounds; None if
    the squares overflow (the general path then takes over)."""
    x_max = (grid.cols - 0.5) * grid.h_m
    y_max = (grid.rows - 0.5) * grid.h_m
    with np.errstate(over='ignore'):
        s = np.max((np.abs(points[:, 0]) + x_max) ** 2 + (np.abs(points[:, 1]) + y_max) ** 2)
    return (TIE_RTOL + GRID_SLACK) * float(s) if s < 1e300 else None


def _bounds(points, y, pi, pj, band: float, strict: bool, n: int):
    """Per agent and row, the x interval where ``d_j - d_i > band`` (strict) or ``>= band``
    for every constraint ``(i, j) = (pi[k], pj[k])`` (``pi`` ascending).

    Returns ``lo, hi`` (n, rows) [m] (open/closed per ``strict``; +-inf without a bound) and
    ``bad`` (n, rows), True where a constraint of equal ``p_x`` fails on the whole row.
    None if a bound is NaN (an overflow; the general path takes over).
    """
    px, py = points[:, 0], points[:, 1]
    sq = px * px + py * py
    a = 2.0 * (px[pi] - px[pj])
    with np.errstate(over='ignore', invalid='ignore'):
        # A bound beyond +-1e308 overflows to +-inf, which is still right (no cell lies
        # there); only inf - inf is not (NaN, handled by the caller).
        return _bounds_of(a, sq, py, y, pi, pj, band, strict, n)


def _bounds_of(a, sq, py, y, pi, pj, band: float, strict: bool, n: int):
    lo = np.full((n, len(y)), -np.inf)
    hi = np.full((n, len(y)), np.inf)
    for side, reduce, out in ((a > 0.0, np.maximum, lo), (a < 0.0, np.minimum, hi)):
        if not np.any(side):
            continue
        i, j, aa = pi[side], pj[side], a[side]
        # d_j - d_i = a x + (sq_j - sq_i) - 2 y (py_j - py_i) crosses the band at
        # x = slope y + cut; per agent the tightest of its constraints, row by row.
        slope = 2.0 * (py[j] - py[i]) / aa
        cut = (sq[i] - sq[j] + band) / aa
        first = np.flatnonzero(np.diff(i, prepend=-1))  # each agent's first constraint
        step = max(1, BLOCK_FLOATS // len(i))
        buf = np.empty((len(i), min(step, len(y))))
        for s in range(0, len(y), step):
            block = buf[:, : len(y[s : s + step])]
            np.multiply.outer(slope, y[s : s + step], out=block)
            block += cut[:, None]
            out[i[first], s : s + step] = reduce.reduceat(block, first, axis=0)
    bad = np.zeros((n, len(y)), dtype=bool)
    par = a == 0.0
    if np.any(par):
        i, j = pi[par], pj[par]
        c = (sq[j] - sq[i])[:, None] - (2.0 * (py[j] - py[i]))[:, None] * y[None, :]
        np.logical_or.at(bad, i, c <= band if strict else c < band)
    if np.isnan(lo).any() or np.isnan(hi).any():
        return None
    return lo, hi, bad


def _columns(lo, hi, bad, grid: GridSpec, strict: bool):
    """Column ranges ``[c0, c1)`` of the cells with ``lo < x < hi`` (strict) or
    ``lo <= x <= hi``, as int64 arrays; ``c1 == c0`` where empty."""
    u_lo = lo / grid.h_m - 0.5  # x = (c + 0.5) h  <=>  c = x / h - 0.5
    u_hi = hi / grid.h_m - 0.5
    c0 = np.floor(u_lo) + 1.0 if strict else np.ceil(u_lo)
    c1 = np.ceil(u_hi) if strict else np.floor(u_hi) + 1.0
    c0 = np.clip(c0, 0, grid.cols).astype(np.int64)
    c1 = np.clip(c1, 0, grid.cols).astype(np.int64)
    return c0, np.where(bad | (c1 < c0), c0, c1)


def _unproven(points, grid: GridSpec, c0, c1, mask, band: float) -> np.ndarray:
    """(n, n) bool: agents ``j`` outside ``mask[i]`` not proven to keep ``d_j - d_i > band``
    on the bounding box of agent ``i``'s sure cells (``d_j - d_i`` is linear in q, so its
    minimum over the box is at a corner)."""
    n = len(points)
    full = c1 > c0
    has = full.any(axis=1)
    big = np.iinfo(np.int64).max
    col_lo = np.where(full, c0, big).min(axis=1)
    col_hi = np.where(full, c1 - 1, -1).max(axis=1)
    row_idx = np.arange(grid.rows)
    row_lo = np.where(full, row_idx[None, :], big).min(axis=1)
    row_hi = np.where(full, row_idx[None, :], -1).max(axis=1)
    x = (np.where(has, np.stack([col_lo, col_hi]), 0) + 0.5) * grid.h_m  # (2, n)
    y = (np.where(has, np.stack([row_lo, row_hi]), 0) + 0.5) * grid.h_m
    corners = np.stack(
        [np.stack([x[a], y[b]], axis=1) for a in (0, 1) for b in (0, 1)], axis=1
    )  # (n, 4, 2)
    d2 = _pair_d2(corners[:, :, None, :], points[None, None, :, :])  # (n, 4, n): to every j
    gap = d2 - d2[np.arange(n), :, np.arange(n)][:, :, None]  # d_j - d_i at i's corners
    weak = (gap <= band).any(axis=1)
    weak &= ~mask & has[:, None]
    np.fill_diagonal(weak, False)
    return weak


def _sure(points: np.ndarray, grid: GridSpec):
    """Every agent's sure column range per row, ``(c0, c1)`` (n, rows), or None."""
    n = len(points)
    band = _band(points, grid)
    if band is None:
        return None
    y = grid.y_m()
    mask = ~np.eye(n, dtype=bool)
    if n - 1 > NEAREST_PAIRS and n * (n - 1) * grid.rows > PRUNE_ABOVE:
        d2 = _squared_distances(points, points)
        np.fill_diagonal(d2, np.inf)
        near = np.argpartition(d2, NEAREST_PAIRS - 1, axis=1)[:, :NEAREST_PAIRS]
        mask = np.zeros((n, n), dtype=bool)
        mask[np.arange(n)[:, None], near] = True
    got = _bounds(points, y, *np.nonzero(mask), band, True, n)
    if got is None:
        return None
    lo, hi, bad = got
    c0, c1 = _columns(lo, hi, bad, grid, True)
    if mask.sum() == n * (n - 1):
        return c0, c1
    # The constraints left out must be irrelevant on the sure cells found; the others are
    # added.  Once is enough: more constraints only shrink the sure cells, which stay inside
    # the boxes on which the rest was proven.  The bounds are a max / min over constraints,
    # so the added ones combine with the first ones exactly.
    weak = _unproven(points, grid, c0, c1, mask, band)
    if not weak.any():
        return c0, c1
    more = _bounds(points, y, *np.nonzero(weak), band, True, n)
    if more is None:
        return None
    np.maximum(lo, more[0], out=lo)
    np.minimum(hi, more[1], out=hi)
    bad |= more[2]
    return _columns(lo, hi, bad, grid, True)


def _expand(starts: np.ndarray, lens: np.ndarray) -> np.ndarray:
    """Concatenated ``arange(s, s + l)`` for each (start, length)."""
    total = int(lens.sum())
    offsets = np.cumsum(lens) - lens
    return np.repeat(starts - offsets, lens) + np.arange(total)


def _cell_centres(cells: np.ndarray, grid: GridSpec) -> np.ndarray:
    r, c = np.divmod(cells, grid.cols)
    return np.stack([(c + 0.5) * grid.h_m, (r + 0.5) * grid.h_m], axis=1)


class _Segments:
    """The grid partition as runs of cells in flat order: ``K`` sure runs, each preceded by
    a gap (possibly empty) and the last followed by one; gap cells decided by the rule."""

    def __init__(self, points: np.ndarray, grid: GridSpec, c0, c1):
        self.points, self.grid = points, grid
        rows, cols = grid.rows, grid.cols
        # Along a row the sure intervals follow p_x (the lower envelope of lines of slope
        # -2 p_x), and of agents with equal p_x at most one has one: in rank order the runs
        # come out sorted by start, with no sort.
        rank = np.argsort(points[:, 0], kind='stable')
        lo, hi = c0[rank].T, c1[rank].T  # (rows, n)
        keep = hi > lo
        base = (np.arange(rows) * cols)[:, None]
        self.start = (base + lo)[keep]
        self.stop = (base + hi)[keep]
        self.agent = np.broadcast_to(rank, lo.shape)[keep]
        self.row = np.broadcast_to(np.arange(rows)[:, None], lo.shape)[keep]
        gap_start = np.concatenate([[0], self.stop])
        self.gap_len = np.append(self.start, rows * cols) - gap_start
        if np.any(self.gap_len < 0):  # pragma: no cover - would be a bug in the bounds
            raise RuntimeError('grid Voronoi: overlapping sure intervals')
        self.gap_cells = _expand(gap_start, self.gap_len)
        self.gap_owner = _tie_rule(_cell_centres(self.gap_cells, grid), points)

    def runs(self, sure_values, gap_value) -> np.ndarray:
        """(C,) array: ``sure_values[k]`` on run k, ``gap_value`` on gap cells."""
        k = len(self.start)
        vals = np.empty(2 * k + 1, dtype=np.asarray(sure_values).dtype)
        lens = np.empty(2 * k + 1, dtype=np.int64)
        vals[0::2], vals[1::2] = gap_value, sure_values
        lens[0::2], lens[1::2] = self.gap_len, self.stop - self.start
        return np.repeat(vals, lens)

    def owner(self) -> np.ndarray:
        owner = self.runs(self.agent, -1)
        owner[self.gap_cells] = self.gap_owner
        return owner


class _GridSolution:
    """Moments of a grid partition; owner and cost on demand."""

    def __init__(self, seg: _Segments, dens: GridDensity):
        self.seg, self.dens = seg, dens
        n = len(seg.points)
        if len(seg.start):
            idx = np.empty(2 * len(seg.start), dtype=np.int64)
            idx[0::2], idx[1::2] = seg.start, seg.stop
            self.run_mass = np.add.reduceat(dens._w, idx)[0::2]
            run_x = np.add.reduceat(dens._wx, idx)[0::2]
        else:
            self.run_mass = run_x = np.zeros(0)
        run_y = dens.grid.y_m()[seg.row] * self.run_mass
        g, go = seg.gap_cells, seg.gap_owner
        self.mass = np.bincount(seg.agent, self.run_mass, n) + np.bincount(go, dens._w[g], n)
        self.first = np.stack(
            [
                np.bincount(seg.agent, run_x, n) + np.bincount(go, dens._wx[g], n),
                np.bincount(seg.agent, run_y, n) + np.bincount(go, dens._wy[g], n),
            ],
            axis=1,
        )

    def owner(self) -> np.ndarray:
        return self.seg.owner()

    def cost(self) -> float:
        seg, grid, pts = self.seg, self.dens.grid, self.seg.points
        # x part cell by cell (the agent's x varies along a row; no cancellation), the y part
        # per run (constant along it).
        dx = seg.runs(pts[seg.agent, 0], 0.0)
        dx[seg.gap_cells] = pts[seg.gap_owner, 0]
        dx = dx.reshape(grid.rows, grid.cols)
        np.subtract(grid.x_m()[None, :], dx, out=dx)
        dx *= dx
        dx *= self.dens.weights
        x_part = float(dx.sum())
        dy_run = grid.y_m()[seg.row] - pts[seg.agent, 1]
        dy_gap = grid.y_m()[seg.gap_cells // grid.cols] - pts[seg.gap_owner, 1]
        y_part = float(np.dot(dy_run * dy_run, self.run_mass))
        y_part += float(np.dot(dy_gap * dy_gap, self.dens._w[seg.gap_cells]))
        return 0.5 * (x_part + y_part)


def _grid_partition(points: np.ndarray, dens: GridDensity) -> Partition:
    got = _sure(points, dens.grid)
    if got is None:
        return _partition(points, dens.grid.centres(), dens._w[:-1])
    sol = _GridSolution(_Segments(points, dens.grid, *got), dens)
    return Partition(_readonly(sol.mass), _readonly(_centroid(sol.mass, sol.first, points)), sol)


def _grid_owners(points: np.ndarray, grid: GridSpec) -> np.ndarray:
    got = _sure(points, grid)
    if got is None:
        return _owners(points, grid.centres())
    return _Segments(points, grid, *got).owner()


def _grid_cells(k: int, points: np.ndarray, grid: GridSpec) -> np.ndarray | None:
    """Ascending cells of agent ``k``: its sure cells plus the cells of its possible set
    (``d_j - d_i >= -band`` for all j, a superset of what the rule can give it) that the
    rule gives it."""
    n = len(points)
    band = _band(points, grid)
    if band is None:
        return None
    pj = np.delete(np.arange(n), k)
    pi = np.full(n - 1, k)
    y = grid.y_m()
    sure = _bounds(points, y, pi, pj, band, True, n)
    maybe = _bounds(points, y, pi, pj, -band, False, n)
    if sure is None or maybe is None:
        return None
    s0, s1 = (c[k] for c in _columns(*sure, grid, True))
    p0, p1 = (c[k] for c in _columns(*maybe, grid, False))
    none = s1 <= s0  # rows without sure cells: every candidate on the "right"
    s0 = np.where(none, p0, s0)
    s1 = np.where(none, p0, s1)
    base = np.arange(grid.rows) * grid.cols
    left = np.minimum(p0, s0)
    right = np.maximum(p1, s1)
    cand = np.concatenate([_expand(base + left, s0 - left), _expand(base + s1, right - s1)])
    mine = cand[_tie_rule(_cell_centres(cand, grid), points) == k]
    cells = np.concatenate([_expand(base + s0, s1 - s0), mine])
    cells.sort()
    return cells


def _local(k: int, points: np.ndarray, dens: GridDensity | None, centres, weights) -> LocalCell:
    """Agent ``k``'s cell among ``points`` (index order == id order)."""
    cells = _grid_cells(k, points, dens.grid) if dens is not None else None
    if cells is None:
        if dens is not None:
            centres, weights = dens.grid.centres(), dens._w[:-1]
        part = _partition(points, centres, weights)
        cells = np.flatnonzero(part.owner == k)
        return LocalCell(_readonly(cells), float(part.mass[k]), _readonly(part.centroid[k]))
    mass = float(np.sum(dens._w[cells]))
    first = np.array([np.sum(dens._wx[cells]), np.sum(dens._wy[cells])])
    centroid = first / mass if mass > 0.0 else points[k]
    return LocalCell(_readonly(cells), mass, _readonly(centroid))


# ----------------------------------------------------------------------------- public API


def owners(points, centres) -> np.ndarray:
    """Owner of every cell: the nearest agent, ties to the lowest index.

    Parameters
    ----------
    points : (N, 2) array_like
        Agent positions [m], N >= 1.
    centres : (C, 2) array_like or GridSpec
        Cell centres [m] (C may be 0); a regular grid takes the fast path.

    Returns
    -------
    (C,) ndarray of int64
        Agent index in ``[0, N)`` of every cell.
    """
    points = _check_points(points)
    arr, grid = _check_centres(centres)
    return _grid_owners(points, grid) if grid is not None else _owners(points, arr)


def partition(points, centres, phi, cell_area) -> Partition:
    """Discrete Voronoi partition with masses (4-4), centroids (4-5) and cost H (4-3).

    Parameters
    ----------
    points : (N, 2) array_like
        Agent positions [m], N >= 1.
    centres : (C, 2) array_like or GridSpec
        Cell centres [m]; a regular grid (a GridSpec, or centres exactly in its layout)
        takes the fast path.
    phi : (C,) array_like
        Density at the cell centres, finite and >= 0 (e.g. ``density(...).ravel()``).
    cell_area : float
        ``A_c`` [m^2], the same for every cell.

    Returns
    -------
    Partition
        Owner per cell, ``M`` (N,), ``C`` (N, 2) (own position where ``M == 0``) and ``H``.
        The metric H of spec 1.3 step 6 is ``partition(p, centres, phi_exact, A).cost``.
        For one density over many calls, :func:`grid_partition` saves its set-up.
    """
    points = _check_points(points)
    arr, grid = _check_centres(centres)
    if grid is not None:
        return _grid_partition(points, GridDensity(grid, phi, cell_area))
    return _partition(points, arr, _check_weights(phi, len(arr), cell_area))


def grid_partition(points, density) -> Partition:
    """:func:`partition` on a regular grid with a density built once (:class:`GridDensity`).

    Parameters
    ----------
    points : (N, 2) array_like
        Agent positions [m], N >= 1.
    density : GridDensity
        The grid, ``phi`` and ``A_c``.

    Returns
    -------
    Partition
        As :func:`partition`; ``owner`` and ``cost`` are computed when first read.
    """
    return _grid_partition(_check_points(points), _check_density(density))


def links(points, range_m) -> np.ndarray:
    """Who hears whom: ``||p_i - p_j|| <= min(R_i, R_j)`` (O4-6).

    Parameters
    ----------
    points : (N, 2) array_like
        Agent positions [m].
    range_m : float or (N,) array_like
        Communication range [m], one for all (the symmetric disc) or one per agent
        (heterogeneous); ``inf`` for no limit.  ``>= 0``.

    Returns
    -------
    (N, N) ndarray of bool
        Symmetric; ``False`` on the diagonal (an agent always knows itself).
    """
    points = _check_points(points)
    r = _check_ranges(range_m, len(points))
    d2 = _squared_distances(points, points)
    reach = np.minimum(r[:, None], r[None, :])
    out = d2 <= reach * reach
    np.fill_diagonal(out, False)
    return out


def local_cell(agent_id, ids, points, centres, phi, cell_area) -> LocalCell:
    """Agent ``agent_id``'s Voronoi cell, mass and centroid from the agents it hears.

    The cell is the discrete Voronoi cell of ``agent_id`` among the agents listed (itself and
    the ones it hears, spec 1.3 step 4), ties to the lowest id.  With every agent listed it
    equals the global cell of :func:`partition`; with fewer it is in general larger (the
    unheard agents' share is taken over).

    Parameters
    ----------
    agent_id : int
        The agent's id; must appear in ``ids``.
    ids : (K,) array_like of int
        Distinct ids of the listed agents, in any order.
    points : (K, 2) array_like
        Their positions [m], row ``k`` for ``ids[k]``.
    centres : (C, 2) array_like or GridSpec
        Cell centres [m]; a regular grid takes the fast path.
    phi : (C,) array_like
        Density at the cell centres, finite and >= 0.
    cell_area : float
        ``A_c`` [m^2].

    Returns
    -------
    LocalCell
    """
    points = _check_points(points)
    ids = _check_ids(ids, len(points))
    row = _check_agent(agent_id, ids)
    arr, grid = _check_centres(centres)
    if grid is not None:
        dens, weights = GridDensity(grid, phi, cell_area), None
    else:
        dens, weights = None, _check_weights(phi, len(arr), cell_area)
    order = np.argsort(ids, kind='stable')  # lowest index == lowest id
    k = int(np.flatnonzero(order == row)[0])
    return _local(k, points[order], dens, arr, weights)


def grid_local_cell(agent_id, ids, points, density) -> LocalCell:
    """:func:`local_cell` on a regular grid with a density built once (:class:`GridDensity`).

    Parameters
    ----------
    agent_id, ids, points
        As :func:`local_cell`.
    density : GridDensity
        The grid, ``phi`` and ``A_c``.

    Returns
    -------
    LocalCell
    """
    points = _check_points(points)
    ids = _check_ids(ids, len(points))
    row = _check_agent(agent_id, ids)
    dens = _check_density(density)
    order = np.argsort(ids, kind='stable')
    k = int(np.flatnonzero(order == row)[0])
    return _local(k, points[order], dens, None, None)
