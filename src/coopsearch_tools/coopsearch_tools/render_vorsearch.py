"""The frames of a chapter 6 mission (continuous Voronoi search) for ``coopsearch render``.

One frame per ``/metrics/vorsearch`` scan k (``t = k dt``: the rows of ``steps.csv``).  Each
shows, in the ``map`` frame [m]:

* the reference uncertainty density phi after scan k on a log scale (light = uncertain, dark
  = clean; the colour bar marks phi*).  The bag holds the prior (``/vorsearch/prior``) and the
  true positions of every scan, and the update (6-5) depends on the poses only (no stochastic
  sensor in chapter 6), so the density is replayed with the simulator's own update
  (:func:`coopsearch_agent.core.vorsearch.sensing.sense`); its sensor (gamma0, r_gamma) is in
  no message and comes from the run folder's ``config.yaml``
  (:func:`coopsearch_tools.render.mission_beside`).  The replay is checked against the bag:
  its E of every scan must equal the recorded one (:data:`ERROR_RTOL`), else the config is
  refused as not the bag's;
* each agent's limited-range cell V'_i (its ``vorsearch/markers``, the latest at or before the
  scan: markers are latched, a bag may miss some) in a translucent shade of its colour;
* every agent (a disc in its colour) at its true position, its trail, its sensing disc
  (r_gamma, solid) and its safety disc (r_o, dashed);
* E (O6-2) and its share of E0, the smallest pair distance and the pairs at ``d <= 2 r_o``
  (collisions, O6-9) of the scan in the title, all as the simulator recorded them.
"""

from __future__ import annotations

import math
import pathlib
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from coopsearch_agent import topics
from coopsearch_agent.core.coverage.voronoi import GridSpec
from coopsearch_agent.core.vorsearch.agent import vorsearch_params
from coopsearch_agent.core.vorsearch.sensing import sense, total_error
from coopsearch_tools import render as R

WHAT = 'a chapter 6 mission'
#: The replayed E of a scan must equal the recorded one to this (relative to E0): the replay
#: runs the simulator's update on the same float64 inputs, so only a wrong sensor differs.
ERROR_RTOL = 1e-9
#: Decades of the colour scale below phi*: a cell at phi* is mid-grey, one a decade cleaner
#: black (deeper is not shown apart), an uncertain one light.
DECADES_BELOW = 1.0
#: Opacity of the cells' shading (below 1: no cell pixel has an agent's exact colour).
CELL_ALPHA = 0.3
NS_CELL = 'vorsearch_cell'  # vorsearch_conversions.NS_CELL: a CUBE_LIST of V'_i's cell centres


@dataclass(frozen=True)
class VorSearchRecording:
    """What a chapter 6 frame needs, read from a bag.  Positions [m] in frame ``map``."""

    steps: tuple  # (S,) scans 0 .. final
    t_s: tuple  # (S,) simulated time of each scan [s]
    grid: GridSpec
    agent_ids: tuple
    xy: np.ndarray  # (S, n, 2) true positions
    log_phi: tuple  # (S,) (rows, cols) float32 log10 of the replayed density after the scan
    phi_star: float
    phi_max: float  # the prior's largest value
    error: tuple  # (S,) E (O6-2), recorded
    error0: float
    min_distance: tuple  # (S,) [m]; inf for one agent
    collisions: tuple  # (S,)
    owner: np.ndarray  # (S, rows * cols) index into agent_ids of the cell V'_i a cell is in
    r_gamma_m: float
    r_o_m: float
    outcome: str


def read(bag: pathlib.Path, present: set, map_agent: int = 1) -> VorSearchRecording:
    """The chapter 6 mission of ``bag``; ValueError naming a topic it lacks, or the
    ``config.yaml`` beside it when that is missing or does not match the bag."""
    from coopsearch_tools.results import read_topics
    from coopsearch_tools.vorsearch_outputs import records_from_metrics

    R.require(bag, present, (topics.METRICS_VORSEARCH, topics.VORSEARCH_PRIOR), WHAT)
    mission = R.mission_beside(bag, "sensor's gamma0 and r_gamma (the density's update)")
    if not mission.vorsearch.enabled:
        raise ValueError(f'BAG: {bag.parent / "config.yaml"} is not a chapter 6 mission')
    params = vorsearch_params(mission)
    marker_topics = sorted(
        t
        for t in present
        if t.startswith('/agent_') and t.endswith(f'/{topics.VORSEARCH_MARKERS}')
    )
    got = read_topics(
        bag, [topics.METRICS_VORSEARCH, topics.VORSEARCH_PRIOR, topics.STATUS, *marker_topics]
    )
    messages = [m for _, m in got[topics.METRICS_VORSEARCH]]
    try:
        records = records_from_metrics(messages)
    except ValueError as exc:  # per-agent arrays of the wrong length
        raise ValueError(f'BAG: {bag}: {exc}') from None
    by_step, stamps = {}, {}
    for msg, rec in zip(messages, records):
        if rec.step not in by_step:
            by_step[rec.step] = (tuple(int(i) for i in msg.agent_ids), rec)
            stamps[rec.step] = int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec)
    scans = []
    for k in range(len(by_step)):  # from scan 0 up to the first gap or the last scan
        if k not in by_step or by_step[k][0] != by_step[0][0]:
            break
        scans.append(by_step[k][1])
        if scans[-1].done:
            break
    if not scans:
        raise ValueError(f'BAG: {bag} has no {topics.METRICS_VORSEARCH} of scan 0 to start from')
    ids = by_step[0][0]

    grid = params.grid
    prior = got[topics.VORSEARCH_PRIOR][-1][1]
    phi = np.asarray(prior.phi, dtype=np.float64)
    shape = (int(prior.rows), int(prior.cols), float(prior.cell_m))
    if shape != (grid.rows, grid.cols, grid.h_m) or phi.size != grid.n_cells:
        raise ValueError(
            f'BAG: {bag.parent / "config.yaml"} does not match the bag: its grid is {grid.rows} '
            f'x {grid.cols} cells of {grid.h_m:g} m, the prior is {shape[0]} x {shape[1]} of '
            f'{shape[2]:g} m'
        )
    phi = phi.reshape(grid.rows, grid.cols)
    phi_max = float(phi.max(initial=0.0))
    xy = np.array([np.column_stack([s.x, s.y]) for s in scans], dtype=float)
    log_phi = []
    e0 = scans[0].error0
    for k, s in enumerate(scans):
        phi = sense(phi, grid, xy[k], params.gamma0, params.r_gamma_m)
        e = total_error(phi, params.phi_star)
        if not math.isclose(e, s.error, rel_tol=ERROR_RTOL, abs_tol=ERROR_RTOL * e0):
            raise ValueError(
                f'BAG: {bag.parent / "config.yaml"} does not match the bag: its sensor '
                f'(gamma0 {params.gamma0:g}, r_gamma {params.r_gamma_m:g} m) replays E = {e:.9g} '
                f'at scan {k}, the bag recorded {s.error:.9g}'
            )
        with np.errstate(divide='ignore'):
            log_phi.append(np.log10(phi).astype(np.float32))

    step_of = {t: k for k, t in stamps.items()}
    cells_of = []  # per agent: {step: flat cells of its V'_i drawn at that step}
    for i in ids:
        cells_at = {}
        for _, arr in got.get(f'{topics.agent_ns(i)}/{topics.VORSEARCH_MARKERS}', []):
            for mk in arr.markers:
                t = int(mk.header.stamp.sec) * 10**9 + int(mk.header.stamp.nanosec)
                if mk.ns == NS_CELL and mk.id == i and t in step_of:
                    pts = np.array([(p.x, p.y) for p in mk.points], dtype=float).reshape(-1, 2)
                    rc = np.floor(pts[:, ::-1] / grid.h_m).astype(np.int64)
                    ok = np.all((rc >= 0) & (rc < (grid.rows, grid.cols)), axis=1)
                    cells_at[step_of[t]] = rc[ok, 0] * grid.cols + rc[ok, 1]
        cells_of.append(cells_at)
    owner = drawn_owners(len(scans), grid.n_cells, cells_of)
    return VorSearchRecording(
        steps=tuple(s.step for s in scans),
        t_s=tuple(stamps[s.step] / 1e9 for s in scans),
        grid=grid,
        agent_ids=ids,
        xy=xy,
        log_phi=tuple(log_phi),
        phi_star=float(params.phi_star),
        phi_max=phi_max,
        error=tuple(s.error for s in scans),
        error0=e0,
        min_distance=tuple(s.min_distance for s in scans),
        collisions=tuple(s.collisions for s in scans),
        owner=owner,
        r_gamma_m=float(params.r_gamma_m),
        r_o_m=float(params.r_o_m),
        outcome=R.outcome(got[topics.STATUS]) if got[topics.STATUS] else 'RUNNING',
    )


def drawn_owners(n_steps: int, n_cells: int, cells_of) -> np.ndarray:
    """``(n_steps, n_cells)`` index into the agents of the cell ``V'_i`` each cell is drawn in
    (-1: none), from ``cells_of[a]``, agent ``a``'s ``{step: flat cells}`` as the bag holds them.

    A step whose marker the bag lacks (the latched topic keeps one message, so a busy recorder
    can miss one) shows the agent's last recorded cell; fresher cells are drawn over older
    ones, so a stale cell never hides a teammate's current one.
    """
    owner = np.full((n_steps, n_cells), -1, dtype=np.int64)
    known = [sorted(c) for c in cells_of]
    for k in range(n_steps):
        shown = []  # (the step its cell was recorded at, agent): the freshest drawn last
        for a in range(len(cells_of)):
            j = np.searchsorted(known[a], k, side='right') - 1
            if j >= 0:
                shown.append((known[a][j], a))
        for at, a in sorted(shown):
            owner[k, cells_of[a][at]] = a
    return owner


def title(rec: VorSearchRecording, k: int) -> str:
    """The title of frame ``k``: the chapter, time, E, the spacing and the collisions."""
    share = rec.error[k] / rec.error0 if rec.error0 > 0 else 0.0
    end = f'  [{rec.outcome}]' if k == len(rec.steps) - 1 else ''
    d = rec.min_distance[k]
    spacing = f'min distance {d:.3g} m' if math.isfinite(d) else 'one agent'
    return (
        f'chapter 6  t {rec.t_s[k]:.1f}/{rec.t_s[-1]:.1f} s (scan {rec.steps[k]})  '
        f'E {rec.error[k]:.4g} ({share:.1%} of E0)\n'
        f'{spacing}  collisions {rec.collisions[k]}{end}'
    )


def frames(rec: VorSearchRecording, size=R.DEFAULT_SIZE) -> Iterator[np.ndarray]:
    """The frames of ``rec``, one per scan: ``(H, W, 3) uint8`` RGB arrays of ``size``."""
    from matplotlib.colors import to_rgba
    from matplotlib.patches import Circle
    from matplotlib.ticker import MaxNLocator

    g = rec.grid
    w_m, h_m = g.cols * g.h_m, g.rows * g.h_m
    fig, canvas = R.figure(size)
    ax = R.map_axes(fig, w_m, h_m)
    top = math.log10(rec.phi_max) if rec.phi_max > 0 else 0.0
    low = math.log10(rec.phi_star) - DECADES_BELOW if rec.phi_star > 0 else top - 6.0
    image = ax.imshow(
        rec.log_phi[0],
        origin='lower',
        extent=(0, w_m, 0, h_m),
        cmap='bone',
        vmin=low,
        vmax=max(top, low + 1.0),
        interpolation='nearest',
    )
    bar = R.colour_bar(fig, image, 'log10 phi (line: phi*)')
    bar.ax.yaxis.set_major_locator(MaxNLocator(integer=True))  # whole decades: short labels
    if rec.phi_star > 0:
        bar.ax.axhline(math.log10(rec.phi_star), color='#ffff66', lw=1.5)
    palette = np.array([to_rgba(R.agent_colour(i), CELL_ALPHA) for i in rec.agent_ids])
    shade = ax.imshow(
        np.zeros((g.rows, g.cols, 4)),
        origin='lower',
        extent=(0, w_m, 0, h_m),
        interpolation='nearest',
        zorder=1,
    )
    discs = []
    for i in rec.agent_ids:
        c = R.agent_colour(i)
        discs.append(
            (
                ax.add_patch(Circle((0, 0), rec.r_gamma_m, fill=False, ec=c, lw=1.2, alpha=0.8)),
                ax.add_patch(
                    Circle((0, 0), rec.r_o_m, fill=False, ec=c, lw=0.8, ls='--', alpha=0.6)
                ),
            )
        )
    team = R.Team(ax, rec.agent_ids)
    text = R.title(ax)
    for k in range(len(rec.steps)):
        image.set_data(rec.log_phi[k])
        rgba = np.zeros((g.n_cells, 4))
        own = rec.owner[k] >= 0
        rgba[own] = palette[rec.owner[k][own]]
        shade.set_data(rgba.reshape(g.rows, g.cols, 4))
        for a, (sensing, safety) in enumerate(discs):
            sensing.center = safety.center = tuple(rec.xy[k, a])
        team.show(rec.xy, k)
        text.set_text(title(rec, k))
        yield R.grab(canvas)
