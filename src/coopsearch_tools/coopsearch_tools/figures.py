"""Figures for the documentation (matplotlib, Agg canvas, no pyplot state).

``figure_2_2(path)`` redraws the thesis's Figure 2-2: the probability maps of scenario 1
(unknown number of targets) and scenario 6 (at most one target) from the same prior, after a
miss and then a hit.
"""

from __future__ import annotations

import pathlib

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from coopsearch_agent.core import sensors as S
from coopsearch_agent.core.belief.factory import make_model
from coopsearch_agent.core.belief.priors import uniform_prior
from coopsearch_agent.core.region import Region

#: Scene of the figure: grid (rows, cols), uncertainty region, sensor, and the looked-at cells
#: as (row, col).
FIG_2_2_SHAPE = (10, 10)
FIG_2_2_REGION = Region(3, 3, 4, 4)  # (col0, row0, n_cols, n_rows)
FIG_2_2_GAMMA, FIG_2_2_EPSILON = 0.9, 0.1
FIG_2_2_MISS_CELL = (4, 4)
FIG_2_2_HIT_CELL = (5, 6)


def figure_2_2(path) -> pathlib.Path:
    """Write Figure 2-2 (scenario 1 left, scenario 6 right; prior, after a miss, after a hit).

    Parameters
    ----------
    path : str or pathlib.Path
        Output image (PNG by extension).

    Returns
    -------
    pathlib.Path
        The written file.
    """
    path = pathlib.Path(path)
    h, w = FIG_2_2_SHAPE
    prior = uniform_prior(FIG_2_2_SHAPE, FIG_2_2_REGION, mass=1.0)
    sensor = S.BernoulliSensor(FIG_2_2_GAMMA, FIG_2_2_EPSILON)
    miss = FIG_2_2_MISS_CELL[0] * w + FIG_2_2_MISS_CELL[1]
    hit = FIG_2_2_HIT_CELL[0] * w + FIG_2_2_HIT_CELL[1]
    columns = []
    for scenario in (1, 6):
        model = make_model(scenario, FIG_2_2_SHAPE, prior, sensor)
        maps = [model.probabilities()[0]]
        model.update([miss], [0])
        maps.append(model.probabilities()[0])
        model.update([hit], [1])
        maps.append(model.probabilities()[0])
        columns.append(maps)
    vmax = max(m.max() for col in columns for m in col)
    fig = Figure(figsize=(7.0, 10.0), constrained_layout=True)
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 2)
    titles = [
        'prior',
        f'after a miss at {FIG_2_2_MISS_CELL}',
        f'after a hit at {FIG_2_2_HIT_CELL}',
    ]
    letters = 'abcdef'
    image = None
    for c, (scenario, maps) in enumerate(zip((1, 6), columns)):
        for r, p in enumerate(maps):
            ax = axes[r, c]
            image = ax.imshow(
                p,
                origin='upper',
                cmap='viridis',
                vmin=0.0,
                vmax=vmax,
                extent=(0, w, h, 0),
                interpolation='nearest',
            )
            c0, r0, nc, nr = FIG_2_2_REGION
            region = p[r0 : r0 + nr, c0 : c0 + nc].copy()
            if r > 0:  # the other cells of the region: unchanged (left) or moved (right)
                for cell in (FIG_2_2_MISS_CELL, FIG_2_2_HIT_CELL)[:r]:
                    region[cell[0] - r0, cell[1] - c0] = np.nan
            ax.set_title(
                f'({letters[3 * c + r]}) scenario {scenario}: {titles[r]}\n'
                f'other region cells: {np.nanmean(region):.4f}',
                fontsize=8,
            )
            ax.set_xticks(range(0, w + 1, 3))
            ax.set_yticks(range(0, h + 1, 3))
            if r > 0:
                cell = FIG_2_2_MISS_CELL if r == 1 else FIG_2_2_HIT_CELL
                ax.add_patch(_cell_box(cell))
            i, j = FIG_2_2_MISS_CELL if r == 1 else FIG_2_2_HIT_CELL
            if r > 0:
                ax.text(
                    j + 0.5,
                    i + 0.5,
                    f'{p[i, j]:.3f}',
                    ha='center',
                    va='center',
                    color='w',
                    fontsize=6,
                )
    fig.colorbar(image, ax=axes, shrink=0.6, label='probability of a target in the cell')
    fig.suptitle(
        f'Figure 2-2: unknown number (left) vs at most one target (right), '
        f'gamma={FIG_2_2_GAMMA}, epsilon={FIG_2_2_EPSILON}',
        fontsize=9,
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def _cell_box(cell) -> Rectangle:
    """A red outline around cell ``(row, col)`` in the image's (x = col, y = row) axes."""
    i, j = cell
    return Rectangle((j, i), 1, 1, fill=False, edgecolor='red', linewidth=1.5)
