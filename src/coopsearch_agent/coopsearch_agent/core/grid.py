"""The square grid every chapter 2 and 3 core shares, and its validators.

A grid of ``H`` rows by ``W`` columns; maps have shape ``(H, W)``; cell ``(i, j)`` (row ``i``
from the south edge, column ``j`` from the west edge) has flat index ``q = i * W + j`` and
centre ``(x, y) = (j + 0.5, i + 0.5)`` in grid units (cells).  Poses published in the ROS
``map`` frame are these coordinates times ``grid.resolution_m``.
"""

from __future__ import annotations

import numpy as np

#: Footprints up to this size are validated with plain Python, faster than numpy there
#: (a map update validates its footprint on every reading).
SMALL_FOOTPRINT = 16

#: "Within range" is ``d <= R * (1 + RANGE_RTOL)``, for the planners and the simulated radio
#: alike: centre distances are irrational, and a pair exactly R apart along a tilted lattice
#: line comes out a few ulps either side of R.
RANGE_RTOL = 1e-12


def check_shape(shape) -> tuple[int, int]:
    """Validate a grid shape ``(H, W)`` and return it as a tuple of ints."""
    try:
        h, w = (int(v) for v in shape)
    except (TypeError, ValueError):
        raise ValueError(
            f'shape must be a pair (H, W) of positive integers, got {shape!r}'
        ) from None
    if h < 1 or w < 1:
        raise ValueError(f'shape must be a pair (H, W) of positive integers, got {shape!r}')
    return h, w


def check_cells(cells, shape, *, unique: bool = True) -> np.ndarray:
    """Validate flat cell indices of a footprint.

    Parameters
    ----------
    cells : (N,) array_like of int
        Flat indices ``q = i * W + j``.
    shape : (H, W)
        Grid shape.
    unique : bool
        Reject repeated indices (a footprint is a set of cells).

    Returns
    -------
    (N,) int64 ndarray
    """
    h, w = shape
    n_cells = h * w
    arr = np.asarray(cells)
    if arr.ndim != 1:
        raise ValueError(f'cells must be a 1-D array of flat indices, got shape {arr.shape}')
    if arr.size == 0:
        return np.zeros(0, dtype=np.int64)
    if arr.dtype.kind not in 'iu':
        raise ValueError(f'cells must be integer flat indices, got dtype {arr.dtype}')
    if arr.size <= SMALL_FOOTPRINT:
        vals = arr.tolist()
        lo, hi = min(vals), max(vals)
        repeated = unique and len(set(vals)) != len(vals)
    else:
        lo, hi = int(arr.min()), int(arr.max())
        srt = np.sort(arr) if unique else arr[:1]
        repeated = bool(np.any(srt[1:] == srt[:-1]))
    if lo < 0 or hi >= n_cells:
        raise ValueError(
            f'cells must lie in the grid, flat indices in [0, {n_cells - 1}]; got [{lo}, {hi}]'
        )
    if repeated:
        raise ValueError('cells must not repeat within one reading')
    return arr.astype(np.int64, copy=False)


def cell_centres(cells, shape) -> np.ndarray:
    """Centres of cells in grid units.

    Parameters
    ----------
    cells : (N,) array_like of int
        Flat indices ``q = i * W + j``.
    shape : (H, W)

    Returns
    -------
    (N, 2) float64 ndarray
        ``(x, y) = (j + 0.5, i + 0.5)``.
    """
    shape = check_shape(shape)
    cells = check_cells(cells, shape, unique=False)
    i, j = np.divmod(cells, shape[1])
    return np.stack([j + 0.5, i + 0.5], axis=1).astype(np.float64)


def check_xy(sensor_xy, name: str = 'sensor_xy') -> np.ndarray:
    """Validate a finite position ``(x, y)`` in grid units; returns a (2,) float64 array."""
    xy = np.asarray(sensor_xy, dtype=np.float64)
    if xy.shape != (2,) or not np.all(np.isfinite(xy)):
        raise ValueError(f'{name} must be a finite (x, y) pair in grid units, got {sensor_xy!r}')
    return xy


def flat_centres(cells, width) -> np.ndarray:
    i, j = np.divmod(cells, width)
    return np.stack([j + 0.5, i + 0.5], axis=1).astype(np.float64)


def cells_outline(cells, shape) -> np.ndarray:
    """The outline of a set of cells: every cell side between a cell of the set and a cell
    outside it (or the grid's edge).

    Parameters
    ----------
    cells : array_like of int
        Flat indices ``q = i * W + j`` (duplicates allowed).
    shape : (H, W)

    Returns
    -------
    (K, 2, 2) ndarray of float64
        Segments ``[[x0, y0], [x1, y1]]`` in grid units, cell ``(i, j)`` being the square
        ``[j, j + 1] x [i, i + 1]``; south sides first, then north, west and east, each in
        ascending flat index.  No segment twice; an empty set gives ``(0, 2, 2)``.
    """
    h, w = check_shape(shape)
    cells = check_cells(cells, (h, w), unique=False)
    inside = np.zeros((h + 2, w + 2), dtype=bool)  # a margin of outside cells all round
    inside[1:-1, 1:-1].flat[cells] = True
    core = inside[1:-1, 1:-1]
    out = []
    # (neighbour across the side, the side's two corners as (dx, dy) offsets from (j, i))
    for di, dj, a, b in (
        (-1, 0, (0, 0), (1, 0)),  # south
        (1, 0, (0, 1), (1, 1)),  # north
        (0, -1, (0, 0), (0, 1)),  # west
        (0, 1, (1, 0), (1, 1)),  # east
    ):
        across = inside[1 + di : h + 1 + di, 1 + dj : w + 1 + dj]
        i, j = np.nonzero(core & ~across)
        p = np.stack([j, i], axis=1).astype(np.float64)
        out.append(np.stack([p + a, p + b], axis=1))
    return np.concatenate(out).reshape(-1, 2, 2)
