"""Thesis chapter 5 experiments (5.5): one team searches and covers a hex grid.

``ch5-refuel`` (Figs 5-9 to 5-11) runs ``missions/ch5_refuel.yaml`` on each of the three
structures (O5-2: open, scattered, rooms) with refuelling (fuel 150) and without (fuel 1000,
``hex.refuelling`` false); ``ch5-comm`` (Fig 5-12) runs ``missions/ch5_comm.yaml`` (fuel 1000)
with (i) no communication limit, (ii) ``hex.comm_range`` 20 with the range constraint ``'all'``
in the DP (5-6) (the rule that also holds the range through the agents' simultaneous moves;
``'all_printed'`` is (5-6) as printed, docs/models.md), (iii) the same range without the
constraint (messages out of range dropped, O5-13) and (iv) a single agent.  Each run is
:func:`coopsearch_tools.hex_runner.run_hex`, the cores the nodes run.

**Pairing.**  Run ``r`` of every variant of a structure has seed ``first_seed + r`` and the same
targets: they are drawn once per (structure, seed) by the world of the base mission (three
agents, :class:`~coopsearch_sim.core.hex_world.HexWorld`) and given to every variant as
``targets.positions`` (the single-agent baseline has one base, so its own draw would differ).

**What is measured** per step (O5-12): the true target cells found (p > 0.9, strict, E47) on
agent 1's map and on the union of the maps, the false finds, and the reference uncertainty
U(t) (5-1) of the world over the free cells.  Per run, :func:`invariants` checks the records
for the invariants of spec 2.7 (fuel, refuelling, safety, range); :func:`separation` says how
often the agents were farther apart than R = 20 (O5-1: on a 30 x 30 grid that needs the far
half of the diagonal).  :func:`acceptance` states the checks of spec 2.7 as met or not.

Outputs in ``out/``: ``results.json`` (configuration, seeds, targets, finals, bands, paired
differences, invariants, acceptance), ``runs/<structure>_<variant>_seed<k>.csv`` (the
``steps.csv`` of every run), ``<name>.png`` (Figs 5-9/5-10 or 5-12: means with 95 % bands per
structure and pooled), ``<name>_snapshots.png`` (Fig 5-11, ``ch5-refuel``) and ``table.md``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import sys
import time
import types
from collections.abc import Mapping, Sequence

import numpy as np

from coopsearch_tools.experiments import statistics
from coopsearch_tools.experiments.jobs import run_jobs
from coopsearch_tools.experiments.spec import merge, read_mission_file

#: The three obstacle layouts (O5-2), in the order of the figures.
STRUCTURES = ('open', 'scattered', 'rooms')
#: The group of every run of a variant, all structures together (Fig 5-9: "average of 150").
POOLED = 'pooled'
#: Fig 5-11: agent 1's limited partition at t = 0, 30, ..., 210 (L1986-L1989).
SNAPSHOT_STEPS = tuple(range(0, 211, 30))
#: The radio range of Fig 5-12 [cells] (L1991); separations are counted against it in every
#: variant, including the unlimited one, to show how often it could bind (O5-1).
RANGE_R = 20.0
#: Acceptance tolerances of spec 2.7.
REFUEL_TOLERANCE = 0.15
SINGLE_TOLERANCE = 0.25

#: ``HexMode`` values as recorded in ``AgentRecord.mode``.
_NORMAL, _REFUEL, _REFUELLING = 0, 1, 2


@dataclasses.dataclass(frozen=True)
class HexExperiment:
    """One chapter 5 experiment: a base mission, variants on top, each on every structure.

    Attributes
    ----------
    variants : mapping
        Label -> overrides of the base (merged one level deep); the first is the reference of
        the paired differences.
    styles : mapping
        Label -> (colour, line style) of the thesis's figure.
    snapshot_structure : str or None
        Fig 5-11 is drawn from run 0 of the first variant on this structure (None: no
        snapshots).
    """

    name: str
    title: str
    mission_file: str
    variants: Mapping
    styles: Mapping
    runs: int
    snapshot_structure: str | None
    thesis: str

    def __post_init__(self):
        object.__setattr__(self, 'variants', types.MappingProxyType(dict(self.variants)))
        object.__setattr__(self, 'styles', types.MappingProxyType(dict(self.styles)))


REFUEL_LABEL, NO_REFUEL_LABEL = 'refuelling, fuel 150', 'no refuelling, fuel 1000'
REFUEL = HexExperiment(
    name='ch5-refuel',
    title='Thesis 5.5, Figs 5-9 to 5-11: refuelling (fuel 150) vs none (fuel 1000)',
    mission_file='ch5_refuel.yaml',
    variants={
        REFUEL_LABEL: {},
        NO_REFUEL_LABEL: {'hex': {'fuel': 1000.0, 'refuelling': False}},
    },
    styles={REFUEL_LABEL: ('tab:blue', '--'), NO_REFUEL_LABEL: ('tab:red', '-')},
    runs=50,
    snapshot_structure='rooms',
    thesis='Figs 5-9 (truly detected targets, average of 150 runs) and 5-10 (average '
    'uncertainty): "performance does not considerably reduce" with refuelling (L1964); '
    'blue dashed = with refuelling, red solid = without (L1975, L1981). Fig 5-11: the '
    'partitions at t = 0, 30, ..., 210 (L1986-L1989). The figures are missing.',
)

NO_LIMIT, WITH_R, WITHOUT_R, SINGLE = (
    'no limit',
    'R = 20, constraint',
    'R = 20, no constraint',
    'single agent',
)
COMM = HexExperiment(
    name='ch5-comm',
    title='Thesis 5.5, Fig 5-12: communication range R = 20 with / without the constraint',
    mission_file='ch5_comm.yaml',
    variants={
        NO_LIMIT: {},
        WITH_R: {'hex': {'comm_range': RANGE_R, 'comm_constraint': 'all'}},
        WITHOUT_R: {'hex': {'comm_range': RANGE_R, 'comm_constraint': 'none'}},
        SINGLE: {'agents': {'count': 1}},
    },
    styles={
        NO_LIMIT: ('tab:blue', '-'),
        WITH_R: ('tab:red', '--'),
        WITHOUT_R: ('tab:green', ':'),
        SINGLE: ('black', '-.'),
    },
    runs=50,
    snapshot_structure=None,
    thesis='Fig 5-12 (L1991, L1996): no limit (blue solid) > R = 20 with the constraint (red '
    'dashed) > R = 20 without it (green dotted), the last "very low ... comparable to ... '
    'single agent missions". The figure is missing.',
)
EXPERIMENTS = (REFUEL, COMM)


def get(name: str) -> HexExperiment:
    for exp in EXPERIMENTS:
        if exp.name == name:
            return exp
    raise ValueError(f'name: must be one of {[e.name for e in EXPERIMENTS]}, got {name!r}')


# ---- missions ------------------------------------------------------------------------------


def raw_mission(
    exp: HexExperiment,
    structure: str,
    label: str | None,
    seed: int,
    *,
    grid: tuple[int, int] | None = None,
    steps: int | None = None,
) -> dict:
    """The raw mission of one run: the base file, the structure, the grid and step changes,
    the variant's overrides (``label`` None: the base only), the seed."""
    if structure not in STRUCTURES:
        raise ValueError(f'structure: must be one of {STRUCTURES}, got {structure!r}')
    raw = merge(read_mission_file(exp.mission_file), {'hex': {'structure': structure}})
    if grid is not None:
        raw = merge(raw, {'grid': {'width': int(grid[0]), 'height': int(grid[1])}})
    if steps is not None:
        raw['steps'] = int(steps)
    if label is not None:
        if label not in exp.variants:
            raise ValueError(f'label: must be one of {list(exp.variants)}, got {label!r}')
        raw = merge(raw, exp.variants[label])
    raw['seed'] = int(seed)
    return raw


def paired_truth(exp: HexExperiment, structure: str, seed: int, **changes) -> tuple:
    """``(targets, obstacles)``, each ``[[col, row], ...]``: the truth of run ``seed`` on
    ``structure`` as the world of the base mission (three agents) draws it."""
    from coopsearch_agent.core.mission.schema import parse_mission
    from coopsearch_sim.core.hex_world import HexWorld

    world = HexWorld(parse_mission(raw_mission(exp, structure, None, seed, **changes)))

    def cells(flat):
        col, row = world.grid.col_row(np.asarray(flat, dtype=np.int64))
        return [[int(c), int(r)] for c, r in zip(col, row)]

    return cells(world.targets), cells(np.flatnonzero(world.blocked))


def mission_for(exp: HexExperiment, structure: str, label: str, seed: int, **changes):
    """The validated mission of one run, paired with every other variant's: the targets of
    :func:`paired_truth` as ``targets.positions``, and, where the variant's own obstacle
    layout differs from the base mission's (the 'scattered' draw skips the base cells, so one
    agent with one base gets another layout), the base mission's obstacles as
    ``hex.structure: cells`` with ``hex.obstacles``."""
    from coopsearch_agent.core.mission.schema import parse_mission
    from coopsearch_sim.core.hex_structures import hex_truth_layout

    raw = raw_mission(exp, structure, label, seed, **changes)
    targets, obstacles = paired_truth(exp, structure, seed, **changes)
    raw = merge(raw, {'targets': {'positions': targets}})
    layout = hex_truth_layout(parse_mission(raw))
    col, row = layout.grid.col_row(np.flatnonzero(layout.blocked))
    if [[int(c), int(r)] for c, r in zip(col, row)] != obstacles:
        raw = merge(raw, {'hex': {'structure': 'cells', 'obstacles': obstacles}})
    return parse_mission(raw)


# ---- per-run checks ------------------------------------------------------------------------


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[(first, last)]`` index pairs of the runs of True in a 1-d bool array."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    d = np.diff(m.astype(np.int8))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1))


def _pair_distances(centres: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """``(steps, pairs)`` Euclidean distances between the agents' centres [cells]."""
    n = cells.shape[1]
    i, j = np.triu_indices(n, 1)
    xy = centres[cells]  # (steps, n, 2)
    return np.hypot(*(xy[:, i, :] - xy[:, j, :]).transpose(2, 0, 1))


def invariants(
    records,
    agent_records,
    trails,
    *,
    grid,
    bases: Sequence[int],
    obstacles: Sequence[int],
    fuel: float,
    refuel_steps: int,
    comm_range: float,
    constraint: str,
    move_cost: float = 1.0,
) -> dict:
    """The invariants of spec 2.7, recomputed from one run's records.

    Parameters
    ----------
    records : list of HexRecord
        ``steps + 1`` records (start of every step, then the end).
    agent_records : list of AgentRecord
        One per agent per step.
    trails : list of list of int
        Per agent, its cell at the start of every step and at the end (``steps + 1``).
    grid : HexGrid
    bases, obstacles : flat cells of the truth
    fuel : float
        ``hex.fuel``, what a refuel restores.
    refuel_steps, comm_range, constraint
        ``hex.refuel_steps``, ``hex.comm_range`` (0: unlimited), ``hex.comm_constraint``.
    move_cost : float
        The fuel of the cheapest move to another cell (model A and B: F costs 1).

    Returns
    -------
    dict
        Counts (see the keys) and ``held``: one bool per invariant.  A REFUEL episode (a run
        of agent records in REFUEL mode) ends at the base when the agent's cell after its last
        REFUEL step is its base; one still under way when the mission ends is ``open``, or
        ``stranded`` when the agent's fuel is then below ``move_cost`` (it can only turn: the
        episode never ends); ``refuel_turns_in_place`` counts the REFUEL steps that left the
        agent in its cell (turns while a teammate holds the way).  A
        refuel (a run of ``refuel_left > 0`` in the records) is good when it counts
        ``refuel_steps, ..., 1`` with the agent on its base and the next record has the fuel
        restored to ``fuel`` on the base; one cut by the mission's end is ``open``.
    """
    n = len(trails)
    cells = np.array(trails, dtype=np.int64).T  # (steps + 1, n)
    left = np.array([r.metrics.refuel_left for r in records], dtype=np.int64)
    fuels = np.array([r.metrics.fuel for r in records], dtype=float)
    rec_cells = np.array([r.metrics.cells for r in records], dtype=np.int64)
    last = records[-1].metrics
    bases = np.asarray(bases, dtype=np.int64)
    steps = len(records) - 1

    min_fuel = min(
        min(r.metrics.min_fuel for r in records),
        float(fuels.min()),
        min((a.fuel for a in agent_records), default=math.inf),
    )
    episodes = away = open_episodes = stranded = turning = 0
    for i in range(n):
        mine = sorted((a for a in agent_records if a.agent == i), key=lambda a: a.step)
        modes = np.array([a.mode for a in mine], dtype=np.int64)
        step_of = np.array([a.step for a in mine], dtype=np.int64)
        for first, k in _runs(modes == _REFUEL):
            episodes += 1
            span = step_of[first : k + 1]
            turning += int(np.count_nonzero(cells[span + 1, i] == cells[span, i]))
            after = int(step_of[k]) + 1
            if cells[after, i] == bases[i]:
                continue
            if after < steps:
                away += 1
            elif fuels[-1, i] < move_cost:
                stranded += 1  # still on the way at the end, and it can no longer move
            else:
                open_episodes += 1
    good = bad = open_refuels = 0
    countdown = np.arange(refuel_steps, 0, -1)
    for i in range(n):
        for a, b in _runs(left[:, i] > 0):
            seq = left[a : b + 1, i]
            at_base = bool(np.all(rec_cells[a : b + 1, i] == bases[i]))
            if b == len(records) - 1:  # cut by the end of the mission
                ok = at_base and np.array_equal(seq, countdown[: seq.size])
                open_refuels += 1 if ok else 0
                bad += 0 if ok else 1
                continue
            ok = (
                at_base
                and np.array_equal(seq, countdown)
                and fuels[b + 1, i] == float(fuel)
                and rec_cells[b + 1, i] == bases[i]
            )
            good += 1 if ok else 0
            bad += 0 if ok else 1
    blocked = np.zeros(grid.n_cells, dtype=bool)
    blocked[np.asarray(obstacles, dtype=np.int64)] = True
    obstacle_entries = int(np.count_nonzero(blocked[cells]))
    shared = 0
    if n > 1:
        srt = np.sort(cells, axis=1)
        shared = int(np.count_nonzero(srt[:, 1:] == srt[:, :-1]))
    range_counted = int(sum(r.metrics.range_violations for r in records))
    range_trails = 0
    if comm_range > 0 and n > 1:
        range_trails = int(np.count_nonzero(_pair_distances(grid.centres(), cells) > comm_range))
    checked = constraint == 'all' and comm_range > 0
    out = {
        'min_fuel': float(min_fuel),
        'fuel_outs': int(last.fuel_outs),
        'refuel_episodes': episodes,
        'refuel_episodes_away': away,
        'refuel_episodes_open': open_episodes,
        'refuel_episodes_stranded': stranded,
        'refuel_turns_in_place': turning,
        'refuels_good': good,
        'refuels_bad': bad,
        'refuels_open': open_refuels,
        'refuels_world': int(last.refuels),
        'refuel_entries_world': int(last.refuel_entries),
        'obstacle_refusals': int(last.obstacle),
        'obstacle_entries': obstacle_entries,
        'off_grid_refusals': int(last.off_grid),
        'collision_refusals': int(last.collision),
        'shared_cells': shared,
        'range_violations': range_counted,
        'range_violations_trails': range_trails,
        'range_checked': checked,
    }
    out['held'] = {
        'fuel_non_negative': out['min_fuel'] >= 0.0,
        'no_fuel_outs': out['fuel_outs'] == 0,
        'refuel_ends_at_base': away == 0 and stranded == 0,
        'refuel_restores_fuel': bad == 0 and good == out['refuels_world'],
        'no_obstacle_entered': out['obstacle_refusals'] == 0 and obstacle_entries == 0,
        'no_shared_cell': out['collision_refusals'] == 0 and shared == 0,
        'range_held': (not checked) or (range_counted == 0 and range_trails == 0),
    }
    return out


def separation(records, grid, r: float = RANGE_R) -> dict:
    """How far apart the agents were: steps with some pair farther than ``r`` [cells], the
    largest pair distance, steps the world's radio graph was disconnected, shares lost."""
    cells = np.array([rec.metrics.cells for rec in records], dtype=np.int64)
    last = records[-1].metrics
    if cells.shape[1] < 2:
        return {
            'steps_beyond_r': 0,
            'max_pair_distance': 0.0,
            'disconnected_steps': 0,
            'shares_lost': int(last.shares_lost),
        }
    d = _pair_distances(grid.centres(), cells)
    return {
        'steps_beyond_r': int(np.count_nonzero((d > r).any(axis=1))),
        'max_pair_distance': float(d.max()),
        'disconnected_steps': int(sum(not rec.metrics.connected for rec in records)),
        'shares_lost': int(last.shares_lost),
    }


#: Most assignments :func:`found_targets` tries before it gives up on proving uniqueness.
FOUND_SEARCH_LIMIT = 100_000


def found_targets(records, targets) -> tuple[list[set], bool]:
    """Which true targets agent 1 had found at every record, inferred from its counts.

    The score gives only counts.  A target newly found at step ``j`` (``true_first`` rises from
    record ``j`` to ``j + 1``) was read at step ``j`` by an agent standing on it, when agent 1
    hears every reading of the step (delay 0, no range limit).  So every target gets a find
    step among the rises at which an agent stood on it, or none, such that each rise is matched
    exactly: the assignments are enumerated (few targets, few candidate steps) and the first
    is taken, earliest find steps first.

    Returns
    -------
    found : list of set
        ``found[j]``: targets found by the decision of step ``j`` (as in record ``j + 1``); the
        last entry repeats the final set.
    exact : bool
        True when exactly one assignment matches every rise.
    """
    import itertools

    targets = sorted({int(t) for t in targets})
    rise = {
        j: records[j + 1].score.true_first - records[j].score.true_first
        for j in range(len(records) - 1)
    }
    rise = {j: r for j, r in rise.items() if r > 0}
    on = {j: {int(c) for c in records[j].metrics.cells} for j in rise}
    options = [[j for j in sorted(rise) if t in on[j]] + [None] for t in targets]
    solutions, tried = [], 0
    for pick in itertools.product(*options):
        tried += 1
        if tried > FOUND_SEARCH_LIMIT:
            break
        counts: dict = {}
        for j in pick:
            if j is not None:
                counts[j] = counts.get(j, 0) + 1
        if counts == rise:
            solutions.append(pick)
            if len(solutions) > 1:
                break
    pick = solutions[0] if solutions else (None,) * len(targets)
    at = {t: j for t, j in zip(targets, pick) if j is not None}
    found = [{t for t, j in at.items() if j <= k} for k in range(len(records) - 1)]
    found.append(set(at))
    return found, len(solutions) == 1


# ---- one run -------------------------------------------------------------------------------


def run_one(job: tuple) -> dict:
    """One run: ``job = (name, structure, label, seed, grid, steps, snapshots?)``."""
    from coopsearch_agent.core.hex.grid import HexGrid
    from coopsearch_tools.hex_outputs import steps_csv_text
    from coopsearch_tools.hex_runner import run_hex

    name, structure, label, seed, grid, steps, snap = job
    exp = get(name)
    m = mission_for(exp, structure, label, seed, grid=grid, steps=steps)
    wanted = [k for k in SNAPSHOT_STEPS if k < m.steps] if snap else []
    result = run_hex(m, snapshot_steps=wanted)
    rec = result.records
    g = HexGrid(m.grid.width, m.grid.height)
    x = result.mission.hex
    row = {
        'structure': structure,
        'variant': label,
        'seed': int(seed),
        'targets': [list(p) for p in m.targets.positions],
        'obstacles': [int(c) for c in result.obstacles],
        'n_agents': m.agents.count,
        'found_true': [r.score.true_first for r in rec],
        'found_true_union': [r.score.true_union for r in rec],
        'found_false': [r.score.false_first for r in rec],
        'found_false_union': [r.score.false_union for r in rec],
        'uncertainty': [r.metrics.uncertainty for r in rec],
        'invariants': invariants(
            rec,
            result.agent_records,
            result.trails,
            grid=g,
            bases=result.bases,
            obstacles=result.obstacles,
            fuel=x.fuel,
            refuel_steps=x.refuel_steps,
            comm_range=x.comm_range,
            constraint=x.comm_constraint,
        ),
        'separation': separation(rec, g),
        'wall_time_s': result.wall_time_s,
        'csv': steps_csv_text(rec, m.agents.count),
        'snapshot': None,
    }
    if snap:
        found, exact = found_targets(rec, result.targets)
        row['snapshot'] = {
            'grid': (g.width, g.height),
            'structure': structure,
            'variant': label,
            'seed': int(seed),
            'obstacles': result.obstacles,
            'bases': result.bases,
            'targets': result.targets,
            'found_exact': exact,
            'frames': [
                {
                    'step': k,
                    'region': result.regions[k],
                    'cells': rec[k].metrics.cells,
                    'headings': rec[k].metrics.headings,
                    'trails': [t[: k + 1] for t in result.trails],
                    'found': sorted(found[k]),
                    'found_true': rec[k + 1].score.true_first,
                    'found_false': rec[k + 1].score.false_first,
                }
                for k in wanted
            ],
        }
    return row


# ---- statistics ----------------------------------------------------------------------------

#: The per-step curves of a run and what they are.
CURVES = {
    'found_true': "truly detected targets (agent 1's map)",
    'found_true_union': 'truly detected targets (union of the maps)',
    'found_false': "falsely detected (agent 1's map)",
    'found_false_union': 'falsely detected (union)',
    'uncertainty': 'reference uncertainty U(t), free cells',
}


def _number(x):
    return None if x is None or not math.isfinite(x) else float(x)


def _band(curves) -> dict:
    mean, low, high = statistics.band(np.asarray(curves, dtype=float))
    return {
        'mean': mean.tolist(),
        'low': [_number(v) for v in low],
        'high': [_number(v) for v in high],
    }


def _interval(values) -> dict:
    iv = statistics.t_interval(values)
    return {'mean': iv.mean, 'low': _number(iv.low), 'high': _number(iv.high), 'n': iv.n}


def groups_of(rows: list) -> list[str]:
    """The structures present in ``rows`` (in :data:`STRUCTURES` order), then :data:`POOLED`."""
    present = {r['structure'] for r in rows}
    return [s for s in STRUCTURES if s in present] + [POOLED]


def _select(rows, group, label) -> list:
    rs = [r for r in rows if r['variant'] == label and group in (POOLED, r['structure'])]
    return sorted(rs, key=lambda r: (STRUCTURES.index(r['structure']), r['seed']))


def summarise(exp: HexExperiment, rows: list) -> dict:
    """Per group (structure, pooled) per variant: the curves' means with 95 % t bands, the
    final values with their t intervals, and the final found (agent 1's map and union) paired
    against the first variant (same structure and seed)."""
    first = next(iter(exp.variants))
    out = {}
    for group in groups_of(rows):
        out[group] = {}
        for label in exp.variants:
            rs = _select(rows, group, label)
            if not rs:
                continue
            entry = {'runs': len(rs)}
            for key in CURVES:
                c = np.array([r[key] for r in rs], dtype=float)
                entry[key] = _band(c)
                entry[f'{key}_final'] = _interval(c[:, -1])
            if label != first:
                ref = {(r['structure'], r['seed']): r for r in _select(rows, group, first)}
                pairs = [
                    (r, ref[(r['structure'], r['seed'])])
                    for r in rs
                    if (r['structure'], r['seed']) in ref
                ]
                for key in ('found_true', 'found_true_union', 'uncertainty'):
                    if not pairs:
                        continue
                    d = statistics.paired_difference(
                        [a[key][-1] for a, _ in pairs], [b[key][-1] for _, b in pairs]
                    )
                    entry[f'{key}_minus_first'] = {
                        'reference': first,
                        'mean': d.mean,
                        'low': _number(d.low),
                        'high': _number(d.high),
                        'method': d.method,
                        'n': d.n,
                    }
            out[group][label] = entry
    return out


def totals(exp: HexExperiment, rows: list) -> dict:
    """The invariants and separations over all runs of each variant (and of every run)."""
    out = {}
    for label in [*exp.variants, 'all']:
        rs = [r for r in rows if label in ('all', r['variant'])]
        if not rs:
            continue
        inv = [r['invariants'] for r in rs]
        sep = [r['separation'] for r in rs]
        t = {
            'runs': len(rs),
            'min_fuel': min(v['min_fuel'] for v in inv),
            'runs_held': {k: sum(1 for v in inv if v['held'][k]) for k in inv[0]['held']},
            'range_checked_runs': sum(1 for v in inv if v['range_checked']),
            'runs_beyond_r': sum(1 for s in sep if s['steps_beyond_r'] > 0),
            'steps_beyond_r': sum(s['steps_beyond_r'] for s in sep),
            'steps': sum(len(r['found_true']) for r in rs),
            'max_pair_distance': max(s['max_pair_distance'] for s in sep),
            'disconnected_steps': sum(s['disconnected_steps'] for s in sep),
            'shares_lost': sum(s['shares_lost'] for s in sep),
        }
        for k in inv[0]:
            if k not in ('held', 'min_fuel', 'range_checked'):
                t[k] = sum(x[k] for x in inv)
        out[label] = t
    return out


# ---- acceptance ----------------------------------------------------------------------------


def _relative(a: float, b: float):
    """``(a - b) / b``; None when ``b`` is 0 (undefined)."""
    return None if b == 0 else (a - b) / b


def acceptance(exp: HexExperiment, finals: Mapping, inv_totals: Mapping | None = None) -> list:
    """The checks of spec 2.7, each ``{check, group, met, value}``.

    Parameters
    ----------
    finals : mapping
        Group (structure or ``'pooled'``) -> variant label -> mean truly detected targets at
        the final time, counted on agent 1's map (O5-12).
    inv_totals : mapping, optional
        :func:`totals` of the runs: adds the invariant checks (each over every run).
    """
    checks = []
    for group, f in finals.items():
        if exp.name == REFUEL.name:
            a, b = f[REFUEL_LABEL], f[NO_REFUEL_LABEL]
            rel = _relative(a, b)
            met = (a == b) if rel is None else abs(rel) <= REFUEL_TOLERANCE
            checks.append(
                {
                    'check': f'refuelling within {REFUEL_TOLERANCE:.0%} of no refuelling in truly '
                    'detected targets at the final time',
                    'group': group,
                    'met': bool(met),
                    'value': {'refuelling': a, 'no refuelling': b, 'relative': rel},
                }
            )
        else:
            a, b, c, s = f[NO_LIMIT], f[WITH_R], f[WITHOUT_R], f[SINGLE]
            checks.append(
                {
                    'check': 'no limit >= R = 20 with the constraint >= R = 20 without it at the '
                    'final time',
                    'group': group,
                    'met': bool(a >= b >= c),
                    'value': {NO_LIMIT: a, WITH_R: b, WITHOUT_R: c},
                }
            )
            rel = _relative(c, s)
            met = (c == s) if rel is None else abs(rel) <= SINGLE_TOLERANCE
            checks.append(
                {
                    'check': f'R = 20 without the constraint within {SINGLE_TOLERANCE:.0%} of the '
                    "single-agent baseline (agent 1's map, O5-12)",
                    'group': group,
                    'met': bool(met),
                    'value': {WITHOUT_R: c, SINGLE: s, 'relative': rel},
                }
            )
    if inv_totals:
        t = inv_totals['all']
        for key, text in (
            ('fuel_non_negative', 'fuel never negative'),
            ('no_fuel_outs', 'no fuel-outs (d~ of hex.fuel_estimate)'),
            ('refuel_ends_at_base', 'every REFUEL episode ends at the base'),
            ('refuel_restores_fuel', 'every refuel restores the fuel after the countdown'),
            ('no_obstacle_entered', 'no agent enters an obstacle'),
            ('no_shared_cell', 'no two agents share a cell'),
            ('range_held', "range held at every step where the constraint is 'all'"),
        ):
            checks.append(
                {
                    'check': f'invariant: {text}',
                    'group': 'all runs',
                    'met': t['runs_held'][key] == t['runs'],
                    'value': f'{t["runs_held"][key]} of {t["runs"]} runs',
                }
            )
    return checks


def finals_of(summary: dict) -> dict:
    """Group -> label -> mean final truly detected (agent 1's map) from a :func:`summarise`."""
    return {
        g: {label: e['found_true_final']['mean'] for label, e in s.items()}
        for g, s in summary.items()
    }


# ---- figures -------------------------------------------------------------------------------


def plot(exp: HexExperiment, summary: dict, path: pathlib.Path) -> None:
    """Figs 5-9/5-10 or 5-12: per group (columns) the truly detected targets on agent 1's map,
    on the union, and U(t) (rows), every variant's mean with its 95 % band."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows_ = ('found_true', 'found_true_union', 'uncertainty')
    groups = list(summary)
    fig = Figure(figsize=(3.6 * len(groups), 8.4), layout='constrained')
    FigureCanvasAgg(fig)
    axes = np.atleast_2d(fig.subplots(len(rows_), len(groups), squeeze=False))
    for col, group in enumerate(groups):
        for row, key in enumerate(rows_):
            ax = axes[row, col]
            for label, e in summary[group].items():
                colour, style = exp.styles[label]
                band = e[key]
                t = np.arange(len(band['mean']))
                ax.plot(
                    t,
                    band['mean'],
                    color=colour,
                    linestyle=style,
                    label=f'{label} (n={e["runs"]})',
                )
                low = np.array([np.nan if v is None else v for v in band['low']])
                high = np.array([np.nan if v is None else v for v in band['high']])
                ax.fill_between(t, low, high, color=colour, alpha=0.15, linewidth=0)
            ax.grid(alpha=0.3)
            if row == 0:
                ax.set_title(group, fontsize=9)
            if col == 0:
                ax.set_ylabel(CURVES[key], fontsize=8)
            if row == len(rows_) - 1:
                ax.set_xlabel('time step')
    axes[0, -1].legend(fontsize=7)
    fig.suptitle(f'{exp.title} (means, 95 % t bands)', fontsize=9)
    fig.savefig(path, dpi=100)


#: Fig 5-11 colours: the three agents' regions in shades of blue, nobody white.
REGION_BLUES = ('#c6dbef', '#6baed6', '#2171b5', '#08306b')


def plot_snapshots(snapshot: dict, path: pathlib.Path) -> None:
    """Fig 5-11: agent 1's view of the limited partition at the snapshot steps (regions in
    shades of blue, obstacles black, bases outlined in blue, targets red, found ones green,
    agents as arrows, trails thin)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from coopsearch_agent.core.hex.grid import HexGrid
    from coopsearch_tools import hex_figures as hf

    frames = snapshot['frames']
    if not frames:
        return
    g = HexGrid(*snapshot['grid'])
    xy = g.centres()
    blocked = np.zeros(g.n_cells, dtype=bool)
    blocked[np.asarray(snapshot['obstacles'], dtype=np.int64)] = True
    ncol = min(4, len(frames))
    nrow = int(math.ceil(len(frames) / ncol))
    fig = Figure(figsize=(4.2 * ncol, 3.9 * nrow), layout='constrained')
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel()
    for ax in axes[len(frames) :]:
        ax.set_axis_off()
    targets = np.asarray(snapshot['targets'], dtype=np.int64)
    for ax, fr in zip(axes, frames):
        hf.draw_cells(
            ax,
            g,
            hf.owner_colours(fr['region'], blocked, REGION_BLUES),
            edgecolor='0.85',
            linewidth=0.2,
        )
        b = xy[np.asarray(snapshot['bases'], dtype=np.int64)]
        ax.scatter(
            b[:, 0],
            b[:, 1],
            s=40,
            marker='h',
            facecolors='none',
            edgecolors='blue',
            linewidths=1.4,
            zorder=3,
        )
        for trail in fr['trails']:
            p = xy[np.asarray(trail, dtype=np.int64)]
            ax.plot(p[:, 0], p[:, 1], color='tab:orange', linewidth=0.5, alpha=0.6)
        found = np.isin(targets, fr['found'])
        for mask, colour in ((~found, 'red'), (found, 'limegreen')):
            if mask.any():
                t = xy[targets[mask]]
                ax.scatter(
                    t[:, 0],
                    t[:, 1],
                    s=60,
                    marker='*',
                    color=colour,
                    edgecolors='k',
                    linewidths=0.4,
                    zorder=4,
                )
        hf.draw_agents(ax, g, fr['cells'], fr['headings'], ('tab:orange',), length=1.4)
        ax.set_title(
            f't = {fr["step"]}: found {fr["found_true"]} true, '
            f'{fr["found_false"]} false (agent 1)',
            fontsize=8,
        )
    note = '' if snapshot['found_exact'] else ' (found targets inferred, not exact)'
    fig.suptitle(
        f'Fig 5-11: agent 1\'s limited partition\n{snapshot["structure"]}, '
        f'{snapshot["variant"]}, seed {snapshot["seed"]}{note}',
        fontsize=9,
    )
    fig.savefig(path, dpi=100)


# ---- table ---------------------------------------------------------------------------------


def _fmt(iv: dict, spec: str = '.2f') -> str:
    if iv['low'] is None:
        return f'{iv["mean"]:{spec}}'
    return f'{iv["mean"]:{spec}} [{iv["low"]:{spec}}, {iv["high"]:{spec}}]'


def table(exp: HexExperiment, summary: dict, tot: dict, checks: list) -> str:
    """The final values per structure and variant, the invariants, the acceptance."""
    lines = [f'### {exp.title}', '']
    lines += [
        '| group | variant | runs | truly detected, agent 1 (95 % CI) | vs first (paired) | '
        'union | falsely detected, agent 1 | U(T) |',
        '|---|---|---|---|---|---|---|---|',
    ]
    for group, s in summary.items():
        for label, e in s.items():
            d = e.get('found_true_minus_first')
            if d is None:
                vs = 'reference'
            elif d['low'] is None:
                vs = f'{d["mean"]:+.2f}'
            else:
                vs = f'{d["mean"]:+.2f} [{d["low"]:+.2f}, {d["high"]:+.2f}]'
            lines.append(
                f'| {group} | {label} | {e["runs"]} | {_fmt(e["found_true_final"])} | {vs} | '
                f'{_fmt(e["found_true_union_final"])} | {_fmt(e["found_false_final"])} | '
                f'{_fmt(e["uncertainty_final"], ".0f")} |'
            )
    lines += [
        '',
        '| variant | runs | min fuel | fuel-outs | REFUEL episodes (at base / away / open / '
        'stranded) | REFUEL turns in place | refuels good / bad / open (world) | obstacle '
        'refusals / entries | collision refusals / shared cells | range violations (counted / '
        f'trails; runs checked) | runs with a pair > {RANGE_R:g} (steps) | max pair distance | '
        'shares lost |',
        '|---|---|---|---|---|---|---|---|---|---|---|---|---|',
    ]
    for label, t in tot.items():
        at_base = (
            t['refuel_episodes']
            - t['refuel_episodes_away']
            - t['refuel_episodes_open']
            - t['refuel_episodes_stranded']
        )
        lines.append(
            f'| {label} | {t["runs"]} | {t["min_fuel"]:g} | {t["fuel_outs"]} | '
            f'{t["refuel_episodes"]} ({at_base} / {t["refuel_episodes_away"]} / '
            f'{t["refuel_episodes_open"]} / {t["refuel_episodes_stranded"]}) | '
            f'{t["refuel_turns_in_place"]} | {t["refuels_good"]} / {t["refuels_bad"]} / '
            f'{t["refuels_open"]} ({t["refuels_world"]}) | {t["obstacle_refusals"]} / '
            f'{t["obstacle_entries"]} | {t["collision_refusals"]} / {t["shared_cells"]} | '
            f'{t["range_violations"]} / {t["range_violations_trails"]}; '
            f'{t["range_checked_runs"]} | {t["runs_beyond_r"]} ({t["steps_beyond_r"]} of '
            f'{t["steps"]}) | {t["max_pair_distance"]:.1f} | {t["shares_lost"]} |'
        )
    lines += ['', 'Acceptance (spec 2.7):', '']
    for c in checks:
        lines.append(
            f'- {"met" if c["met"] else "NOT met"} ({c["group"]}): {c["check"]}: {c["value"]}'
        )
    return '\n'.join(lines)


# ---- the experiment ------------------------------------------------------------------------


def _jsonable(row: dict) -> dict:
    keep = (
        'structure',
        'variant',
        'seed',
        'targets',
        'obstacles',
        'n_agents',
        'invariants',
        'separation',
        'wall_time_s',
    )
    out = {k: row[k] for k in keep}
    for key in CURVES:
        out[f'{key}_final'] = row[key][-1]
    return out


def run_hex_experiment(
    name: str,
    runs: int | None,
    jobs: int,
    out: pathlib.Path,
    seed: int = 0,
    *,
    grid: tuple[int, int] | None = None,
    steps: int | None = None,
    structures: Sequence[str] = STRUCTURES,
    stream=sys.stderr,
) -> dict:
    """Run chapter 5 experiment ``name`` and write its outputs to ``out``.

    Parameters
    ----------
    runs : int or None
        Paired runs per variant and structure (None: the thesis's 50); seeds ``seed`` ..
        ``seed + runs - 1``.
    jobs : int
        Worker processes.
    grid : (width, height), optional
        Another grid size (the 20 x 20 sensitivity run of O5-1).
    steps : int, optional
        Another mission length (tests).
    structures : sequence of str
        A subset of :data:`STRUCTURES`.
    """
    from coopsearch_tools.experiments.run import slug

    exp = get(name)
    runs = exp.runs if runs is None else runs
    if runs < 1 or jobs < 1:
        raise ValueError(f'runs and jobs: must be >= 1, got {runs}, {jobs}')
    structures = tuple(structures)
    if not structures or any(s not in STRUCTURES for s in structures):
        raise ValueError(
            f'structures: must be a non-empty subset of {STRUCTURES}, got {structures}'
        )
    first = next(iter(exp.variants))
    snap_structure = exp.snapshot_structure if exp.snapshot_structure in structures else None
    if exp.snapshot_structure and snap_structure is None:
        snap_structure = structures[0]
    job_list = [
        (name, s, label, seed + r, grid, steps, s == snap_structure and label == first and r == 0)
        for s in structures
        for label in exp.variants
        for r in range(runs)
    ]
    out = pathlib.Path(out)
    (out / 'runs').mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    stream.write(
        f'experiment {name}: {len(structures)} structures x {len(exp.variants)} variants x '
        f'{runs} runs on {jobs} job(s)\n'
    )
    rows = run_jobs(run_one, job_list, jobs, name, stream)
    for row in rows:
        f = f'{row["structure"]}_{slug(row["variant"])}_seed{row["seed"]}.csv'
        (out / 'runs' / f).write_text(row.pop('csv'))
    summary = summarise(exp, rows)
    tot = totals(exp, rows)
    checks = acceptance(exp, finals_of(summary), tot)
    base = read_mission_file(exp.mission_file)
    command = f'coopsearch experiment {name} --runs {runs} --jobs {jobs} --seed {seed}'
    if grid is not None:
        command += f' --grid {grid[0]}x{grid[1]}'
    result = {
        'experiment': name,
        'title': exp.title,
        'thesis_reports': exp.thesis,
        'runs_per_variant_and_structure': runs,
        'first_seed': seed,
        'structures': list(structures),
        'grid': list(grid)
        if grid is not None
        else [base['grid']['width'], base['grid']['height']],
        'steps': steps if steps is not None else base['steps'],
        'mission_file': f'missions/{exp.mission_file}',
        'base_mission': base,
        'variants': {k: dict(v) for k, v in exp.variants.items()},
        'pairing': 'run r of every variant of a structure: seed first_seed + r and the targets '
        "drawn by the base mission's world (targets.positions)",
        'counting': "truly detected = true target cells with p > 0.9 on agent 1's map (O5-12); "
        'union = on any map',
        'confidence_intervals': '95 %: curves and finals, Student t; paired differences, '
        'paired t or BCa bootstrap (statistics.paired_difference)',
        'summary': summary,
        'invariants': tot,
        'acceptance': checks,
        'runs': [_jsonable(r) for r in rows],
        'run_wall_time_s_mean': float(np.mean([r['wall_time_s'] for r in rows])),
        'wall_time_s': time.monotonic() - t0,
        'jobs': jobs,
        'command': f'{command} --out {out}',
    }
    (out / 'results.json').write_text(json.dumps(result, indent=2, allow_nan=False) + '\n')
    plot(exp, summary, out / f'{slug(name)}.png')
    snap = next((r['snapshot'] for r in rows if r['snapshot']), None)
    if snap:
        plot_snapshots(snap, out / f'{slug(name)}_snapshots.png')
    text = table(exp, summary, tot, checks)
    (out / 'table.md').write_text(text + '\n')
    stream.write(text + '\n')
    return result
