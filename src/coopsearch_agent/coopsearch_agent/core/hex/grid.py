"""The hexagonal grid of chapter 5: odd-r offset cells, axial coordinates, six headings.

Layout (pointy-top hexagons, rows of ``width`` cells stacked ``height`` high, odd rows shifted
half a cell east):

* cell ``(col, row)`` has flat index ``c = row * width + col``: maps have shape
  ``(height, width)`` and flatten row-major, as the square grid's do;
* axial coordinates ``(q, r) = (col - (row - (row & 1)) // 2, row)``;
* centre ``(x, y) = (col + 0.5 * (row & 1), row * sqrt(3) / 2)`` in centre spacings (neighbouring
  centres are exactly 1 apart), ``y`` pointing north; poses in the ROS ``map`` frame are these
  times ``grid.resolution_m`` (plus half a cell, so that every centre has positive coordinates,
  see :meth:`HexGrid.map_xy`);
* heading ``h`` in 0..5 points at ``60 h`` degrees counter-clockwise from east (the yaw of the
  agent's pose); turning left adds 1, turning right subtracts 1 (mod 6).

The state of an agent is the pair (cell, heading), flattened to ``s = 6 c + h``; the digraph of
:mod:`coopsearch_agent.core.hex.graph` is built over these states.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

#: Headings of a hex grid: six, 60 degrees apart (thesis L1777, L1946).
N_HEADINGS = 6

#: Axial step of each heading, counter-clockwise from east (y north): E, NE, NW, W, SW, SE.
AXIAL_STEPS = ((1, 0), (0, 1), (-1, 1), (-1, 0), (0, -1), (1, -1))

#: Row height of the odd-r layout in centre spacings.
ROW_HEIGHT = math.sqrt(3.0) / 2.0


class HexGrid(NamedTuple):
    """A ``width`` x ``height`` odd-r hex grid (cells; centre spacing 1)."""

    width: int
    height: int

    @property
    def n_cells(self) -> int:
        return self.width * self.height

    @property
    def n_states(self) -> int:
        return self.n_cells * N_HEADINGS

    @property
    def shape(self) -> tuple[int, int]:
        """The maps' shape ``(height, width)``."""
        return (self.height, self.width)

    def index(self, col, row):
        """Flat index of ``(col, row)`` (scalars or arrays); no bounds check."""
        return np.asarray(row) * self.width + np.asarray(col)

    def col_row(self, cells) -> tuple[np.ndarray, np.ndarray]:
        """``(col, row)`` of flat indices."""
        c = np.asarray(cells)
        return c % self.width, c // self.width

    def contains(self, col, row) -> np.ndarray:
        col, row = np.asarray(col), np.asarray(row)
        return (col >= 0) & (col < self.width) & (row >= 0) & (row < self.height)

    def axial(self, cells) -> tuple[np.ndarray, np.ndarray]:
        """Axial ``(q, r)`` of flat indices."""
        col, row = self.col_row(cells)
        return col - (row - (row & 1)) // 2, row

    def centres(self) -> np.ndarray:
        """``(n_cells, 2)`` cell centres ``(x, y)`` in centre spacings."""
        col, row = self.col_row(np.arange(self.n_cells))
        return np.column_stack([col + 0.5 * (row & 1), row * ROW_HEIGHT])

    def map_xy(self, cells, resolution_m: float) -> np.ndarray:
        """``(N, 2)`` positions [m] in the ``map`` frame: centres plus half a cell, scaled."""
        c = np.atleast_1d(np.asarray(cells))
        col, row = self.col_row(c)
        xy = np.column_stack([col + 0.5 * (row & 1) + 0.5, row * ROW_HEIGHT + 0.5])
        return xy * float(resolution_m)

    def neighbours(self) -> np.ndarray:
        """``(n_cells, 6)`` int: the cell one step along each heading, -1 off the grid."""
        q, r = self.axial(np.arange(self.n_cells))
        out = np.full((self.n_cells, N_HEADINGS), -1, dtype=np.int64)
        for h, (dq, dr) in enumerate(AXIAL_STEPS):
            r2 = r + dr
            col2 = q + dq + (r2 - (r2 & 1)) // 2
            ok = self.contains(col2, r2)
            out[ok, h] = self.index(col2[ok], r2[ok])
        return out

    def distances(self, cells) -> np.ndarray:
        """``(len(cells), n_cells)`` Euclidean distances between centres [centre spacings]."""
        xy = self.centres()
        c = np.atleast_1d(np.asarray(cells, dtype=np.int64))
        return np.hypot(*(xy[None, :, :] - xy[c][:, None, :]).transpose(2, 0, 1))

    def hex_distance(self, a, b) -> np.ndarray:
        """Grid distance (fewest moves ignoring headings and obstacles) between cells."""
        qa, ra = self.axial(a)
        qb, rb = self.axial(b)
        dq, dr = qa - qb, ra - rb
        return (np.abs(dq) + np.abs(dr) + np.abs(dq + dr)) // 2


def check_grid(width, height) -> HexGrid:
    """Validate a grid size and return the :class:`HexGrid`."""
    for name, v in (('width', width), ('height', height)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f'{name} must be a positive integer, got {v!r}')
    return HexGrid(int(width), int(height))


def check_hex_grid(grid) -> HexGrid:
    """``grid`` itself if it is a :class:`HexGrid`."""
    if not isinstance(grid, HexGrid):
        raise ValueError(f'grid must be a HexGrid, got {type(grid).__name__}')
    return grid


def check_cell_list(cells, grid: HexGrid, name: str) -> np.ndarray:
    """Validate flat cell indices (any number, repeats allowed) and return them as int64."""
    c = np.atleast_1d(np.asarray(cells if cells is not None else []))
    if c.size == 0:
        return np.zeros(0, dtype=np.int64)
    if c.ndim != 1 or c.dtype.kind not in 'iu':
        raise ValueError(f'{name} must be a 1-d integer array of cells, got {c.dtype} {c.shape}')
    if c.min() < 0 or c.max() >= grid.n_cells:
        raise ValueError(f'{name} must be cells in [0, {grid.n_cells - 1}], got {c.tolist()}')
    return c.astype(np.int64)


def check_mask(mask, grid: HexGrid, name: str = 'blocked') -> np.ndarray:
    """Validate a per-cell boolean mask (flat ``(n_cells,)`` or ``(height, width)``)."""
    m = np.asarray(mask)
    if m.dtype != bool:
        raise ValueError(f'{name} must be a boolean array, got dtype {m.dtype}')
    if m.shape not in ((grid.n_cells,), grid.shape):
        raise ValueError(
            f'{name} must have shape ({grid.n_cells},) or {grid.shape}, got {m.shape}'
        )
    return m.reshape(-1)


def check_states(states, grid: HexGrid, name: str = 'states') -> np.ndarray:
    """Validate flat (cell, heading) states ``6 c + h`` and return them as int64."""
    s = np.atleast_1d(np.asarray(states))
    if s.dtype.kind not in 'iu' or s.ndim != 1:
        raise ValueError(f'{name} must be a 1-d integer array, got {s.dtype} {s.shape}')
    if s.size and (s.min() < 0 or s.max() >= grid.n_states):
        raise ValueError(f'{name} must be in [0, {grid.n_states - 1}], got {s.tolist()}')
    return s.astype(np.int64)


def state(cell: int, heading: int) -> int:
    """The flat state of ``(cell, heading)``."""
    return int(cell) * N_HEADINGS + int(heading) % N_HEADINGS


def heading_yaw(heading) -> np.ndarray:
    """Yaw [rad] of a heading index (frame ``map``)."""
    return np.asarray(heading) * (math.pi / 3.0)
