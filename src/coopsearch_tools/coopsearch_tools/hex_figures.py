"""Hex-grid drawings of chapter 5 (matplotlib, Agg canvas, no pyplot state).

* :func:`draw_cells`: every cell of a :class:`~coopsearch_agent.core.hex.grid.HexGrid` as a
  real pointy-top hexagon (one :class:`~matplotlib.collections.PolyCollection`), one face colour
  per cell;
* :func:`draw_agents`: agents as arrows along their headings;
* :func:`figure_ch5_cases` (``coopsearch figure ch5-cases``): the illustrative cases of
  Figs 5-2 to 5-7 on a 15 x 11 grid with two agents, from the partition core the agents run
  (:func:`coopsearch_agent.core.hex.partition.partition`); it returns the cell counts per agent
  of every panel (they are quoted in ``docs/results.md``).

Geometry (:mod:`coopsearch_agent.core.hex.grid`): centres ``(col + 0.5 (row & 1),
row sqrt(3)/2)`` in centre spacings, so a hexagon has circumradius ``1 / sqrt(3)`` and vertices
at 30 + 60 k degrees.
"""

from __future__ import annotations

import math
import pathlib
from typing import NamedTuple

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure

from coopsearch_agent.core.hex.grid import HexGrid, heading_yaw, state
from coopsearch_agent.core.hex.partition import partition

#: Circumradius of a cell [centre spacings] (neighbouring centres are 1 apart).
HEX_RADIUS = 1.0 / math.sqrt(3.0)

#: Vertex offsets of a pointy-top hexagon, (6, 2).
_ANGLES = np.radians(30.0 + 60.0 * np.arange(6))
_VERTICES = HEX_RADIUS * np.column_stack([np.cos(_ANGLES), np.sin(_ANGLES)])

#: Colours of the two agents' regions in the cases figure, and of nobody's cells / obstacles.
CASE_COLOURS = ('#9ecae1', '#fdae6b')
AGENT_EDGE = ('#08519c', '#a63603')
NOBODY = '#ffffff'
OBSTACLE = '#000000'


def hexagons(grid: HexGrid) -> np.ndarray:
    """``(n_cells, 6, 2)`` vertices of every cell's hexagon [centre spacings]."""
    return grid.centres()[:, None, :] + _VERTICES[None, :, :]


def draw_cells(ax, grid: HexGrid, facecolors, *, edgecolor='0.75', linewidth=0.3) -> None:
    """Draw every cell as a hexagon.

    Parameters
    ----------
    ax : matplotlib Axes
    grid : HexGrid
    facecolors : (n_cells, 4) RGBA array or sequence of n_cells colours
    """
    fc = (
        np.asarray([to_rgba(c) for c in facecolors])
        if not isinstance(facecolors, np.ndarray)
        else facecolors
    )
    if fc.shape != (grid.n_cells, 4):
        raise ValueError(f'facecolors: must be ({grid.n_cells}, 4) RGBA, got {fc.shape}')
    ax.add_collection(
        PolyCollection(hexagons(grid), facecolors=fc, edgecolors=edgecolor, linewidths=linewidth)
    )
    xy = grid.centres()
    pad = HEX_RADIUS + 0.2
    ax.set_xlim(xy[:, 0].min() - pad, xy[:, 0].max() + pad)
    ax.set_ylim(xy[:, 1].min() - pad, xy[:, 1].max() + pad)
    ax.set_aspect('equal')
    ax.set_xticks([])
    ax.set_yticks([])


def draw_agents(ax, grid: HexGrid, cells, headings, colors, *, length=0.8, labels=True) -> None:
    """Agents as arrows from their cell centres along their headings (60 h degrees CCW from
    east); ``labels`` writes the ids 1, 2, ... beside them."""
    xy = grid.centres()[np.asarray(cells, dtype=np.int64)]
    yaw = heading_yaw(np.asarray(headings))
    for k, ((x, y), a) in enumerate(zip(xy, yaw)):
        ax.annotate(
            '',
            xy=(x + 0.5 * length * math.cos(a), y + 0.5 * length * math.sin(a)),
            xytext=(x - 0.5 * length * math.cos(a), y - 0.5 * length * math.sin(a)),
            arrowprops=dict(arrowstyle='-|>', color=colors[k % len(colors)], lw=1.6),
        )
        if labels:
            ax.text(x, y - 0.55, str(k + 1), ha='center', va='top', fontsize=6)


def owner_colours(owner, blocked, colours, nobody=NOBODY, obstacle=OBSTACLE) -> np.ndarray:
    """``(n_cells, 4)`` RGBA: ``colours[owner]`` per owned cell, ``nobody`` for owner -1,
    ``obstacle`` on blocked cells."""
    owner = np.asarray(owner)
    palette = np.array([to_rgba(c) for c in colours])
    out = np.tile(np.asarray(to_rgba(nobody)), (owner.size, 1))
    own = owner >= 0
    out[own] = palette[owner[own] % len(palette)]
    out[np.asarray(blocked, dtype=bool)] = to_rgba(obstacle)
    return out


# ---- Figs 5-2 to 5-7: the illustrative cases ---------------------------------------------

#: The cases' grid (the spec's 2.1 check used 15 x 11, 165 cells).
CASES_GRID = HexGrid(15, 11)
#: (col, row) of the two agents in panels (a)-(c).
CASES_AGENTS = ((3, 5), (11, 5))
#: (col, row) of the two agents on the uncertainty map (agent 1 in the certain upper half).
CASES_ZETA_AGENTS = ((3, 8), (11, 2))
#: Rows below this are uncertain (zeta = 1), the others certain (zeta = 0): Fig 5-6.
CASES_UNCERTAIN_ROWS = 5
#: Limited range of panel (b) [actions] (O5-4: T = 4).
CASES_RANGE = 4
#: Panel (c): a wall on this column with a gap on these rows.
CASES_WALL_COL = 6
CASES_WALL_GAP_ROWS = (9, 10)


class CasePanel(NamedTuple):
    """One panel of :func:`figure_ch5_cases`: its partition and what it says."""

    key: str
    title: str
    owner: np.ndarray  # (n_cells,) the drawn owners (limited ones in panel b)
    blocked: np.ndarray
    cells: tuple
    headings: tuple
    counts: tuple  # cells per agent
    uncertainty: tuple | None  # zeta summed over each agent's cells (panels on the zeta map)
    note: str


def _counts(owner, n=2) -> tuple:
    return tuple(int(np.count_nonzero(owner == i)) for i in range(n))


def ch5_cases() -> list[CasePanel]:
    """The panels of Figs 5-2 to 5-7 (model A, c_o costs unless a panel says otherwise)."""
    g = CASES_GRID
    free = np.zeros(g.n_cells, dtype=bool)
    a = [int(g.index(c, r)) for c, r in CASES_AGENTS]
    panels = []

    def states(cells, h):
        return np.array([state(c, h) for c in cells], dtype=np.int64)

    east = partition(g, free, states(a, 0))
    west = partition(g, free, states(a, 3))
    changed = int(np.count_nonzero(east.owner != west.owner))
    panels.append(
        CasePanel(
            'a0',
            '(a) Fig 5-2: both heading 0 deg',
            east.owner,
            free,
            tuple(a),
            (0, 0),
            _counts(east.owner),
            None,
            '',
        )
    )
    panels.append(
        CasePanel(
            'a180',
            '(a) Fig 5-2: both heading 180 deg',
            west.owner,
            free,
            tuple(a),
            (3, 3),
            _counts(west.owner),
            None,
            f'{changed} cells change owner vs 0 deg',
        )
    )
    lim = partition(g, free, states(a, 0), region_actions=CASES_RANGE)
    nobody = int(np.count_nonzero(lim.limited < 0))
    panels.append(
        CasePanel(
            'b',
            f'(b) Fig 5-3: range <= {CASES_RANGE} actions',
            lim.limited,
            free,
            tuple(a),
            (0, 0),
            _counts(lim.limited),
            None,
            f'{nobody} cells unassigned',
        )
    )
    wall = np.zeros(g.shape, dtype=bool)
    wall[:, CASES_WALL_COL] = True
    wall[list(CASES_WALL_GAP_ROWS), CASES_WALL_COL] = False
    wall = wall.reshape(-1)
    geo = partition(g, wall, states(a, 0))
    moved = int(np.count_nonzero((geo.owner != east.owner) & ~wall))
    panels.append(
        CasePanel(
            'c',
            '(c) Fig 5-4: obstacles (a wall with a gap)',
            geo.owner,
            wall,
            tuple(a),
            (0, 0),
            _counts(geo.owner),
            None,
            f'{moved} free cells change owner vs no wall',
        )
    )
    z_cells = [int(g.index(c, r)) for c, r in CASES_ZETA_AGENTS]
    rows = np.arange(g.n_cells) // g.width
    zeta = (rows < CASES_UNCERTAIN_ROWS).astype(float)
    zs = states(z_cells, 0)

    def on_zeta(key, title, w_e, w_f, note=''):
        p = partition(g, free, zs, zeta=zeta, w_e=w_e, w_f=w_f)
        unc = tuple(float(zeta[p.owner == i].sum()) for i in range(2))
        return CasePanel(
            key, title, p.owner, free, tuple(z_cells), (0, 0), _counts(p.owner), unc, note
        ), p

    plain = partition(g, free, zs)
    fuel_panel, fuel_p = on_zeta('e', '(e) Fig 5-7 a: w_e = 0 (pure fuel)', 0.0, 1.0)
    same = bool(np.array_equal(fuel_p.owner, plain.owner))
    fuel_panel = fuel_panel._replace(note=f'equals the partition without zeta: {same}')
    weighted, _ = on_zeta('d', '(d) Fig 5-6 b: w_e = w_f = 1 (5-12)', 1.0, 1.0)
    no_fuel, _ = on_zeta('f', '(f) Fig 5-7 b: w_f = 0 (E32)', 1.0, 0.0)
    layout = CasePanel(
        'zeta',
        'Fig 5-6 a: lower half uncertain (zeta = 1)',
        np.full(g.n_cells, -1),
        free,
        tuple(z_cells),
        (0, 0),
        (0, 0),
        None,
        'grey: zeta = 1',
    )
    panels += [layout, weighted, fuel_panel, no_fuel]
    return panels


def figure_ch5_cases(path) -> tuple[pathlib.Path, list[CasePanel]]:
    """Write the illustrative-cases figure (Figs 5-2 to 5-7) and return its panels.

    Parameters
    ----------
    path : str or pathlib.Path
        Output image (PNG by extension).
    """
    path = pathlib.Path(path)
    g = CASES_GRID
    panels = ch5_cases()
    fig = Figure(figsize=(16.0, 7.6), constrained_layout=True)
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 4).ravel()
    rows = np.arange(g.n_cells) // g.width
    for ax, p in zip(axes, panels):
        if p.key == 'zeta':
            colours = np.where(
                (rows < CASES_UNCERTAIN_ROWS)[:, None],
                np.asarray(to_rgba('0.6')),
                np.asarray(to_rgba('white')),
            )
        else:
            colours = owner_colours(p.owner, p.blocked, CASE_COLOURS)
        draw_cells(ax, g, colours)
        draw_agents(ax, g, p.cells, p.headings, AGENT_EDGE)
        text = f'cells {list(p.counts)}' if p.key != 'zeta' else ''
        if p.uncertainty is not None:
            text += f', zeta {[round(u, 2) for u in p.uncertainty]}'
        if p.note:
            text += ('\n' if text else '') + p.note
        ax.set_title(f'{p.title}\n{text}', fontsize=8)
    fig.suptitle(
        f'Limited turn-rate Voronoi partitions, {g.width} x {g.height} hex grid, model A '
        '(agent 1 blue, agent 2 orange, nobody white, obstacles black)',
        fontsize=9,
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path, panels
