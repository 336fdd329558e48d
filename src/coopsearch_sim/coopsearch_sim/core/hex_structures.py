"""The obstacle truth of a chapter 5 world: structures S1 open, S2 scattered, S3 rooms (O5-2).

The thesis's three layouts (Fig 5-8, L1960, L1969) are missing, so each is a rule here,
deterministic given the grid size and ``hex.structure_seed`` (never the mission's ``seed``: a
layout is fixed across the Monte Carlo runs of a structure, L1960):

* ``'open'``: no obstacle inside the grid; the grid's edge is the wall (a move off the grid is
  refused like a move into an obstacle).
* ``'scattered'``: ``k = round(obstacle_fraction * n_cells)`` obstacle cells (half up), never on
  a base.  The non-base cells are visited in the order of one permutation drawn from
  ``np.random.default_rng(structure_seed)``; a cell becomes an obstacle unless that would cut
  the free cells apart, until ``k`` are placed.  When no cell is skipped (the usual case at 10 %)
  this is exactly the uniform draw "the first ``k`` of a random permutation"; a skipped cell is
  the deterministic repair (skipped cells are tried again, in the same order, in further passes
  while one fits).  Removing a cell can only disconnect the free cells when its free neighbours
  form two or more arcs around it (neighbours at headings ``h`` and ``h + 1`` touch), so only
  those cells pay for a full connectivity check.
* ``'rooms'``: rooms and corridors, scaled to the grid (:func:`rooms_mask`): bands of rooms
  ``ROOM_PITCH`` cells apart separated by ``CORRIDOR_ROWS``-row corridors between two wall rows,
  rooms within a band separated by wall columns; every wall segment has a ``DOOR_CELLS`` gap in
  its middle (each room has a door into the next room and into each corridor it borders).  A full
  row or column of cells is a wall on the odd-r grid: a move changes the row and the column by at
  most one.  Base cells are never walls (a wall through a base has a gap there).
* ``'cells'``: only ``hex.obstacles``.

``hex.obstacles`` are always added.  The bases are ``hex.bases`` of the resolved mission (the
default-base rule lives in :func:`coopsearch_agent.core.mission.world.resolve`).  The layout is
refused (:class:`MissionError` naming the key) unless the bases are free and every free cell is
reachable from them, moving between neighbouring free cells (which is reachability under action
model A, whose in-place turns reach every heading; model B has no in-place turn, and a dead end
only a reversal leaves is not ruled out by this check).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from coopsearch_agent.core.hex.grid import N_HEADINGS, HexGrid, check_grid, check_mask
from coopsearch_agent.core.mission.schema import Mission, MissionError
from coopsearch_agent.core.mission.world import resolve

#: Cells from one room's wall to the next along each axis ('rooms'); 10 makes the 30 x 30
#: grid of O5-1 three by three rooms and the 20 x 20 sensitivity grid two by two.
ROOM_PITCH = 10

#: Free rows of a corridor between two bands of rooms ('rooms'): two lets agents pass.
CORRIDOR_ROWS = 2

#: Width of a door (the gap in a wall segment) [cells]; two, so a door is not a single cell
#: that one agent standing in it closes.
DOOR_CELLS = 2

#: Fewest free rows or columns of a room; a grid too small for that has fewer rooms.
MIN_ROOM = 3


class HexLayout(NamedTuple):
    """The obstacle truth and the bases of a chapter 5 world (arrays read-only)."""

    grid: HexGrid
    blocked: np.ndarray  # (n_cells,) bool: an obstacle
    bases: np.ndarray  # (n_agents,) int64: agent i's base cell


def _read_only(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def _adjacency(grid: HexGrid) -> csr_matrix:
    """The undirected cell adjacency of the grid (every in-grid neighbour pair)."""
    nb = grid.neighbours()
    src = np.repeat(np.arange(grid.n_cells), N_HEADINGS)
    dst = nb.reshape(-1)
    ok = dst >= 0
    data = np.ones(int(ok.sum()), dtype=np.int8)
    return csr_matrix((data, (src[ok], dst[ok])), shape=(grid.n_cells, grid.n_cells))


def free_components(grid: HexGrid, blocked) -> np.ndarray:
    """Connected components of the free cells (neighbouring free cells are joined).

    Returns
    -------
    (n_cells,) int64
        Component label of each free cell (0, 1, ... in order of their lowest cell); -1 where
        blocked.
    """
    free = ~check_mask(blocked, grid)
    labels = np.full(grid.n_cells, -1, dtype=np.int64)
    idx = np.flatnonzero(free)
    if idx.size:
        sub = _adjacency(grid)[idx][:, idx]
        _, lab = connected_components(sub, directed=False)
        # relabel by first appearance so that labels do not depend on scipy's numbering
        _, first, inverse = np.unique(lab, return_index=True, return_inverse=True)
        order = np.argsort(np.argsort(first))
        labels[idx] = order[inverse]
    return labels


def _split(total: int, parts: int) -> list[int]:
    """``total`` cells in ``parts`` near-equal runs, the longer ones first."""
    return [len(a) for a in np.array_split(np.arange(total), parts)]


def _door(start: int, length: int) -> range:
    """The cells of the door in the middle of a wall segment ``[start, start + length)``."""
    d = min(DOOR_CELLS, length)
    first = start + (length - d) // 2
    return range(first, first + d)


def rooms_mask(grid: HexGrid) -> np.ndarray:
    """The walls of the 'rooms' structure (before base cells are cleared).

    Rows, south to north: ``ny`` bands of rooms; between two bands a wall row, ``CORRIDOR_ROWS``
    corridor rows and a wall row.  Columns: ``nx`` rooms per band separated by single wall
    columns (``nx = round(width / ROOM_PITCH)``, ``ny = round(height / ROOM_PITCH)``, at least 1,
    fewer when a room would have fewer than ``MIN_ROOM`` rows or columns; the free rows and
    columns are split as evenly as possible, longer runs first).  Doors (``DOOR_CELLS`` wide,
    centred): one in each wall column of each band, and one per room in each corridor wall.

    Returns
    -------
    (n_cells,) bool
        True on a wall cell.
    """
    w, h = grid.width, grid.height
    corridor = CORRIDOR_ROWS + 2
    ny = max(1, int(round(h / ROOM_PITCH)))
    while ny > 1 and (h - (ny - 1) * corridor) // ny < MIN_ROOM:
        ny -= 1
    nx = max(1, int(round(w / ROOM_PITCH)))
    while nx > 1 and (w - (nx - 1)) // nx < MIN_ROOM:
        nx -= 1
    walls = np.zeros((h, w), dtype=bool)  # [row, col]
    # room columns: [c0, c0 + width) per room, a wall column after each but the last
    cols, c = [], 0
    for k, n in enumerate(_split(w - (nx - 1), nx)):
        cols.append((c, n))
        c += n
        if k < nx - 1:
            cols.append((c, -1))  # a wall column
            c += 1
    rooms_x = [(c0, n) for c0, n in cols if n > 0]
    wall_cols = [c0 for c0, n in cols if n < 0]
    r = 0
    for k, n in enumerate(_split(h - (ny - 1) * corridor, ny)):
        for wc in wall_cols:
            walls[r : r + n, wc] = True
            walls[list(_door(r, n)), wc] = False
        r += n
        if k < ny - 1:
            for wall_row in (r, r + corridor - 1):
                walls[wall_row, :] = True
                for c0, width in rooms_x:
                    walls[wall_row, list(_door(c0, width))] = False
            r += corridor
    return walls.reshape(-1)


def _ring_arcs(free_ring: np.ndarray) -> int:
    """Runs of free neighbours around a cell (the ring of six is cyclic)."""
    if free_ring.all():
        return 1
    return int(np.count_nonzero(free_ring & ~np.roll(free_ring, 1)))


def scattered_mask(
    grid: HexGrid, fraction: float, rng: np.random.Generator, keep=None
) -> np.ndarray:
    """The 'scattered' structure: ``round(fraction * n_cells)`` obstacles, free cells connected.

    Parameters
    ----------
    grid : HexGrid
    fraction : float
        In ``[0, 1)``: the obstacles' share of all the grid's cells.
    rng : numpy.random.Generator
        One permutation of the candidate cells is drawn from it.
    keep : (n_cells,) bool, optional
        Cells never made obstacles (the bases).

    Returns
    -------
    (n_cells,) bool

    Raises
    ------
    MissionError
        Naming ``hex.obstacle_fraction`` when fewer cells than asked can be blocked without
        cutting the free cells apart.
    """
    if not 0.0 <= float(fraction) < 1.0:
        raise ValueError(f'fraction must be in [0, 1), got {fraction!r}')
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f'rng must be a numpy.random.Generator, got {type(rng).__name__}')
    keep = np.zeros(grid.n_cells, bool) if keep is None else check_mask(keep, grid, 'keep')
    k = int(np.floor(float(fraction) * grid.n_cells + 0.5))
    blocked = np.zeros(grid.n_cells, dtype=bool)
    order = rng.permutation(np.flatnonzero(~keep))
    if k == 0:
        return blocked
    nb = grid.neighbours()
    placed = 0
    while True:  # passes over the skipped cells, in permutation order, while one fits
        skipped = []
        for c in order:
            ring = nb[c]
            free_ring = (ring >= 0) & ~blocked[np.maximum(ring, 0)]
            blocked[c] = True
            if _ring_arcs(free_ring) > 1 and free_components(grid, blocked).max() > 0:
                blocked[c] = False  # it would cut the free cells apart: skip it (the repair)
                skipped.append(c)
                continue
            placed += 1
            if placed == k:
                return blocked
        if len(skipped) == len(order):
            break
        order = skipped
    raise MissionError(
        f'hex.obstacle_fraction: only {placed} of the {k} scattered obstacles fit in the '
        f'{grid.width}x{grid.height} grid without cutting the free cells apart; use a smaller '
        f'fraction, got {fraction!r}'
    )


def hex_truth_layout(mission: Mission) -> HexLayout:
    """The obstacle truth and bases of a chapter 5 mission.

    Parameters
    ----------
    mission : Mission
        With ``hex.enabled``; resolved here if its bases are not filled in yet.

    Returns
    -------
    HexLayout

    Raises
    ------
    ValueError
        The mission is not a chapter 5 one.
    MissionError
        Naming ``hex.bases`` / ``hex.obstacles`` / ``hex.structure`` when a base is an obstacle
        or a free cell cannot be reached from the bases.
    """
    if not mission.hex.enabled:
        raise ValueError('mission: a hex layout needs hex.enabled = true')
    m = mission if mission.hex.bases else resolve(mission)
    x = m.hex
    grid = check_grid(m.grid.width, m.grid.height)
    bases = np.array([grid.index(c, r) for c, r in x.bases], dtype=np.int64)
    keep = np.zeros(grid.n_cells, dtype=bool)
    keep[bases] = True
    if x.structure == 'scattered':
        blocked = scattered_mask(
            grid, x.obstacle_fraction, np.random.default_rng(x.structure_seed), keep
        )
    elif x.structure == 'rooms':
        blocked = rooms_mask(grid) & ~keep
    else:  # 'open' and 'cells'
        blocked = np.zeros(grid.n_cells, dtype=bool)
    for c, r in x.obstacles:
        blocked[grid.index(c, r)] = True
    on_base = np.flatnonzero(blocked[bases])
    if on_base.size:
        i = int(on_base[0])
        raise MissionError(
            f'hex.bases[{i}]: base cell {list(x.bases[i])} is an obstacle (hex.obstacles); '
            'a base must be free'
        )
    labels = free_components(grid, blocked)
    cut = np.flatnonzero((labels >= 0) & (labels != labels[bases[0]]))
    if cut.size:
        col, row = grid.col_row(int(cut[0]))
        raise MissionError(
            f'hex.obstacles: with hex.structure = {x.structure!r} the obstacles cut {cut.size} '
            f'free cells off from the bases (the first at {[int(col), int(row)]}); every free '
            'cell must be reachable from the bases'
        )
    return HexLayout(grid, _read_only(blocked), _read_only(bases))
