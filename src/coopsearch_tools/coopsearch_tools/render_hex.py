"""The frames of a chapter 5 mission (hex grid) for ``coopsearch render``.

One frame per ``/metrics/hex`` step (the world at the start of step k: the rows of
``steps.csv``), drawn in the hex grid's centre spacings (:mod:`coopsearch_agent.core.hex.grid`;
the ``map`` frame's metres divided by ``grid.resolution_m``, less half a cell) with the hexagons
of :mod:`coopsearch_tools.hex_figures`:

* every cell as a hexagon: obstacles dark grey (the truth, ``/mission/obstacles``), the bases
  outlined in blue, and each agent's limited-range region (its ``hex/status`` of the step,
  ``region_cells``) in a light shade of its colour (an agent's region drawn over a lower id's
  where the two agents' views overlap), nobody's cells white;
* the true targets (stars, ``/mission/targets``) and every cell an agent has declared found
  so far (its ``hex/status`` ``found_cells``; rings: green on a true target, orange elsewhere);
* every agent (a disc in its colour, a black arrow along its heading out of it) at its cell of the
  step, with its trail; beside the map, each agent's mode and fuel (the simulator's);
* the simulator's found counts (on agent 1's map, O5-12, and on any map) and the smallest fuel
  in the title.

The grid's width and height are in no message of the bag (flat cell indices need the width):
they come from the run folder's ``config.yaml`` (:func:`coopsearch_tools.render.mission_beside`),
checked against the bag (every step's cells at that step's ``/mission/status`` positions).
"""

from __future__ import annotations

import pathlib
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from coopsearch_agent import topics
from coopsearch_agent.core.hex.grid import ROW_HEIGHT, HexGrid, heading_yaw
from coopsearch_agent.core.hex.types import HexMode
from coopsearch_tools import render as R

WHAT = 'a chapter 5 mission'
#: Points of one hexagon in the simulator's TRIANGLE_LIST markers (6 triangles, the centre
#: first in each: :func:`coopsearch_agent.hex_conversions.hex_triangles`).
HEX_POINTS = 18
#: How far a position may be from its cell's centre when the config is checked [centre
#: spacings]: rounding only (the simulator publishes the centres).
POSITION_ATOL = 1e-6
#: Share of white in an agent's region colour (so that no region cell has the agent's own).
REGION_WHITE = 0.6
BASE_EDGE = '#1a4de6'  # the bases' blue of the simulator's markers
#: Length of the heading arrows [centre spacings], from the agent's centre.
ARROW = 0.6
#: Obstacles: dark grey (black would not show on the frame's black).
OBSTACLE = '#4d4d4d'


@dataclass(frozen=True)
class HexRecording:
    """What a chapter 5 frame needs, read from a bag.  Cells are flat indices of ``grid``."""

    steps: tuple  # (S,) 0 .. final
    grid: HexGrid
    resolution_m: float
    agent_ids: tuple  # 1-based, ascending
    cells: np.ndarray  # (S, n) the agents' cells
    headings: np.ndarray  # (S, n) 0..5
    fuel: np.ndarray  # (S, n) the simulator's fuel
    modes: np.ndarray  # (S, n) HexMode of the agent's latest status, -1 before its first
    owner: np.ndarray  # (S, n_cells) index into agent_ids of the region a cell is in, -1 none
    blocked: np.ndarray  # (n_cells,) bool: obstacles (the truth)
    bases: tuple  # base cells
    targets: tuple  # true target cells
    found: tuple  # ((step, cell, true?), ...) the first declaration of each cell
    found_true: tuple  # (S,) on agent 1's map (O5-12)
    found_false: tuple
    found_true_union: tuple  # (S,) on any map
    min_fuel: tuple  # (S,)
    n_targets: int
    outcome: str


def cells_at(grid: HexGrid, xy_m, res: float) -> np.ndarray:
    """The cells whose centres are at ``xy_m`` ``(N, 2)`` [m] (the inverse of
    :meth:`HexGrid.map_xy`, rounded to the nearest centre)."""
    xy = np.asarray(xy_m, dtype=float).reshape(-1, 2) / res - 0.5
    row = np.rint(xy[:, 1] / ROW_HEIGHT).astype(np.int64)
    col = np.rint(xy[:, 0] - 0.5 * (row & 1)).astype(np.int64)
    return grid.index(col, row)


def _marker_points(msg, ns: str) -> list:
    """The hexagons' centres [m] of the TRIANGLE_LIST marker ``ns`` of a MarkerArray."""
    out = []
    for mk in msg.markers if msg is not None else ():
        if mk.ns == ns and len(mk.points) % HEX_POINTS == 0:
            out += [(p.x, p.y) for p in mk.points[::HEX_POINTS]]
    return out


def _placed_as_recorded(grid: HexGrid, res: float, cells: np.ndarray, status) -> bool:
    """Whether ``grid`` puts the agents' cells ``(S, n)`` of every step at the positions of
    that step's status record (the simulator publishes both; a wrong width moves every agent
    off row 0)."""
    if not status or cells.max(initial=0) >= grid.n_cells:
        return False
    for rec in status[: len(cells)]:
        xy = np.column_stack([rec.x_m, rec.y_m])
        if xy.shape != (cells.shape[1], 2) or not np.allclose(
            grid.map_xy(cells[rec.step], res) / res, xy / res, rtol=0.0, atol=POSITION_ATOL
        ):
            return False
    return True


def read(bag: pathlib.Path, present: set, map_agent: int = 1) -> HexRecording:
    """The chapter 5 mission of ``bag``; ValueError naming a topic it lacks, or the
    ``config.yaml`` beside it when that is missing or does not match the bag."""
    from coopsearch_tools.hex_outputs import records_from_metrics
    from coopsearch_tools.results import read_topics

    R.require(bag, present, (topics.METRICS_HEX, topics.STATUS), WHAT)
    mission = R.mission_beside(bag, "hex grid's width and height")
    grid = HexGrid(mission.grid.width, mission.grid.height)
    res = float(mission.grid.resolution_m)
    status_topics = sorted(
        t for t in present if t.startswith('/agent_') and t.endswith(f'/{topics.HEX_STATUS}')
    )
    got = read_topics(
        bag,
        [topics.METRICS_HEX, topics.STATUS, topics.TARGETS, topics.HEX_OBSTACLES, *status_topics],
    )
    messages = [m for _, m in got[topics.METRICS_HEX]]
    by_step = {}
    try:
        for msg, rec in zip(messages, records_from_metrics(messages)):
            by_step.setdefault(rec.metrics.step, (tuple(int(i) for i in msg.agent_ids), rec))
    except ValueError as exc:  # per-agent arrays of the wrong length
        raise ValueError(f'BAG: {bag}: {exc}') from None
    recs = []
    for k in range(len(by_step)):  # from step 0 up to the first gap
        if k not in by_step or by_step[k][0] != by_step[0][0]:
            break
        recs.append(by_step[k][1])
    if not recs:
        raise ValueError(f'BAG: {bag} has no {topics.METRICS_HEX} of step 0 to start from')
    ids = by_step[0][0]
    cells = np.array([r.metrics.cells for r in recs], dtype=np.int64)
    if not _placed_as_recorded(grid, res, cells, R._records(got[topics.STATUS])):
        raise ValueError(
            f'BAG: {bag.parent / "config.yaml"} does not match the bag: its {grid.width} x '
            f'{grid.height} grid of {res:g} m cells does not put the agents where '
            f'{topics.STATUS} has them'
        )

    steps = [r.metrics.step for r in recs]
    n = len(ids)
    modes = np.full((len(recs), n), -1, dtype=np.int64)
    owner = np.full((len(recs), grid.n_cells), -1, dtype=np.int64)
    first_found = {}
    for a, i in enumerate(ids):
        name = f'{topics.agent_ns(i)}/{topics.HEX_STATUS}'
        latest = {}
        for _, msg in got.get(name, []):
            if int(msg.agent_id) == i and int(msg.step) not in latest:
                latest[int(msg.step)] = msg
        known = sorted(latest)
        for k, step in enumerate(steps):
            j = np.searchsorted(known, step, side='right') - 1
            if j < 0:
                continue
            msg = latest[known[j]]
            modes[k, a] = int(msg.mode)
            region = np.asarray(msg.region_cells, dtype=np.int64)
            owner[k, region[region < grid.n_cells]] = a
        for step in known:
            for c in np.asarray(latest[step].found_cells, dtype=np.int64):
                first_found[int(c)] = min(first_found.get(int(c), step), step)
    mismatch = ValueError(
        f'BAG: {bag.parent / "config.yaml"} does not match the bag: its {grid.width} x '
        f'{grid.height} grid of {res:g} m cells does not hold the cells of the bag'
    )

    def cells_of(points) -> tuple:
        """The cells at ``points`` [m], which must be cell centres of ``grid``."""
        xy = np.asarray(points, dtype=float).reshape(-1, 2)
        c = cells_at(grid, xy, res)
        if np.any((c < 0) | (c >= grid.n_cells)) or not np.allclose(
            grid.map_xy(c, res) / res, xy / res, rtol=0.0, atol=POSITION_ATOL
        ):
            raise mismatch
        return tuple(int(v) for v in c)

    obstacles = got[topics.HEX_OBSTACLES][-1][1] if got[topics.HEX_OBSTACLES] else None
    blocked = np.zeros(grid.n_cells, dtype=bool)
    blocked[list(cells_of(_marker_points(obstacles, 'hex_obstacles')))] = True
    truth = got[topics.TARGETS]
    targets = cells_of([(p.position.x, p.position.y) for p in truth[-1][1].poses] if truth else [])
    return HexRecording(
        steps=tuple(steps),
        grid=grid,
        resolution_m=res,
        agent_ids=ids,
        cells=cells,
        headings=np.array([r.metrics.headings for r in recs], dtype=np.int64),
        fuel=np.array([r.metrics.fuel for r in recs], dtype=float),
        modes=modes,
        owner=owner,
        blocked=blocked,
        bases=cells_of(_marker_points(obstacles, 'hex_bases')),
        targets=targets,
        found=tuple(
            (s, c, c in targets) for c, s in sorted(first_found.items(), key=lambda kv: kv[::-1])
        ),
        found_true=tuple(r.score.true_first for r in recs),
        found_false=tuple(r.score.false_first for r in recs),
        found_true_union=tuple(r.score.true_union for r in recs),
        min_fuel=tuple(r.metrics.min_fuel for r in recs),
        n_targets=len(targets),
        outcome=R.outcome(got[topics.STATUS]),
    )


def mode_name(mode: int) -> str:
    return HexMode(mode).name if mode in set(HexMode) else '?'


def title(rec: HexRecording, k: int) -> str:
    """The title of frame ``k``: the chapter, the step, the found counts and the fuel."""
    last = rec.steps[-1]
    end = f'  [{rec.outcome}]' if k == len(rec.steps) - 1 else ''
    return (
        f'chapter 5  step {rec.steps[k]}/{last}  found {rec.found_true[k]}/{rec.n_targets} '
        f"(+{rec.found_false[k]} false) on agent 1's map\n"
        f'{rec.found_true_union[k]} on any map  min fuel {rec.min_fuel[k]:g}{end}'
    )


def label(rec: HexRecording, k: int, a: int) -> str:
    """The side label of agent ``a`` (index) in frame ``k``: its id, mode and fuel."""
    return f'{rec.agent_ids[a]}  fuel {rec.fuel[k, a]:g}\n{mode_name(rec.modes[k, a])}'


def frames(rec: HexRecording, size=R.DEFAULT_SIZE) -> Iterator[np.ndarray]:
    """The frames of ``rec``, one per step: ``(H, W, 3) uint8`` RGB arrays of ``size``."""
    from matplotlib.collections import PolyCollection
    from matplotlib.colors import to_rgba
    from matplotlib.patches import Rectangle

    from coopsearch_tools.hex_figures import draw_cells, hexagons, owner_colours

    grid = rec.grid
    centres = grid.centres()
    fig, canvas = R.figure(size)
    ax = R.map_axes(fig, 1.0, 1.0)
    light = [
        tuple(REGION_WHITE + (1.0 - REGION_WHITE) * v for v in to_rgba(R.agent_colour(i))[:3])
        for i in rec.agent_ids
    ]
    draw_cells(ax, grid, owner_colours(rec.owner[0], rec.blocked, light, obstacle=OBSTACLE))
    cells = ax.collections[-1]  # draw_cells' PolyCollection: its colours change per frame
    ax.add_collection(
        PolyCollection(
            hexagons(grid)[list(rec.bases)], facecolors='none', edgecolors=BASE_EDGE, lw=2.0
        )
    )
    R.stars(ax, centres[list(rec.targets)])
    found = tuple((s, *centres[c], ok) for s, c, ok in rec.found)
    rings = R.FoundRings(ax)
    team = R.Team(ax, rec.agent_ids)
    xy = centres[rec.cells]  # (S, n, 2)
    arrows = ax.quiver(
        xy[0, :, 0],
        xy[0, :, 1],
        np.zeros(len(rec.agent_ids)),
        np.zeros(len(rec.agent_ids)),
        angles='xy',
        scale_units='xy',
        scale=1.0,
        color='black',
        width=0.006,
        zorder=5.5,  # over the trails, under the discs: a pointer out of the disc
    )
    text = R.title(ax)
    labels = []
    for a, i in enumerate(rec.agent_ids):
        y = 0.9 - 0.07 * a
        fig.patches.append(
            Rectangle(
                (0.875, y - 0.012),
                0.014,
                0.014,
                transform=fig.transFigure,
                color=R.agent_colour(i),
                alpha=0.8,
                figure=fig,
            )
        )
        labels.append(fig.text(0.895, y, '', color='white', fontsize=7, va='top'))
    for k in range(len(rec.steps)):
        cells.set_facecolor(owner_colours(rec.owner[k], rec.blocked, light, obstacle=OBSTACLE))
        team.show(xy, k)
        yaw = heading_yaw(rec.headings[k])
        arrows.set_offsets(xy[k])
        arrows.set_UVC(ARROW * np.cos(yaw), ARROW * np.sin(yaw))
        rings.show(found, rec.steps[k])
        text.set_text(title(rec, k))
        for a, lab in enumerate(labels):
            lab.set_text(label(rec, k, a))
        yield R.grab(canvas)
