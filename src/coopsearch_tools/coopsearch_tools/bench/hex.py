"""``coopsearch bench hex``: time of one chapter 5 partition and of one full decision.

Measures, in one run on this machine, :func:`coopsearch_agent.core.hex.partition.partition`
(model A, (5-12) with ``vor_w_e = 0, vor_w_f = 1``: O5-6; no limited range; ties to the lowest
id) on hex grids of ``--sizes`` with ``--teams`` agents, every size with every team:

* ``partition``: the per-step cost, with the blocked map's graph built beforehand
  (:func:`~coopsearch_agent.core.hex.partition.prepare`, timed on its own as ``prepare``),
  as the agent core calls it; ``one_shot``: the same call building the graph itself;
* ``reference``: :func:`reference_partition` below, a plain-Python heap Dijkstra per agent
  written straight from the definition (L1758-L1762), on the SAME inputs in the same run; it
  is the benchmark's yardstick only (never used in production) and slow (seconds at
  100 x 100), so it runs on ``--ref-repeats`` layouts; ``same_owners`` says whether it gave the
  same owners as ``partition`` on every one (the command exits 1 if not).

The map is S2-like (O5-2): ``--obstacles`` of the cells blocked at random, agents in distinct
free cells with random headings, a few seeded layouts cycled.  Every ``partition`` figure is
the median of repeated timings (:func:`coopsearch_tools.bench.timing.median_time`).  The
default sizes and teams (30, 50, 100 cells a side; 3, 5, 10 agents) give the partition's growth
with the grid and with the team.

* ``decision`` (``--decisions WxH:N ...``): :meth:`HexAgentCore.decide` of agent 1 of an
  ``N``-agent team, after every agent sensed (spec 2.4 steps 2-6: fuse, age, partition with the
  limited range, density, the DP (5-5)-(5-7)* with its fuel and range rules), on a resolved
  ``hex.structure: scattered`` mission (10 % obstacles) whose bases, where the team starts, are
  distinct random cells.  ``decide_ms``: the teammates' shares carry no new obstacle (the usual
  step); ``decide_new_obstacle_ms``: one share brings a new obstacle, so the agent also rebuilds
  its graph, its way-home costs and the partition's cache.  Each timed call decides on its own
  copy of the sensed agent (copies made outside the timed interval); ``same_decisions`` says
  whether every copy decided alike (the command exits 1 if not).
"""

from __future__ import annotations

import argparse
import copy
import heapq
import os
import pathlib
import platform
import sys

import numpy as np

from coopsearch_agent.core.hex import partition as P
from coopsearch_agent.core.hex.graph import NO_STATE, action_model, transitions
from coopsearch_agent.core.hex.grid import N_HEADINGS, HexGrid
from coopsearch_tools.argtypes import non_negative_int, positive_int
from coopsearch_tools.bench.timing import median_time, write_results

#: Goal on the project's 2-core machine: a partition of 100 x 100 cells, 10 agents (6e4
#: states) within one step's budget.
GOAL_SIZE, GOAL_TEAM, GOAL_MS = (100, 100), 10, 20.0
DEFAULT_SIZES = ((30, 30), (50, 50), (100, 100))
DEFAULT_TEAMS = (3, 5, 10)
#: Spec 2.7's budget of a full chapter 5 decision (partition + DP), 100 x 100 cells, 10 agents.
DECISION_GOAL_MS = 50.0
DEFAULT_DECISIONS = ((30, 30, 3), (100, 100, 10))
#: Seeded layouts per configuration (cycled by the timing loop), and the timing budget.
N_LAYOUTS = 4
MEASURE_S = 0.3
MIN_REPS = 10
MAX_REPS = 2000
OBSTACLE_FRACTION = 0.1  # S2 (O5-2)


def reference_partition(grid: HexGrid, blocked, agent_states, model: str = 'A') -> np.ndarray:
    """THE BENCHMARK REFERENCE (not production): owners by one heap Dijkstra per agent.

    ``d_i(q) = min_h C_i((q, h))`` with the ``c_o`` costs; the owner of a cell is the lowest
    index among the agents of least ``d_i(q)``; an agent's own cell is its own; -1 where no
    agent gets.  Plain Python over the successor table: readable, and as slow as that is.
    """
    succ = transitions(grid, blocked, model).tolist()
    c_o = action_model(model).cost
    n_states = grid.n_states
    best = [np.inf] * grid.n_cells
    owner = [-1] * grid.n_cells
    for i, source in enumerate(int(s) for s in agent_states):
        dist = [np.inf] * n_states
        dist[source] = 0.0
        heap = [(0.0, source)]
        while heap:
            d, s = heapq.heappop(heap)
            if d > dist[s]:
                continue
            for a, t in enumerate(succ[s]):
                if t != NO_STATE and d + c_o[a] < dist[t]:
                    dist[t] = d + c_o[a]
                    heapq.heappush(heap, (dist[t], t))
        for q in range(grid.n_cells):
            dq = min(dist[N_HEADINGS * q : N_HEADINGS * q + N_HEADINGS])
            if dq < best[q]:  # strict: on a tie the earlier (lower) index stays
                best[q], owner[q] = dq, i
    for i, s in enumerate(agent_states):
        owner[int(s) // N_HEADINGS] = i
    return np.array(owner, dtype=np.int64)


def layouts(grid: HexGrid, n_agents: int, n: int, obstacle_fraction: float, rng):
    """A blocked map and ``n`` team layouts (flat states) in distinct free cells."""
    blocked = rng.random(grid.n_cells) < obstacle_fraction
    free = np.flatnonzero(~blocked)
    if free.size < n_agents:
        raise ValueError(f'{n_agents} agents do not fit in {free.size} free cells')
    teams = [
        rng.choice(free, n_agents, replace=False) * N_HEADINGS
        + rng.integers(0, N_HEADINGS, n_agents)
        for _ in range(n)
    ]
    return blocked, teams


def _median_ms(fn, cases, min_repeats=MIN_REPS, max_repeats=MAX_REPS, min_time_s=MEASURE_S):
    timing = median_time(
        fn, cases, min_time_s=min_time_s, min_repeats=min_repeats, max_repeats=max_repeats
    )
    return timing.median_ms, timing.repeats


def bench_partition(
    sizes=DEFAULT_SIZES,
    teams=DEFAULT_TEAMS,
    repeats: int = MIN_REPS,
    ref_repeats: int = 2,
    seed: int = 0,
    obstacle_fraction: float = OBSTACLE_FRACTION,
) -> list[dict]:
    """One row per (size, team): partition() beside the reference on the same inputs.

    Parameters
    ----------
    sizes : sequence of (width, height)
        Hex grids [cells].
    teams : sequence of int
        Agent counts (>= 1).
    repeats : int
        At least this many timed ``partition`` calls per row (>= 1).
    ref_repeats : int
        Layouts the reference runs on, once each (0: skip it).
    seed : int
        Of the maps and layouts (one stream per row).
    obstacle_fraction : float
        Of the cells blocked, in [0, 0.5).

    Returns
    -------
    list of dict
        ``width, height, n_agents, n_states, partition_ms, partition_repeats, one_shot_ms,
        prepare_ms, reference_ms, reference_repeats, speedup, same_owners`` (the reference
        fields None when it did not run).
    """
    if repeats < 1:
        raise ValueError(f'repeats must be >= 1, got {repeats}')
    if ref_repeats < 0:
        raise ValueError(f'ref_repeats must be >= 0, got {ref_repeats}')
    if not 0.0 <= obstacle_fraction < 0.5:
        raise ValueError(f'obstacle_fraction must be in [0, 0.5), got {obstacle_fraction}')
    rows = []
    for width, height in sizes:
        grid = HexGrid(int(width), int(height))
        for n_agents in teams:
            if n_agents < 1:
                raise ValueError(f'teams must be >= 1 agents, got {n_agents}')
            rng = np.random.default_rng([seed, grid.width, grid.height, n_agents])
            blocked, team_states = layouts(grid, n_agents, N_LAYOUTS, obstacle_fraction, rng)
            prepare_ms, _ = _median_ms(
                lambda: P.prepare(grid, blocked), [()], min_repeats=3, max_repeats=50
            )
            graph = P.prepare(grid, blocked)
            cases = [(s,) for s in team_states]
            part_ms, part_reps = _median_ms(
                lambda s: P.partition(grid, None, s, graph=graph), cases, min_repeats=repeats
            )
            one_ms, _ = _median_ms(
                lambda s: P.partition(grid, blocked, s), cases, min_repeats=3, max_repeats=200
            )
            row = {
                'width': grid.width,
                'height': grid.height,
                'n_agents': int(n_agents),
                'n_states': grid.n_states,
                'obstacle_fraction': obstacle_fraction,
                'partition_ms': part_ms,
                'partition_repeats': part_reps,
                'one_shot_ms': one_ms,
                'prepare_ms': prepare_ms,
                'reference_ms': None,
                'reference_repeats': 0,
                'speedup': None,
                'same_owners': None,
            }
            if ref_repeats:
                ref_cases = cases[: min(ref_repeats, len(cases))]
                ref_owners = []  # kept (an append is negligible beside seconds of Python)
                ref_ms, ref_reps = _median_ms(
                    lambda s: ref_owners.append(reference_partition(grid, blocked, s)),
                    ref_cases,
                    min_repeats=len(ref_cases),
                    max_repeats=len(ref_cases),
                    min_time_s=0.0,
                )
                # outside the timed calls: the two give the same owners on every layout run
                same = all(
                    np.array_equal(P.partition(grid, None, s, graph=graph).owner, want)
                    for (s,), want in zip(ref_cases, ref_owners)
                )
                row.update(
                    reference_ms=ref_ms,
                    reference_repeats=ref_reps,
                    speedup=ref_ms / part_ms,
                    same_owners=same,
                )
            rows.append(row)
            print(
                f'  hex partition {grid.width}x{grid.height}, {n_agents} agents: {part_ms:.2f} ms',
                file=sys.stderr,
                flush=True,
            )
    return rows


def decision_team(width: int, height: int, n_agents: int, seed: int):
    """A sensed chapter 5 team: ``(world, cores, inboxes)`` at step 0.

    A resolved ``scattered`` mission (10 % obstacles, O5-2) of ``width x height`` hex cells
    whose ``n_agents`` bases (the start cells) are distinct random cells drawn from ``seed``;
    every agent has sensed step 0 and the channel has delivered its inbox.
    """
    from coopsearch_agent.core.hex.agent import HexAgentCore, hex_params
    from coopsearch_agent.core.mission.schema import parse_mission
    from coopsearch_agent.core.mission.world import resolve
    from coopsearch_sim.core.hex_world import HexWorld

    grid = HexGrid(int(width), int(height))
    if not 1 <= n_agents <= grid.n_cells // 2:
        raise ValueError(f'teams: {n_agents} agents do not fit in {grid.n_cells // 2} cells')
    rng = np.random.default_rng([seed, grid.width, grid.height, n_agents, 1])
    cells = rng.choice(grid.n_cells, n_agents, replace=False)
    raw = {
        'name': 'bench-hex-decision',
        'seed': seed,
        'steps': 10,
        'grid': {'width': grid.width, 'height': grid.height},
        'targets': {'count': 4, 'region_size': 1},
        'agents': {'count': n_agents},
        'sensor': {'model': 'bernoulli', 'gamma': 0.9, 'epsilon': 0.1, 'footprint': 1},
        'belief': {'scenario': 1},
        'planner': {'kind': 'dp', 'T': 4},
        'hex': {
            'enabled': True,
            'structure': 'scattered',
            'obstacle_fraction': OBSTACLE_FRACTION,
            'structure_seed': seed,
            'bases': [[int(c % grid.width), int(c // grid.width)] for c in cells],
        },
    }
    m = resolve(parse_mission(raw))
    world = HexWorld(m)
    params = hex_params(m)
    cores = [HexAgentCore(params, i) for i in range(n_agents)]
    shares = [c.sense(state, reading) for c, (state, reading) in zip(cores, world.observe())]
    return world, cores, world.route(shares)


def _decision_key(d) -> tuple:
    return (int(d.action.action), int(d.action.mode), d.plan, d.value, d.region.tobytes())


def _time_decisions(core, inbox, repeats: int):
    """Median [ms] of ``decide(inbox)`` on ``repeats`` copies of ``core``, and whether every
    copy decided alike; also the first decision."""
    copies = [(copy.deepcopy(core),) for _ in range(repeats)]
    decisions = []
    ms, _ = _median_ms(
        lambda c: decisions.append(c.decide(inbox)),
        copies,
        min_repeats=repeats,
        max_repeats=repeats,
        min_time_s=0.0,
    )
    same = len({_decision_key(d) for d in decisions}) == 1
    return ms, same, decisions[0]


def bench_decision(configs=DEFAULT_DECISIONS, repeats: int = MIN_REPS, seed: int = 0) -> list:
    """One row per ``(width, height, n_agents)``: agent 1's full decision (module docstring).

    Returns
    -------
    list of dict
        ``width, height, n_agents, n_states, decide_ms, decide_new_obstacle_ms, repeats,
        same_decisions, mode, reason, action, region_size``.
    """
    if repeats < 1:
        raise ValueError(f'repeats must be >= 1, got {repeats}')
    rows = []
    for width, height, n_agents in configs:
        world, cores, inboxes = decision_team(width, height, n_agents, seed)
        me = cores[0]
        steady = [sh._replace(obstacles=()) for sh in inboxes[0]]
        # a free cell nobody stands on and nobody knows yet, as a teammate's new obstacle
        known = me.blocked.copy()
        for sh in inboxes[0]:
            known[list(sh.obstacles)] = True
        free = np.flatnonzero(~world.blocked & ~known)
        free = free[~np.isin(free, world.cell)]
        news = [sh._replace(obstacles=()) for sh in inboxes[0]]
        if news:
            news[0] = news[0]._replace(obstacles=(int(free[len(free) // 2]),))
        ms, same, d = _time_decisions(me, steady, repeats)
        new_ms, same_new, _ = _time_decisions(me, news, repeats)
        grid = world.grid
        rows.append(
            {
                'width': grid.width,
                'height': grid.height,
                'n_agents': int(n_agents),
                'n_states': grid.n_states,
                'obstacle_fraction': OBSTACLE_FRACTION,
                'decide_ms': ms,
                'decide_new_obstacle_ms': new_ms if news else None,
                'repeats': repeats,
                'same_decisions': same and same_new,
                'mode': d.action.mode.name,
                'reason': d.reason,
                'action': d.action.action.name,
                'region_size': int((d.region == 0).sum()),
            }
        )
        print(
            f'  hex decision {grid.width}x{grid.height}, {n_agents} agents: {ms:.2f} ms',
            file=sys.stderr,
            flush=True,
        )
    return rows


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (positive_int(v) for v in text.lower().split('x'))
    except (ValueError, argparse.ArgumentTypeError):
        raise argparse.ArgumentTypeError(f'expected WIDTHxHEIGHT, got {text!r}') from None
    return w, h


def _decision(text: str) -> tuple[int, int, int]:
    try:
        size, n = text.lower().split(':')
        return (*_size(size), positive_int(n))
    except (ValueError, argparse.ArgumentTypeError):
        raise argparse.ArgumentTypeError(f'expected WIDTHxHEIGHT:AGENTS, got {text!r}') from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``coopsearch bench hex``."""
    parser.add_argument(
        '--json', type=pathlib.Path, default=None, help='write the results to this JSON file'
    )
    parser.add_argument(
        '--sizes',
        type=_size,
        nargs='+',
        default=list(DEFAULT_SIZES),
        help='hex grids WIDTHxHEIGHT of the partition (default 30x30 50x50 100x100)',
    )
    parser.add_argument(
        '--teams',
        type=positive_int,
        nargs='+',
        default=list(DEFAULT_TEAMS),
        help='agent counts of the partition (default 3 5 10)',
    )
    parser.add_argument(
        '--decisions',
        type=_decision,
        nargs='*',
        default=list(DEFAULT_DECISIONS),
        help='full decisions to time, WIDTHxHEIGHT:AGENTS (default 30x30:3 100x100:10; '
        'none: skip)',
    )
    parser.add_argument(
        '--repeats',
        type=positive_int,
        default=MIN_REPS,
        help='least timed partition calls; timed decisions (each on its own copy)',
    )
    parser.add_argument(
        '--ref-repeats',
        type=non_negative_int,
        default=2,
        help='layouts the plain-Python reference runs on (0: none; seconds each at 100x100)',
    )
    parser.add_argument('--seed', type=non_negative_int, default=0)


def run(args) -> dict:
    """Measure every configuration; returns the JSON-able results."""
    load_before = os.getloadavg()[0]  # a shared machine: say how busy it was
    rows = bench_partition(args.sizes, args.teams, args.repeats, args.ref_repeats, args.seed)
    decisions = bench_decision(args.decisions, args.repeats, args.seed)

    def at_goal(table):
        return [
            r
            for r in table
            if (r['width'], r['height']) == GOAL_SIZE and r['n_agents'] == GOAL_TEAM
        ]

    goal, goal_decision = at_goal(rows), at_goal(decisions)
    return {
        'benchmark': 'hex',
        'configuration': {
            'sizes': [list(s) for s in args.sizes],
            'teams': list(args.teams),
            'decisions': [list(d) for d in args.decisions],
            'repeats': args.repeats,
            'ref_repeats': args.ref_repeats,
            'seed': args.seed,
            'model': 'A',
            'vor_w_e': 0.0,
            'vor_w_f': 1.0,
            'obstacle_fraction': OBSTACLE_FRACTION,
            'layouts': N_LAYOUTS,
        },
        'machine': {
            'python': platform.python_version(),
            'numpy': np.__version__,
            'cpus': os.cpu_count(),
            'platform': platform.platform(),
            'load_average_1min': [load_before, os.getloadavg()[0]],
        },
        'goals': {
            f'{GOAL_SIZE[0]}x{GOAL_SIZE[1]}_{GOAL_TEAM}_agents_ms<={GOAL_MS:g}': (
                None if not goal else goal[0]['partition_ms'] <= GOAL_MS
            ),
            f'decision_{GOAL_SIZE[0]}x{GOAL_SIZE[1]}_{GOAL_TEAM}_agents_ms<='
            f'{DECISION_GOAL_MS:g}': (
                None if not goal_decision else goal_decision[0]['decide_ms'] <= DECISION_GOAL_MS
            ),
        },
        'rows': rows,
        'growth': growth(rows),
        'decisions': decisions,
    }


def growth(rows) -> dict:
    """The partition's median time [ms] by grid (rows, ascending cells) and team (columns,
    ascending), and the ratio of the largest to the smallest of each: how the cost grows."""
    sizes = sorted({(r['width'], r['height']) for r in rows}, key=lambda s: s[0] * s[1])
    teams = sorted({r['n_agents'] for r in rows})
    ms = {(r['width'], r['height'], r['n_agents']): r['partition_ms'] for r in rows}
    table = [[ms.get((w, h, n)) for n in teams] for w, h in sizes]

    def ratio(a, b):
        return None if a is None or b is None else a / b

    return {
        'sizes': [list(s) for s in sizes],
        'teams': teams,
        'partition_ms': table,
        'size_ratio': [ratio(table[-1][j], table[0][j]) for j in range(len(teams))],
        'team_ratio': [ratio(row[-1], row[0]) for row in table],
    }


def _fmt(value, spec='.2f'):
    return '-' if value is None else format(value, spec)


def format_table(results: dict) -> str:
    lines = [
        'Turn-rate Voronoi partition, model A, c_o costs, 10 % obstacles (ms, median)',
        'load average (1 min) before/after: '
        + ' / '.join(f'{v:.1f}' for v in results['machine']['load_average_1min']),
        '',
        '| grid | agents | states | partition [ms] | one-shot [ms] | prepare [ms] | '
        'reference [ms] | speed-up | same owners |',
        '|------|-------:|-------:|---------------:|--------------:|-------------:|'
        '---------------:|---------:|---|',
    ]
    same_text = {None: '-', True: 'yes', False: 'NO'}
    for r in results['rows']:
        lines.append(
            f"| {r['width']}x{r['height']} | {r['n_agents']} | {r['n_states']} | "
            f"{r['partition_ms']:.2f} | {r['one_shot_ms']:.2f} | {r['prepare_ms']:.2f} | "
            f"{_fmt(r['reference_ms'], '.0f')} | {_fmt(r['speedup'], '.0f')} | "
            f"{same_text[r['same_owners']]} |"
        )
    g = results['growth']
    if len(g['sizes']) > 1 or len(g['teams']) > 1:
        lines += [
            '',
            'Partition [ms, median] by grid (rows) and team (columns)',
            '',
            '| grid | ' + ' | '.join(f'{n} agents' for n in g['teams']) + ' |',
            '|------|' + '---:|' * len(g['teams']),
        ]
        for (w, h), row in zip(g['sizes'], g['partition_ms']):
            lines.append(f'| {w}x{h} | ' + ' | '.join(_fmt(v) for v in row) + ' |')
    if results['decisions']:
        lines += [
            '',
            'Full decision of agent 1 (HexAgentCore.decide after sense: fuse, age, partition, '
            'density, DP), 10 % obstacles (ms, median)',
            '',
            '| grid | agents | states | decide [ms] | with a new obstacle [ms] | repeats | '
            'decision | same decisions |',
            '|------|-------:|-------:|------------:|-------------------------:|--------:|'
            '---|---|',
        ]
        for r in results['decisions']:
            lines.append(
                f"| {r['width']}x{r['height']} | {r['n_agents']} | {r['n_states']} | "
                f"{r['decide_ms']:.2f} | {_fmt(r['decide_new_obstacle_ms'])} | {r['repeats']} | "
                f"{r['mode']} {r['action']} ({r['reason']}) | "
                f"{'yes' if r['same_decisions'] else 'NO'} |"
            )
    lines += ['', 'Goals: ' + ', '.join(f'{k}: {v}' for k, v in results['goals'].items())]
    return '\n'.join(lines)


def main(args) -> int:
    """Entry point of ``coopsearch bench hex``; returns the exit status."""
    try:
        results = run(args)
    except ValueError as exc:
        print(f'coopsearch bench hex: {exc}', file=sys.stderr)
        return 2
    print(format_table(results))
    write_results(args.json, results, indent=1)
    if any(r['same_owners'] is False for r in results['rows']):
        print('coopsearch bench hex: partition and the reference disagree', file=sys.stderr)
        return 1
    if any(not r['same_decisions'] for r in results['decisions']):
        print('coopsearch bench hex: copies of one agent decided differently', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    _parser = argparse.ArgumentParser(prog='coopsearch bench hex')
    add_arguments(_parser)
    sys.exit(main(_parser.parse_args()))
