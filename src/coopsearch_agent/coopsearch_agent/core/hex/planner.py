"""The multi-objective DP of chapter 5, (5-4)-(5-7) with E29, and the REFUEL choice (5-8)-(5-11).

One decision of an agent in state ``s0 = 6 c + h`` (spec 2.3):

    (5-7)*  J_k(s) = min_{u in U_feas(s)} [ g(s', k+1) + J_{k+1}(s') ],  s' = succ[s, u],  J_T = 0
    (5-4)   g(s', k) = lam^k ( -w_e zeta_plan(cell(s')) + w_c g_c(cell(s')) ),   k = 1 .. T

The exponent counts the actions taken: the first entered state has ``k = 1`` (the thesis's
absolute ``lam^k`` up to a common factor, which leaves the argmin alone).  The state of the DP is
(cell, heading, fuel, in-plan zeta); the model is deterministic, so the exhaustive enumeration of
the ``3^T`` action sequences (T <= :data:`MAX_HORIZON`) IS the DP: ``J = min`` over feasible
sequences of the summed stage costs.  It is vectorised (one gather per level, no per-sequence
Python loop).

* **In-plan uncertainty** (O5-9): the plan multiplies a cell's zeta by ``mu`` each time it enters
  or stays in it; a stage uses the in-plan value *before* that visit's reduction, so the ``m``-th
  visit of a cell on the plan is worth ``mu^(m-1) zeta``.  The current cell starts unreduced in
  the plan (the ageing of this step already reduced it in ``zeta``).  ``phi``, ``V_i`` and
  ``g_c`` stay fixed over the horizon; ``g_c`` comes from :func:`coverage_terms` (printed or
  normalised, O5-8).
* **Constraints (5-6)**, on every entered state of the horizon:
  the move exists (``succ != NO_STATE``: not off the grid, not into a known obstacle); the cell is
  not a teammate's current cell nor in ``forbidden``; it is in the agent's (limited) region; the
  range to the teammates' **current** cells (O5-9): ``'all'`` every teammate within ``R``,
  ``'any'`` at least one (relay), ``'none'`` no test (without teammates the range holds
  vacuously), where "within" of teammate ``j`` is ``d <= R`` for the agent's own cell and
  ``d <= R - margin_j`` for any other cell (``range_margins``, default 0: (5-6) as printed; see
  "Range margins" below); fuel (L1861): ``mu_f home[s'] + t_ref <= f0 - sum of c_o so far``
  when ``home`` is given.  With ``trail`` (``hex.fuel_estimate: visited``, model A) ``home`` is
  finite only on the visited cells, and the rule uses the *trail bound* instead of ``home[s']``:
  the cost of walking the plan back over its own cells (a turn undone by the opposite turn, a
  move by turning about, moving back and turning about again, 4 in model A; or, after moving
  back, ``home`` there) until a visited cell, whichever is cheaper.  The cells a plan enters are
  ones the agent will have stood in, so the bound is an upper bound of the way home whenever
  ``home`` is.  Distances are Euclidean between centres; "within R" is
  ``d <= R (1 + RANGE_RTOL)`` (``- margin_j`` away from the agent's own cell).
* **Ties** (O5-7): sequences are ordered lexicographically by actions F < L < R (index 0, 1, 2),
  the first action most significant; the chosen one is the first whose value is within
  :data:`TIE_RTOL` of the best (relative to the largest absolute stage sum), so exactly equal
  alternatives are broken the same way whatever the summation order.

**Range margins** (beyond the thesis, docs/models.md; the agent core chooses them).  The agents
move at once, each testing (5-6) against the others' cells at decision time, so two agents within
``R`` can both step away and end up farther apart (up to ``R + 1``).  A move changes a cell centre
by at most :data:`MOVE_LENGTH`, so if of two agents ``i`` and ``j`` within ``R`` one (``j``) moves
only into cells within ``R - MOVE_LENGTH`` of ``i``'s cell and the other only into cells within
``R`` of ``j``'s, or either keeps its cell, the two are within ``R`` after the step (triangle
inequality: ``|c_i - c_j| <= |c_j - p_i| + |p_i - c_i| <= R``).  One margin per pair is enough, and
the agent core gives it to the lower-ranked agent of each pair only: with the margin on both sides,
a pair between ``R - 1`` and ``R`` apart can be left without any move (from some lattice offsets
every neighbour of either cell is farther than ``R - 1`` from the other: a fixed point), whereas
the pair's range never keeps the agent without it from stepping towards the other.  The agent's own
cell is tested against ``R`` itself: staying (turning in place) never separates a pair, and an own
cell beyond ``R`` of a teammate is the case where the ladder below drops the range.  The plan's
later cells obey the same rule against the teammates' current cells: the plan models the teammates
as staying where they are (O5-9), and then its next cells are the ones the next decision would
allow; a margin growing with the stage would shrink the plans without making the applied first
action any safer.

**When no full sequence is feasible** (L1894-L1914).  Only the fuel rule can fail for an agent
whose current state satisfies the constraints (an in-place rotation keeps the cell, the region
and the range), which is the thesis's REFUEL case.  The current state may however violate the
range (a teammate moved away since the last step) or, in Model B, every move may leave the
region.  So :func:`decide` walks a ladder of constraint sets, from strict to relaxed:

1. region + range: feasible with fuel -> NORMAL ``DP``; feasible without fuel -> REFUEL;
2. region only (range dropped): likewise, NORMAL reason ``DP_RANGE_RELAXED``, or REFUEL;
3. neither (never into blocked or teammates' cells): NORMAL ``DP_REGION_RELAXED``, or REFUEL;
4. nothing at all: :data:`NO_ACTION` (Model B boxed in; the agent should stay).

Without ``home`` (no fuel rule) the REFUEL branches never apply.

**REFUEL choice** (:func:`refuel_step`, also used by :func:`decide`): among single actions,
minimise the cost of going home through the action, ``c_o(u) + home[s']`` (ties F, L, R, exact:
costs are sums of 0.5 and 1); candidates must satisfy region + range (5-8)/(5-9), else region
only (5-10)/(5-11), else neither (still never into blocked or teammates' cells), and have a
finite ``home[s']``.  Why ``c_o + home[s']`` rather than the literal ``min home[s']`` of (5-8):
with exact costs it is exactly "follow the shortest path to the base" (L1914), whereas ``home[s']``
alone can prefer a move whose successor ties a turn's and so take a path 0.5 longer.
When some candidate in the region brings the agent strictly closer (``home[s'] <
home[s0]``), only such candidates compete: an in-place turn keeps region and range, so without
this rule a REFUEL agent whose way home leaves the range turns on the spot until its fuel runs
out, although (5-10)/(5-11) would take it home.  Otherwise (a teammate stands on the way, or the
next cell of the way is in another agent's region) the ladder is as above, and the agent waits
by turning in its own cell rather than leave its region (which keeps two agents from entering
one cell at once).

**Giving way** (a choice beyond the thesis, docs/models.md; the agent core decides when).  A
region that does not hold the agent's own cell means the agent stands on a going teammate's way
home (:func:`coopsearch_agent.core.hex.partition.right_of_way`) and must leave it.  On the
rungs that keep the region, the states before the plan's first move (turns in its own cell)
count as inside, the plan must leave, and only the sequences that leave at the earliest action
(among those the rung admits) compete; the horizon is at least :data:`EXIT_ACTIONS` (three
turns face any neighbour in model A, then the move), so a way out is always within the plan.
In REFUEL the choice is the earliest way out, then the least ``sum c_o`` to the exit plus
``home`` from the exit state (range kept, else dropped); without a way out (boxed in) only the
third rung remains.  The region never holds the way (the partition gives it to the going
agent), so the agent steps off it and does not come back while the teammate is on its way.

**Coverage term** (:func:`coverage_terms`, (5-4) without ``lam^k``): for every cell ``c``,
``g_c(c) = sum_{q in V} |q - c| phi(q)`` with ``V`` the agent's unlimited cell (O5-8), or
``g_c(c) / M_V``, ``M_V = sum_{q in V} phi(q)`` (normalised, E31: the phi-weighted mean distance,
which one move changes by at most 1).  As for the density, the distance between two cells
depends only on their (row, column) offset and the parity of the source row, so it is two
full-size FFT convolutions of ``phi 1_V`` (one per row parity): exact to rounding, O(n log n)
for all cells at once.
"""

from __future__ import annotations

import functools
import itertools
import math
from enum import StrEnum
from typing import NamedTuple

import numpy as np
from scipy.signal import fftconvolve

from coopsearch_agent.core.grid import RANGE_RTOL  # "within range" (shared with the sim)
from coopsearch_agent.core.hex.graph import NO_STATE
from coopsearch_agent.core.hex.grid import (
    N_HEADINGS,
    ROW_HEIGHT,
    HexGrid,
    check_cell_list,
    check_hex_grid,
    check_mask,
)
from coopsearch_agent.core.hex.types import HexMode
from coopsearch_agent.core.types import readonly

#: Largest horizon (3^8 = 6561 sequences); the mission schema's ``HEX_MAX_HORIZON``.
MAX_HORIZON = 8

#: Sequences whose value is within this fraction of the largest absolute stage sum of the
#: feasible sequences count as tied: far above the ~1e-16 summation-order noise, far below any
#: meaningful difference of uncertainty or coverage.
TIE_RTOL = 1e-9


#: The largest distance [centre spacings] between the centres of a state's cell and its
#: successor's cell, for every action of both models: a move enters a neighbour, whose centre is
#: exactly one spacing away, and a turn keeps the cell.  The range margin of one move.
MOVE_LENGTH = 1.0

#: Actions searched for a way off a teammate's way home: three turns face any neighbour (model
#: A), then the move.
EXIT_ACTIONS = 4

#: The action index of a decision with no feasible action (the agent should stay in place).
NO_ACTION = -1

#: M_V below this (a cell whose density vanishes, e.g. every p = 0) gives a normalised coverage
#: term of 0 instead of 0 / 0.
MIN_MASS = 1e-300

COMM_CONSTRAINTS = ('none', 'all', 'any')


class DecisionReason(StrEnum):
    """Which rung of the constraint ladder produced a decision (module docstring)."""

    DP = 'dp'  # every constraint kept
    DP_RANGE_RELAXED = 'dp, range dropped'
    DP_REGION_RELAXED = 'dp, range and region dropped'
    REFUEL = 'refuel'  # (5-8)/(5-9)
    REFUEL_RANGE_RELAXED = 'refuel, range dropped'  # (5-10)/(5-11)
    REFUEL_REGION_RELAXED = 'refuel, range and region dropped'
    BOXED_IN = 'no feasible action'


class HexDecision(NamedTuple):
    """One decision (frozen; ``states`` is read-only).

    Attributes
    ----------
    action : int
        Action to apply now (0, 1, 2 = F, L, R of the model), or :data:`NO_ACTION`.
    mode : HexMode
        NORMAL (the DP) or REFUEL (on the way home).
    value : float
        NORMAL: ``J`` of the chosen sequence; REFUEL: ``c_o(u) + home[s']``; inf for NO_ACTION.
    states : (T,) or (1,) or (0,) int64 ndarray
        Planned states after each action (REFUEL: the one successor).
    plan : tuple of int
        The planned actions (``plan[0] == action``; ``()`` for NO_ACTION).
    n_feasible : int
        Feasible sequences (NORMAL) or candidate actions (REFUEL) on the rung used.
    reason : DecisionReason
    """

    action: int
    mode: HexMode
    value: float
    states: np.ndarray
    plan: tuple
    n_feasible: int
    reason: DecisionReason


# ----------------------------------------------------------------------------- validation


def _check_succ(succ, grid: HexGrid) -> np.ndarray:
    s = np.asarray(succ)
    if s.shape != (grid.n_states, 3) or s.dtype.kind not in 'iu':
        raise ValueError(
            f'succ must be an integer ({grid.n_states}, 3) successor table '
            f'(graph.transitions), got {s.dtype} {s.shape}'
        )
    if s.min() < NO_STATE or s.max() >= grid.n_states:
        raise ValueError(f'succ entries must be in [{NO_STATE}, {grid.n_states - 1}]')
    return s.astype(np.int64, copy=False)


def _check_state(s0, grid: HexGrid) -> int:
    if isinstance(s0, (bool, np.bool_)) or not isinstance(s0, (int, np.integer)):
        raise ValueError(f's0 must be an integer state 6 c + h, got {s0!r}')
    if not 0 <= s0 < grid.n_states:
        raise ValueError(f's0 must be in [0, {grid.n_states - 1}], got {s0}')
    return int(s0)


def _check_costs(costs) -> np.ndarray:
    c = np.asarray(costs, dtype=np.float64)
    if c.shape != (3,) or not np.all(np.isfinite(c)) or c.min() < 0.0:
        raise ValueError(f'costs must be three finite costs c_o >= 0 (F, L, R), got {costs!r}')
    return c


def _check_horizon(horizon) -> int:
    if isinstance(horizon, (bool, np.bool_)) or not isinstance(horizon, (int, np.integer)):
        raise ValueError(f'horizon must be an integer in [1, {MAX_HORIZON}], got {horizon!r}')
    if not 1 <= horizon <= MAX_HORIZON:
        raise ValueError(f'horizon must be an integer in [1, {MAX_HORIZON}], got {horizon!r}')
    return int(horizon)


def _check_float(value, name: str, lo: float, hi: float = math.inf, *, lo_open=False):
    v = float(value)
    ok = (v > lo if lo_open else v >= lo) and v <= hi
    if not (math.isfinite(v) and ok):
        lb = '(' if lo_open else '['
        raise ValueError(f'{name} must be finite and in {lb}{lo}, {hi}], got {value!r}')
    return v


def _check_vector(values, grid: HexGrid, name: str, *, finite=True) -> np.ndarray:
    v = np.asarray(values, dtype=np.float64)
    if v.shape not in ((grid.n_cells,), grid.shape):
        raise ValueError(f'{name} must have shape ({grid.n_cells},), got {v.shape}')
    v = v.reshape(-1)
    if finite and not np.all(np.isfinite(v)):
        raise ValueError(f'{name} must be finite')
    return v


def _check_home(home, grid: HexGrid):
    if home is None:
        return None
    h = np.asarray(home, dtype=np.float64)
    if h.shape != (grid.n_states,):
        raise ValueError(
            f'home must have shape ({grid.n_states},) (one cost per state), got {h.shape}'
        )
    if np.any(np.isnan(h)) or h.min() < 0.0:
        raise ValueError('home must be >= 0 (inf where the base is unreachable), not NaN')
    return h


def _check_comm(comm_range, constraint) -> tuple[float, str]:
    if constraint not in COMM_CONSTRAINTS:
        raise ValueError(f'constraint must be one of {COMM_CONSTRAINTS}, got {constraint!r}')
    r = float(comm_range)
    if math.isnan(r) or r < 0.0:
        raise ValueError(f'comm_range must be >= 0 [cells] (0 or inf: unlimited), got {r!r}')
    return (math.inf if r == 0.0 else r), constraint


def _check_margins(range_margins, n_mates: int) -> np.ndarray:
    m = np.asarray(range_margins, dtype=np.float64).reshape(-1)
    if m.size == 0:
        return np.zeros(n_mates)
    if m.size != n_mates or not np.all(np.isfinite(m)) or m.min() < 0.0:
        raise ValueError(
            f'range_margins must hold one finite margin >= 0 [cells] per teammate '
            f'({n_mates}), got {range_margins!r}'
        )
    return m


class _Common(NamedTuple):
    """Validated inputs shared by :func:`plan` and :func:`refuel_step`."""

    grid: HexGrid
    succ: np.ndarray
    s0: int
    costs: np.ndarray
    region: np.ndarray
    home: np.ndarray | None
    forbidden: np.ndarray  # (n_cells,) bool: teammates' cells and the extra forbidden cells
    mates_xy: np.ndarray  # (m, 2)
    margins: np.ndarray  # (m,) [cells]: how far inside R a cell other than the agent's stays
    comm_range: float
    constraint: str


def _common(
    grid, succ, s0, costs, region, home, teammates, forbidden, comm_range, constraint, margins=()
):
    grid = check_hex_grid(grid)
    succ = _check_succ(succ, grid)
    s0 = _check_state(s0, grid)
    costs = _check_costs(costs)
    region = check_mask(region, grid, 'region')
    home = _check_home(home, grid)
    mates = check_cell_list(teammates, grid, 'teammates')
    extra = check_cell_list(forbidden, grid, 'forbidden')
    comm_range, constraint = _check_comm(comm_range, constraint)
    margins = _check_margins(margins, mates.size)
    forb = np.zeros(grid.n_cells, dtype=bool)
    forb[mates] = True
    forb[extra] = True
    if forb[s0 // N_HEADINGS]:
        raise ValueError(
            f'teammates/forbidden must not hold the agent\'s own cell {s0 // N_HEADINGS}'
        )
    return _Common(
        grid,
        succ,
        s0,
        costs,
        region,
        home,
        forb,
        _centres(grid)[mates],
        margins,
        comm_range,
        constraint,
    )


# ----------------------------------------------------------------------------- engine


@functools.lru_cache(maxsize=MAX_HORIZON)
def sequences(horizon: int) -> np.ndarray:
    """``(3^T, T)`` int64: every action sequence, lexicographic (F < L < R, first action first)."""
    seq = np.array(list(itertools.product(range(3), repeat=_check_horizon(horizon))), np.int64)
    seq.setflags(write=False)
    return seq


@functools.lru_cache(maxsize=8)
def _centres(grid: HexGrid) -> np.ndarray:
    xy = grid.centres()
    xy.setflags(write=False)
    return xy


def _in_range(c: _Common, cells: np.ndarray) -> np.ndarray:
    """Range constraint (5-6) at ``cells`` (any shape), against the teammates' current cells:
    ``d <= R`` at the agent's own cell, ``d <= R - margin`` elsewhere (module docstring)."""
    if c.constraint == 'none' or c.mates_xy.shape[0] == 0 or math.isinf(c.comm_range):
        return np.ones(cells.shape, dtype=bool)
    uniq, inverse = np.unique(cells, return_inverse=True)  # a plan tree holds few cells
    xy = _centres(c.grid)[uniq]
    d = np.hypot(xy[:, None, 0] - c.mates_xy[:, 0], xy[:, None, 1] - c.mates_xy[:, 1])
    moved = (uniq != c.s0 // N_HEADINGS)[:, None]
    limit = c.comm_range * (1.0 + RANGE_RTOL) - np.where(moved, c.margins, 0.0)
    within = d <= limit  # (n_unique, m)
    ok = within.all(axis=1) if c.constraint == 'all' else within.any(axis=1)
    return ok[inverse].reshape(cells.shape)


def _rollout(c: _Common, seq: np.ndarray) -> np.ndarray:
    """``(N, T)`` states entered by each action sequence from ``s0``, NO_STATE from the first
    impossible action on."""
    n_seq, t_len = seq.shape
    states = np.empty((n_seq, t_len), dtype=np.int64)
    cur = np.full(n_seq, c.s0, dtype=np.int64)
    for k in range(t_len):
        nxt = c.succ[cur, seq[:, k]]
        states[:, k] = np.where(cur == NO_STATE, NO_STATE, nxt)
        cur = states[:, k]
    return states


def _region_ok(c: _Common, cells: np.ndarray):
    """The region constraint per entered state, and the index of each sequence's first move.

    ``cells`` is ``(N, T)``.  When the region holds the agent's own cell, ``first`` is None.
    Otherwise the agent gives way (module docstring): the states before its first move (turns
    in its own cell) are allowed, and ``first`` is the index of the first action that enters
    another cell (``T`` if none does).
    """
    here = c.s0 // N_HEADINGS
    inside = c.region[cells]
    if c.region[here]:
        return inside, None
    moved = np.cumsum(cells != here, axis=1) > 0
    first = np.where(moved.any(axis=1), moved.argmax(axis=1), cells.shape[1])
    return inside | ~moved, first


def _earliest(keep: np.ndarray, first: np.ndarray | None, pool: np.ndarray) -> np.ndarray:
    """``keep`` restricted to the sequences of ``pool & keep`` that leave first (give way)."""
    if first is None:
        return keep
    cand = pool & keep
    if not cand.any():
        return keep
    return keep & (first == first[cand].min())


def _choose(values: np.ndarray, scale: np.ndarray, mask: np.ndarray) -> int:
    """Index of the first ``mask`` entry within the tie tolerance of the masked minimum."""
    v = np.where(mask, values, np.inf)
    best = v.min()
    tol = TIE_RTOL * float(scale[mask].max())
    return int(np.flatnonzero(v <= best + tol)[0])


def _give_way_choice(c: _Common) -> HexDecision | None:
    """REFUEL on a going teammate's way: the earliest exit into the region, then the cheapest
    way home through it, ``sum c_o (to the exit) + home[exit state]``; None when boxed in."""
    seq = sequences(EXIT_ACTIONS)
    n_seq, t_len = seq.shape
    states = _rollout(c, seq)
    safe = np.where(states == NO_STATE, c.s0, states)
    cells = safe // N_HEADINGS
    inside, first = _region_ok(c, cells)
    upto = np.arange(t_len)[None, :] <= first[:, None]  # the actions up to the exit
    entered = (states != NO_STATE) & ~c.forbidden[cells] & inside
    # one row per way out: the sequences that differ only after the exit, the first of each
    # (F after the exit) stands for them all
    valid = (first < t_len) & (entered | ~upto).all(axis=1) & ((seq == 0) | upto).all(axis=1)
    at_exit = safe[np.arange(n_seq), np.minimum(first, t_len - 1)]
    value = (c.costs[seq] * upto).sum(axis=1) + c.home[at_exit]
    valid &= np.isfinite(value)
    ranged = (_in_range(c, cells) | ~upto).all(axis=1)
    for keep, reason in (
        (ranged, DecisionReason.REFUEL),
        (True, DecisionReason.REFUEL_RANGE_RELAXED),
    ):
        cand = valid & keep
        if cand.any():
            cand &= first == first[cand].min()
            i = int(np.argmin(np.where(cand, value, np.inf)))  # first of equal: F, L, R
            a = int(seq[i, 0])
            return HexDecision(
                a,
                HexMode.REFUEL,
                float(value[i]),
                readonly([states[i, 0]], np.int64),
                (a,),
                int(cand.sum()),
                reason,
            )
    return None


def _trail_bound(c: _Common, seq: np.ndarray, safe: np.ndarray) -> np.ndarray:
    """``(N, T)`` upper bound of the cost home from each planned state over the cells whose
    ``home`` is finite plus the plan's own cells up to that state (model A; module docstring).

    ``b_0 = home[s0]``; after action ``a_t`` into ``s_t``:
    ``b_t = min(home[s_t], undo(a_t) + b_{t-1})``, where a turn is undone by the opposite turn
    and a move F from ``(c, h)`` by turning about in the new cell (three turns) and moving back
    into ``c``, arriving at ``(c, h + 3)``: ``about + c_F + min(home[(c, h + 3)], about +
    b_{t-1})``.  Every term is the cost of a walk over cells the agent will have stood in, so
    ``b_t`` bounds the way home from above whenever ``home`` does.
    """
    n_seq, t_len = seq.shape
    about = 3.0 * min(c.costs[1], c.costs[2])
    undo_turn = np.array([math.inf, c.costs[2], c.costs[1]])
    out = np.empty((n_seq, t_len))
    prev_state = np.full(n_seq, c.s0, dtype=np.int64)
    prev = np.full(n_seq, c.home[c.s0])
    for k in range(t_len):
        a = seq[:, k]
        turned_about = (prev_state // N_HEADINGS) * N_HEADINGS + (
            prev_state % N_HEADINGS + N_HEADINGS // 2
        ) % N_HEADINGS
        moved_back = about + c.costs[0] + np.minimum(c.home[turned_about], about + prev)
        back = np.where(a == 0, moved_back, undo_turn[a] + prev)
        out[:, k] = np.minimum(c.home[safe[:, k]], back)
        prev, prev_state = out[:, k], safe[:, k]
    return out


def _refuel_choice(c: _Common) -> HexDecision:
    leave = not c.region[c.s0 // N_HEADINGS]
    if leave:
        d = _give_way_choice(c)
        if d is not None:
            return d
    nxt = c.succ[c.s0]
    ok = nxt != NO_STATE
    safe = np.where(ok, nxt, c.s0)
    cell = safe // N_HEADINGS
    ok &= ~c.forbidden[cell]
    to_home = c.costs + c.home[safe]
    ok &= np.isfinite(to_home)
    closer = ok & (c.home[safe] < c.home[c.s0])
    if (closer & c.region[cell]).any():  # progress first (module docstring)
        ok = closer
    rungs = (
        (c.region[cell] & _in_range(c, cell), DecisionReason.REFUEL),
        (c.region[cell], DecisionReason.REFUEL_RANGE_RELAXED),
        (np.ones(3, dtype=bool), DecisionReason.REFUEL_REGION_RELAXED),
    )
    for keep, reason in rungs[2:] if leave else rungs:
        cand = ok & keep
        if cand.any():
            a = int(np.argmin(np.where(cand, to_home, np.inf)))  # first of equal costs: F, L, R
            return HexDecision(
                a,
                HexMode.REFUEL,
                float(to_home[a]),
                readonly([nxt[a]], np.int64),
                (a,),
                int(cand.sum()),
                reason,
            )
    return _no_action(HexMode.REFUEL)


def _no_action(mode: HexMode) -> HexDecision:
    return HexDecision(
        NO_ACTION, mode, math.inf, readonly([], np.int64), (), 0, DecisionReason.BOXED_IN
    )


# ----------------------------------------------------------------------------- coverage term


@functools.lru_cache(maxsize=8)
def _distance_kernels(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Per source-row parity: centre distance of every (row, col) offset of a grid, as a
    ``(2 height - 1, 2 width - 1)`` array indexed ``[d_row + height - 1, d_col + width - 1]``."""
    dr, dc = np.meshgrid(
        np.arange(-(height - 1), height), np.arange(-(width - 1), width), indexing='ij'
    )
    out = []
    for parity in (0, 1):
        dx = dc + 0.5 * (((parity + dr) & 1) - parity)
        k = np.hypot(dx, dr * ROW_HEIGHT)
        k.setflags(write=False)
        out.append(k)
    return out[0], out[1]


def _check_region_cells(region_cells, grid: HexGrid) -> np.ndarray:
    r = np.asarray(region_cells)
    if r.dtype == bool:
        return check_mask(r, grid, 'region_cells')
    mask = np.zeros(grid.n_cells, dtype=bool)
    mask[check_cell_list(r, grid, 'region_cells')] = True
    return mask


def coverage_terms(grid, region_cells, phi, normalised=False) -> np.ndarray:
    """The DP's coverage term (5-4) (without ``lam^k``) of every cell.

    Parameters
    ----------
    grid : HexGrid
    region_cells : (k,) int or (n_cells,) bool
        The cells of ``V``: the agent's unlimited Voronoi cell at decision time (O5-8).
    phi : (n_cells,) array_like
        Density (5-2), finite, >= 0.
    normalised : bool
        Divide by ``M_V = sum_{q in V} phi(q)`` (E31, O5-8).

    Returns
    -------
    (n_cells,) ndarray
        ``g_c(c) = sum_{q in V} |q - c| phi(q)`` [cells x density] (or its ``/ M_V``), >= 0;
        all 0 when ``M_V`` vanishes (an empty ``V`` or ``phi = 0`` on it).
    """
    grid = check_hex_grid(grid)
    v = _check_region_cells(region_cells, grid)
    phi = _check_vector(phi, grid, 'phi')
    if phi.min() < 0.0:
        raise ValueError('phi must be >= 0')
    w = np.where(v, phi, 0.0).reshape(grid.shape)
    mass = float(w.sum())
    if not mass > MIN_MASS:
        return np.zeros(grid.n_cells)
    h, wd = grid.shape
    out = np.zeros(grid.shape)
    for parity, kern in enumerate(_distance_kernels(grid.width, grid.height)):
        part = np.zeros(grid.shape)
        part[parity::2] = w[parity::2]
        if part.any():
            out += fftconvolve(part, kern, mode='full')[h - 1 : 2 * h - 1, wd - 1 : 2 * wd - 1]
    # FFT rounding is ~1e-16 of the largest term; a sum of distances times densities is >= 0
    out = np.maximum(out, 0.0).reshape(-1)
    return out / mass if normalised else out


# ----------------------------------------------------------------------------- public API


def decide(
    succ,
    s0,
    *,
    grid,
    costs,
    fuel,
    region,
    zeta,
    gc,
    w_e,
    w_c,
    lam,
    mu,
    horizon,
    teammates=(),
    comm_range=math.inf,
    constraint='none',
    home=None,
    mu_f=1.2,
    t_ref=5.0,
    forbidden=(),
    trail=False,
    range_margins=(),
) -> HexDecision:
    """One NORMAL-mode decision: the DP (5-5)-(5-7)* over every action sequence.

    Parameters
    ----------
    succ : (n_states, 3) int
        Successor table (:func:`coopsearch_agent.core.hex.graph.transitions` on the known map).
    s0 : int
        Current state ``6 c + h``.
    grid : HexGrid
    costs : (3,) float
        ``c_o`` of F, L, R (:func:`~coopsearch_agent.core.hex.graph.action_model` ``.cost``).
    fuel : float
        Current fuel ``f_i(k)`` >= 0 (only used with ``home``).
    region : (n_cells,) bool
        The agent's limited-range Voronoi cell ``V_i^r`` at decision time.
    zeta : (n_cells,) float
        Uncertainty after this step's ageing, finite, >= 0.
    gc : (n_cells,) float
        Coverage term of every cell (:func:`coverage_terms`); it must be finite at every cell a
        feasible sequence of the rung used enters (NaN elsewhere is allowed).
    w_e, w_c : float
        Weights (>= 0) of exploration and coverage (L1962: 0.9, 0.1).
    lam : float
        Discount in (0, 1] (L1962: 1).
    mu : float
        In-plan reduction of a visited cell's zeta, in (0, 1] (5-1: 0.5).
    horizon : int
        ``T`` in [1, :data:`MAX_HORIZON`] (L1958: 4).
    teammates : (m,) int, optional
        Teammates' current cells: never entered; the range constraint's positions.
    comm_range : float
        ``R`` [cells, Euclidean], >= 0; 0 or inf: unlimited (as ``hex.comm_range``).
    constraint : {'none', 'all', 'any'}
        The range rule (5-6); the agent core maps ``hex.comm_constraint`` onto it and
        ``range_margins``.
    home : (n_states,) float, optional
        Cost from every state to the base (inf: unreachable); None: no fuel rule.
    mu_f, t_ref : float
        Fuel rule ``mu_f home[s'] + t_ref <= fuel after the action`` (L1956: 1.2, 5).
    forbidden : (k,) int, optional
        More cells never to enter.
    trail : bool
        The fuel rule's cost home at each planned state is the trail bound
        (``_trail_bound``, model A only) instead of ``home[s']``: with ``home`` over the
        visited cells only (``hex.fuel_estimate: visited``), the plan's own new cells get a
        finite, still upper, cost.
    range_margins : (m,) float, optional
        Per teammate, how far inside ``R`` [cells] every planned cell other than the agent's
        own must be (module docstring, "Range margins"); empty: all 0, (5-6) as printed.

    Returns
    -------
    HexDecision
    """
    c = _common(
        grid,
        succ,
        s0,
        costs,
        region,
        home,
        teammates,
        forbidden,
        comm_range,
        constraint,
        range_margins,
    )
    g = c.grid
    f0 = _check_float(fuel, 'fuel', 0.0)
    zeta = _check_vector(zeta, g, 'zeta')
    if zeta.min() < 0.0:
        raise ValueError('zeta must be >= 0')
    gc = _check_vector(gc, g, 'gc', finite=False)
    w_e = _check_float(w_e, 'w_e', 0.0)
    w_c = _check_float(w_c, 'w_c', 0.0)
    lam = _check_float(lam, 'lam', 0.0, 1.0, lo_open=True)
    mu = _check_float(mu, 'mu', 0.0, 1.0, lo_open=True)
    mu_f = _check_float(mu_f, 'mu_f', 0.0)
    t_ref = _check_float(t_ref, 't_ref', 0.0)
    horizon = _check_horizon(horizon)
    if not c.region[c.s0 // N_HEADINGS]:  # giving way: plan far enough to turn and leave
        horizon = max(horizon, EXIT_ACTIONS)
    seq = sequences(horizon)
    n_seq, t_len = seq.shape

    # --- roll every sequence out: states (N, T), NO_STATE after the first impossible move
    states = _rollout(c, seq)
    exists = (states != NO_STATE).all(axis=1)
    safe = np.where(states == NO_STATE, c.s0, states)
    cells = safe // N_HEADINGS
    basic = exists & ~c.forbidden[cells].any(axis=1)
    inside, first = _region_ok(c, cells)
    in_region = inside.all(axis=1)
    if first is not None:
        in_region &= first < t_len  # giving way: the plan must leave the cell
    in_range = _in_range(c, cells).all(axis=1)
    if c.home is None:
        fuel_ok = np.ones(n_seq, dtype=bool)
    else:
        left = f0 - np.cumsum(c.costs[seq], axis=1)
        bound = _trail_bound(c, seq, safe) if trail else c.home[safe]
        fuel_ok = (mu_f * bound + t_ref <= left).all(axis=1)

    # --- values: in-plan zeta is mu^(earlier visits of the cell on this plan) zeta
    earlier = np.tril(np.ones((t_len, t_len), dtype=bool), -1)  # [k, j]: j < k
    visits = ((cells[:, :, None] == cells[:, None, :]) & earlier).sum(axis=2)
    z_plan = zeta[cells] * mu**visits
    g_c = gc[cells]
    unknown = ~np.isfinite(g_c)  # only an error where a chosen rung's sequence uses it
    no_gc = unknown.any(axis=1)
    g_c = np.where(unknown, 0.0, g_c)
    disc = lam ** np.arange(1, t_len + 1, dtype=np.float64)
    values = ((-w_e * z_plan + w_c * g_c) * disc).sum(axis=1)
    scale = ((w_e * z_plan + w_c * np.abs(g_c)) * disc).sum(axis=1)

    rungs = (
        (in_region & in_range, DecisionReason.DP),
        (in_region, DecisionReason.DP_RANGE_RELAXED),
        (np.ones(n_seq, dtype=bool), DecisionReason.DP_REGION_RELAXED),
    )
    for j, (keep, reason) in enumerate(rungs):
        if j < 2:  # the rungs that keep the region: giving way, leave as early as possible
            keep = _earliest(keep, first, basic)
        ok = basic & keep & fuel_ok
        if ok.any():
            if (ok & no_gc).any():
                raise ValueError('gc must be finite at every cell a feasible sequence enters')
            i = _choose(values, scale, ok)
            return HexDecision(
                int(seq[i, 0]),
                HexMode.NORMAL,
                float(values[i]),
                readonly(states[i]),
                tuple(int(a) for a in seq[i]),
                int(ok.sum()),
                reason,
            )
        if c.home is not None and (basic & keep).any():
            return _refuel_choice(c)  # only the fuel rule fails on this rung: go home
    return _no_action(HexMode.NORMAL)


def refuel_step(
    succ,
    s0,
    *,
    grid,
    costs,
    region,
    home,
    teammates=(),
    comm_range=math.inf,
    constraint='none',
    forbidden=(),
    range_margins=(),
) -> HexDecision:
    """One REFUEL-mode decision (5-8)-(5-11): the next action on the way home.

    Minimises ``c_o(u) + home[s']`` over single actions that keep region and range, else region
    only, else neither (never into blocked or teammates' cells, never to a state with
    ``home = inf``); ties F, L, R.  The agent core decides when REFUEL starts and ends (at the
    base it switches to REFUELLING); this only chooses.

    Parameters
    ----------
    succ, s0, grid, costs, region, teammates, comm_range, constraint, forbidden, range_margins
        As in :func:`decide`.
    home : (n_states,) float
        Cost from every state to the base (inf: unreachable).

    Returns
    -------
    HexDecision
        Mode REFUEL; :data:`NO_ACTION` if no action qualifies.
    """
    if home is None:
        raise ValueError('home must be given: (n_states,) cost to the base')
    c = _common(
        grid,
        succ,
        s0,
        costs,
        region,
        home,
        teammates,
        forbidden,
        comm_range,
        constraint,
        range_margins,
    )
    return _refuel_choice(c)
