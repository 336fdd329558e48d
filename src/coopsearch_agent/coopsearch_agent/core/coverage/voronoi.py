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
0.4 m) still go to the lowest index.  :func:`owners` finds the two nearest agents of every
cell with ``scipy.spatial.cKDTree`` and resolves the cells whose two nearest are tied by a
vectorised brute-force pass over all agents (a tie may involve more than two agents).

Empty cells: an agent that owns no cell, or only cells of zero density, has mass 0 and its
centroid is DEFINED as its own position, so that the control law (4-10) exerts no pull on it
(only damping).  Positions are in the ``map`` frame [m], like the cell centres.

Communication (O4-6): agents ``i`` and ``j`` hear each other when
``||p_i - p_j|| <= min(R_i, R_j)``; one common range ``R`` is the symmetric disc, ``R = inf``
the thesis's "no limit".  An agent computes its LOCAL cell from itself and the agents it hears
(spec 1.3 step 4), with the same tie rule on the agents' ids: :func:`local_cell`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

#: Squared distances within this relative distance of the nearest count as tied (the cell
#: goes to the lowest index).  Far above the ~1e-16 rounding of ``dx*dx + dy*dy``, far below
#: any real difference on a grid (a 1 um offset at 1 km is 1e-9).
TIE_RTOL = 1e-12


# ----------------------------------------------------------------------------- results


@dataclass(frozen=True, eq=False)
class Partition:
    """The discrete Voronoi partition of the cells and its moments.

    Attributes
    ----------
    owner : (C,) ndarray of int64
        Index of the agent owning each cell (read-only).
    mass : (N,) ndarray
        ``M_i`` (4-4) [phi units * m^2] (read-only).
    centroid : (N, 2) ndarray
        ``C_i`` (4-5) [m]; the agent's own position where ``M_i == 0`` (read-only).
    cost : float
        ``H`` (4-3) [phi units * m^4].
    """

    owner: np.ndarray
    mass: np.ndarray
    centroid: np.ndarray
    cost: float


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


def _check_centres(centres) -> np.ndarray:
    return _check_xy(centres, 'centres', 0)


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


# ----------------------------------------------------------------------------- maths


def _pair_d2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise squared distances of two ``(K, 2)`` arrays, as ``dx*dx + dy*dy``."""
    dx = a[..., 0] - b[..., 0]
    dy = a[..., 1] - b[..., 1]
    return dx * dx + dy * dy


def _squared_distances(centres: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``(C, N)`` squared distances, in the same arithmetic as :func:`_pair_d2`."""
    return _pair_d2(centres[:, None, :], points[None, :, :])


def _owners(points: np.ndarray, centres: np.ndarray) -> np.ndarray:
    n, n_cells = len(points), len(centres)
    if n == 1 or n_cells == 0:
        return np.zeros(n_cells, dtype=np.int64)
    _, idx = cKDTree(points).query(centres, k=2)
    rows = np.arange(n_cells)
    d2 = np.stack([_pair_d2(centres, points[idx[:, k]]) for k in (0, 1)], axis=1)
    owner = idx[:, 0].astype(np.int64)
    nearest = d2.min(axis=1)
    # The tree's two nearest, in our own arithmetic: if the second is within the tie band of
    # the first (or rounding swapped them), other agents may be tied too -> brute force.
    tied = d2.max(axis=1) <= nearest + TIE_RTOL * nearest
    if np.any(tied):
        cells = rows[tied]
        full = _squared_distances(centres[cells], points)
        least = full.min(axis=1, keepdims=True)
        owner[cells] = np.argmax(full <= least + TIE_RTOL * least, axis=1)
    return owner


def _partition(points: np.ndarray, centres: np.ndarray, weights: np.ndarray) -> Partition:
    n = len(points)
    owner = _owners(points, centres)
    mass = np.bincount(owner, weights, minlength=n)
    first = np.stack(
        [np.bincount(owner, weights * centres[:, d], minlength=n) for d in (0, 1)], axis=1
    )
    # Empty cell (zero mass): centroid := own position, so (4-10) exerts no pull.
    safe = np.where(mass > 0.0, mass, 1.0)
    centroid = np.where((mass > 0.0)[:, None], first / safe[:, None], points)
    cost = 0.5 * float(np.sum(_pair_d2(centres, points[owner]) * weights))
    return Partition(_readonly(owner), _readonly(mass), _readonly(centroid), cost)


# ----------------------------------------------------------------------------- public API


def owners(points, centres) -> np.ndarray:
    """Owner of every cell: the nearest agent, ties to the lowest index.

    Parameters
    ----------
    points : (N, 2) array_like
        Agent positions [m], N >= 1.
    centres : (C, 2) array_like
        Cell centres [m] (C may be 0).

    Returns
    -------
    (C,) ndarray of int64
        Agent index in ``[0, N)`` of every cell.
    """
    return _owners(_check_points(points), _check_centres(centres))


def partition(points, centres, phi, cell_area) -> Partition:
    """Discrete Voronoi partition with masses (4-4), centroids (4-5) and cost H (4-3).

    Parameters
    ----------
    points : (N, 2) array_like
        Agent positions [m], N >= 1.
    centres : (C, 2) array_like
        Cell centres [m].
    phi : (C,) array_like
        Density at the cell centres, finite and >= 0 (e.g. ``density(...).ravel()``).
    cell_area : float
        ``A_c`` [m^2], the same for every cell.

    Returns
    -------
    Partition
        Owner per cell, ``M`` (N,), ``C`` (N, 2) (own position where ``M == 0``) and ``H``.
        The metric H of spec 1.3 step 6 is ``partition(p, centres, phi_exact, A).cost``.
    """
    points = _check_points(points)
    centres = _check_centres(centres)
    weights = _check_weights(phi, len(centres), cell_area)
    return _partition(points, centres, weights)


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
    centres : (C, 2) array_like
        Cell centres [m].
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
    hits = np.flatnonzero(ids == agent_id)
    if isinstance(agent_id, (bool, np.bool_)) or len(hits) != 1:
        raise ValueError(f'agent_id must be one of ids {ids.tolist()}, got {agent_id!r}')
    centres = _check_centres(centres)
    weights = _check_weights(phi, len(centres), cell_area)
    order = np.argsort(ids, kind='stable')  # lowest index == lowest id
    part = _partition(points[order], centres, weights)
    k = int(np.flatnonzero(order == hits[0])[0])
    return LocalCell(
        _readonly(np.flatnonzero(part.owner == k)),
        float(part.mass[k]),
        _readonly(part.centroid[k]),
    )
