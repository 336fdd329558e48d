"""Rolling-horizon dynamic-programming search planner (thesis chapter 3, eqs. 3-3 to 3-12).

At every decision step an agent in state ``(x, y, heading_index)`` expands the full tree
of ``3**T`` turn sequences over the horizon ``T`` with the very :class:`MotionModel` the
simulator uses, scores every path with the single-step gain (3-4)/(3-12)

    g_tau = lambda**(tau - 1) * delta_tau * sum_{q in Omega_tau} rho_tau(q) * v_tau(q),

and executes the first turn of the best path (rolling horizon, 3-6).  Because the model is
deterministic (the expectation in 3-3 is over the target maps only, which enter through the
cell values), the DP recursion ``J = max_u (g + J')`` equals the maximum over all leaves of
the summed path gain, so the tree is scored leaf-wise.

* ``Omega_tau`` is every cell the square footprint covers while moving from step ``tau-1``
  to ``tau`` (ERRATA 6), exactly :meth:`MotionModel.swept_cells`.
* ``v_tau(q)`` is the cell value (the not-yet-found targets' probabilities summed, or an
  uncertainty map) after the looks the *same* path already took at ``q``: a cell swept ``m``
  times earlier on the path is worth ``sum_i f^m(p_i(q))``, where ``f`` is the caller's
  after-look function (:func:`dempster_after_look`, :func:`miss_posterior_after_look`).
  No cell is counted twice at its prior value.
* ``rho_tau(q)`` in [0, 1] is the cooperation discount (3-10, 3-11), built by
  :mod:`coopsearch_agent.core.cooperation`; 1 without cooperation.

Two implementations share the path ordering and the selection rule:
:func:`plan_vectorised` (level-by-level array expansion of the whole tree, no per-path
Python loop; the production path) and :func:`plan_recursive` (the thesis's recursive
function, for tests and the benchmark).  :func:`plan_joint` expands the joint tree of the
whole team ("fully cooperative", section 3.4.2.2) with the same engine.

Path order and ties: the children of a node are ordered by turn ``-1, 0, +1``, earlier steps
are more significant, so path ``p`` of the tree has turn digits ``p`` in base 3.  The chosen
path is the lowest-index one whose value is within :data:`TIE_RTOL` (relative) of the best,
so equal-valued alternatives (e.g. an all-zero map) are broken identically in every run and
by both implementations, whatever the floating-point summation order.

Feasibility: a step whose end point leaves the grid is infeasible, and a path with an
infeasible step is never chosen while some fully feasible path exists.  Otherwise (an agent
boxed in near a corner) the planner picks among the paths with the longest feasible prefix by
prefix value; if even every first move leaves the grid, it returns the first move whose end
point is closest to the grid centre (the simulator then clips the move).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from coopsearch_agent.core.search import tree_kernel
from coopsearch_agent.core.search.motion import TURNS, MotionModel
from coopsearch_agent.core.types import readonly

#: Largest single-agent horizon accepted (3**10 = 59049 leaves).
MAX_HORIZON = 10
#: Largest number of tree levels (agents * horizon) of a joint tree (3**14 ~ 4.8 M leaves).
MAX_JOINT_LEVELS = 14
#: Paths whose value is within this relative distance of the best count as tied; far above
#: the ~1e-16 summation-order noise, far below any meaningful gain difference.
TIE_RTOL = 1e-12

_TURNS = np.asarray(TURNS, dtype=np.int64)

AfterLook = Callable[[np.ndarray], np.ndarray]


# ----------------------------------------------------------------------------- after-look


def dempster_after_look(mu: float) -> AfterLook:
    """After-look map for Dempster uncertainty maps (3-7): ``zeta -> mu * zeta``.

    Parameters
    ----------
    mu : float
        Uncertainty reduction rate in (0, 1).
    """
    mu = float(mu)
    if not 0.0 < mu < 1.0:
        raise ValueError(f'mu must be in (0, 1), got {mu!r}')

    def after_look(values):
        return mu * values

    return after_look


def miss_posterior_after_look(true_positive: float, false_positive: float) -> AfterLook:
    """After-look map for Bayesian probability maps: the posterior after a miss.

    ``p -> p (1 - g) / (p (1 - g) + (1 - p)(1 - e))`` with ``g`` = P(detect | target) and
    ``e`` = P(detect | no target).  Why the miss posterior and not the expected posterior:
    the expected posterior of a Bayesian map equals the prior (it is a martingale), so it
    would value a second look at a cell exactly like the first.  The miss posterior is what
    the map becomes in the likely outcome (no detection; a detection ends the search of that
    target anyway), and it gives the diminishing return that keeps a path from re-sweeping
    a cell.  It is monotone in ``p``, maps [0, 1] into [0, 1], and lowers ``p`` when
    ``g > e``.

    Parameters
    ----------
    true_positive : float
        ``g`` in (0, 1].
    false_positive : float
        ``e`` in [0, 1), with ``e < g``.
    """
    g = float(true_positive)
    e = float(false_positive)
    if not 0.0 < g <= 1.0:
        raise ValueError(f'true_positive must be in (0, 1], got {true_positive!r}')
    if not 0.0 <= e < 1.0:
        raise ValueError(f'false_positive must be in [0, 1), got {false_positive!r}')
    if not e < g:
        raise ValueError(f'false_positive must be < true_positive, got {e!r} >= {g!r}')

    def after_look(p):
        num = p * (1.0 - g)
        den = num + (1.0 - p) * (1.0 - e)
        # den == 0 only when p == 1 and g == 1: a sure target surely seen; value 0 after.
        return np.divide(num, den, out=np.zeros_like(num, dtype=float), where=den > 0.0)

    return after_look


# ----------------------------------------------------------------------------- results


@dataclass(frozen=True, eq=False)
class Plan:
    """Result of one planning decision.

    Attributes
    ----------
    turn : int
        Action to execute now, one of :data:`TURNS`.
    turns : tuple of int
        The best plan, ``T`` turns (``turns[0] == turn``).
    positions : (T, 2) ndarray
        Predicted positions ``(x, y)`` [cells] at the end of each planned step (read-only).
    headings : (T,) ndarray of int
        Predicted heading indices after each planned step (read-only).
    expected_gain : float
        Value of the plan (sum of the weighted single-step gains); for :func:`plan_joint` the
        value of the team's joint plan.  0 when no first move is feasible.
    n_feasible_steps : int
        Leading steps of the plan that stay in the grid (``T`` normally).
    path_index : int
        Index of the chosen path in the tree ordering (turn digits in base 3).
    n_paths : int
        Number of leaves scored.
    joint_turns : (n_agents, T) ndarray of int or None
        For :func:`plan_joint`, every agent's planned turns (team order).
    """

    turn: int
    turns: tuple
    positions: np.ndarray
    headings: np.ndarray
    expected_gain: float
    n_feasible_steps: int
    path_index: int
    n_paths: int
    joint_turns: Optional[np.ndarray] = field(default=None)

    @property
    def feasible(self) -> bool:
        """True when the whole plan stays in the grid."""
        return self.n_feasible_steps == len(self.turns)


# ----------------------------------------------------------------------------- validation


def _check_horizon(horizon) -> int:
    if isinstance(horizon, (bool, np.bool_)) or int(horizon) != horizon:
        raise ValueError(f'horizon must be an integer in [1, {MAX_HORIZON}], got {horizon!r}')
    horizon = int(horizon)
    if not 1 <= horizon <= MAX_HORIZON:
        raise ValueError(f'horizon must be an integer in [1, {MAX_HORIZON}], got {horizon!r}')
    return horizon


def _check_model(model) -> MotionModel:
    if not isinstance(model, MotionModel):
        raise ValueError(f'model must be a MotionModel, got {type(model).__name__}')
    return model


def _check_states(model: MotionModel, states, name: str) -> tuple:
    """``(x, y, heading_index)`` or ``(N, 3)`` -> three ``(N,)`` arrays (heading as int)."""
    _check_model(model)
    if isinstance(states, tuple) and len(states) == 3:  # one state: the same checks, scalar
        try:
            x, y, h = (float(v) for v in states)
        except (TypeError, ValueError):
            pass  # not three numbers: the array checks below say what is wrong
        else:
            if math.isfinite(x) and math.isfinite(y) and math.isfinite(h):
                if h == round(h) and 0 <= h < model.n_headings and model.inside(x, y):
                    return np.array([x]), np.array([y]), np.array([int(h)], dtype=np.int64)
    arr = np.asarray(states, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(
            f'{name} must be (x, y, heading_index) or an (N, 3) array, '
            f'got shape {np.shape(states)}'
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f'{name} must be finite')
    x, y, h = arr[:, 0], arr[:, 1], arr[:, 2]
    if np.any(h != np.round(h)) or np.any(h < 0) or np.any(h >= model.n_headings):
        raise ValueError(
            f'{name} heading_index must be an integer in [0, {model.n_headings}), got {h.tolist()}'
        )
    if not np.all(model.inside(x, y)):
        raise ValueError(
            f'{name} positions must lie in the grid x in [0, {model.width}), '
            f'y in [0, {model.height}), got {arr[:, :2].tolist()}'
        )
    return x.copy(), y.copy(), h.astype(np.int64)


def _check_maps(model: MotionModel, maps) -> np.ndarray:
    arr = np.asarray(maps, dtype=float)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[1:] != (model.height, model.width):
        raise ValueError(
            f'maps must be (H, W) or (M, H, W) with (H, W) = '
            f'({model.height}, {model.width}), got shape {np.shape(maps)}'
        )
    if not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
        raise ValueError('maps must be finite and >= 0')
    return arr


def _check_rho(model: MotionModel, rho, horizon: int) -> Optional[np.ndarray]:
    if rho is None:
        return None
    arr = np.asarray(rho, dtype=float)
    if arr.shape != (horizon, model.height, model.width):
        raise ValueError(
            f'rho must have shape (horizon, H, W) = '
            f'({horizon}, {model.height}, {model.width}), got {arr.shape}'
        )
    if not np.all(np.isfinite(arr)) or np.any(arr < 0.0) or np.any(arr > 1.0):
        raise ValueError('rho must lie in [0, 1]')
    return arr


def _step_weights(horizon: int, discount, delta) -> np.ndarray:
    """``lambda**(tau-1) * delta_tau`` for tau = 1..T (3-4); the first step is undiscounted,
    which only rescales the thesis's absolute ``lambda**k`` and leaves the argmax alone."""
    if np.ndim(delta) == 0:  # the common case, computed once
        return _scalar_step_weights(horizon, float(discount), float(delta)).copy()
    return _step_weights_array(horizon, discount, delta)


@functools.lru_cache(maxsize=256)
def _scalar_step_weights(horizon: int, discount: float, delta: float) -> np.ndarray:
    return readonly(_step_weights_array(horizon, discount, delta))


def _step_weights_array(horizon: int, discount, delta) -> np.ndarray:
    lam = float(discount)
    if not 0.0 < lam <= 1.0:
        raise ValueError(f'discount (lambda) must be in (0, 1], got {discount!r}')
    d = (
        np.broadcast_to(np.asarray(delta, dtype=float), (horizon,))
        if np.ndim(delta) == 0
        else np.asarray(delta, dtype=float)
    )
    if d.shape != (horizon,):
        raise ValueError(f'delta must be a scalar or have shape ({horizon},), got {d.shape}')
    if not np.all(np.isfinite(d)) or np.any(d < 0.0) or np.any(d > 1.0):
        raise ValueError(f'delta must lie in [0, 1], got {d.tolist()}')
    return lam ** np.arange(horizon, dtype=float) * d


# ----------------------------------------------------------------------------- value table


def value_table(maps, after_look: AfterLook, n_looks: int) -> np.ndarray:
    """Cell values after ``m`` earlier looks, ``m = 0 .. n_looks-1``.

    Parameters
    ----------
    maps : (M, H, W) or (H, W) array_like
        One map per not-yet-found target (probabilities), or one uncertainty map.
    after_look : callable
        Vectorised map from a cell's value to its value after one look.
    n_looks : int
        Depth of the table (the planner needs ``T`` for one agent, ``n * T`` jointly).

    Returns
    -------
    (n_looks, H, W) ndarray
        ``V[m] = sum_i f^m(maps[i])``.
    """
    arr = np.asarray(maps, dtype=float)
    if arr.ndim == 2:
        arr = arr[None]
    if not callable(after_look):
        raise ValueError('after_look must be a callable')
    if int(n_looks) < 1:
        raise ValueError(f'n_looks must be >= 1, got {n_looks!r}')
    out = np.empty((int(n_looks),) + arr.shape[1:])
    cur = arr
    for m in range(int(n_looks)):
        if m:
            cur = np.asarray(after_look(cur), dtype=float)
            if cur.shape != arr.shape or not np.all(np.isfinite(cur)):
                raise ValueError('after_look must return finite values of its input shape')
        out[m] = cur.sum(axis=0)
    return out


# ----------------------------------------------------------------------------- swept cells


def segment_cells(model: MotionModel, x0, y0, x1, y1) -> np.ndarray:
    """Vectorised :meth:`MotionModel.swept_cells` for many segments at once.

    Parameters
    ----------
    x0, y0, x1, y1 : (N,) array_like
        Segment start and end points [cells].

    Returns
    -------
    (N, E) ndarray of int64
        Flat indices of the cells each segment sweeps, one row per segment, ``-1`` for
        padding and for footprint cells outside the grid.  Row ``i`` holds (with repeats)
        exactly the set ``model.swept_cells(x0[i], y0[i], x1[i], y1[i])``.
    """
    rows, cols, keep = _segment_rows_cols(
        model, *(np.atleast_1d(np.asarray(a, dtype=float)) for a in (x0, y0, x1, y1))
    )
    ok = keep & (rows >= 0) & (rows < model.height) & (cols >= 0) & (cols < model.width)
    return np.where(ok, rows * model.width + cols, -1)


def _segment_rows_cols(model: MotionModel, x0, y0, x1, y1):
    """Rows, columns and keep-mask ``(N, E)`` of the footprint cells swept by each segment."""
    row0, col0, valid, start, end = _swept_blocks(model, x0, y0, x1, y1)
    s = model.footprint
    off = np.arange(s, dtype=np.int64)
    rows = (row0[:, :, None, None] + off[None, None, :, None]).repeat(s, axis=3)
    cols = (col0[:, :, None, None] + off[None, None, None, :]).repeat(s, axis=2)
    rows = rows.reshape(len(x0), -1)
    cols = cols.reshape(len(x0), -1)
    keep = np.repeat(valid, s * s, axis=1) & _not_start_or_end(rows, cols, start, end, s)
    return rows, cols, keep


def _not_start_or_end(rows, cols, start, end, s):
    """Cells outside the start block, or inside the end block (swept_cells' rule)."""
    (sr, sc), (er, ec) = start, end
    in_start = (
        (rows >= sr[:, None])
        & (rows < sr[:, None] + s)
        & (cols >= sc[:, None])
        & (cols < sc[:, None] + s)
    )
    in_end = (
        (rows >= er[:, None])
        & (rows < er[:, None] + s)
        & (cols >= ec[:, None])
        & (cols < ec[:, None] + s)
    )
    return ~in_start | in_end


def _crossing_times(p0, p1, s):
    """Times in [0, 1] at which the block corner ``p - s/2 + 0.5`` crosses an integer,
    ``(N, K)``, padded with 1.0 (a repeat of the end time, removed by the dedupe)."""
    a = p0 - s / 2.0 + 0.5
    d = p1 - p0
    lo = np.minimum(a, a + d)
    hi = np.maximum(a, a + d)
    first = np.floor(lo) + 1.0
    n = np.maximum(np.ceil(hi) - first, 0.0).astype(np.int64)
    k_max = int(n.max()) if n.size else 0
    ks = first[:, None] + np.arange(k_max, dtype=float)[None, :]
    moving = d != 0.0
    ok = (np.arange(k_max)[None, :] < n[:, None]) & moving[:, None]
    safe_d = np.where(moving, d, 1.0)[:, None]
    return np.where(ok, (ks - a[:, None]) / safe_d, 1.0)


def _swept_blocks(model: MotionModel, x0, y0, x1, y1):
    """Footprint blocks a segment passes through, as :meth:`MotionModel.swept_cells` does.

    The block (lowest row and column of the snapped square) is constant between the times
    its corner crosses a cell boundary; it is evaluated at the midpoint of every interval
    between distinct crossing times, and at the end point.  Replicates swept_cells operation
    by operation so that the cells agree bit for bit.

    Returns
    -------
    row0, col0 : (N, M) ndarray of int64
        Block corners at the samples.
    valid : (N, M) ndarray of bool
        Which samples exist (segments have different numbers of crossings).
    start, end : tuple of two (N,) ndarrays
        ``(row, col)`` of the start and end blocks.
    """
    s = model.footprint
    t = np.concatenate(
        [
            np.zeros((len(x0), 1)),
            np.ones((len(x0), 1)),
            _crossing_times(x0, x1, s),
            _crossing_times(y0, y1, s),
        ],
        axis=1,
    )
    t = np.sort(np.clip(t, 0.0, 1.0), axis=1)
    dup = np.zeros(t.shape, dtype=bool)
    dup[:, 1:] = t[:, 1:] == t[:, :-1]
    t = np.sort(np.where(dup, np.inf, t), axis=1)  # distinct times first, then inf
    mid = (t[:, :-1] + t[:, 1:]) / 2.0
    valid = np.concatenate([np.isfinite(mid), np.ones((len(x0), 1), dtype=bool)], axis=1)
    mid = np.where(np.isfinite(mid), mid, 1.0)
    xs = np.concatenate([x0[:, None] + mid * (x1 - x0)[:, None], x1[:, None]], axis=1)
    ys = np.concatenate([y0[:, None] + mid * (y1 - y0)[:, None], y1[:, None]], axis=1)
    col0 = np.floor(xs - s / 2.0 + 0.5).astype(np.int64)
    row0 = np.floor(ys - s / 2.0 + 0.5).astype(np.int64)
    start = (
        np.floor(y0 - s / 2.0 + 0.5).astype(np.int64),
        np.floor(x0 - s / 2.0 + 0.5).astype(np.int64),
    )
    end = (row0[:, -1], col0[:, -1])
    return row0, col0, valid, start, end


# ----------------------------------------------------------------------------- tree engine


@dataclass(frozen=True)
class _Tree:
    value: np.ndarray  # (P,) prefix value of every leaf
    depth: np.ndarray  # (P,) number of leading feasible levels of every leaf
    levels: list  # per level: (agent, x1, y1, h1) arrays over that level's nodes
    n_agents: int
    horizon: int
    cells: Optional[list] = None  # per level: (N, E) flat grid indices swept, -1 off grid


def _window(model: MotionModel, x, y, horizon: int):
    """Box ``(r0, c0, n_rows, n_cols)`` holding every cell any path can sample.

    Not clipped to the grid: the off-grid part is padding whose value and discount are 0, so
    the hot loop needs no in-grid test.
    """
    reach = horizon * model.speed + model.footprint / 2.0 + 0.5
    c0 = int(np.floor(np.min(x) - reach)) - 1
    c1 = int(np.floor(np.max(x) + reach)) + 2
    r0 = int(np.floor(np.min(y) - reach)) - 1
    r1 = int(np.floor(np.max(y) + reach)) + 2
    return r0, c0, r1 - r0, c1 - c0


def _to_window(model: MotionModel, arr: np.ndarray, r0, c0, wh, ww) -> np.ndarray:
    """``(K, H, W)`` grid arrays -> ``(K, wh * ww + 1)`` window arrays, zero off the grid
    and in the extra last (dummy) slot."""
    out = np.zeros((arr.shape[0], wh, ww))
    gr0, gc0 = max(r0, 0), max(c0, 0)
    gr1, gc1 = min(r0 + wh, model.height), min(c0 + ww, model.width)
    if gr1 > gr0 and gc1 > gc0:
        out[:, gr0 - r0 : gr1 - r0, gc0 - c0 : gc1 - c0] = arr[:, gr0:gr1, gc0:gc1]
    return np.concatenate([out.reshape(arr.shape[0], -1), np.zeros((arr.shape[0], 1))], axis=1)


@functools.lru_cache(maxsize=64)
def _step_tables(model: MotionModel):
    """One step's displacement per heading, computed as :meth:`MotionModel.step` computes it
    (``x + speed * cos`` with ``x = 0``), and the heading change of each turn."""
    zero = np.zeros(model.n_headings)
    step_x, step_y, _ = model.step(zero, zero, np.arange(model.n_headings), 0)
    # writable (the kernel takes one array type), private to this module: never modified
    return step_x, step_y, _TURNS * model.turn_steps


@functools.lru_cache(maxsize=64)
def _step_lists(model: MotionModel):
    """:func:`_step_tables` as Python lists, for stepping one path."""
    return tuple(a.tolist() for a in _step_tables(model))


def _window_tables(model, xs, ys, horizon, maps, after_look, rho, n_looks):
    """The search window and the gain table in window coordinates.

    Returns ``(r0, c0, wh, ww, vr)``: window slot of grid cell (r, c) is
    ``(r - r0) * ww + (c - c0)``, and one extra last (dummy) slot; ``vr`` is
    ``(1 or T, n_looks, wh * ww + 1)``, ``rho_tau * V[m]`` per slot (zero off the grid and in
    the dummy slot), one table when there is no cooperation discount.
    """
    r0, c0, wh, ww = _window(model, xs, ys, horizon)
    # The value table only for the grid part of the window (after_look runs on real cells).
    gr0, gc0 = max(r0, 0), max(c0, 0)
    gr1, gc1 = min(r0 + wh, model.height), min(c0 + ww, model.width)
    n_loc = wh * ww + 1
    v_loc = np.zeros((n_looks, n_loc))
    v_win = v_loc[:, :-1].reshape(n_looks, wh, ww)
    if gr1 > gr0 and gc1 > gc0:
        v_win[:, gr0 - r0 : gr1 - r0, gc0 - c0 : gc1 - c0] = value_table(
            maps[:, gr0:gr1, gc0:gc1], after_look, n_looks
        )
    if rho is None or not np.any(rho != 1.0):  # no cooperation: the same table every step
        return r0, c0, wh, ww, v_loc[None]
    rho_loc = _to_window(model, rho, r0, c0, wh, ww)
    return r0, c0, wh, ww, v_loc[None, :, :] * rho_loc[:, None, :]


def _expand_tree(
    model, xs, ys, hs, horizon, maps, after_look, rho, weights, keep_cells=False
) -> _Tree:
    """Score the whole (joint) tree level by level with array operations.

    Level ``l`` moves agent ``l % n`` for its step ``tau = l // n``; every node carries the
    number of looks each window cell has had on its path (``counts``), so a child reads the
    after-look value of its swept cells in one gather.  Work and memory are O(3**levels * E)
    plus O(3**(levels-1) * window) for the counts.  A gain is summed left to right in
    ascending cell order (``cumsum``), as the recursive reference and the compiled kernel sum
    it, so the three agree bit for bit.
    """
    n = len(xs)
    n_levels = n * horizon
    r0, c0, wh, ww, vr3 = _window_tables(model, xs, ys, horizon, maps, after_look, rho, n_levels)
    n_loc = wh * ww + 1
    dummy = n_loc - 1  # slot for dropped samples; value 0
    s = model.footprint
    foot_r = np.repeat(np.arange(s), s)  # footprint offsets, row-major
    foot_c = np.tile(np.arange(s), s)

    # Phase 1: every node's position, level by level (sequential float accumulation, as the
    # simulator does it).  Level `lev` holds 3**(lev+1) nodes; node c's parent is c // 3.
    ax = [np.array([x]) for x in xs]
    ay = [np.array([y]) for y in ys]
    ah = [np.array([h], dtype=np.int64) for h in hs]
    step_x, step_y, turn_offsets = _step_tables(model)
    levels, seg0x, seg0y = [], [], []
    for lev in range(n_levels):
        a = lev % n
        h1 = ((ah[a][:, None] + turn_offsets[None, :]) % model.n_headings).ravel()
        x1 = np.repeat(ax[a], 3) + step_x[h1]
        y1 = np.repeat(ay[a], 3) + step_y[h1]
        seg0x.append(np.repeat(ax[a], 3))
        seg0y.append(np.repeat(ay[a], 3))
        levels.append((a, x1, y1, h1))
        for b in range(n):
            if b == a:
                ax[b], ay[b], ah[b] = x1, y1, h1
            else:
                ax[b], ay[b], ah[b] = np.repeat(ax[b], 3), np.repeat(ay[b], 3), np.repeat(ah[b], 3)

    # Phase 2: the window slots every edge sweeps, all levels in one batch.
    x0 = np.concatenate(seg0x)
    y0 = np.concatenate(seg0y)
    x1 = np.concatenate([lv[1] for lv in levels])
    y1 = np.concatenate([lv[2] for lv in levels])
    inside_all = model.inside(x1, y1)
    row0, col0, valid, start, end = _swept_blocks(model, x0, y0, x1, y1)
    n_seg = x0.size
    rows = (row0[:, :, None] + foot_r).reshape(n_seg, -1)
    cols = (col0[:, :, None] + foot_c).reshape(n_seg, -1)
    keep = np.repeat(valid, s * s, axis=1) & _not_start_or_end(rows, cols, start, end, s)
    loc_all = np.where(keep, (rows - r0) * ww + (cols - c0), dummy)
    loc_all.sort(axis=1)  # swept_cells order; repeats adjacent
    first_all = np.ones(loc_all.shape, dtype=bool)
    first_all[:, 1:] = loc_all[:, 1:] != loc_all[:, :-1]
    vr, tau_stride = vr3.ravel(), (vr3.shape[1] if vr3.shape[0] > 1 else 0)

    # Phase 3: look counts and gains, level by level.
    counts = np.zeros((1, n_loc), dtype=np.int16)
    value = np.zeros(1)
    depth = np.zeros(1, dtype=np.int64)
    kept = [] if keep_cells else None
    lo = 0
    for lev in range(n_levels):
        tau = lev // n
        n_child = 3 * value.size
        loc = loc_all[lo : lo + n_child]
        first = first_all[lo : lo + n_child]
        inside = inside_all[lo : lo + n_child]
        lo += n_child
        child = np.arange(n_child)[:, None]
        looks = counts[child // 3, loc].astype(np.intp)
        g = np.where(first, vr[(tau * tau_stride + looks) * n_loc + loc], 0.0)
        g = np.cumsum(g, axis=1)[:, -1]  # left to right, as the reference and the kernel
        pdepth = np.repeat(depth, 3)
        step_ok = (pdepth == lev) & inside
        value = np.repeat(value, 3) + np.where(step_ok, weights[tau] * g, 0.0)
        depth = pdepth + step_ok
        if keep_cells:  # for tests: window slots -> grid cells
            rr, cc = loc // ww + r0, loc % ww + c0
            on = (loc != dummy) & (rr >= 0) & (rr < model.height) & (cc >= 0) & (cc < model.width)
            kept.append(np.where(on, rr * model.width + cc, -1))
        if lev + 1 < n_levels:
            counts = np.repeat(counts, 3, axis=0)
            counts[child, loc] = looks + 1
    return _Tree(value, depth, levels, n, horizon, kept)


def _select(value: np.ndarray, depth: np.ndarray, min_depth: int = 1) -> Optional[int]:
    """Index of the chosen leaf: longest feasible prefix, then best value (ties within
    :data:`TIE_RTOL` go to the lowest index).  None when no leaf reaches ``min_depth``."""
    dmax = int(depth.max())
    if dmax < min_depth:
        return None
    v = np.where(depth == dmax, value, -np.inf)
    best = float(v.max())
    tol = TIE_RTOL * max(1.0, abs(best))
    return int(np.flatnonzero(v >= best - tol)[0])


def _digits(index: int, n_levels: int) -> np.ndarray:
    """Base-3 digits of a leaf index, most significant (first level) first."""
    out = np.zeros(n_levels, dtype=np.int64)
    for i in range(n_levels - 1, -1, -1):
        index, out[i] = divmod(index, 3)
    return out


def _centre_fallback(model: MotionModel, x: float, y: float, h: int) -> int:
    """Turn whose end point is closest to the grid centre (lowest turn wins ties)."""
    x1, y1, _ = model.step(x, y, h, _TURNS)
    d2 = (x1 - model.width / 2.0) ** 2 + (y1 - model.height / 2.0) ** 2
    return int(np.argmin(d2))


def _plan_from_digits(
    model,
    x,
    y,
    h,
    digits_own,
    value,
    depth,
    index,
    n_paths,
    joint=None,
    tree: Optional[_Tree] = None,
    agent: int = 0,
) -> Plan:
    turns = _TURNS[digits_own]
    pos = np.empty((len(turns), 2))
    head = np.empty(len(turns), dtype=np.int64)
    if tree is not None:  # read the states the tree computed
        n_levels = len(tree.levels)
        for tau in range(len(turns)):
            lev = tau * tree.n_agents + agent
            _, x1, y1, h1 = tree.levels[lev]
            node = index // 3 ** (n_levels - 1 - lev)
            pos[tau] = (x1[node], y1[node])
            head[tau] = h1[node]
    else:  # x + step_x[h] step by step, as the tree and MotionModel.step compute it
        step_x, step_y, turn_off = _step_lists(model)
        cx, cy, ch = float(x), float(y), int(h)
        for i, d in enumerate(digits_own):
            ch = (ch + turn_off[d]) % model.n_headings
            cx, cy = cx + step_x[ch], cy + step_y[ch]
            pos[i] = (cx, cy)
            head[i] = ch
    return Plan(
        turn=int(turns[0]),
        turns=tuple(int(u) for u in turns),
        positions=readonly(pos),
        headings=readonly(head),
        expected_gain=float(value),
        n_feasible_steps=int(depth),
        path_index=int(index),
        n_paths=int(n_paths),
        joint_turns=None if joint is None else readonly(joint),
    )


def _infeasible_plan(model, x, y, h, horizon, n_paths) -> Plan:
    first = _centre_fallback(model, x, y, h)
    digits = np.ones(horizon, dtype=np.int64)  # then straight on
    digits[0] = first
    index = int(np.sum(digits * 3 ** np.arange(horizon - 1, -1, -1)))
    return _plan_from_digits(model, x, y, h, digits, 0.0, 0, index, n_paths)


# ----------------------------------------------------------------------------- public planners


def _prepare(model, state, maps, horizon, after_look, rho, discount, delta):
    _check_model(model)
    horizon = _check_horizon(horizon)
    maps = _check_maps(model, maps)
    rho = _check_rho(model, rho, horizon)
    weights = _step_weights(horizon, discount, delta)
    if not callable(after_look):
        raise ValueError('after_look must be a callable')
    return horizon, rho, weights, maps


def plan_vectorised(
    model: MotionModel,
    state,
    maps,
    horizon: int,
    *,
    after_look: AfterLook,
    rho=None,
    discount: float = 1.0,
    delta=1.0,
) -> Plan:
    """Best turn sequence over the horizon, whole tree scored with array operations.

    Parameters
    ----------
    model : MotionModel
        The agents' kinematics (the simulator's).
    state : (3,) array_like
        ``(x, y, heading_index)`` of the planning agent, position in the grid [cells].
    maps : (H, W) or (M, H, W) array_like
        Cell values >= 0: the not-yet-found targets' probability maps, or an uncertainty map.
    horizon : int
        Look-ahead ``T`` in [1, :data:`MAX_HORIZON`].
    after_look : callable
        Vectorised value-after-one-look map (see :func:`dempster_after_look`,
        :func:`miss_posterior_after_look`).
    rho : (T, H, W) array_like, optional
        Cooperation discount in [0, 1] per look-ahead step (3-11, 3-16); 1 when None.
    discount : float
        Time discount ``lambda`` in (0, 1].
    delta : float or (T,) array_like
        Probability that the agent is operational at each look-ahead step, in [0, 1].

    Returns
    -------
    Plan
    """
    return _one_agent(_search_numpy, model, state, maps, horizon, after_look, rho, discount, delta)


def _one_agent(search, model, state, maps, horizon, after_look, rho, discount, delta) -> Plan:
    """The frame the single-agent planners share: the checks, ``search(model, x, y, h,
    horizon, maps, after_look, rho, weights) -> (index or None, value, depth, n_paths, tree or
    None)``, then the :class:`Plan` (the centre fallback when no first move is feasible)."""
    x, y, h = _check_states(model, state, 'state')
    if x.size != 1:
        raise ValueError(f'state must be a single (x, y, heading_index), got {x.size} states')
    horizon, rho, weights, maps = _prepare(
        model, state, maps, horizon, after_look, rho, discount, delta
    )
    index, value, depth, n_paths, tree = search(
        model, x, y, h, horizon, maps, after_look, rho, weights
    )
    x0, y0, h0 = float(x[0]), float(y[0]), int(h[0])
    if index is None:
        return _infeasible_plan(model, x0, y0, h0, horizon, n_paths)
    digits = _digits(index, horizon)
    return _plan_from_digits(model, x0, y0, h0, digits, value, depth, index, n_paths, tree=tree)


def _search_numpy(model, x, y, h, horizon, maps, after_look, rho, weights):
    tree = _expand_tree(model, x, y, h, horizon, maps, after_look, rho, weights)
    index = _select(tree.value, tree.depth)
    if index is None:
        return None, 0.0, 0, tree.value.size, tree
    return index, tree.value[index], tree.depth[index], tree.value.size, tree


def plan_recursive(
    model: MotionModel,
    state,
    maps,
    horizon: int,
    *,
    after_look: AfterLook,
    rho=None,
    discount: float = 1.0,
    delta=1.0,
) -> Plan:
    """Reference implementation of :func:`plan_vectorised`: the thesis's recursive DP.

    Visits the tree node by node with scalar :meth:`MotionModel.step` and
    :meth:`MotionModel.swept_cells` calls and a per-cell look counter, then applies the same
    selection rule.  Same arguments and result; slow (a Python call per node).
    """
    return _one_agent(
        _search_recursive, model, state, maps, horizon, after_look, rho, discount, delta
    )


def _search_recursive(model, x, y, h, horizon, maps, after_look, rho, weights):
    values = value_table(maps, after_look, horizon)
    v_flat = values.reshape(values.shape[0], -1)
    rho_flat = (np.ones((horizon, model.height, model.width)) if rho is None else rho).reshape(
        horizon, -1
    )
    looks = np.zeros(model.n_cells, dtype=np.int64)
    leaf_value, leaf_depth = [], []

    def visit(tau, cx, cy, ch, value, depth):
        if tau == horizon:
            leaf_value.append(value)
            leaf_depth.append(depth)
            return
        for u in TURNS:
            nx, ny, nh = model.step(cx, cy, ch, u)
            nx, ny, nh = float(nx), float(ny), int(nh)
            cells = model.swept_cells(cx, cy, nx, ny)
            if depth == tau and bool(model.inside(nx, ny)):
                g = 0.0
                for q in cells:
                    g += rho_flat[tau, q] * v_flat[looks[q], q]
                looks[cells] += 1
                visit(tau + 1, nx, ny, nh, value + weights[tau] * g, depth + 1)
                looks[cells] -= 1
            else:
                visit(tau + 1, nx, ny, nh, value, depth)

    visit(0, float(x[0]), float(y[0]), int(h[0]), 0.0, 0)
    value = np.asarray(leaf_value)
    depth = np.asarray(leaf_depth)
    index = _select(value, depth)
    if index is None:
        return None, 0.0, 0, value.size, None
    return index, value[index], depth[index], value.size, None


def _kernel_search(model, xs, ys, hs, horizon, maps, after_look, rho, weights):
    """``(leaf index, value, depth, cells read)`` of the chosen leaf of the (joint) tree, by
    the compiled kernel (:func:`coopsearch_agent.core.search.tree_kernel.search_tree`)."""
    n_levels = len(xs) * horizon
    r0, c0, _, ww, vr = _window_tables(model, xs, ys, horizon, maps, after_look, rho, n_levels)
    step_x, step_y, turn_off = _step_tables(model)
    return tree_kernel.search_tree(
        xs, ys, hs, n_levels, step_x, step_y, turn_off, model.width, model.height,
        model.footprint, model.speed, r0, c0, ww, vr, weights, TIE_RTOL,
    )  # fmt: skip


def plan_kernel(
    model: MotionModel,
    state,
    maps,
    horizon: int,
    *,
    after_look: AfterLook,
    rho=None,
    discount: float = 1.0,
    delta=1.0,
) -> Plan:
    """The production planner: :func:`plan_vectorised`'s decision by the compiled kernel.

    The tree is walked depth first (:mod:`coopsearch_agent.core.search.tree_kernel`): the
    same path, the same value bit for bit, the same :class:`Plan`; memory O(T * swept cells).
    Same arguments as :func:`plan_vectorised`.
    """
    return _one_agent(
        _search_kernel, model, state, maps, horizon, after_look, rho, discount, delta
    )


def _search_kernel(model, x, y, h, horizon, maps, after_look, rho, weights):
    index, value, depth, _ = _kernel_search(
        model, x, y, h, horizon, maps, after_look, rho, weights
    )
    return (index if depth >= 1 else None), value, depth, 3**horizon, None


def kernel_cell_reads(model: MotionModel, state, maps, horizon: int, *, after_look, rho=None):
    """How many cell values the kernel reads for this decision (one per swept cell of every
    edge it walks): the work a decision cannot avoid, for the benchmark's lower bound."""
    x, y, h = _check_states(model, state, 'state')
    horizon, rho, weights, maps = _prepare(model, state, maps, horizon, after_look, rho, 1.0, 1.0)
    return _kernel_search(model, x, y, h, horizon, maps, after_look, rho, weights)[3]


def plan_joint(
    model: MotionModel,
    agents,
    self_index: int,
    maps,
    horizon: int,
    *,
    after_look: AfterLook,
    rho=None,
    discount: float = 1.0,
    delta=1.0,
    engine: str = 'kernel',
) -> Plan:
    """Fully cooperative decision: expand the joint tree of the whole team (section 3.4.2.2).

    Every agent solves the same centralised problem (the team in a fixed order, e.g. by id)
    and executes its own first turn, so a team with the same maps agrees on one joint plan.
    Within a step, agents move in team order and a cell swept by several agents gets one
    look per agent (``mu**m`` for Dempster maps, 3-8).  The joint tree has ``3**(n T)``
    leaves: exact, but exponential; ``n * T`` is limited to :data:`MAX_JOINT_LEVELS`.  The
    compiled kernel walks it depth first in O(n T * swept cells) memory (its limit is time);
    the numpy engine, the reference, holds a level's look counts, O(3**(n T - 1) * window).

    Parameters
    ----------
    agents : (n, 3) array_like
        ``(x, y, heading_index)`` of every team member, in team order.
    self_index : int
        Row of the planning agent in ``agents``.
    engine : {'kernel', 'numpy'}
        The compiled depth-first kernel (production) or the level-by-level numpy expansion
        (the reference); the same decision, bit for bit.
    Other parameters as :func:`plan_vectorised`; ``rho`` (if given) discounts every agent.

    Returns
    -------
    Plan
        The planning agent's part of the best joint plan; ``expected_gain`` is the team's
        joint value and ``joint_turns`` holds every agent's turns.  If the best joint plan
        cannot even start with a feasible move of this agent (a teammate earlier in the order
        is boxed in), falls back to this agent's non-cooperative plan.
    """
    xs, ys, hs = _check_states(model, agents, 'agents')
    n = xs.size
    if (
        isinstance(self_index, (bool, np.bool_))
        or int(self_index) != self_index
        or not 0 <= int(self_index) < n
    ):
        raise ValueError(f'self_index must be an integer in [0, {n}), got {self_index!r}')
    self_index = int(self_index)
    horizon = _check_horizon(horizon)
    if n * horizon > MAX_JOINT_LEVELS:
        raise ValueError(f'n_agents * horizon must be <= {MAX_JOINT_LEVELS}, got {n} * {horizon}')
    horizon, rho_arr, weights, maps_arr = _prepare(
        model, agents, maps, horizon, after_look, rho, discount, delta
    )
    n_paths = 3 ** (n * horizon)
    if engine == 'kernel':
        index, value, depth, _ = _kernel_search(
            model, xs, ys, hs, horizon, maps_arr, after_look, rho_arr, weights
        )
        if depth < self_index + 1:
            index = None
    elif engine == 'numpy':
        tree = _expand_tree(model, xs, ys, hs, horizon, maps_arr, after_look, rho_arr, weights)
        index = _select(tree.value, tree.depth, min_depth=self_index + 1)
        if index is not None:
            value, depth = tree.value[index], tree.depth[index]
    else:
        raise ValueError(f"engine must be 'kernel' or 'numpy', got {engine!r}")
    if index is None:
        solo = plan_kernel if engine == 'kernel' else plan_vectorised
        return solo(
            model,
            (xs[self_index], ys[self_index], hs[self_index]),
            maps,
            horizon,
            after_look=after_look,
            rho=rho,
            discount=discount,
            delta=delta,
        )
    digits = _digits(index, n * horizon).reshape(horizon, n).T  # (n, T)
    own_depth = int(np.clip((depth - self_index + n - 1) // n, 0, horizon))
    return _plan_from_digits(
        model,
        float(xs[self_index]),
        float(ys[self_index]),
        int(hs[self_index]),
        digits[self_index],
        value,
        own_depth,
        index,
        n_paths,
        joint=_TURNS[digits],
    )


def apply_planned_looks(model: MotionModel, maps, start, plan: Plan, after_look: AfterLook):
    """The maps after the looks a plan will take: ``after_look`` once per planned step at every
    cell that step sweeps (:meth:`MotionModel.swept_cells`), the plan's feasible steps only.

    Returns a new ``(M, H, W)`` array; ``maps`` is not modified.
    """
    out = np.array(maps, dtype=float, copy=True)
    if out.ndim == 2:
        out = out[None]
    k = plan.n_feasible_steps
    if k == 0:
        return out
    pts = np.vstack([np.asarray(start, dtype=float)[None, :2], plan.positions[:k]])
    cells = segment_cells(model, pts[:-1, 0], pts[:-1, 1], pts[1:, 0], pts[1:, 1])
    looks = np.zeros(model.n_cells, dtype=np.int64)
    for row in cells:  # one look per step at each distinct cell it sweeps
        looks[np.unique(row[row >= 0])] += 1
    flat = out.reshape(out.shape[0], -1)
    for m in range(1, int(looks.max()) + 1):
        q = np.flatnonzero(looks >= m)
        flat[:, q] = np.asarray(after_look(flat[:, q]), dtype=float)
    return out


def plan_central(
    model: MotionModel,
    agents,
    self_index: int,
    maps,
    horizon: int,
    *,
    after_look: AfterLook,
    discount: float = 1.0,
    delta=1.0,
) -> Plan:
    """Full cooperation as a central controller: the team planned member by member.

    Member 0 plans alone (:func:`plan_kernel`); member ``j`` plans on the maps after the looks
    that members ``0 .. j-1`` have planned (:func:`apply_planned_looks`), so it is not drawn
    to cells the earlier members will already sweep.  Every agent of a team with the same maps
    and states computes the same members' plans and executes its own first turn.  This is the
    thesis's fully cooperative method read as a sequential central plan (its cost, 3 x a
    decision for three agents, fits it); it costs ``self_index + 1`` single-agent decisions,
    at any horizon, where the exact joint tree (:func:`plan_joint`) costs ``3**(n T)``.

    Parameters
    ----------
    agents : (n, 3) array_like
        ``(x, y, heading_index)`` of every team member, in team order.
    self_index : int
        Row of the planning agent in ``agents``.
    Other parameters as :func:`plan_vectorised`.

    Returns
    -------
    Plan
        The planning agent's plan; ``joint_turns`` holds the turns of members
        ``0 .. self_index`` (those it depends on).
    """
    xs, ys, hs = _check_states(model, agents, 'agents')
    n = xs.size
    if (
        isinstance(self_index, (bool, np.bool_))
        or int(self_index) != self_index
        or not 0 <= int(self_index) < n
    ):
        raise ValueError(f'self_index must be an integer in [0, {n}), got {self_index!r}')
    self_index = int(self_index)
    current = _check_maps(model, maps)
    turns = []
    for j in range(self_index + 1):
        state = (float(xs[j]), float(ys[j]), int(hs[j]))
        plan = plan_kernel(
            model, state, current, horizon, after_look=after_look, discount=discount, delta=delta
        )
        turns.append(plan.turns)
        if j < self_index:
            current = apply_planned_looks(model, current, state, plan, after_look)
    return Plan(
        turn=plan.turn,
        turns=plan.turns,
        positions=plan.positions,
        headings=plan.headings,
        expected_gain=plan.expected_gain,
        n_feasible_steps=plan.n_feasible_steps,
        path_index=plan.path_index,
        n_paths=plan.n_paths,
        joint_turns=readonly(np.asarray(turns, dtype=np.int64)),
    )
