"""The compiled decision kernel of the chapter 3 planner: the DP tree walked depth first.

:func:`search_tree` scores the same tree as
:func:`coopsearch_agent.core.search.planner.plan_vectorised` (one agent) and the joint tree of
:func:`~coopsearch_agent.core.search.planner.plan_joint` (level ``l`` moves agent ``l % n``),
with the same numbers: every position is ``x + step_x[h]`` accumulated level by level, every
swept cell is found by the operations of :meth:`MotionModel.swept_cells`, every gain is the
sum, in ascending cell order, of ``rho * V[looks]`` over the cells an edge sweeps, and the
leaf is chosen by the planner's rule (longest feasible prefix, then the lowest-index leaf
within :data:`~coopsearch_agent.core.search.planner.TIE_RTOL` of the best).  So the chosen
path and its value are bit for bit those of the numpy planner and the recursive reference.

What makes it fast:

* the tree is walked depth first with an explicit stack, so a node's swept cells and gain are
  computed once and shared by all the leaves below it (``(3**(L+1) - 3) / 2`` edges for
  ``3**L`` leaves), and the look counts live in one window-sized array that each edge
  increments on the way down and decrements on the way back;
* a step that leaves the grid ends its branch: every leaf below has the prefix's value and
  depth, and only the first of them can be chosen, so the subtree is not walked;
* the leaf is selected on the fly: only leaves whose value beats every earlier leaf of the
  deepest class can be chosen, and only those within the tie tolerance of the running best
  are kept, so the memory is O(levels * swept cells), whatever the size of the tree (the
  joint tree of a team is limited by time, not memory).

The kernel is compiled by numba on first use and cached on disk; :func:`warm_up` compiles (or
loads) it so that no timed decision pays for it.
"""

from __future__ import annotations

import time

import numba
import numpy as np

#: Initial capacity of the buffer of candidate leaves (grown when needed).
_RECORDS = 16


@numba.njit(cache=True, nogil=True)
def _swept(x0, y0, x1, y1, s, width, height, r0, c0, ww, times, stamp, mark, out):
    """Window slots of the grid cells the footprint sweeps from (x0, y0) to (x1, y1), in
    ascending order, written to ``out``; returns how many.  The operations are those of
    ``MotionModel.swept_cells`` (and ``planner._swept_blocks``), in the same order."""
    half = s / 2.0
    n_t = 2
    times[0] = 0.0
    times[1] = 1.0
    for axis in range(2):
        p0 = x0 if axis == 0 else y0
        p1 = x1 if axis == 0 else y1
        a = p0 - half + 0.5
        d = p1 - p0
        if d != 0.0:
            lo = min(a, a + d)
            hi = max(a, a + d)
            first = np.floor(lo) + 1.0
            n = int(max(np.ceil(hi) - first, 0.0))
            for k in range(n):
                t = ((first + k) - a) / d
                times[n_t] = min(max(t, 0.0), 1.0)
                n_t += 1
    # sort (insertion: a handful of values), then walk the distinct ones
    for i in range(1, n_t):
        v = times[i]
        j = i - 1
        while j >= 0 and times[j] > v:
            times[j + 1] = times[j]
            j -= 1
        times[j + 1] = v
    sr = int(np.floor(y0 - half + 0.5))
    sc = int(np.floor(x0 - half + 0.5))
    er = int(np.floor(y1 - half + 0.5))
    ec = int(np.floor(x1 - half + 0.5))
    n_out = 0
    prev = times[0]
    i = 1
    while True:
        # the next sample: the midpoint of the next interval between distinct times, or the end
        while i < n_t and times[i] == prev:
            i += 1
        if i < n_t:
            mid = (prev + times[i]) / 2.0
            br = int(np.floor(y0 + mid * (y1 - y0) - half + 0.5))
            bc = int(np.floor(x0 + mid * (x1 - x0) - half + 0.5))
            prev = times[i]
        else:
            br, bc = er, ec
        for dr in range(s):
            r = br + dr
            if r < 0 or r >= height:
                continue
            for dc in range(s):
                c = bc + dc
                if c < 0 or c >= width:
                    continue
                in_start = sr <= r < sr + s and sc <= c < sc + s
                in_end = er <= r < er + s and ec <= c < ec + s
                if in_start and not in_end:
                    continue
                loc = (r - r0) * ww + (c - c0)
                if stamp[loc] != mark:
                    stamp[loc] = mark
                    out[n_out] = loc
                    n_out += 1
        if i >= n_t:
            break
    for k in range(1, n_out):  # ascending slots (= ascending grid cells): the gain's order
        v = out[k]
        j = k - 1
        while j >= 0 and out[j] > v:
            out[j + 1] = out[j]
            j -= 1
        out[j + 1] = v
    return n_out


@numba.njit(cache=True, nogil=True)
def _offer(rec_v, rec_i, state, best, index, value, depth, tie_rtol):
    """Offer a leaf to the selection; returns the (possibly grown) buffers and the new best.

    ``state`` is ``[deepest depth so far, first kept record, one past the last]``.  A leaf is
    kept only if its value beats every earlier leaf of the deepest class; records whose value
    is below the running best minus the tie tolerance can never be chosen (the threshold only
    rises) and are dropped.
    """
    if depth < state[0]:
        return rec_v, rec_i, best
    if depth > state[0]:
        state[0] = depth
        state[1] = 0
        state[2] = 0
        best = -np.inf
    if not value > best:
        return rec_v, rec_i, best
    best = value
    if state[2] == rec_v.size:  # full: compact, then grow if still full
        n = state[2] - state[1]
        rec_v[:n] = rec_v[state[1] : state[2]].copy()
        rec_i[:n] = rec_i[state[1] : state[2]].copy()
        state[1] = 0
        state[2] = n
        if n == rec_v.size:
            grown_v = np.empty(2 * n)
            grown_i = np.empty(2 * n, np.int64)
            grown_v[:n] = rec_v
            grown_i[:n] = rec_i
            rec_v, rec_i = grown_v, grown_i
    rec_v[state[2]] = value
    rec_i[state[2]] = index
    state[2] += 1
    thr = best - tie_rtol * max(1.0, abs(best))
    while rec_v[state[1]] < thr:
        state[1] += 1
    return rec_v, rec_i, best


@numba.njit(cache=True, nogil=True)
def _search(
    xs, ys, hs, n_levels, step_x, step_y, turn_off, width, height, s, r0, c0, ww, vr, weights,
    max_samples, tie_rtol,
):  # fmt: skip
    n = xs.size
    n_h = step_x.size
    n_loc = vr.shape[2]
    coop = vr.shape[0] > 1
    counts = np.zeros(n_loc, np.int64)
    stamp = np.zeros(n_loc, np.int64)
    cx = xs.copy()
    cy = ys.copy()
    ch = hs.copy()
    sx = np.empty(n_levels)
    sy = np.empty(n_levels)
    sh = np.empty(n_levels, np.int64)
    digit = np.full(n_levels, -1, np.int64)
    val = np.zeros(n_levels + 1)
    prefix = np.zeros(n_levels + 1, np.int64)
    cells = np.empty((n_levels, max_samples * s * s), np.int64)
    n_cells = np.zeros(n_levels, np.int64)
    times = np.empty(max_samples + 2)
    below = np.ones(n_levels, np.int64)  # leaves under one node of level l
    for lev in range(n_levels - 2, -1, -1):
        below[lev] = 3 * below[lev + 1]
    rec_v = np.empty(_RECORDS)
    rec_i = np.empty(_RECORDS, np.int64)
    state = np.array([-1, 0, 0], np.int64)
    best = -np.inf
    mark = 0
    reads = 0
    lev = 0
    while lev >= 0:
        a = lev % n
        if digit[lev] >= 0:  # take back the previous child of this level
            for k in range(n_cells[lev]):
                counts[cells[lev, k]] -= 1
            n_cells[lev] = 0
            cx[a] = sx[lev]
            cy[a] = sy[lev]
            ch[a] = sh[lev]
        digit[lev] += 1
        if digit[lev] == 3:
            digit[lev] = -1
            lev -= 1
            continue
        x0, y0 = cx[a], cy[a]
        sx[lev], sy[lev], sh[lev] = x0, y0, ch[a]
        h1 = (ch[a] + turn_off[digit[lev]]) % n_h
        x1 = x0 + step_x[h1]
        y1 = y0 + step_y[h1]
        index = prefix[lev] * 3 + digit[lev]
        if not (x1 >= 0.0 and x1 < width and y1 >= 0.0 and y1 < height):
            # the branch ends: every leaf below has this prefix's value and depth
            rec_v, rec_i, best = _offer(
                rec_v, rec_i, state, best, index * below[lev], val[lev], lev, tie_rtol
            )
            continue
        cx[a], cy[a], ch[a] = x1, y1, h1
        mark += 1
        m = _swept(x0, y0, x1, y1, s, width, height, r0, c0, ww, times, stamp, mark, cells[lev])
        n_cells[lev] = m
        tau = lev // n
        tv = tau if coop else 0
        reads += m
        g = 0.0
        for k in range(m):
            loc = cells[lev, k]
            g += vr[tv, counts[loc], loc]
        for k in range(m):
            counts[cells[lev, k]] += 1
        val[lev + 1] = val[lev] + weights[tau] * g
        if lev + 1 == n_levels:
            rec_v, rec_i, best = _offer(
                rec_v, rec_i, state, best, index, val[lev + 1], n_levels, tie_rtol
            )
            continue
        prefix[lev + 1] = index
        lev += 1
    return rec_i[state[1]], rec_v[state[1]], state[0], reads


def _arg(a, dtype):
    """A C-contiguous, writable array of ``dtype``: one type per argument, so the kernel is
    compiled once (numba types read-only and non-contiguous arrays apart)."""
    if isinstance(a, np.ndarray) and a.dtype == dtype:
        if a.flags.c_contiguous and a.flags.writeable:
            return a
    return np.require(a, dtype=dtype, requirements=('C', 'W'))


def search_tree(
    xs, ys, hs, n_levels, step_x, step_y, turn_off, width, height, footprint, speed,
    r0, c0, ww, vr, weights, tie_rtol,
):  # fmt: skip
    """Walk the (joint) tree; returns ``(leaf index, value, depth)`` of the chosen leaf and
    the number of cell values it read (one per swept cell of every edge walked).

    Parameters
    ----------
    xs, ys, hs : (n,) arrays
        The agents' positions [cells] and heading indices, in team order.
    n_levels : int
        ``n * T``; level ``l`` moves agent ``l % n`` for its step ``l // n``.
    step_x, step_y : (n_headings,) arrays
        One step's displacement for each heading, as ``MotionModel.step`` computes it.
    turn_off : (3,) array of int
        Heading-index change of the turns ``-1, 0, +1``.
    r0, c0, ww : int
        The window's first row and column and its width: window slot of grid cell (r, c)
        is ``(r - r0) * ww + (c - c0)``.
    vr : (1 or T, n_looks, n_slots) array
        ``rho * V[looks]`` per window slot (one table without cooperation).
    weights : (T,) array
        ``lambda**(tau-1) * delta_tau``.
    """
    max_samples = 2 * int(np.ceil(speed)) + 4
    index, value, depth, reads = _search(
        _arg(xs, np.float64),
        _arg(ys, np.float64),
        _arg(hs, np.int64),
        int(n_levels),
        _arg(step_x, np.float64),
        _arg(step_y, np.float64),
        _arg(turn_off, np.int64),
        int(width),
        int(height),
        int(footprint),
        int(r0),
        int(c0),
        int(ww),
        _arg(vr, np.float64),
        _arg(weights, np.float64),
        max_samples,
        float(tie_rtol),
    )
    return int(index), float(value), int(depth), int(reads)


#: Seconds the first :func:`warm_up` of this process took (compiling or loading the cache).
first_call_s: float | None = None


def warm_up() -> float:
    """Compile the kernel (or load it from numba's on-disk cache) with a one-cell problem.

    Returns the seconds it took the first time in this process, 0.0 afterwards.  Agents call
    it when they are built, so that no decision pays for compilation.
    """
    global first_call_s
    if first_call_s is not None:
        return 0.0
    t0 = time.perf_counter()
    search_tree(
        np.array([0.5]), np.array([0.5]), np.array([0]), 1, np.array([1.0, 0.0, -1.0]),
        np.array([0.0, 1.0, 0.0]), np.array([-1, 0, 1]), 1, 1, 1, 1.0, -2, -2, 5,
        np.zeros((1, 1, 25)), np.ones(1), 1e-12,
    )  # fmt: skip
    first_call_s = time.perf_counter() - t0
    return first_call_s
