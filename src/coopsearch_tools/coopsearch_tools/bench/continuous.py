"""``coopsearch bench continuous``: one chapter 6 control step of a team, against a per-cell
reference.

Measures, in one run on this machine, on a 10 m x 10 m domain of ``--grids`` cells a side
(100: the thesis's 0.1 m cells, L2311; 1000: 1 cm cells) with ``--teams`` agents:

* ``team_step``: **one control step of the team** (spec 3.3 steps 1-6: the scan (6-5) of
  every agent's disc, then every agent's limited-range cell, masses, centroid and errors, the
  potential, the latched switch and the saturated command), with the core's functions in the
  order :meth:`~coopsearch_agent.core.vorsearch.agent.VorSearchAgentCore.step` calls them,
  the scan done once for the team.  This is the figure of the goals (issue 10: <= 1 ms at
  100 x 100, <= 20 ms at 1000 x 1000, 5 agents);
* ``agents_step``: every agent's own :meth:`VorSearchAgentCore.step` (each agent scans its
  own copy of the map, as in the nodes and the in-process runner: n scans, n commands), on a
  shallow copy of a prepared agent per call (the copy, microseconds, is inside the figure);
  ``world_sense``: :meth:`VorSearchWorld.sense` (the reference scan and its metrics);
* a breakdown of ``team_step``: the scan, the cells ``V'_i`` with their aggregates, ``V''_i``
  with ``e_i`` and ``q*_i`` (computed by the core only when the switch needs them), the
  potential and the switch.

Two states per grid (:func:`make_state`):

* ``'nominal'``: mid-search: scenario 2's three Gaussians (sigma 1.5 m) at a mean of 1 per
  cell, the agents at random safe positions (pairs > 2 r_o) with random speeds up to
  0.3 m/s, every agent in NOMINAL with an uncleared disc (the usual step: ``V''_i`` is not
  needed);
* ``'perturb'``: late search: the map clean (``phi*/2``) but for small dirty patches (four by
  the walls, one more in the middle), up to 5 agents at rest on a lattice at least 2.5 m apart
  (the corners of a 5 m square and its centre, on cell corners), their discs clean: every
  agent's Cbar holds, so it computes ``e_i`` and ``q*_i`` over the bounding box of the dirty
  cells (nearly the whole grid here) and switches to (6-35).  Every step in PERTURB pays this
  too (the latch re-reads ``e_i``).

``reference``: :func:`reference_step` below, THE BENCHMARK'S YARDSTICK (never used in
production): a plain-Python loop over cells written straight from the definitions ((6-4),
(6-5), (6-15), (6-16), (6-23)-(6-28), (6-32), (6-34)-(6-36) with the latch, the saturation),
on the same state in the same run.  It visits the cells that can matter (module
:func:`reference_step`'s docstring: those within a disc's bounding square, and, for an agent
whose switch asks for ``V''_i``, the cells with ``phi > phi*``), so it runs in about a
second at 1000 x 1000 as well; ``agree`` says whether the production step gave the same map,
cells, errors, targets, modes and commands (to :data:`RTOL`), and the command exits 1 if not.

**BLAS threads.**  The cells' moments are ``np.dot`` products; above a size (a disc at 1 cm
cells holds 31416 of them) OpenBLAS runs them on several threads, and on a machine whose
cores are busy those threads wait on each other: one ``np.dot`` of 31416 floats then takes
about 12 ms instead of 6 us.  ``machine.blas`` records a probe of it and the thread settings
(``OPENBLAS_NUM_THREADS=1`` in the environment removes it).

Every figure is the median (and the 90th percentile) of repeated timings
(:func:`coopsearch_tools.bench.timing.median_time`'s rule).
"""

from __future__ import annotations

import argparse
import copy
import math
import os
import pathlib
import platform
import sys
import time

import numpy as np

from coopsearch_agent.core.coverage.voronoi import GridSpec
from coopsearch_agent.core.vorsearch import collision as _col
from coopsearch_agent.core.vorsearch import control as _ctl
from coopsearch_agent.core.vorsearch import geometry as _geo
from coopsearch_agent.core.vorsearch import sensing as _sen
from coopsearch_agent.core.vorsearch.agent import VorSearchAgentCore, VorSearchParams
from coopsearch_tools.argtypes import non_negative_int, positive_int
from coopsearch_tools.bench.timing import median_time, write_results

#: The domain side [m] (L2311) and the goals of issue 10 [ms] by cells a side (5 agents).
DOMAIN_M = 10.0
GOALS_MS = {100: 1.0, 1000: 20.0}
GOAL_TEAM = 5
DEFAULT_GRIDS = (100, 1000)
DEFAULT_TEAMS = (5,)
STATES = ('nominal', 'perturb')
#: Timing budget per figure.
MEASURE_S = 0.5
MIN_REPS = 20
MAX_REPS = 5000
#: Largest relative difference at which production and reference agree (sums in another
#: order differ by rounding: ~1e-13 relative at 10^4 cells).
RTOL = 1e-9
#: The late-search state: its cleared value, patch width [m] and the lattice of its agents.
PATCH_SIGMA_M = 0.2
LATTICE_M = (2.5, 5.0, 7.5)
#: Four patches by the walls (the dirty box spans the grid) and one the centre agent owns.
PATCHES_M = ((0.6, 5.0), (9.4, 5.0), (5.0, 0.6), (5.0, 9.4), (5.0, 6.9))


# ----------------------------------------------------------------------------- states


def params_for(side: int) -> VorSearchParams:
    """The thesis's parameters (spec 3.4, mass_scale 10) on a ``side x side`` grid of the
    10 m domain."""
    return VorSearchParams(GridSpec(int(side), int(side), DOMAIN_M / int(side)))


def _lattice(n: int) -> np.ndarray:
    a, b, c = LATTICE_M
    order = [(a, a), (c, a), (a, c), (c, c), (b, b)]  # each owns a dirty patch
    if n > len(order):
        raise ValueError(f"the 'perturb' state holds at most {len(order)} agents, got {n}")
    return np.array(order[:n], dtype=float)


def make_state(kind: str, side: int, n_agents: int, seed: int = 0) -> dict:
    """A bench state (module docstring): ``params, phi (rows, cols), positions (n, 2) [m],
    velocities (n, 2) [m/s], kind``."""
    from coopsearch_sim.core import vorsearch_world as W

    if kind not in STATES:
        raise ValueError(f'kind must be one of {list(STATES)}, got {kind!r}')
    if n_agents < 1:
        raise ValueError(f'n_agents must be >= 1, got {n_agents}')
    prm = params_for(side)
    grid = prm.grid
    rng = np.random.default_rng([seed, side, n_agents, STATES.index(kind)])
    if kind == 'nominal':
        centres = W.draw_centres(grid, 3, rng)
        phi = np.array(W.gaussian_density(grid, centres, 1.5, float(grid.n_cells)))
        pos = W.start_positions('random', n_agents, grid, prm.r_o_m, rng)
        speed = rng.uniform(0.0, 0.3, n_agents)
        angle = rng.uniform(0.0, 2.0 * math.pi, n_agents)
        vel = np.stack([speed * np.cos(angle), speed * np.sin(angle)], axis=1)
    else:
        # on cell corners: a disc about a corner holds a symmetric set of cell centres (none
        # at exactly r_gamma), so the centroid is the agent's position and ubar = 0
        pos = np.round(_lattice(n_agents) / grid.h_m) * grid.h_m
        vel = np.zeros_like(pos)
        x, y = grid.x_m(), grid.y_m()
        phi = np.full((grid.rows, grid.cols), prm.phi_star / 2.0)
        for cx, cy in PATCHES_M:
            gx = np.exp(-((x - cx) ** 2) / (2 * PATCH_SIGMA_M**2))
            gy = np.exp(-((y - cy) ** 2) / (2 * PATCH_SIGMA_M**2))
            phi += np.outer(gy, gx)
    phi.setflags(write=False)
    return {'params': prm, 'phi': phi, 'positions': pos, 'velocities': vel, 'kind': kind}


# ----------------------------------------------------------------------------- production


def _rngs(n: int, seed: int):
    return [np.random.default_rng([seed, 63, i + 1]) for i in range(n)]


def production_step(state: dict, seed: int = 0, outer: bool = False, rngs=None) -> dict:
    """One control step of the team with the core's functions (module docstring): the scan
    once, then each agent's cell, potential and command from a fresh latch (NOMINAL).

    ``outer``: also read every agent's ``e_i`` and ``q*_i`` afterwards (for the comparison;
    not part of the timed step).  ``rngs``: the agents' generators, made once by the caller as
    the agents hold theirs (a redraw, which these states never need, would then change them);
    default: fresh ones from ``seed``.
    """
    prm = state['params']
    grid, pts, vel = prm.grid, state['positions'], state['velocities']
    phi = _sen._sense(state['phi'], grid, pts, prm.mu0, prm.r_gamma_m)
    out = {'phi': phi, 'cells': [], 'commands': []}
    for k, rng in enumerate(_rngs(len(pts), seed) if rngs is None else rngs):
        cell = _geo._limited_cell(k, pts, phi, grid, prm.r_gamma_m, prm.phi_star, prm.mass_scale)
        rep = _col._repulsion(k, pts, prm.r_o_m, prm.r_gamma_m)
        rep2 = rep
        if prm.r_gamma_prime_m != prm.r_gamma_m:
            rep2 = _col._repulsion(k, pts, prm.r_o_m, prm.r_gamma_prime_m)
        outranked = bool(len(rep2.interacting) and rep2.interacting[0] < k)
        cmd = _ctl._command(
            _ctl.LatchState(), cell, vel[k], rep.gradient, rep2.gradient, prm.gains, prm.rule,
            rng, outranked,
        )  # fmt: skip
        out['cells'].append(cell)
        out['commands'].append(cmd)
    if outer:
        out['error_total'] = [c.error_total for c in out['cells']]
        out['q_star'] = [c.q_star for c in out['cells']]
    return out


def agent_cores(state: dict, seed: int = 0) -> list:
    """The team's :class:`VorSearchAgentCore` objects, each holding the state's map."""
    prm = state['params']
    return [
        VorSearchAgentCore(i + 1, prm, state['phi'], rng)
        for i, rng in enumerate(_rngs(len(state['positions']), seed))
    ]


def agents_step(cores: list, state: dict) -> list:
    """Every agent's own step (its scan, cell and command) on a shallow copy of each core:
    the cores replace, never change, their map and latch, so a copy starts from the same
    state every call."""
    pts, vel = state['positions'], state['velocities']
    n = len(pts)
    out = []
    for k, core in enumerate(cores):
        mates = {j + 1: pts[j] for j in range(n) if j != k}
        out.append(copy.copy(core).step(pts[k], vel[k], mates))
    return out


# ----------------------------------------------------------------------------- reference


def reference_step(state: dict) -> dict:
    """THE BENCHMARK REFERENCE (not production): the team's step by a loop over cells.

    Written from the definitions, with plain Python floats: cell ``(r, c)`` has centre
    ``((c + 0.5) h, (r + 0.5) h)`` and area ``h^2``; its owner is the agent at the least
    squared distance ``dx*dx + dy*dy`` (the lowest index on a tie); the scan multiplies its
    ``phi`` by ``1 - mu0 (r_gamma^2 - d^2)`` when the owner is within ``r_gamma`` (6-5);
    ``V'_i`` are the cells owned by i within ``r_gamma``, whose ``phi A`` sums give ``M'_i``
    (times the mass scale), ``C'_i`` and ``e'_i``; the potential sums (6-32)'s slope with the
    finite clip at ``d <= 2 r_o`` (O6-9); the command is (6-34), or (6-35) when Cbar holds
    (``|ubar| < u_tol``, ``e'_i <= e_tol < e_i``), with ``e_i = e'_i + e''_i`` and ``q*`` the
    cell of ``V''_i`` of highest phi (nearest to the agent, then lowest index, on ties), then
    scaled to ``|u| <= u_max``.

    Which cells it visits: a cell farther than ``r_gamma`` from every agent keeps its phi and
    is in no ``V'_i``, so the first pass visits only the cells of each agent's bounding square
    ``|x - p_x|, |y - p_y| <= r_gamma + h``; a cell with ``phi <= phi*`` outside every disc adds
    nothing to any ``e''_i`` and is no candidate for ``q*``, so the second pass, run only when
    some agent's Cbar asks for ``V''_i``, computes owners only for cells with ``phi > phi*``.

    Returns
    -------
    dict
        ``phi`` (rows, cols) after the scan, per agent ``mass``, ``centroid``,
        ``error_inner``, ``error_total`` (None when not needed), ``q_star`` (None when not
        needed or none), ``mode`` (0 NOMINAL, 1 PERTURB) and ``command`` [m/s^2]; ``cells``:
        the cells of the first pass; ``stalled``: agents whose (6-35) stalled (Cbar': a
        random redraw the reference does not reproduce).
    """
    prm = state['params']
    g = prm.grid
    rows, cols, h = g.rows, g.cols, g.h_m
    area = h * h
    rg, r_o = prm.r_gamma_m, prm.r_o_m
    rg2 = rg * rg
    mu0 = 2.0 * (prm.gamma0 - 0.5) / rg2
    star = prm.phi_star
    gains, rule = prm.gains, prm.rule
    pts = [(float(p[0]), float(p[1])) for p in state['positions']]
    vel = [(float(v[0]), float(v[1])) for v in state['velocities']]
    n = len(pts)
    phi = np.array(state['phi'], dtype=float).tolist()

    def owner_of(x, y):
        best, best_d2 = 0, math.inf
        for i, (px, py) in enumerate(pts):
            dx, dy = x - px, y - py
            d2 = dx * dx + dy * dy
            if d2 < best_d2:
                best, best_d2 = i, d2
        return best, best_d2

    # pass 1: the cells of the agents' bounding squares
    visit = set()
    for px, py in pts:
        c0 = max(0, int(math.floor((px - rg - h) / h)))
        c1 = min(cols - 1, int(math.ceil((px + rg + h) / h)))
        r0 = max(0, int(math.floor((py - rg - h) / h)))
        r1 = min(rows - 1, int(math.ceil((py + rg + h) / h)))
        for r in range(r0, r1 + 1):
            for c in range(c0, c1 + 1):
                visit.add((r, c))
    new = [row[:] for row in phi]
    mass = [0.0] * n
    first_x, first_y = [0.0] * n, [0.0] * n
    err_in = [0.0] * n
    for r, c in sorted(visit):
        x, y = (c + 0.5) * h, (r + 0.5) * h
        i, d2 = owner_of(x, y)
        if d2 <= rg2:
            value = phi[r][c] * (1.0 - mu0 * (rg2 - d2))
            new[r][c] = value
            mass[i] += value * area
            first_x[i] += value * area * x
            first_y[i] += value * area * y
            err_in[i] += max(0.0, value - star) * area
    centroid = [
        (first_x[i] / mass[i], first_y[i] / mass[i]) if mass[i] > 0.0 else pts[i] for i in range(n)
    ]
    # the potential (6-32), its slope with the clip of O6-9
    grad = [[0.0, 0.0] for _ in range(n)]
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            dx, dy = pts[i][0] - pts[j][0], pts[i][1] - pts[j][1]
            d = math.sqrt(dx * dx + dy * dy)
            dc = 2.0 * r_o + 0.01 * (rg - r_o) if d <= 2.0 * r_o else d
            slope = 2.0 * (rg - r_o) / (dc - 2.0 * r_o) ** 2 if dc < 2.0 * rg else 0.0
            if d > 0.0:
                grad[i][0] += slope * dx / d
                grad[i][1] += slope * dy / d
    ubar = []
    for i in range(n):
        m = prm.mass_scale * mass[i]
        ubar.append(
            tuple(
                -gains.k_c * m * (pts[i][a] - centroid[i][a])
                - gains.k_p * vel[i][a]
                + gains.k_u * grad[i][a]
                for a in range(2)
            )
        )
    asks = [math.hypot(*ubar[i]) < rule.u_tol and err_in[i] <= rule.e_tol for i in range(n)]
    # pass 2, only for the agents whose Cbar asks for V''_i: the cells with phi > phi*
    err_out = [0.0] * n
    best = [None] * n  # (phi, d2, flat index) of the best q* candidate so far
    if any(asks):
        for r in range(rows):
            row = new[r]
            for c in range(cols):
                value = row[c]
                if value <= star:
                    continue
                x, y = (c + 0.5) * h, (r + 0.5) * h
                i, d2 = owner_of(x, y)
                if not asks[i] or d2 <= rg2:
                    continue
                err_out[i] += (value - star) * area
                key = (-value, d2, r * cols + c)
                if best[i] is None or key < best[i]:
                    best[i] = key
    out = {
        'phi': np.array(new),
        'mass': [prm.mass_scale * m for m in mass],
        'centroid': centroid,
        'error_inner': err_in,
        'error_total': [err_in[i] + err_out[i] if asks[i] else None for i in range(n)],
        'q_star': [],
        'mode': [],
        'command': [],
        'cells': len(visit),
        'stalled': [],
    }
    for i in range(n):
        q = None
        if asks[i] and best[i] is not None:
            flat = best[i][2]
            q = ((flat % cols + 0.5) * h, (flat // cols + 0.5) * h)
        perturb = asks[i] and err_in[i] + err_out[i] > rule.e_tol and q is not None
        if perturb:
            u = tuple(
                -gains.k_c_prime * (pts[i][a] - q[a])
                - gains.k_p_prime * vel[i][a]
                + gains.k_u_prime * grad[i][a]
                for a in range(2)
            )
            if math.hypot(*u) < rule.u_tol and math.hypot(*vel[i]) < rule.v_tol:
                out['stalled'].append(i)
        else:
            u = ubar[i]
        norm = math.hypot(*u)
        if norm > rule.u_max:
            u = (u[0] * rule.u_max / norm, u[1] * rule.u_max / norm)
        out['q_star'].append(q if asks[i] else None)
        out['mode'].append(1 if perturb else 0)
        out['command'].append(u)
    return out


def compare(prod: dict, ref: dict) -> dict:
    """Largest differences between :func:`production_step` (with ``outer``) and
    :func:`reference_step`, and whether they agree to :data:`RTOL`."""
    phi_p, phi_r = np.asarray(prod['phi']), ref['phi']
    scale = max(1.0, float(np.max(np.abs(phi_r))))
    cells = prod['cells']
    cmds = prod['commands']

    def rel(a, b):
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b)))) if a.size else 0.0

    diffs = {
        'phi': float(np.max(np.abs(phi_p - phi_r))) / scale,
        'mass': rel([c.mass for c in cells], ref['mass']),
        'centroid': rel([c.centroid for c in cells], ref['centroid']),
        'error_inner': rel([c.error_inner for c in cells], ref['error_inner']),
        'command': rel([c.u for c in cmds], ref['command']),
    }
    needed = [i for i, e in enumerate(ref['error_total']) if e is not None]
    diffs['error_total'] = rel(
        [prod['error_total'][i] for i in needed], [ref['error_total'][i] for i in needed]
    )
    same_q = all(
        (prod['q_star'][i] is None) == (ref['q_star'][i] is None)
        and (ref['q_star'][i] is None or np.array_equal(prod['q_star'][i], ref['q_star'][i]))
        for i in needed
    )
    same_modes = [int(c.mode != _ctl.Mode.NOMINAL) for c in cmds] == ref['mode']
    agree = all(v <= RTOL for v in diffs.values()) and same_q and same_modes and not ref['stalled']
    return {
        'max_rel_diff': diffs,
        'same_q_star': bool(same_q),
        'same_modes': bool(same_modes),
        'modes': ref['mode'],
        'needs_outer': len(needed),
        'agree': bool(agree),
    }


# ----------------------------------------------------------------------------- timing


def _measure(fn, cases, min_time_s=MEASURE_S, min_repeats=MIN_REPS, max_repeats=MAX_REPS):
    """``(median_ms, p90_ms, repeats)`` of ``fn(*case)``: as many calls as the house's timing
    rule makes, each recording its own duration; both figures come from those durations (the
    rule's own median times the wrapper too, and could exceed their 90th percentile)."""
    durations = []

    def timed(*case):
        t0 = time.perf_counter()
        fn(*case)
        durations.append(time.perf_counter() - t0)

    timing = median_time(
        timed, cases, min_time_s=min_time_s, min_repeats=min_repeats, max_repeats=max_repeats
    )
    ms = 1e3 * np.asarray(durations)
    return float(np.median(ms)), float(np.percentile(ms, 90)), timing.repeats


def _figure(fn, cases, **kw) -> dict:
    med, p90, reps = _measure(fn, cases, **kw)
    return {'median_ms': med, 'p90_ms': p90, 'repeats': reps}


def breakdown(state: dict, **kw) -> dict:
    """Medians [ms] of the parts of :func:`production_step`: ``sense`` (the team's scan),
    ``cells`` (every ``V'_i`` and its aggregates), ``outer`` (every agent's ``V''_i``,
    ``e_i`` and ``q*_i``, which the core computes only when the switch asks), and
    ``potential_switch`` (the potential, the switch and the saturation, on cells whose
    ``V''_i`` parts are already known)."""
    prm = state['params']
    grid, pts, vel = prm.grid, state['positions'], state['velocities']
    phi = _sen._sense(state['phi'], grid, pts, prm.mu0, prm.r_gamma_m)
    n = len(pts)

    def cells():
        return [
            _geo._limited_cell(k, pts, phi, grid, prm.r_gamma_m, prm.phi_star, prm.mass_scale)
            for k in range(n)
        ]

    def outer():
        for c in cells():
            c.error_total  # noqa: B018 (computed on first read)

    known = cells()
    for c in known:
        c.error_total  # noqa: B018
        c.q_star  # noqa: B018

    def switch():
        for k, rng in enumerate(_rngs(n, 0)):
            rep = _col._repulsion(k, pts, prm.r_o_m, prm.r_gamma_m)
            _ctl._command(
                _ctl.LatchState(), known[k], vel[k], rep.gradient, rep.gradient, prm.gains,
                prm.rule, rng, False,
            )  # fmt: skip

    def sense():
        _sen._sense(state['phi'], grid, pts, prm.mu0, prm.r_gamma_m)

    parts = {
        'sense': sense,
        'cells': cells,
        'cells_and_outer': outer,
        'potential_switch': switch,
    }
    out = {k: _measure(f, [()], **kw)[0] for k, f in parts.items()}
    out['outer'] = max(0.0, out.pop('cells_and_outer') - out['cells'])
    return out


def bench_case(side: int, n_agents: int, kind: str, seed: int = 0, reference: bool = True,
               **kw) -> dict:  # fmt: skip
    """One row: the timings of one grid, team and state, and the reference's comparison."""
    from coopsearch_sim.core.vorsearch_world import VorSearchWorld

    state = make_state(kind, side, n_agents, seed)
    prm = state['params']
    gens = _rngs(len(state['positions']), seed)  # made once, as the agents hold theirs
    team = _figure(lambda: production_step(state, seed, rngs=gens), [()], **kw)
    cores = agent_cores(state, seed)
    agents = _figure(lambda: agents_step(cores, state), [()], **kw)
    world = VorSearchWorld(prm, state['phi'], state['positions'], state['velocities'])
    sense = _figure(lambda: copy.copy(world).sense(), [()], **kw)
    # outside the timed calls: the agents' own steps give the team step's commands exactly
    prod = production_step(state, seed, outer=True)
    own = agents_step(cores, state)
    same_as_agents = all(
        np.array_equal(a.command, c.u) and a.mode == c.mode for a, c in zip(own, prod['commands'])
    )
    row = {
        'cells_a_side': int(side),
        'cell_m': prm.grid.h_m,
        'n_cells': prm.grid.n_cells,
        'n_agents': int(n_agents),
        'state': kind,
        'team_step': team,
        'agents_step': agents,
        'world_sense': sense,
        'breakdown_ms': breakdown(state, **kw),
        'modes': [c.mode.name for c in prod['commands']],
        'saturated': [bool(c.saturated) for c in prod['commands']],
        'same_as_agent_cores': bool(same_as_agents),
        'reference_ms': None,
        'reference_cells': None,
        'comparison': None,
    }
    goal = GOALS_MS.get(int(side)) if n_agents == GOAL_TEAM else None
    row['goal_ms'] = goal
    row['meets_goal'] = None if goal is None else team['median_ms'] <= goal
    row['over_goal'] = None if goal is None else team['median_ms'] / goal
    if reference:
        t0 = time.perf_counter()
        ref = reference_step(state)
        row['reference_ms'] = 1e3 * (time.perf_counter() - t0)
        row['reference_cells'] = ref['cells']
        row['comparison'] = compare(prod, ref)
        row['speedup'] = row['reference_ms'] / team['median_ms']
    print(
        f'  continuous {side}x{side}, {n_agents} agents, {kind}: team step '
        f'{team["median_ms"]:.3f} ms',
        file=sys.stderr,
        flush=True,
    )
    return row


def profile(side: int, n_agents: int, kind: str, seed: int = 0, calls: int = 20) -> list:
    """The top functions (by own time) of ``calls`` team steps under cProfile: ``[function,
    calls per step, own ms per step, cumulative ms per step]`` (cProfile slows small calls
    down; the shares, not the totals, are the point)."""
    import cProfile
    import pstats

    state = make_state(kind, side, n_agents, seed)
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(calls):
        production_step(state, seed)
    prof.disable()
    stats = pstats.Stats(prof)
    rows = []
    for (file, line, func), (_cc, nc, tt, ct, _callers) in stats.stats.items():
        name = f'{pathlib.Path(file).name}:{line}({func})'
        rows.append([name, nc / calls, 1e3 * tt / calls, 1e3 * ct / calls])
    rows.sort(key=lambda r: -r[2])
    return rows[:12]


# ----------------------------------------------------------------------------- CLI


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``coopsearch bench continuous``."""
    parser.add_argument(
        '--json', type=pathlib.Path, default=None, help='write the results to this JSON file'
    )
    parser.add_argument(
        '--grids',
        type=positive_int,
        nargs='+',
        default=list(DEFAULT_GRIDS),
        help='cells a side of the 10 m domain (default 100 1000: 0.1 m and 1 cm cells)',
    )
    parser.add_argument(
        '--teams',
        type=positive_int,
        nargs='+',
        default=list(DEFAULT_TEAMS),
        help='agent counts (default 5)',
    )
    parser.add_argument(
        '--states', choices=STATES, nargs='+', default=list(STATES), help='bench states'
    )
    parser.add_argument(
        '--min-repeats', type=positive_int, default=MIN_REPS, help='least timed calls per figure'
    )
    parser.add_argument(
        '--measure-s', type=float, default=MEASURE_S, help='least seconds of timing per figure'
    )
    parser.add_argument('--no-reference', action='store_true', help='skip the per-cell reference')
    parser.add_argument(
        '--profile', action='store_true', help='also profile the team step of every row'
    )
    parser.add_argument('--seed', type=non_negative_int, default=0)


#: Environment variables that set the BLAS's threads (read by OpenBLAS when numpy loads).
BLAS_ENV = ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS')


def blas_probe(n: int = 31416, **kw) -> dict:
    """Median [ms] of ``np.dot`` of two (n,) vectors (the BLAS's ``ddot``, threaded by
    OpenBLAS above a size) and of ``(a * b).sum()`` (numpy's own loop), with the BLAS thread
    settings of the environment: at 1 cm cells a disc holds ``pi 100^2 = 31416`` cells, whose
    moments :func:`~coopsearch_agent.core.vorsearch.geometry.limited_cell` takes with
    ``np.dot``."""
    rng = np.random.default_rng(0)
    a, b = rng.random(n), rng.random(n)
    return {
        'n': n,
        'dot_ms': _measure(lambda: np.dot(a, b), [()], **kw)[0],
        'multiply_sum_ms': _measure(lambda: float((a * b).sum()), [()], **kw)[0],
        'env': {k: os.environ.get(k) for k in BLAS_ENV},
    }


def run(args) -> dict:
    """Measure every configuration; returns the JSON-able results."""
    if not args.measure_s >= 0:
        raise ValueError(f'measure-s must be >= 0, got {args.measure_s}')
    load_before = os.getloadavg()[0]  # a shared machine: say how busy it was
    kw = {'min_time_s': args.measure_s, 'min_repeats': args.min_repeats}
    rows = []
    for side in args.grids:
        for n in args.teams:
            for kind in args.states:
                row = bench_case(side, n, kind, args.seed, not args.no_reference, **kw)
                if args.profile:
                    row['profile_top'] = profile(side, n, kind, args.seed)
                rows.append(row)
    goals = {}
    for side, ms in GOALS_MS.items():
        hits = [r for r in rows if r['cells_a_side'] == side and r['n_agents'] == GOAL_TEAM]
        key = f'team_step_{side}x{side}_{GOAL_TEAM}_agents_ms<={ms:g}'
        goals[key] = None if not hits else all(r['meets_goal'] for r in hits)
    return {
        'benchmark': 'continuous',
        'configuration': {
            'grids': list(args.grids),
            'domain_m': DOMAIN_M,
            'teams': list(args.teams),
            'states': list(args.states),
            'min_repeats': args.min_repeats,
            'measure_s': args.measure_s,
            'seed': args.seed,
            'mass_scale': params_for(args.grids[0]).mass_scale,
            'rtol': RTOL,
        },
        'machine': {
            'python': platform.python_version(),
            'numpy': np.__version__,
            'cpus': os.cpu_count(),
            'platform': platform.platform(),
            'load_average_1min': [load_before, os.getloadavg()[0]],
            'blas': blas_probe(**kw),
        },
        'goals': goals,
        'rows': rows,
    }


def _fmt(value, spec='.3f'):
    return '-' if value is None else format(value, spec)


def format_table(results: dict) -> str:
    lines = [
        'One chapter 6 control step of the team, 10 m x 10 m (ms: median / p90)',
        'load average (1 min) before/after: '
        + ' / '.join(f'{v:.1f}' for v in results['machine']['load_average_1min'])
        + '; BLAS: np.dot of {n} floats {dot_ms:.3f} ms, (a * b).sum() {multiply_sum_ms:.3f} ms '
        '(env {env})'.format(**results['machine']['blas']),
        '',
        '| grid | agents | state | team step | goal | agents\' own steps | world scan | '
        'scan / cells / outer / switch (median) | reference [ms] | agree |',
        '|---|---:|---|---|---|---|---|---|---:|---|',
    ]
    agree = {None: '-', True: 'yes', False: 'NO'}
    for r in results['rows']:
        t, a, w, b = r['team_step'], r['agents_step'], r['world_sense'], r['breakdown_ms']
        goal = '-' if r['goal_ms'] is None else (
            f'<= {r["goal_ms"]:g}: {"met" if r["meets_goal"] else "NOT met"} '
            f'({r["over_goal"]:.2f}x)'
        )  # fmt: skip
        c = r['comparison']
        lines.append(
            f"| {r['cells_a_side']}x{r['cells_a_side']} | {r['n_agents']} | {r['state']} | "
            f"{t['median_ms']:.3f} / {t['p90_ms']:.3f} | {goal} | "
            f"{a['median_ms']:.3f} / {a['p90_ms']:.3f} | {w['median_ms']:.3f} / "
            f"{w['p90_ms']:.3f} | {b['sense']:.3f} / {b['cells']:.3f} / {b['outer']:.3f} / "
            f"{b['potential_switch']:.3f} | {_fmt(r['reference_ms'], '.0f')} | "
            f"{agree[None if c is None else c['agree']]} |"
        )
    lines += ['', 'Goals: ' + ', '.join(f'{k}: {v}' for k, v in results['goals'].items())]
    return '\n'.join(lines)


def main(args) -> int:
    """Entry point of ``coopsearch bench continuous``; returns the exit status."""
    try:
        results = run(args)
    except ValueError as exc:
        print(f'coopsearch bench continuous: {exc}', file=sys.stderr)
        return 2
    print(format_table(results))
    write_results(args.json, results, indent=1)
    bad = [r for r in results['rows'] if r['comparison'] and not r['comparison']['agree']]
    if bad or not all(r['same_as_agent_cores'] for r in results['rows']):
        print('coopsearch bench continuous: production and reference disagree', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    _parser = argparse.ArgumentParser(prog='coopsearch bench continuous')
    add_arguments(_parser)
    sys.exit(main(_parser.parse_args()))
