"""The limited turn-rate Voronoi partition of chapter 5 (thesis 5.1, L1758-L1775; spec 2.1).

Every agent ``i`` is a generator ``(p_i, theta_i)``, a state ``s_i = 6 c + h`` of the digraph of
:mod:`coopsearch_agent.core.hex.graph` with the (5-12) edge costs
``c = w_e (zeta_a + zeta_b) / 2 + w_f c_o``:

* ``C_i(s)`` = shortest-path cost from ``s_i`` to state ``s`` (Dijkstra, scipy.sparse.csgraph);
* ``d_i(q) = min_h C_i((q, h))`` (L1758);
* ``V_i = {q : d_i(q) <= d_j(q) for all j}`` (L1762): ``owner[q]`` is the agent of least
  ``d_i(q)``; blocked cells and cells no agent reaches belong to nobody (-1);
* ``B(s_i, r)`` = cells reachable from ``s_i`` in at most ``r`` actions, any heading (E33, O5-4:
  ``region_actions = T``; the literal "walks of fewer than r nodes" is ``region_actions = r - 1``);
  ``limited[q] = owner[q]`` where ``q`` is in the owner's ``B``, else -1 (L1775);
  ``region_actions = 0`` means no limit (``limited == owner``).

**Ties** (O5-7).  Costs of the default partition (``w_e = 0``) are sums of multiples of 0.5, so
equal costs are common and exact in float64.  A tie is exact float equality; it goes to the
lowest agent index (``ties='lowest_id'``) or the highest (``'highest_id'``), exactly.  One
multi-source Dijkstra gives ``D(s) = min_i C_i(s)``; csgraph reports one source per state but
not which one on ties, so the agents attaining ``D(s)`` are found on the *tight* subgraph
(edges ``u -> v`` with ``D(u) + c == D(v)``): an agent attains ``s`` iff ``s`` is reachable
from its state through tight edges.  Where a tight edge joins states reported for different
agents (a tie), a second, small Dijkstra on the states tight-reachable from there finds the
best rank exactly (integer costs ``1 + rank`` from a super source, zero-cost tight edges).
In exact arithmetic this is the set ``{i : C_i(s) = D(s)}``; with ``w_e > 0`` and
uncertainties that are not dyadic fractions, float sums of different paths may round
differently, and a tie is then decided on the tight subgraph of ``D`` as just described.

**An agent's own cell is its own** (before the tie rule): ``d_i(p_i) = 0``, and another agent
can tie there only through zero-cost edges (``w_f = 0``, ``zeta = 0``) or a refuelling agent's
path; the DP needs ``p_i`` in ``V_i``.

**Refuelling agents** (L1902): a refuelling agent gives the edges of its shortest path to its
base cost 0 and every other edge ``refuel_cost`` (very large), so ``d_i(q) = refuel_cost *``
(fewest edges from the path to ``q``); everyone else uses (5-12).  When the other agents reach
a cell more cheaply than ``refuel_cost`` (always, in practice), the refuelling agent owns
exactly the cells of its path plus its own cell, except cells where another agent stands; cells
only it can reach are its own too.  The path is :func:`coopsearch_agent.core.hex.fuel.home_path`
(c_o costs, tie order F, L, R); with its base unreachable, its path is its own state.

**Right of way** (:func:`right_of_way`; a choice beyond the thesis, docs/models.md).  L1902
alone deadlocks when two refuelling agents' ways home cross: the shared cells go to one of them
by the tie rule, and if that one's next cell is the other's cell, each waits for the other.  So
the refuelling agents are ranked by the tie rule's order (``ties``) and, in that order, each one
either *goes*, claiming the cells of its way home not claimed yet, or, if it stands on a cell an
earlier (higher) agent's way has claimed, *yields*: for this step it is partitioned like any
agent (normal costs) and steps aside.  An agent already on its base always goes (it refuels
there now).  Only the going agents get the L1902 costs (``partition(refuelling=going)``); every
agent standing on a cell claimed by another agent's way leaves it (the agent core takes its own
cell out of its region).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.sparse import coo_matrix, csgraph

from coopsearch_agent.core.hex import fuel
from coopsearch_agent.core.hex.graph import HexGraph, edge_costs, graph_for, hex_graph
from coopsearch_agent.core.hex.grid import N_HEADINGS, HexGrid, check_mask, check_states

TIES = ('lowest_id', 'highest_id')


class Partition(NamedTuple):
    """A turn-rate Voronoi partition (read-only arrays).

    owner : (n_cells,) int64
        Owning agent (index into ``agent_states``), -1 for blocked or unreachable cells.
    cost : (n_cells,) float
        The owner's ``d(owner, q)`` [cost units of (5-12)], inf where ``owner == -1``.
    limited : (n_cells,) int64
        ``owner`` inside the owner's ``region_actions`` range, else -1.
    """

    owner: np.ndarray
    cost: np.ndarray
    limited: np.ndarray


class RightOfWay(NamedTuple):
    """Which refuelling agents follow their way home this step (read-only arrays).

    going : (n_agents,) bool
        Refuelling agents that follow their way home: the partition's ``refuelling``.
    yielding : (n_agents,) bool
        Refuelling agents on a cell claimed by a higher agent's way: they step aside.
    claim : (n_cells,) int64
        The going agent (index) whose way holds the cell, the highest in rank where ways
        overlap; -1 on no way.
    paths : tuple of (k,) int64 ndarray
        Per agent its way home as states (:func:`~coopsearch_agent.core.hex.fuel.home_path`,
        its own state first); an empty (0,) array for agents that do not go.
    """

    going: np.ndarray
    yielding: np.ndarray
    claim: np.ndarray
    paths: tuple


def prepare(grid: HexGrid, blocked, model: str = 'A') -> HexGraph:
    """The per-map cache of :func:`partition` (:func:`~coopsearch_agent.core.hex.graph.hex_graph`).

    Build it once per blocked map and pass it as ``graph=``: a partition then costs its
    Dijkstra runs only.
    """
    return hex_graph(grid, blocked, model)


def partition(
    grid: HexGrid,
    blocked,
    agent_states,
    *,
    model: str = 'A',
    zeta=None,
    w_e: float = 0.0,
    w_f: float = 1.0,
    ties: str = 'lowest_id',
    region_actions: int = 0,
    refuelling=None,
    refuel_cost: float = 1e6,
    home=None,
    graph: HexGraph | None = None,
    paths=None,
) -> Partition:
    """The (limited) turn-rate Voronoi partition of the agents.

    Parameters
    ----------
    grid : HexGrid
    blocked : (n_cells,) or (height, width) bool, or None with ``graph``
        Known obstacles.
    agent_states : (n_agents,) int
        States ``6 c + h``, one per agent (>= 1 agent), in free cells, no two in one cell.
    model : {'A', 'B'}
    zeta, w_e, w_f
        The (5-12) costs (:func:`coopsearch_agent.core.hex.graph.edge_costs`).
    ties : {'lowest_id', 'highest_id'}
    region_actions : int
        The limited range ``r >= 0`` [actions]; 0: no limit.
    refuelling : (n_agents,) bool, optional
        Agents in REFUEL mode (default none).
    refuel_cost : float
        A refuelling agent's cost of an edge off its path (finite, > 0).
    home : (n_agents,) int, optional
        Each agent's base cell (free); needed when an agent is refuelling.
    graph : HexGraph, optional
        :func:`coopsearch_agent.core.hex.graph.hex_graph` of ``grid``, ``blocked``, ``model``,
        built once per blocked map: a call then costs the Dijkstra runs only.
    paths : sequence of (k,) int arrays, optional
        The refuelling agents' ways home (:attr:`RightOfWay.paths` of the same inputs), one
        entry per agent; computed here when not given.

    Returns
    -------
    Partition
    """
    graph = graph_for(grid, blocked, model, graph)
    states = _check_agents(agent_states, graph)
    n = states.size
    if ties not in TIES:
        raise ValueError(f'ties must be one of {list(TIES)}, got {ties!r}')
    r = _check_count(region_actions, 'region_actions')
    refuel = _check_refuelling(refuelling, n)
    refuel_cost = float(refuel_cost)
    if not (math.isfinite(refuel_cost) and refuel_cost > 0):
        raise ValueError(f'refuel_cost must be finite and > 0, got {refuel_cost}')
    bases = _check_home(home, graph, n, required=bool(refuel.any()))
    if paths is not None and len(paths) != n:
        raise ValueError(f'paths must hold one way per agent ({n}), got {len(paths)}')
    weights = edge_costs(graph, zeta, w_e, w_f)

    # rank: the tie rule's order (smaller wins)
    rank = np.arange(n) if ties == 'lowest_id' else np.arange(n)[::-1].copy()
    normal = np.flatnonzero(~refuel)
    cost, best = _cell_minimum(graph, weights, states[normal], rank[normal])
    for i in np.flatnonzero(refuel):
        if paths is None:
            path = _home_way(graph, states[i], bases[i])
        else:
            path = np.asarray(paths[i])
            if path.size == 0 or path[0] != states[i]:
                raise ValueError(f'paths[{i}] must be agent {i}\'s way home from its state')
        d_i = _refuelling_costs(graph, path, refuel_cost)
        wins = (d_i < cost) | ((d_i == cost) & (rank[i] < best))
        cost = np.where(wins, d_i, cost)
        best = np.where(wins, rank[i], best)
    rank_to_agent = np.argsort(rank)
    owner = np.full(grid.n_cells, -1, dtype=np.int64)
    ok = np.isfinite(cost)
    owner[ok] = rank_to_agent[best[ok].astype(np.int64)]
    cells = states // N_HEADINGS
    owner[cells] = np.arange(n)
    cost[cells] = 0.0
    cost[~ok] = np.inf

    if r == 0:
        limited = owner.copy()
    else:
        within = _within_actions(graph, states, r)
        limited = np.full(grid.n_cells, -1, dtype=np.int64)
        ok = owner >= 0
        keep = np.zeros(grid.n_cells, dtype=bool)
        keep[ok] = within[owner[ok], np.flatnonzero(ok)]
        limited[keep] = owner[keep]
    for a in (owner, cost, limited):
        a.flags.writeable = False
    return Partition(owner, cost, limited)


def right_of_way(
    grid: HexGrid,
    blocked,
    agent_states,
    refuelling,
    home,
    *,
    model: str = 'A',
    ties: str = 'lowest_id',
    graph: HexGraph | None = None,
    free=None,
) -> RightOfWay:
    """Which refuelling agents go home this step and which give way (module docstring).

    Parameters
    ----------
    grid, blocked, agent_states, model, ties, graph
        As in :func:`partition`.
    refuelling : (n_agents,) bool
        Agents in REFUEL mode.
    home : (n_agents,) int
        Each agent's base cell (free); may be None when no agent is refuelling.
    free : (n_cells,) bool, optional
        Cells known to be free (``hex.fuel_estimate: visited``): the ways home run over these
        cells only (:func:`~coopsearch_agent.core.hex.fuel.visited_home_costs`), as the agents
        follow them; None: over the whole known map.

    Returns
    -------
    RightOfWay
        In rank order (``ties``), a refuelling agent goes unless its cell is already claimed
        by a going agent's way and is not its base; a going agent claims the cells of its
        way that no higher agent has claimed.
    """
    graph = graph_for(grid, blocked, model, graph)
    states = _check_agents(agent_states, graph)
    n = states.size
    if ties not in TIES:
        raise ValueError(f'ties must be one of {list(TIES)}, got {ties!r}')
    refuel = _check_refuelling(refuelling, n)
    bases = _check_home(home, graph, n, required=bool(refuel.any()))
    if free is not None:
        free = check_mask(free, grid, 'free')
    cells = states // N_HEADINGS
    order = np.flatnonzero(refuel)
    if ties == 'highest_id':
        order = order[::-1]
    going = np.zeros(n, dtype=bool)
    claim = np.full(grid.n_cells, -1, dtype=np.int64)
    empty = np.zeros(0, dtype=np.int64)
    empty.flags.writeable = False
    paths = [empty] * n
    for i in order:
        if claim[cells[i]] >= 0 and cells[i] != bases[i]:
            continue  # on a higher agent's way: it yields this step
        going[i] = True
        path = np.asarray(_home_way(graph, states[i], bases[i], free), dtype=np.int64)
        path.flags.writeable = False
        paths[i] = path
        way = np.unique(path // N_HEADINGS)
        way = way[claim[way] < 0]
        claim[way] = i
    yielding = refuel & ~going
    for a in (going, yielding, claim):
        a.flags.writeable = False
    return RightOfWay(going, yielding, claim, tuple(paths))


def turn_distances(
    grid: HexGrid,
    blocked,
    source_state: int,
    model: str = 'A',
    *,
    zeta=None,
    w_e: float = 0.0,
    w_f: float = 1.0,
    graph: HexGraph | None = None,
) -> np.ndarray:
    """``d((p, theta), q)`` of one agent to every cell (L1758).

    Returns
    -------
    (n_cells,) float
        Cost units of (5-12); inf for blocked and unreachable cells; read-only.
    """
    graph = graph_for(grid, blocked, model, graph)
    s = _check_agents(
        np.array([source_state]) if np.isscalar(source_state) else source_state,
        graph,
        name='source_state',
    )
    if s.size != 1:
        raise ValueError(f'source_state must be one state, got {s.tolist()}')
    dist = csgraph.dijkstra(graph.matrix(edge_costs(graph, zeta, w_e, w_f)), indices=int(s[0]))
    out = dist.reshape(grid.n_cells, N_HEADINGS).min(axis=1)
    out.flags.writeable = False
    return out


# -- validation ----------------------------------------------------------------------------------


def _check_agents(agent_states, graph: HexGraph, name: str = 'agent_states') -> np.ndarray:
    s = check_states(agent_states, graph.grid, name)
    if s.size == 0:
        raise ValueError(f'{name} must hold at least one state, got none')
    cells = s // N_HEADINGS
    if np.any(graph.blocked[cells]):
        raise ValueError(f'{name}: cells {cells[graph.blocked[cells]].tolist()} are blocked')
    if np.unique(cells).size != cells.size:
        raise ValueError(f'{name}: two agents share a cell, got cells {cells.tolist()}')
    return s


def _check_count(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f'{name} must be an integer >= 0, got {value!r}')
    return int(value)


def _check_refuelling(refuelling, n: int) -> np.ndarray:
    if refuelling is None:
        return np.zeros(n, dtype=bool)
    f = np.asarray(refuelling)
    if f.dtype != bool or f.shape != (n,):
        raise ValueError(f'refuelling must be a ({n},) bool array, got {f.dtype} {f.shape}')
    return f


def _check_home(home, graph: HexGraph, n: int, required: bool) -> np.ndarray | None:
    if home is None:
        if required:
            raise ValueError('home: the base cells are needed when an agent is refuelling')
        return None
    h = np.asarray(home)
    if h.dtype.kind not in 'iu' or h.shape != (n,):
        raise ValueError(f'home must be ({n},) integer cells, got {h.dtype} {h.shape}')
    if h.min() < 0 or h.max() >= graph.grid.n_cells:
        raise ValueError(f'home must be cells in [0, {graph.grid.n_cells - 1}], got {h.tolist()}')
    if np.any(graph.blocked[h]):
        raise ValueError(f'home: base cells {h[graph.blocked[h]].tolist()} are blocked')
    return h.astype(np.int64)


# -- the maths -----------------------------------------------------------------------------------


def _cell_minimum(graph: HexGraph, weights, sources, ranks):
    """Per cell: the least ``d_i(q)`` over these agents and the best rank attaining it.

    Returns ``(cost, best)`` (n_cells,) float arrays; inf where no agent reaches the cell.
    """
    n_cells, n_states = graph.grid.n_cells, graph.grid.n_states
    if sources.size == 0:
        return np.full(n_cells, np.inf), np.full(n_cells, np.inf)
    dist, _, origin = csgraph.dijkstra(
        graph.matrix(weights), indices=sources, min_only=True, return_predecessors=True
    )
    reached = origin >= 0  # csgraph marks unreachable states -9999
    rank_of = np.zeros(n_states)
    rank_of[sources] = ranks
    state_rank = np.full(n_states, np.inf)
    state_rank[reached] = rank_of[origin[reached]]
    tight = reached[graph.dst] & (dist[graph.src] + weights == dist[graph.dst])
    mixed = tight & (state_rank[graph.src] != state_rank[graph.dst])
    if mixed.any():
        _resolve_ties(graph, tight, np.unique(graph.dst[mixed]), sources, ranks, state_rank)
    d = dist.reshape(n_cells, N_HEADINGS)
    cost = d.min(axis=1)
    attains = (d == cost[:, None]) & np.isfinite(cost)[:, None]
    best = np.where(attains, state_rank.reshape(n_cells, N_HEADINGS), np.inf).min(axis=1)
    return cost, best


def _resolve_ties(graph: HexGraph, tight, heads, sources, ranks, state_rank) -> None:
    """Set ``state_rank`` (in place) to the best rank attaining each state.

    csgraph's label is exact wherever no tight edge into a state's tight ancestry joins two
    labels; the other states are those reachable through tight edges from the ``heads`` of
    such edges (region ``R``, few: the ties near Voronoi boundaries).  In ``R`` the best rank
    is a Dijkstra on ``R`` plus a super source: a 0-cost edge for every tight edge inside
    ``R``, and from the super source an edge ``1 + rank`` to each state of ``R`` with a tight
    predecessor outside ``R`` (its exact label) or an agent's own state.  Costs are small
    integers, exact in float64; the 0-cost edges are explicit entries (edges for csgraph).
    """
    n_states = graph.grid.n_states
    in_r = np.zeros(n_states, dtype=bool)
    in_r[heads] = True
    frontier = heads
    while frontier.size:
        e = graph.edge_of[frontier].ravel()
        e = e[e >= 0]
        nxt = graph.dst[e[tight[e]]]
        frontier = np.unique(nxt[~in_r[nxt]])
        in_r[frontier] = True
    region = np.flatnonzero(in_r)
    local = np.full(n_states, -1, dtype=np.int64)
    local[region] = np.arange(region.size)
    e = graph.in_edges[region]
    v = np.broadcast_to(np.arange(region.size)[:, None], e.shape)
    ok = e >= 0
    ok[ok] = tight[e[ok]]
    e, v = e[ok], v[ok]
    u = local[graph.src[e]]
    inside = u >= 0
    seed = np.full(region.size, np.inf)  # the super source's edge to each state of R
    np.minimum.at(seed, v[~inside], 1.0 + state_rank[graph.src[e[~inside]]])
    own = local[sources] >= 0
    np.minimum.at(seed, local[sources[own]], 1.0 + ranks[own].astype(float))
    has_seed = np.isfinite(seed)
    n = region.size
    rows = np.concatenate([u[inside], np.full(int(has_seed.sum()), n)])
    cols = np.concatenate([v[inside], np.flatnonzero(has_seed)])
    data = np.concatenate([np.zeros(int(inside.sum())), seed[has_seed]])
    g = coo_matrix((data, (rows, cols)), shape=(n + 1, n + 1)).tocsr()  # no duplicate pairs
    state_rank[region] = csgraph.dijkstra(g, indices=n)[:n] - 1.0


def _home_way(graph: HexGraph, state: int, base: int, free=None) -> list[int]:
    """A refuelling agent's path (L1902): its shortest way home (over ``free`` cells only when
    given), or its own state if none."""
    if free is None:
        costs = fuel.home_costs(graph.grid, None, base, graph.model, graph=graph)
    else:
        costs = fuel.visited_home_costs(graph.grid, None, free, base, graph.model, graph=graph)
    if np.isfinite(costs[state]):
        return fuel.home_path(graph.grid, None, state, base, graph.model, graph=graph, costs=costs)
    return [int(state)]


def _refuelling_costs(graph: HexGraph, path, refuel_cost: float) -> np.ndarray:
    """A refuelling agent's ``d_i(q)``: ``refuel_cost`` times the fewest edges from its path."""
    hops = csgraph.dijkstra(
        graph.matrix(graph.c_o), indices=np.asarray(path), min_only=True, unweighted=True
    )
    return (refuel_cost * hops).reshape(graph.grid.n_cells, N_HEADINGS).min(axis=1)


def _within_actions(graph: HexGraph, states, r: int) -> np.ndarray:
    """``(n_agents, n_cells)`` bool: cells reachable from each state in <= ``r`` actions."""
    n, n_states = states.size, graph.grid.n_states
    seen = np.zeros(n * n_states, dtype=bool)
    frontier = np.arange(n) * n_states + states
    seen[frontier] = True
    for _ in range(r):
        agent, s = np.divmod(frontier, n_states)
        nxt = graph.succ[s]
        new = (agent[:, None] * n_states + nxt)[nxt >= 0]
        new = np.unique(new[~seen[new]])
        if new.size == 0:
            break
        seen[new] = True
        frontier = new
    return seen.reshape(n, graph.grid.n_cells, N_HEADINGS).any(axis=2)
