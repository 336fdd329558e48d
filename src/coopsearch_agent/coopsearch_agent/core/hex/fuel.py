"""The way home of chapter 5: exact and approximate costs to the base (thesis 5.3.6, L1857-L1868).

Fuel is spent at ``c_o`` per action (move 1, turn 0.5 in model A: L1946), and an action is
feasible only if the agent can still get home (L1861):

    C_i(B_i) = mu_f * d~(p_i, B_i) + t_ref  <=  f_i          mu_f = 1.2, t_ref = 5 (L1956)

* :func:`home_costs`, the **exact** ``d~`` (O5-10 default): the least sum of ``c_o`` from every
  state to the base cell with any heading, by one reverse Dijkstra (the transposed graph, the
  base's six states as sources) on the known map.
* :func:`visited_home_costs`, the **visited** ``d~`` (``hex.fuel_estimate: visited``, beyond
  the thesis, docs/models.md): the same reverse Dijkstra on the graph restricted to the cells
  somebody has stood in (certainly free), so that no wall not yet seen can block the way it
  gives: ``visited >= true >= exact`` (the exact one is on the known map, where unseen walls
  count as free).
* :func:`home_path`: a shortest way home, deterministic: from each state the first action in
  the order F, L, R whose successor ``s'`` has ``home[s'] + c_o == home[s]`` (within
  :data:`PATH_RTOL`; model A and B costs are multiples of 0.5, so exact in float64).
* :func:`approximate_home_cost` / :func:`approximate_home_path` (one state) and
  :func:`approximate_home_costs` (every state, memoised), the thesis's **approximate
  internal geodesic** (L1865-L1866, O5-10 alternative), a bug algorithm on hex centres:

  - *line*: step to the first cell of the hex line (cube lerp and round) from the current
    cell to the base, i.e. straight at the base; a straight line through hex centres that is
    not along a heading zigzags, and every change of direction counts as a turn;
  - *hit*: when that cell is blocked or off the grid, remember the Euclidean distance to the
    base and follow the obstacle keeping it on the right (scan the directions counter-clockwise
    from just left of the blocked one; afterwards from the last move's direction - 1);
  - *leave*: back to *line* at the first cell strictly closer (Euclidean, by more than
    :data:`CLOSER_ATOL`) to the base than the hit point whose line step is free;
  - cost: 1 per move plus 0.5 per 60 degrees of heading change before each move (model A
    costs), starting from the agent's heading; the final heading is free;
  - it fails (``inf``) when it comes back to a configuration (cell, heading, mode, hit cell)
    it has been in (a loop: the walk is deterministic, so it would never end), or when the cell
    it hits has no free neighbour.

  The walk only enters free cells and turns in place, so it is a feasible model A walk: when it
  succeeds, ``approximate >= exact`` always.  E34's under-estimates come from *straight-line*
  estimates (Euclidean distance, blind to turns and walls), not from this walk; with either,
  the map is the *known* one, and walls not yet seen make the true cost larger (hence
  ``mu_f``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from coopsearch_agent.core.hex.graph import NO_STATE, HexGraph, action_model, graph_for
from coopsearch_agent.core.hex.grid import (
    AXIAL_STEPS,
    N_HEADINGS,
    ROW_HEIGHT,
    HexGrid,
    check_grid,
    check_mask,
)

#: Relative tolerance of "on a shortest path" in :func:`home_path`: sums of 0.5-multiples are
#: exact, so any slack below 0.5 / max cost picks the same actions; this one only absorbs
#: rounding should costs ever not be dyadic.
PATH_RTOL = 1e-9
#: "Closer than the hit point" in the bug walk must beat float noise in two Euclidean
#: distances (~1e-15 relative); centre distances that differ do so by far more than this.
CLOSER_ATOL = 1e-9
#: Nudge of the hex-line lerp so that points exactly between two cells round consistently
#: (the usual cube-rounding epsilon); far below half a cell.
LINE_NUDGE = (1e-6, 2e-6, -3e-6)


class ApproxPath(NamedTuple):
    """The approximate geodesic's walk: its cells (start first, base last) and its cost.

    ``cost`` is inf (and ``cells`` the walk until it failed) when the walk does not get home.
    """

    cells: tuple[int, ...]
    cost: float


def home_costs(
    grid: HexGrid, blocked, base_cell: int, model: str = 'A', *, graph: HexGraph | None = None
) -> np.ndarray:
    """Exact cost ``sum c_o`` from every state to the base cell (any heading on arrival).

    Parameters
    ----------
    grid : HexGrid
    blocked : (n_cells,) or (height, width) bool, or None with ``graph``
        The known obstacles.
    base_cell : int
        A free cell.
    model : {'A', 'B'}
    graph : HexGraph, optional
        The prebuilt graph of ``grid``, ``blocked`` and ``model``.

    Returns
    -------
    (n_states,) float
        [fuel units]; 0 at the base's states, inf where the base cannot be reached (blocked
        cells included); read-only.
    """
    graph = graph_for(grid, blocked, model, graph)
    base = _check_cell(base_cell, graph.blocked, 'base_cell')
    costs = csgraph.dijkstra(
        graph.reverse_c_o, indices=base * N_HEADINGS + np.arange(N_HEADINGS), min_only=True
    )
    costs.flags.writeable = False
    return costs


def visited_home_costs(
    grid: HexGrid,
    blocked,
    visited,
    base_cell: int,
    model: str = 'A',
    *,
    graph: HexGraph | None = None,
) -> np.ndarray:
    """Cost ``sum c_o`` home over the **visited** cells only (``hex.fuel_estimate: visited``).

    The reverse Dijkstra of :func:`home_costs` on the (cell, heading) graph restricted to the
    cells of ``visited`` and the base: no edge enters or leaves another cell.  A visited cell
    is certainly free (an agent stood in it), so the way home this gives cannot meet a wall
    nobody has seen, and its cost bounds the true way home's from above.

    Parameters
    ----------
    grid : HexGrid
    blocked : (n_cells,) or (height, width) bool, or None with ``graph``
        The known obstacles.
    visited : (n_cells,) or (height, width) bool
        Cells known to be free: the agent's trail, its teammates' shared cells, the bases (the
        agent's current cell must be in it for its own way home); the base is added.
    base_cell : int
        A free cell.
    model : {'A', 'B'}
    graph : HexGraph, optional
        The prebuilt graph of ``grid``, ``blocked`` and ``model``.

    Returns
    -------
    (n_states,) float
        [fuel units]; 0 at the base's states, inf outside the visited cells and where the base
        cannot be reached over them; read-only.
    """
    graph = graph_for(grid, blocked, model, graph)
    base = _check_cell(base_cell, graph.blocked, 'base_cell')
    free = check_mask(visited, grid, 'visited') & ~graph.blocked
    free[base] = True
    keep_state = np.repeat(free, N_HEADINGS)
    rev = graph.reverse_c_o
    rows = np.repeat(np.arange(grid.n_states), np.diff(rev.indptr))
    keep = keep_state[rows] & keep_state[rev.indices]
    n = grid.n_states
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows[keep], minlength=n), out=indptr[1:])
    restricted = sp.csr_matrix((rev.data[keep], rev.indices[keep], indptr), shape=(n, n))
    costs = csgraph.dijkstra(
        restricted, indices=base * N_HEADINGS + np.arange(N_HEADINGS), min_only=True
    )
    costs.flags.writeable = False
    return costs


def home_path(
    grid: HexGrid,
    blocked,
    state: int,
    base_cell: int,
    model: str = 'A',
    *,
    graph: HexGraph | None = None,
    costs=None,
) -> list[int]:
    """A shortest way home: the states from ``state`` to the first state in the base cell.

    Parameters
    ----------
    state : int
        The agent's state ``6 c + h`` (a free cell from which the base can be reached).
    costs : (n_states,) float, optional
        :func:`home_costs` of this base and map, if already computed.

    Returns
    -------
    list of int
        ``[state, ..., s_base]``, each the successor of the one before under the first action
        (order F, L, R) that stays on a shortest path; ``[state]`` at the base.
    """
    graph = graph_for(grid, blocked, model, graph)
    base = _check_cell(base_cell, graph.blocked, 'base_cell')
    s = _check_state(state, graph.blocked)
    if costs is None:
        costs = home_costs(grid, None, base, model, graph=graph)
    else:
        costs = np.asarray(costs, dtype=float)
        if costs.shape != (grid.n_states,):
            raise ValueError(f'costs must have shape ({grid.n_states},), got {costs.shape}')
    if not np.isfinite(costs[s]):
        raise ValueError(f'state {s}: the base cell {base} cannot be reached from it')
    c_o = action_model(model).cost
    path = [s]
    # each step lowers the cost by c_o >= 0.5: a bound, not a loop guard that can fire
    for _ in range(int(costs[s] / min(c_o)) + 1):
        if s // N_HEADINGS == base:
            return path
        here = costs[s]
        for a in range(3):
            t = int(graph.succ[s, a])
            if t != NO_STATE and abs(costs[t] + c_o[a] - here) <= PATH_RTOL * max(1.0, here):
                s = t
                break
        else:  # pragma: no cover - costs are the reverse Dijkstra of this graph
            raise RuntimeError(f'home_path: no action from state {s} stays on a shortest path')
        path.append(s)
    if s // N_HEADINGS != base:  # pragma: no cover - same reason
        raise RuntimeError('home_path: the walk did not reach the base')
    return path


def approximate_home_cost(
    grid: HexGrid, blocked, state: int, base_cell: int, *, graph: HexGraph | None = None
) -> float:
    """The approximate internal geodesic cost home of one state (L1865; inf if it fails).

    See :func:`approximate_home_path` and the module docstring for the walk.
    """
    return approximate_home_path(grid, blocked, state, base_cell, graph=graph).cost


def approximate_home_path(
    grid: HexGrid, blocked, state: int, base_cell: int, *, graph: HexGraph | None = None
) -> ApproxPath:
    """The bug walk of the approximate internal geodesic from ``state`` to ``base_cell``.

    Parameters
    ----------
    grid : HexGrid
    blocked : (n_cells,) or (height, width) bool, or None with ``graph``
        The known obstacles.
    state : int
        The agent's state ``6 c + h`` in a free cell.
    base_cell : int
        A free cell.
    graph : HexGraph, optional
        Any graph built for ``grid`` and ``blocked`` (only its map is used).

    Returns
    -------
    ApproxPath
        Its cost is model A's: 1 per move, 0.5 per 60 degrees turned before a move.
    """
    bug = _bug(grid, blocked, base_cell, graph)
    s = _check_state(state, bug.blocked)
    cell, heading = s // N_HEADINGS, s % N_HEADINGS
    cells, cost = [cell], 0.0
    hit, hit_dist = -1, math.inf  # hit cell (-1: line mode) and its distance to the base
    seen = set()
    while cell != bug.base:
        if hit >= 0 and bug.may_leave(cell, hit_dist):
            hit, hit_dist = -1, math.inf
        config = (cell, heading, hit)
        if config in seen:  # deterministic: it would loop for ever
            return ApproxPath(tuple(cells), math.inf)
        seen.add(config)
        if hit < 0:
            h_move = bug.line_heading(cell)
            if bug.step(cell, h_move) < 0:
                hit, hit_dist = cell, bug.euclid(cell)
                h_move = bug.first_free(cell, h_move + 1)
                if h_move < 0:
                    return ApproxPath(tuple(cells), math.inf)
        else:
            h_move = bug.first_free(cell, heading - 1)
        cost += _turn_cost(heading, h_move) + 1.0
        cell, heading = bug.step(cell, h_move), h_move
        cells.append(cell)
    return ApproxPath(tuple(cells), cost)


def approximate_home_costs(
    grid: HexGrid, blocked, base_cell: int, *, graph: HexGraph | None = None
) -> np.ndarray:
    """:func:`approximate_home_cost` of every state at once (the same walk, memoised).

    From a cell in line mode the walk does not depend on the heading it arrived with (that
    only prices the first turn), so each cell's walk to the next line-mode cell is followed
    once: ``cost(c, h) = turn(h, first move of c) + rest(c)``.  A chain of line-mode cells
    that comes back to itself is the single walk's loop: inf.

    Returns
    -------
    (n_states,) float
        [fuel units, model A]; 0 at the base's states; inf for blocked cells and where the
        walk fails; read-only.
    """
    bug = _bug(grid, blocked, base_cell, graph)
    first = {bug.base: -1}  # line-mode cell -> heading of its first move (-1: none)
    rest = {bug.base: 0.0}  # line-mode cell -> cost of its walk after the first turn
    for start in np.flatnonzero(~bug.blocked).tolist():
        chain, on_chain, x = [], set(), start
        while x not in rest and x not in on_chain:
            on_chain.add(x)
            m, seg_cost, y, h_y = bug.segment(x)
            chain.append((x, m, seg_cost, y, h_y))
            if y < 0:
                break
            x = y
        looped = x in on_chain and x not in rest
        for x, m, seg_cost, y, h_y in reversed(chain):
            first[x] = m
            if looped or y < 0 or not math.isfinite(rest[y]):
                rest[x] = math.inf
            else:
                rest[x] = (
                    seg_cost + (_turn_cost(h_y, first[y]) if first[y] >= 0 else 0.0) + rest[y]
                )
    out = np.full((grid.n_cells, N_HEADINGS), np.inf)
    free = np.flatnonzero(~bug.blocked)
    m = np.array([first[c] for c in free.tolist()])
    r = np.array([rest[c] for c in free.tolist()])
    turns = (m[:, None] - np.arange(N_HEADINGS)[None, :]) % N_HEADINGS
    turn_cost = 0.5 * np.minimum(turns, N_HEADINGS - turns)
    out[free] = np.where(m[:, None] >= 0, turn_cost, 0.0) + r[:, None]
    out = out.reshape(-1)
    out.flags.writeable = False
    return out


def _turn_cost(h_from: int, h_to: int) -> float:
    """Model A's cost of turning in place from heading ``h_from`` to ``h_to`` (0.5 per 60 deg)."""
    k = (h_to - h_from) % N_HEADINGS
    return 0.5 * min(k, N_HEADINGS - k)


def _bug(grid: HexGrid, blocked, base_cell, graph: HexGraph | None) -> _BugWalker:
    if graph is not None:
        is_blocked = graph_for(grid, blocked, graph.model, graph).blocked
    else:
        check_grid(*grid)
        is_blocked = check_mask(blocked, grid)
    base = _check_cell(base_cell, is_blocked, 'base_cell')
    return _BugWalker(grid, is_blocked, base)


class _BugWalker:
    """The moves of the bug walk on one map towards one base (plain Python: one cell at a time)."""

    def __init__(self, grid: HexGrid, blocked: np.ndarray, base: int):
        self.width, self.height = grid.width, grid.height
        self.blocked = blocked
        self.base = base
        self.bq, self.br = self.axial(base)
        brow = base // grid.width
        self.bx, self.by = base % grid.width + 0.5 * (brow & 1), brow * ROW_HEIGHT

    def axial(self, cell: int) -> tuple[int, int]:
        col, row = cell % self.width, cell // self.width
        return col - (row - (row & 1)) // 2, row

    def step(self, cell: int, h: int) -> int:
        """The cell one move along heading ``h``, or -1 if off the grid or blocked."""
        q, r = self.axial(cell)
        dq, dr = AXIAL_STEPS[h % N_HEADINGS]
        r2 = r + dr
        col2 = q + dq + (r2 - (r2 & 1)) // 2
        if not (0 <= r2 < self.height and 0 <= col2 < self.width):
            return -1
        c2 = r2 * self.width + col2
        return -1 if self.blocked[c2] else c2

    def euclid(self, cell: int) -> float:
        """Distance from the centre of ``cell`` to the base's [centre spacings]."""
        col, row = cell % self.width, cell // self.width
        return math.hypot(col + 0.5 * (row & 1) - self.bx, row * ROW_HEIGHT - self.by)

    def line_heading(self, cell: int) -> int:
        """The heading of the first step of the hex line from ``cell`` (not the base) to the
        base: the cube lerp at ``t = 1 / n`` (``n`` cells away), nudged, then cube-rounded."""
        q, r = self.axial(cell)
        bq, br = self.bq, self.br
        t = 1.0 / ((abs(q - bq) + abs(r - br) + abs(q + r - bq - br)) // 2)
        x = q + (bq - q) * t + LINE_NUDGE[0]
        z = r + (br - r) * t + LINE_NUDGE[1]
        y = -q - r + (q + r - bq - br) * t + LINE_NUDGE[2]
        rx, ry, rz = round(x), round(y), round(z)
        dx, dy, dz = abs(rx - x), abs(ry - y), abs(rz - z)
        if dx > dy and dx > dz:
            rx = -ry - rz
        elif dy <= dz:
            rz = -rx - ry
        return AXIAL_STEPS.index((rx - q, rz - r))

    def first_free(self, cell: int, h_from: int) -> int:
        """The first heading ``h_from, h_from + 1, ...`` (counter-clockwise) with a free move,
        -1 if none: scanning from the wall keeps it on the right."""
        for k in range(N_HEADINGS):
            h = (h_from + k) % N_HEADINGS
            if self.step(cell, h) >= 0:
                return h
        return -1

    def may_leave(self, cell: int, hit_dist: float) -> bool:
        """Leave the wall: strictly closer than the hit point and the line step is free."""
        return (
            self.euclid(cell) < hit_dist - CLOSER_ATOL
            and self.step(cell, self.line_heading(cell)) >= 0
        )

    def segment(self, x: int) -> tuple[int, float, int, int]:
        """From line-mode cell ``x`` (not the base) to the next line-mode cell (or the base).

        Returns ``(first heading, cost after the first turn, next cell, heading there)``; the
        next cell is -1 (cost inf) when the walk fails on the way.
        """
        h = self.line_heading(x)
        y = self.step(x, h)
        if y >= 0:
            return h, 1.0, y, h
        hit_dist = self.euclid(x)
        m = self.first_free(x, h + 1)
        if m < 0:
            return -1, math.inf, -1, -1
        cost, cell, heading = 1.0, self.step(x, m), m
        seen = set()
        while cell != self.base and not self.may_leave(cell, hit_dist):
            if (cell, heading) in seen:
                return m, math.inf, -1, -1
            seen.add((cell, heading))
            h2 = self.first_free(cell, heading - 1)
            cost += _turn_cost(heading, h2) + 1.0
            cell, heading = self.step(cell, h2), h2
        return m, cost, cell, heading


def return_cost(d, mu_f: float, t_ref: float):
    """``C_i(B_i) = mu_f * d + t_ref`` (L1861, L1956): the fuel the way home must leave.

    Parameters
    ----------
    d : float or ndarray
        Cost home (exact or approximate) [fuel units], >= 0 or inf.
    mu_f : float
        Safety factor, finite, >= 1 (L1868).
    t_ref : float
        The refuelling time added [fuel units], finite, >= 0.

    Returns
    -------
    float or ndarray (as ``d``)
    """
    mu_f, t_ref = float(mu_f), float(t_ref)
    if not (math.isfinite(mu_f) and mu_f >= 1.0):
        raise ValueError(f'mu_f must be finite and >= 1, got {mu_f}')
    if not (math.isfinite(t_ref) and t_ref >= 0.0):
        raise ValueError(f't_ref must be finite and >= 0, got {t_ref}')
    arr = np.asarray(d, dtype=float)
    if np.any(np.isnan(arr)) or np.any(arr < 0):
        raise ValueError('d must be >= 0 (inf allowed)')
    out = mu_f * arr + t_ref
    return float(out) if out.ndim == 0 else out


def _check_cell(cell, blocked: np.ndarray, name: str) -> int:
    """A free cell index of the flat ``blocked`` mask."""
    if isinstance(cell, bool) or not isinstance(cell, (int, np.integer)):
        raise ValueError(f'{name} must be an integer cell, got {cell!r}')
    if not 0 <= cell < blocked.size:
        raise ValueError(f'{name} must be in [0, {blocked.size - 1}], got {cell}')
    if blocked[cell]:
        raise ValueError(f'{name} {cell} is blocked')
    return int(cell)


def _check_state(state, blocked: np.ndarray) -> int:
    """A state ``6 c + h`` whose cell is free in the flat ``blocked`` mask."""
    if isinstance(state, bool) or not isinstance(state, (int, np.integer)):
        raise ValueError(f'state must be an integer state 6 c + h, got {state!r}')
    n_states = blocked.size * N_HEADINGS
    if not 0 <= state < n_states:
        raise ValueError(f'state must be in [0, {n_states - 1}], got {state}')
    if blocked[state // N_HEADINGS]:
        raise ValueError(f'state {state}: its cell {state // N_HEADINGS} is blocked')
    return int(state)
