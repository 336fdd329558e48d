"""The frames of a chapter 4 mission (search and service coverage) for ``coopsearch render``.

One frame per ``/metrics/coverage`` record (every ``coverage.metrics_period_s`` of simulated
time and at the end: the rows of ``coverage.csv``), so ``--frame-step k`` is the k-th record,
at ``t = k metrics_period_s``.  Each frame shows, in the ``map`` frame [m]:

* the search team as :mod:`coopsearch_tools.render` draws a chapter 2-3 mission
  (:func:`~coopsearch_tools.render.read_search`): a search agent's maps (``--map-agent``,
  default agent 1) of the search step the record names, the regions, the true targets, the
  search agents (discs) at that step with their trails, and the accepted found declarations;
* the service agents (squares) at the record's positions, with their trails;
* their Voronoi partition, the one the true coverage cost H (4-3) of the record is taken over:
  every grid cell of the search agents' map goes to its nearest service agent
  (:func:`coopsearch_agent.core.coverage.voronoi.owners`, the cores' tie rule), and the cell
  edges between two owners are drawn.  The bag holds what that needs (the positions in
  ``/metrics/coverage``, the grid in the ``belief``); the service agents' LOCAL cells (what
  each computes from the teammates it hears, O4-6) are not drawn;
* H, the simulator's found counts and the time in the title.
"""

from __future__ import annotations

import pathlib
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from coopsearch_agent import topics
from coopsearch_agent.core.coverage.voronoi import GridSpec, owners
from coopsearch_tools import render as R

WHAT = 'a chapter 4 mission'
#: How the service agents are drawn (the search agents: discs).
SERVICE_MARKER = 's'


@dataclass(frozen=True)
class CoverageRecording:
    """What a chapter 4 frame needs, read from a bag.  Positions [m] in frame ``map``."""

    search: R.Recording  # the search team (its steps are search steps)
    steps: tuple  # (F,) 0 .. F-1: the metrics records
    t_s: tuple  # (F,) simulated time of each record [s]
    search_step: tuple  # (F,) search steps done at each record
    cost: tuple  # (F,) H (4-3), exact density of the real targets
    found_true: tuple  # (F,) the simulator's counts
    found_false: tuple
    service_ids: tuple  # the service agents, ascending
    service_xy: np.ndarray  # (F, n_service, 2)


def read(bag: pathlib.Path, present: set, map_agent: int = 1) -> CoverageRecording:
    """The chapter 4 mission of ``bag``; ValueError naming a topic it lacks."""
    from coopsearch_tools.coverage_outputs import records_from_metrics
    from coopsearch_tools.results import read_topic

    R.require(bag, present, (topics.METRICS_COVERAGE,), WHAT)
    search = R.read_search(bag, present, map_agent, WHAT)
    messages = [m for _, m in read_topic(bag, topics.METRICS_COVERAGE)]
    by_tick = {}
    for msg, rec in zip(messages, records_from_metrics(messages)):
        ids = tuple(int(i) for i in msg.agent_ids)
        if len(rec.x_m) == len(rec.y_m) == len(ids) > 0:  # else malformed: left out
            by_tick[rec.tick] = (ids, rec)  # a repeat of a tick: the last
    if not by_tick:
        raise ValueError(f'BAG: {bag} has no {topics.METRICS_COVERAGE} record to draw')
    ticks = sorted(by_tick)
    ids = by_tick[ticks[0]][0]
    recs = [by_tick[t][1] for t in ticks if by_tick[t][0] == ids]  # the team of the first
    return CoverageRecording(
        search=search,
        steps=tuple(range(len(recs))),
        t_s=tuple(r.t_s for r in recs),
        search_step=tuple(r.search_step for r in recs),
        cost=tuple(r.cost_exact for r in recs),
        found_true=tuple(r.found_true for r in recs),
        found_false=tuple(r.found_false for r in recs),
        service_ids=ids,
        service_xy=np.array([np.column_stack([r.x_m, r.y_m]) for r in recs], dtype=float),
    )


def partition_edges(points: np.ndarray, grid: GridSpec) -> np.ndarray:
    """``(E, 2, 2)`` segments [m]: the cell edges between cells of two owners
    (:func:`~coopsearch_agent.core.coverage.voronoi.owners` of ``points`` over ``grid``)."""
    own = owners(points, grid).reshape(grid.rows, grid.cols)
    h = grid.h_m
    r, c = np.nonzero(own[:, 1:] != own[:, :-1])  # between columns c and c + 1
    x = (c + 1) * h
    vertical = np.stack([np.column_stack([x, r * h]), np.column_stack([x, (r + 1) * h])], 1)
    r, c = np.nonzero(own[1:, :] != own[:-1, :])  # between rows r and r + 1
    y = (r + 1) * h
    horizontal = np.stack([np.column_stack([c * h, y]), np.column_stack([(c + 1) * h, y])], 1)
    return np.concatenate([vertical, horizontal]).reshape(-1, 2, 2)


def title(rec: CoverageRecording, k: int) -> str:
    """The title of frame ``k``: the chapter, time, search step, H and the found counts."""
    s = rec.search
    end = f'  [{s.outcome}]' if k == len(rec.steps) - 1 else ''
    return (
        f'chapter 4  t {rec.t_s[k]:g}/{rec.t_s[-1]:g} s  search step {rec.search_step[k]}  '
        f'H {rec.cost[k]:.4g}\nfound {rec.found_true[k]}/{s.n_targets} '
        f'(+{rec.found_false[k]} false)  map: agent {s.map_agent}{end}'
    )


def frames(rec: CoverageRecording, size=R.DEFAULT_SIZE) -> Iterator[np.ndarray]:
    """The frames of ``rec``, one per metrics record: ``(H, W, 3) uint8`` RGB arrays."""
    from matplotlib.collections import LineCollection

    s = rec.search
    grid = GridSpec(s.height, s.width, s.resolution_m)
    fig, canvas = R.figure(size)
    ax = R.map_axes(fig, s.width * s.resolution_m, s.height * s.resolution_m)
    image = R.search_background(fig, ax, s)
    edges = LineCollection([], colors='#ffff99', linewidths=1.0, alpha=0.7, zorder=2)
    ax.add_collection(edges)
    rings = R.FoundRings(ax)
    searchers = R.Team(ax, s.agent_ids)
    service = R.Team(ax, rec.service_ids, marker=SERVICE_MARKER, size=10)
    text = R.title(ax)
    last_search = len(s.steps) - 1
    for k in range(len(rec.steps)):
        step = min(rec.search_step[k], last_search)  # the search team's state at the record
        R.show_map(image, s, step)
        edges.set_segments(partition_edges(rec.service_xy[k], grid))
        searchers.show(s.xy, step)
        service.show(rec.service_xy, k)
        rings.show(s.found, step)
        text.set_text(title(rec, k))
        yield R.grab(canvas)
