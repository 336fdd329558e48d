"""The (cell, heading) digraph of chapter 5 and its two action models (thesis 5.1, L1749-L1777).

Every agent is a state ``s = 6 c + h`` (:mod:`coopsearch_agent.core.hex.grid`); an action
moves it to a successor state at a cost ``c_o`` (time, and fuel: L1946).

* **Model A** (default, consistent with L1749, L1894 and L1946): ``F`` moves one cell along the
  heading (cost 1), ``L`` and ``R`` rotate +-60 degrees in place (cost 0.5 each).
* **Model B** (the Fig 5-1 text, L1751): ``F`` (cost 1), ``LF`` and ``RF`` rotate then move
  (cost 1.5); there is no turn on the spot.

Actions are indexed 0, 1, 2 in the order F, L(F), R(F): the planner's tie order (O5-7).  A move
off the grid or into a blocked cell is infeasible; blocked cells' states have no successor and no
predecessor (known obstacles leave the graph, L1853).
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from coopsearch_agent.core.hex.grid import N_HEADINGS, HexGrid, check_mask

#: Marks an infeasible action in a successor table.
NO_STATE = -1


class ActionModel(NamedTuple):
    """Names, heading change, whether it moves, and cost ``c_o`` of actions 0, 1, 2."""

    name: str
    names: tuple[str, str, str]
    turn: tuple[int, int, int]
    moves: tuple[bool, bool, bool]
    cost: tuple[float, float, float]


MODELS = {
    'A': ActionModel('A', ('F', 'L', 'R'), (0, 1, -1), (True, False, False), (1.0, 0.5, 0.5)),
    'B': ActionModel('B', ('F', 'LF', 'RF'), (0, 1, -1), (True, True, True), (1.0, 1.5, 1.5)),
}


def action_model(model: str) -> ActionModel:
    """The :class:`ActionModel` named ``'A'`` or ``'B'``."""
    try:
        return MODELS[model]
    except (KeyError, TypeError):
        raise ValueError(f"model must be one of {sorted(MODELS)}, got {model!r}") from None


def transitions(grid: HexGrid, blocked, model: str = 'A') -> np.ndarray:
    """Successor of every state under each action.

    Parameters
    ----------
    grid : HexGrid
    blocked : (n_cells,) or (height, width) bool
        Cells the agent cannot enter (known obstacles).
    model : {'A', 'B'}

    Returns
    -------
    (n_states, 3) int64
        ``succ[s, a]``: the state after action ``a`` from ``s``, or :data:`NO_STATE`.
    """
    am = action_model(model)
    free = ~check_mask(blocked, grid)
    nb = grid.neighbours()
    cells = np.repeat(np.arange(grid.n_cells), N_HEADINGS)
    heads = np.tile(np.arange(N_HEADINGS), grid.n_cells)
    succ = np.full((grid.n_states, 3), NO_STATE, dtype=np.int64)
    for a in range(3):
        h2 = (heads + am.turn[a]) % N_HEADINGS
        c2 = nb[cells, h2] if am.moves[a] else cells
        ok = (c2 >= 0) & free[cells]
        ok[ok] &= free[c2[ok]]
        succ[ok, a] = c2[ok] * N_HEADINGS + h2[ok]
    return succ


# -- the weighted digraph (5-12) ---------------------------------------------------------------
#
# The edges are stored once per blocked map (:class:`HexGraph`, canonical CSR order), so that
# the partition, which runs every step, only recomputes the weights.
# Zero-cost edges (``w_f = 0`` on cells with ``zeta = 0``) are stored as EXPLICIT zeros of the
# CSR matrix: scipy.sparse.csgraph treats an explicit entry of a sparse matrix as an edge
# whatever its value (a dense input's zeros are "no edge"), so the matrix must never go through
# an operation that drops explicit zeros (``eliminate_zeros``, sparse + sparse, a dense round
# trip).  ``test_hex_grid.py`` checks that such an edge is still used.


@dataclasses.dataclass(frozen=True, eq=False)
class HexGraph:
    """The feasible actions of one blocked map, as edges of the (cell, heading) digraph.

    Build it with :func:`hex_graph` once per blocked map; the arrays are read-only.

    Attributes
    ----------
    grid : HexGrid
    model : str
        ``'A'`` or ``'B'``.
    blocked : (n_cells,) bool
    succ : (n_states, 3) int64
        :func:`transitions` of the map.
    src, dst : (n_edges,) int64
        Source and target state of every edge, sorted by ``src`` then ``dst`` (canonical CSR).
    action : (n_edges,) int64
        The action (0, 1, 2 = F, L(F), R(F)) of every edge.
    c_o : (n_edges,) float
        The action's fixed cost [fuel units].
    indptr : (n_states + 1,) int32
        CSR row pointer of the edges (the column indices are ``dst``).
    edge_of : (n_states, 3) int64
        The edge of action ``a`` from state ``s`` (-1: infeasible), an index into the arrays
        above.
    in_edges : (n_states, 3) int64
        The edges into each state (at most 3 in either model), -1 padded.
    reverse_c_o : (n_states, n_states) scipy.sparse.csr_matrix
        The transposed graph (every edge reversed) with the ``c_o`` costs: distances TO a set
        of states (the way home).
    """

    grid: HexGrid
    model: str
    blocked: np.ndarray
    succ: np.ndarray
    src: np.ndarray
    dst: np.ndarray
    action: np.ndarray
    c_o: np.ndarray
    indptr: np.ndarray
    edge_of: np.ndarray
    in_edges: np.ndarray
    reverse_c_o: sp.csr_matrix = dataclasses.field(repr=False)
    _dst32: np.ndarray = dataclasses.field(repr=False)

    @property
    def n_edges(self) -> int:
        return int(self.src.size)

    def matrix(self, weights) -> sp.csr_matrix:
        """The ``(n_states, n_states)`` CSR matrix of the edges with these ``(n_edges,)`` weights.

        The index arrays are shared with the graph (not copied); zero weights stay explicit
        entries, i.e. edges.
        """
        w = np.asarray(weights, dtype=float)
        if w.shape != (self.n_edges,):
            raise ValueError(f'weights must have shape ({self.n_edges},), got {w.shape}')
        n = self.grid.n_states
        return sp.csr_matrix((w, self._dst32, self.indptr), shape=(n, n), copy=False)


def hex_graph(grid: HexGrid, blocked, model: str = 'A') -> HexGraph:
    """Build the :class:`HexGraph` of a blocked map (the cache of :func:`state_graph`).

    Parameters
    ----------
    grid : HexGrid
    blocked : (n_cells,) or (height, width) bool
    model : {'A', 'B'}
    """
    am = action_model(model)
    blocked_flat = check_mask(blocked, grid).copy()
    succ = transitions(grid, blocked_flat, model)
    ok = succ != NO_STATE
    src = np.repeat(np.arange(grid.n_states, dtype=np.int64), 3).reshape(-1, 3)[ok]
    action = np.broadcast_to(np.arange(3, dtype=np.int64), succ.shape)[ok]
    dst = succ[ok]
    # Canonical CSR (columns sorted within a row): scipy may sort a matrix's indices in place,
    # which would reorder arrays shared with the graph.
    order = np.lexsort((dst, src))
    src, dst, action = src[order], dst[order], action[order]
    c_o = np.asarray(am.cost, dtype=float)[action]
    indptr = np.zeros(grid.n_states + 1, dtype=np.int32)
    np.cumsum(ok.sum(axis=1), out=indptr[1:])
    edges = np.arange(src.size, dtype=np.int64)
    edge_of = np.full((grid.n_states, 3), -1, dtype=np.int64)
    edge_of[src, action] = edges
    by_dst = np.argsort(dst, kind='stable')
    slot = edges - np.searchsorted(dst[by_dst], dst[by_dst])  # rank among the same target
    in_edges = np.full((grid.n_states, 3), -1, dtype=np.int64)
    in_edges[dst[by_dst], slot] = by_dst
    arrays = (blocked_flat, succ, src, dst, action, c_o, indptr, edge_of, in_edges)
    for a in arrays:
        a.flags.writeable = False
    dst32 = dst.astype(np.int32)
    dst32.flags.writeable = False
    n = grid.n_states
    reverse = sp.csr_matrix((c_o, dst32, indptr), shape=(n, n)).T.tocsr()
    for a in (reverse.data, reverse.indices, reverse.indptr):
        a.flags.writeable = False
    return HexGraph(grid, am.name, *arrays, reverse_c_o=reverse, _dst32=dst32)


def _check_weight(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a finite number >= 0, got {value!r}') from None
    if not (math.isfinite(v) and v >= 0.0):
        raise ValueError(f'{name} must be a finite number >= 0, got {value!r}')
    return v


def check_zeta(zeta, grid: HexGrid) -> np.ndarray:
    """Validate an uncertainty map: ``(n_cells,)`` or ``(height, width)``, finite, >= 0."""
    z = np.asarray(zeta, dtype=float)
    if z.shape not in ((grid.n_cells,), grid.shape):
        raise ValueError(f'zeta must have shape ({grid.n_cells},) or {grid.shape}, got {z.shape}')
    z = z.reshape(-1)
    if not np.all(np.isfinite(z)) or np.any(z < 0):
        raise ValueError('zeta must be finite and >= 0 in every cell')
    return z


def edge_costs(graph: HexGraph, zeta=None, w_e: float = 0.0, w_f: float = 1.0) -> np.ndarray:
    """The (5-12) cost of every edge of ``graph`` (thesis L1926).

    ``c(v_a -> v_b) = w_e (zeta(cell_a) + zeta(cell_b)) / 2 + w_f c_o``; a rotation in place
    (model A's L, R) has ``cell_a == cell_b`` and so pays its own cell's ``zeta``.

    Parameters
    ----------
    graph : HexGraph
    zeta : (n_cells,) or (height, width) float, optional
        Uncertainty (finite, >= 0); needed when ``w_e > 0``, ignored when ``w_e == 0``.
    w_e, w_f : float
        Weights (finite, >= 0, not both 0).  ``w_e = 0, w_f = 1`` gives ``c_o`` (O5-6).

    Returns
    -------
    (n_edges,) float, >= 0, in the graph's edge order.
    """
    w_e = _check_weight(w_e, 'w_e')
    w_f = _check_weight(w_f, 'w_f')
    if w_e == 0.0 and w_f == 0.0:
        raise ValueError('w_e and w_f: at least one must be > 0 (else every edge costs 0)')
    cost = graph.c_o * w_f if w_f != 1.0 else graph.c_o.copy()
    if w_e > 0.0:
        if zeta is None:
            raise ValueError('zeta: needed when w_e > 0')
        z = check_zeta(zeta, graph.grid)
        cells_a = graph.src // N_HEADINGS
        cells_b = graph.dst // N_HEADINGS
        cost += w_e * ((z[cells_a] + z[cells_b]) / 2.0)
    elif zeta is not None:
        check_zeta(zeta, graph.grid)
    return cost


def state_graph(
    grid: HexGrid,
    blocked,
    model: str = 'A',
    zeta=None,
    w_e: float = 0.0,
    w_f: float = 1.0,
    *,
    graph: HexGraph | None = None,
) -> sp.csr_matrix:
    """The weighted (cell, heading) digraph with the (5-12) costs, for scipy.sparse.csgraph.

    Parameters
    ----------
    grid : HexGrid
    blocked : (n_cells,) or (height, width) bool
        Known obstacles: their states have no edges (L1853).
    model : {'A', 'B'}
    zeta, w_e, w_f
        As in :func:`edge_costs`.
    graph : HexGraph, optional
        A graph built by :func:`hex_graph` for the same ``grid``, ``blocked`` and ``model``
        (skips rebuilding the edges).

    Returns
    -------
    (n_states, n_states) scipy.sparse.csr_matrix
        Entry ``[s, t]`` is the cost of the edge ``s -> t``; zero-cost edges are explicit
        entries (csgraph reads every explicit entry of a sparse matrix as an edge).
    """
    graph = graph_for(grid, blocked, model, graph)
    return graph.matrix(edge_costs(graph, zeta, w_e, w_f))


def graph_for(grid: HexGrid, blocked, model: str, graph: HexGraph | None) -> HexGraph:
    """``graph`` after checking it was built for these inputs, else a new :func:`hex_graph`.

    ``blocked`` may be None when a graph is given (the graph's own map is used).
    """
    if graph is None:
        if blocked is None:
            raise ValueError('blocked: needed when no graph is given')
        return hex_graph(grid, blocked, model)
    if not isinstance(graph, HexGraph):
        raise ValueError(f'graph must be a HexGraph from hex_graph(), got {type(graph).__name__}')
    action_model(model)
    if graph.grid != grid or graph.model != model:
        raise ValueError(
            f'graph was built for {graph.grid} model {graph.model!r}, not {grid} model {model!r}'
        )
    if blocked is not None and not np.array_equal(graph.blocked, check_mask(blocked, grid)):
        raise ValueError('graph was built for another blocked map')
    return graph
