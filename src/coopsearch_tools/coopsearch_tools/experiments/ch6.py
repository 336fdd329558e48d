"""Thesis chapter 6 experiments (6.4): Voronoi-based search with limited-range sensors.

``ch6-uniform`` (scenario 1, Figs 6-2 to 6-7) runs ``missions/ch6_uniform.yaml``: a uniform
prior (``phi = 1`` per cell, ``E0 = 9000`` at ``phi* = 0.1``), teams of 3 and 5 agents from
random starts with every pair more than ``2 r_o`` apart (O6-5).  ``ch6-gaussian`` (scenario 2,
Figs 6-8 to 6-13) runs ``missions/ch6_gaussian.yaml``: three Gaussian uncertainty centres
uniform in Q (O6-3), the team at the bottom-left corner on a 1.1 m grid (spec 3.5's starts,
INSIDE the repulsion band ``2 r_gamma = 2 m``), and again with the corner starts spaced
``2.2 m >= 2 r_gamma`` along the two walls (O6-5's better choice), the starts for which the
no-collision bar of spec 3.7 is stated.

Groups of variants (each with 3 and 5 agents):

* the full law (6-34)-(6-36) at ``mass_scale = 10`` (O6-1), the thesis's gains (L2313);
* the point-mass ablation (L2290): ``k_u = k_u' = 0`` (no collision avoidance in either law,
  collisions allowed and counted);
* the braking governor (beyond the thesis, ``vorsearch.safety: brake``): the full law with
  every command passed through the governor that keeps each agent's closing speed within what
  it can stop in half the gap (:func:`coopsearch_agent.core.vorsearch.collision.braking_limits`),
  with the same starts (and, in scenario 2, the spaced starts too); its bars are stated beside
  the thesis law's;
* wheeled robots (scenario 1, issue 10's "one variant runs 3 robots through wmr_node"): every
  agent a unicycle whose double-integrator command goes through chapter 4's dynamic feedback
  linearisation (4-16)*, the ``wmr_node``'s core with the mission's ``vorsearch.wmr`` limits.
  These runs are :func:`coopsearch_tools.vorsearch_runner.run_vorsearch`, ``coopsearch
  run``'s engine (the one a lockstep launch with ``wmr_node`` processes equals byte for byte),
  read back as a :class:`VorSearchRun` (:func:`run_of_result`);
* the mass-scale sensitivity (E44): ``mass_scale`` 1 and 100 on the first
  ``sensitivity_runs`` seeds (10 by default: fewer runs, and said so in every output); its
  ``mass_scale = 10`` row is the full law's runs of the same seeds.

**Pairing.**  Run ``r`` of every variant has seed ``first_seed + r``.  The world draws the
starts and the Gaussian centres from ``[seed, stream]`` streams
(:mod:`coopsearch_sim.core.vorsearch_world`), so every variant of a seed has the same density,
and a 5-agent team's first three agents start where the 3-agent team does (the rejection draws
of an agent depend only on the earlier ones).

Each run is :func:`coopsearch_sim.core.vorsearch_world.simulate_config` (the cores the nodes
run; the wheeled group, ``coopsearch run``'s engine, which gives double integrators the same
runs to the bit) until ``E = 0`` or the cap (400 s, O6-8).  Per run: ``t(E <= 50 %, 10 %,
1 %, 0)``, the minimum pairwise distance and the collisions (``d <= 2 r_o``, O6-9), wall clamps
(O6-7), mode switches and conflict redraws, the saturation (:func:`saturation`), and the
invariants of spec 3.3 (:func:`invariants`).  :func:`acceptance` states the bars of spec 3.7
as met or not.

**Saturation, counted two ways** (:func:`saturation`).  Spec 3.7's bar is the fraction of
(step, agent) commands scaled to ``u_max``; it is the verdict.  Beside it, the fraction of
time at ``|u| >= u_max`` OUTSIDE the saturated bursts that a switch of law starts: every
switch to (6-35) starts saturated, because ``q*`` lies outside the disc (more than
``r_gamma = 1 m`` away, so ``k_c' |p - q*| > 0.5``) and the command stays at the bound until
the agent has built up speed towards it; the same holds for a conflict redraw, and for the
switch back to (6-34) when the disc reaches uncleared cells (the mass jumps).  Those bursts are
what the law's step input does by design; the remainder is saturation the thesis's "rarely went
over that limit" (L2361) speaks of.  Both are reported, with the saturated steps split by cause
(after a switch to (6-35), after a switch back, within the potential's reach ``2 r_gamma`` of a
teammate, other).

Outputs in ``out/``: ``results.json`` (configuration, seeds, per-run finals, summaries,
reference numbers of spec 3.5, acceptance), ``runs/<variant>_seed<k>.csv`` (every run's scans
and commands), ``<name>.png`` (E(t) mean with 95 % bands, 3 vs 5 agents, Figs 6-3 / 6-9),
``<name>_control.png`` (mean |u| and |v| over time, Figs 6-4 to 6-7 / 6-10 to 6-13),
``<name>_snapshots.png`` (paths of the first run over the uncertainty map, Figs 6-2 / 6-8),
``<name>_sensitivity.png`` and ``table.md``.
"""

from __future__ import annotations

import dataclasses
import io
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

#: Team sizes of every experiment (L2317, L2361).
TEAMS = (3, 5)
#: The error fractions whose first-passage times are reported (O6-8).
FRACTIONS = (0.5, 0.1, 0.01, 0.0)
#: Acceptance bars of spec 3.7.
ZERO_SHARE = 0.9  # E reaches 0 in >= 90 % of runs within the cap
SATURATED_SHARE = 0.05  # saturated steps <= 5 %
ABLATION_TOLERANCE = 0.25  # point mass within 25 % of the full law in t(E <= 1 %)
FASTER_AFTER_S = 10.0  # 5 agents below 3 at every t > 10 s
#: Invariant tolerance on |u| (spec 3.7: |u| <= 0.5 + 1e-12).
U_SLACK = 1e-12
#: A command counts as "at the bound" when |u| >= u_max (1 - AT_MAX_RTOL) (the scaled vector's
#: norm is u_max up to rounding).
AT_MAX_RTOL = 1e-9
#: Mass scales of the sensitivity (O6-1); the full law's is 10.
SENSITIVITY_SCALES = (1.0, 100.0)
SENSITIVITY_RUNS = 10

FULL = 'full law'
POINT_MASS = 'point mass (k_u = 0)'
SPACED = 'spaced corner starts (2.2 m)'
BRAKE = 'braking governor'
BRAKE_SPACED = 'braking governor, spaced corner starts'
WHEELED = 'wheeled robots (unicycles, DFL)'
_BRAKE = {'vorsearch': {'safety': 'brake'}}

_NOMINAL = 0  # control.Mode values as recorded in VorSearchRun.modes


def mass_label(scale: float) -> str:
    return f'mass_scale {scale:g}'


#: Spec 3.5's reference numbers (5 seeds per cell, cap 300 s): (scenario, n, mass_scale) ->
#: (median t50, t10, t1, t0 [s] (None: > 300 s or not reached), runs at 0 of 5, min distance
#: [m], runs < 2 r_o, saturated fraction, mean |u|, mean |v|).
REFERENCE = {
    ('uniform', 3, 1.0): (None, None, None, None, 0, 1.35, 0, 0.00, 0.004, 0.010),
    ('uniform', 5, 1.0): (None, None, None, None, 0, 1.13, 0, 0.00, 0.007, 0.011),
    ('uniform', 3, 10.0): (19.8, 99.8, 170.8, 248.2, 5, 1.35, 0, 0.00, 0.089, 0.167),
    ('uniform', 5, 10.0): (10.2, 46.8, 122.4, 158.6, 5, 1.13, 0, 0.00, 0.079, 0.134),
    ('uniform', 3, 100.0): (9.8, 36.6, 64.9, 88.5, 5, 0.01, 3, 0.23, 0.281, 0.567),
    ('uniform', 5, 100.0): (5.5, 21.2, 38.6, 63.1, 5, 0.27, 4, 0.15, 0.246, 0.460),
    ('gaussians', 3, 1.0): (133.0, None, None, None, 0, 1.10, 0, 0.01, 0.017, 0.021),
    ('gaussians', 5, 1.0): (24.5, None, None, None, 0, 1.10, 0, 0.00, 0.019, 0.017),
    ('gaussians', 3, 10.0): (22.6, 72.4, 134.0, None, 2, 1.06, 0, 0.01, 0.076, 0.112),
    ('gaussians', 5, 10.0): (4.3, 24.2, 62.9, 242.3, 5, 0.93, 1, 0.01, 0.056, 0.066),
    ('gaussians', 3, 100.0): (10.8, 31.2, 52.0, 67.0, 5, 0.00, 4, 0.12, 0.277, 0.548),
    ('gaussians', 5, 100.0): (3.9, 18.6, 30.9, 51.4, 5, 0.02, 4, 0.06, 0.257, 0.463),
}
REFERENCE_FIELDS = (
    't50_s',
    't10_s',
    't1_s',
    't0_s',
    'runs_at_zero_of_5',
    'min_distance_m',
    'runs_below_2ro',
    'saturated_fraction',
    'mean_u',
    'mean_v',
)


@dataclasses.dataclass(frozen=True)
class VorExperiment:
    """One chapter 6 experiment: a base mission, groups of variants, each with every team.

    Attributes
    ----------
    groups : mapping
        Group label -> overrides of the base mission (merged one level deep), run with
        ``runs`` seeds; ``main`` is the full law (the acceptance's reference).
    ablation : str
        The point-mass group.
    spaced : str or None
        A group whose starts are all at least ``2 r_gamma`` apart (scenario 2), or None.
    governed : tuple of str
        Groups run with the braking governor (beyond the thesis); the acceptance states the
        bars for them too.
    sensitivity : mapping
        Group label -> overrides, run with ``sensitivity_runs`` seeds.
    snapshot_times_s : tuple of float
        Fig 6-2 / 6-8 frames of the first run of the main group.
    figures : mapping
        Which thesis figure each output reproduces (for captions).
    """

    name: str
    title: str
    mission_file: str
    groups: Mapping
    main: str
    ablation: str
    spaced: str | None
    governed: tuple
    sensitivity: Mapping
    teams: tuple
    runs: int
    sensitivity_runs: int
    snapshot_times_s: tuple
    figures: Mapping
    thesis: str

    def __post_init__(self):
        for name in ('groups', 'sensitivity', 'figures'):
            object.__setattr__(self, name, types.MappingProxyType(dict(getattr(self, name))))
        if self.main not in self.groups or self.ablation not in self.groups:
            raise ValueError('main and ablation must be groups of the experiment')
        if not set(self.governed) <= set(self.groups):
            raise ValueError('governed must name groups of the experiment')

    @property
    def scenario(self) -> str:
        return read_mission_file(self.mission_file)['vorsearch']['scenario']

    def all_groups(self) -> dict:
        return {**self.groups, **self.sensitivity}


_POINT_MASS = {'vorsearch': {'k_u': 0.0, 'k_u_prime': 0.0}}
#: every agent of the team a unicycle (``kinds`` is filled to the team's size by raw_mission)
_WHEELED = {'vorsearch': {'kinds': 'unicycle'}}
_SENSITIVITY = {mass_label(s): {'vorsearch': {'mass_scale': s}} for s in SENSITIVITY_SCALES}

UNIFORM = VorExperiment(
    name='ch6-uniform',
    title='Thesis 6.4 scenario 1, Figs 6-2 to 6-7: uniform prior, 3 vs 5 agents',
    mission_file='ch6_uniform.yaml',
    groups={FULL: {}, POINT_MASS: _POINT_MASS, BRAKE: _BRAKE, WHEELED: _WHEELED},
    main=FULL,
    ablation=POINT_MASS,
    spaced=None,
    governed=(BRAKE,),
    sensitivity=_SENSITIVITY,
    teams=TEAMS,
    runs=50,
    sensitivity_runs=SENSITIVITY_RUNS,
    snapshot_times_s=(0.0, 30.0, 60.0, 90.0, 120.0, 150.0),
    figures={'error': 'Fig 6-3', 'control': 'Figs 6-4 to 6-7', 'snapshots': 'Fig 6-2'},
    thesis='L2317-L2319: the agents "eventually explore the entire domain and reduce the value '
    'of uncertainty below any desired threshold"; 5 agents reduce the error faster than 3 '
    '(Fig 6-3: red dashed 3, blue solid 5); |u| and |v| "reasonable" (Figs 6-4 to 6-7); '
    'L2361: |u| "rarely went over" 0.5; L2290: close to point-mass agents. Figures missing.',
)
GAUSSIAN = VorExperiment(
    name='ch6-gaussian',
    title='Thesis 6.4 scenario 2, Figs 6-8 to 6-13: three Gaussian centres, corner starts',
    mission_file='ch6_gaussian.yaml',
    groups={
        FULL: {},
        SPACED: {'vorsearch': {'starts': 'corner_spaced'}},
        POINT_MASS: _POINT_MASS,
        BRAKE: _BRAKE,
        BRAKE_SPACED: merge(_BRAKE, {'vorsearch': {'starts': 'corner_spaced'}}),
    },
    main=FULL,
    ablation=POINT_MASS,
    spaced=SPACED,
    governed=(BRAKE, BRAKE_SPACED),
    sensitivity=_SENSITIVITY,
    teams=TEAMS,
    runs=50,
    sensitivity_runs=SENSITIVITY_RUNS,
    snapshot_times_s=(0.0, 20.0, 40.0, 60.0, 80.0, 100.0),
    figures={'error': 'Fig 6-9', 'control': 'Figs 6-10 to 6-13', 'snapshots': 'Fig 6-8'},
    thesis='L2355-L2361: the agents concentrate on the high-uncertainty areas; 5 agents reduce '
    'the error faster than 3 (Fig 6-9); |u| and |v| reasonable (Figs 6-10 to 6-13); |u| '
    '"rarely went over" 0.5. Figures missing.',
)
EXPERIMENTS = (UNIFORM, GAUSSIAN)


def get(name: str) -> VorExperiment:
    for exp in EXPERIMENTS:
        if exp.name == name:
            return exp
    raise ValueError(f'name: must be one of {[e.name for e in EXPERIMENTS]}, got {name!r}')


def label_of(group: str, n_agents: int) -> str:
    """The variant label of a group and a team size."""
    return f'{group}, {n_agents} agents'


# ---- missions ------------------------------------------------------------------------------


def raw_mission(
    exp: VorExperiment, group: str, n_agents: int, seed: int, cap_s: float | None = None
) -> dict:
    """The raw mission of one run: the base file, the group's overrides, the team, the seed
    (and another cap, for short test runs)."""
    groups = exp.all_groups()
    if group not in groups:
        raise ValueError(f'group: must be one of {list(groups)}, got {group!r}')
    raw = merge(read_mission_file(exp.mission_file), groups[group])
    raw = merge(raw, {'agents': {'count': int(n_agents)}})
    kinds = raw['vorsearch'].get('kinds')
    if isinstance(kinds, str):  # one kind for the whole team, whatever its size
        raw['vorsearch']['kinds'] = [kinds] * int(n_agents)
    if cap_s is not None:
        raw = merge(raw, {'vorsearch': {'cap_s': float(cap_s)}})
    dt = float(raw['vorsearch'].get('dt_s', 0.1))
    raw['steps'] = int(round(float(raw['vorsearch'].get('cap_s', 400.0)) / dt))
    raw['seed'] = int(seed)
    return raw


def mission_for(exp: VorExperiment, group: str, n_agents: int, seed: int, cap_s=None):
    """The validated mission of one run."""
    from coopsearch_agent.core.mission.schema import parse_mission

    return parse_mission(raw_mission(exp, group, n_agents, seed, cap_s))


# ---- per-run checks ------------------------------------------------------------------------


def invariants(error, phi_min, u_norm, u_max: float = 0.5) -> dict:
    """The invariants of spec 3.3 / 3.7 over one run.

    Parameters
    ----------
    error : (K,) array_like
        ``E`` after every scan.
    phi_min : (K,) array_like
        The smallest ``phi`` over the cells after every scan.
    u_norm : (S, n) array_like
        ``|u|`` applied [m/s^2].
    u_max : float
        The bound [m/s^2].

    Returns
    -------
    dict
        ``error_rise_max`` (largest ``E_{k+1} - E_k``, <= 0 when E never rises),
        ``error_rises`` (scans where E rose), ``phi_min``, ``u_norm_max``, and ``held``:
        ``error_non_increasing``, ``phi_non_negative``, ``u_bounded`` (``|u| <= u_max +
        1e-12``).
    """
    e = np.asarray(error, dtype=float)
    phi = np.asarray(phi_min, dtype=float)
    u = np.asarray(u_norm, dtype=float)
    if e.ndim != 1 or phi.shape != e.shape or e.size == 0:
        raise ValueError(f'error and phi_min must be (K,) alike, got {e.shape}, {phi.shape}')
    d = np.diff(e)
    rise = float(d.max()) if d.size else 0.0
    u_top = float(u.max()) if u.size else 0.0
    finite = bool(np.all(np.isfinite(e)) and np.all(np.isfinite(phi)) and np.all(np.isfinite(u)))
    return {
        'error_rise_max': rise,
        'error_rises': int(np.count_nonzero(d > 0.0)),
        'phi_min': float(phi.min()),
        'u_norm_max': u_top,
        'held': {
            'error_non_increasing': finite and bool(np.all(d <= 0.0)),
            'phi_non_negative': finite and bool(phi.min() >= 0.0),
            'u_bounded': finite and u_top <= float(u_max) + U_SLACK,
        },
    }


def _bursts(at_max: np.ndarray, starts: np.ndarray, events: np.ndarray) -> np.ndarray:
    """Bool mask (S,): the steps of the runs of ``at_max`` that begin at a ``starts`` step; a
    run ends at the first step below the bound or at the next of ``events`` (the next switch,
    whose burst is its own); a start step below the bound begins no burst."""
    out = np.zeros(at_max.shape, dtype=bool)
    for s in np.flatnonzero(starts & at_max):
        stop = ~at_max[s + 1 :] | events[s + 1 :]
        off = np.flatnonzero(stop)
        end = s + 1 + (int(off[0]) if off.size else at_max.size - s - 1)
        out[s:end] = True
    return out


def saturation(u_norm, saturated, modes, stalled, near, u_max: float = 0.5) -> dict:
    """The saturation of one run, counted two ways (module docstring).

    Parameters
    ----------
    u_norm : (S, n) array_like
        ``|u|`` applied [m/s^2].
    saturated : (S, n) array_like of bool
        Commands scaled to ``u_max`` (the core's flag).
    modes : (S, n) array_like of int
        The law of each step (0 NOMINAL, 1 PERTURB, 2 CONFLICT).
    stalled : (S, n) array_like of bool
        Conflict redraws (``q*`` drawn anew: a new step input, like a switch).
    near : (S, n) array_like of bool
        A teammate within the potential's reach (``2 r_gamma``) at the step.
    u_max : float
        [m/s^2].

    Returns
    -------
    dict
        Counts over the (step, agent) commands: ``commands``, ``saturated``, ``at_max``
        (``|u| >= u_max (1 - 1e-9)``), ``switches_to_perturb`` (into PERTURB/CONFLICT, redraws
        included), ``switches_to_nominal``, the at-bound steps ``after_switch_to_perturb``
        and ``after_switch_to_nominal`` (the bursts those switches start: from the switch
        while ``|u|`` stays at the bound, up to the next switch), ``near_teammate``
        and ``other`` (the remaining at-bound steps), and the fractions ``fraction``
        (saturated / commands: spec 3.7's bar) and ``outside_switch_fraction`` ((at_max -
        both bursts) / commands).
    """
    u = np.asarray(u_norm, dtype=float)
    sat = np.asarray(saturated, dtype=bool)
    m = np.asarray(modes, dtype=np.int64)
    st = np.asarray(stalled, dtype=bool)
    nr = np.asarray(near, dtype=bool)
    if not (u.shape == sat.shape == m.shape == st.shape == nr.shape) or u.ndim != 2:
        raise ValueError('u_norm, saturated, modes, stalled and near must be (S, n) alike')
    at_max = u >= float(u_max) * (1.0 - AT_MAX_RTOL)
    prev = np.vstack([np.full((1, m.shape[1]), _NOMINAL), m[:-1]]) if m.size else m
    to_perturb = ((m != prev) & (m != _NOMINAL)) | st
    to_nominal = (m != prev) & (m == _NOMINAL)
    burst_p = np.zeros_like(at_max)
    burst_n = np.zeros_like(at_max)
    events = to_perturb | to_nominal
    for a in range(m.shape[1]):
        burst_p[:, a] = _bursts(at_max[:, a], to_perturb[:, a], events[:, a])
        burst_n[:, a] = _bursts(at_max[:, a], to_nominal[:, a], events[:, a])
    rest = at_max & ~burst_p & ~burst_n
    commands = int(u.size)
    return {
        'commands': commands,
        'saturated': int(sat.sum()),
        'at_max': int(at_max.sum()),
        'switches_to_perturb': int(to_perturb.sum()),
        'switches_to_nominal': int(to_nominal.sum()),
        'after_switch_to_perturb': int(burst_p.sum()),
        'after_switch_to_nominal': int(burst_n.sum()),
        'near_teammate': int((rest & nr).sum()),
        'other': int((rest & ~nr).sum()),
        'fraction': float(sat.sum() / commands) if commands else 0.0,
        'outside_switch_fraction': float(rest.sum() / commands) if commands else 0.0,
    }


def _nearest(positions: np.ndarray) -> np.ndarray:
    """(K, n) distance of every agent to its nearest teammate [m] (inf when alone)."""
    d = positions[:, :, None, :] - positions[:, None, :, :]
    d = np.sqrt((d * d).sum(axis=-1))
    n = positions.shape[1]
    d[:, np.arange(n), np.arange(n)] = np.inf
    return d.min(axis=2)


def _finite(x):
    return None if x is None or not math.isfinite(x) else float(x)


# ---- one run -------------------------------------------------------------------------------


def _csv_text(run) -> str:
    """One run's scans and commands: one row per scan ``k`` (t = k dt): E, E/E0, the minimum
    pairwise distance, collisions, the smallest phi, then the command of step k (clamps, mean
    |u|, saturated commands, conflict redraws) and per agent its position, |u|, |v|, mode
    and saturation flag; the command columns of the last scan are nan (no command after it)."""
    k_n, n = run.positions.shape[0], run.n_agents
    s_n = k_n - 1

    def pad(a):
        a = np.asarray(a, dtype=float)
        out = np.full((k_n,) + a.shape[1:], np.nan)
        out[:s_n] = a
        return out

    u, v = pad(run.u_norm), pad(run.v_norm)
    modes = pad(run.modes)
    clamps = pad(run.clamps)
    sat = pad(run.saturated.sum(axis=1)) if s_n else np.full(k_n, np.nan)
    redraws = pad(run.stalled.sum(axis=1)) if s_n else np.full(k_n, np.nan)
    sat_i = pad(run.saturated)
    cols = [
        np.arange(k_n),
        run.t_s,
        run.error,
        run.error / run.e0 if run.e0 > 0 else np.zeros(k_n),
        run.min_distance,
        run.collisions,
        run.phi_min,
        clamps,
        pad(run.u_norm.mean(axis=1)) if s_n else np.full(k_n, np.nan),
        sat,
        redraws,
    ]
    header = [
        'step',
        't_s',
        'E',
        'E_over_E0',
        'min_distance_m',
        'collisions',
        'phi_min',
        'clamps',
        'u_mean',
        'saturated',
        'redraws',
    ]
    for i in range(n):
        cols += [run.positions[:, i, 0], run.positions[:, i, 1], u[:, i], v[:, i], modes[:, i]]
        cols.append(sat_i[:, i])
        header += [f'x{i + 1}_m', f'y{i + 1}_m', f'u{i + 1}', f'v{i + 1}', f'mode{i + 1}']
        header.append(f'sat{i + 1}')
    table = np.column_stack([np.asarray(c, dtype=float) for c in cols])
    buf = io.StringIO()
    np.savetxt(buf, table, fmt='%.7g', delimiter=',', header=','.join(header), comments='')
    return buf.getvalue()


def _snapshot(run, params, config, times_s) -> dict:
    """The first run's frames: the reference density replayed from the prior and the poses
    (the update depends only on poses), with each frame's E checked against the run's."""
    from coopsearch_agent.core.vorsearch import sensing
    from coopsearch_sim.core import vorsearch_world as W

    grid = params.grid
    if run.scenario == 'uniform':
        phi = W.uniform_density(grid, config.total)
    else:
        phi = W.gaussian_density(grid, run.centres, config.sigma_m, config.total)
    phi0 = np.asarray(phi, dtype=np.float32)
    last_k = len(run.t_s) - 1
    want = [(float(t), min(int(round(t / run.dt_s)), last_k)) for t in times_s]
    at = {}
    matches = True
    for k in range(max(k for _, k in want) + 1):
        phi = sensing.sense(phi, grid, run.positions[k], params.gamma0, params.r_gamma_m)
        if any(k == kk for _, kk in want):
            matches = matches and sensing.total_error(phi, params.phi_star) == float(run.error[k])
            at[k] = np.asarray(phi, dtype=np.float32)
    frames = [
        {
            't_s': t,
            'step': k,
            'run_t_s': float(run.t_s[k]),
            'phi': at[k],
            'positions': np.asarray(run.positions[: k + 1]),
            'error_fraction': float(run.error[k] / run.e0) if run.e0 else 0.0,
        }
        for t, k in want
    ]
    return {
        'extent_m': (params.width_m, params.height_m),
        'phi0': phi0,
        'centres': np.asarray(run.centres),
        'r_o_m': params.r_o_m,
        'r_gamma_m': params.r_gamma_m,
        'n_agents': run.n_agents,
        'seed': run.seed,
        'end_t_s': float(run.t_s[-1]),
        'frames': frames,
        'replay_matches': bool(matches),
    }


def run_one(job: tuple) -> dict:
    """One run: ``job = (experiment name, group, n_agents, seed, snapshot?, cap_s)``."""
    from coopsearch_agent.core.vorsearch.agent import vorsearch_params
    from coopsearch_sim.core.vorsearch_world import pair_distances, simulate_config

    name, group, n_agents, seed, snap, cap_s = job
    exp = get(name)
    m = mission_for(exp, group, n_agents, seed, cap_s)
    x = m.vorsearch
    params = vorsearch_params(x)
    t0 = time.perf_counter()
    if x.kinds:  # wheeled robots: coopsearch run's engine, which steps their DFL compensators
        from coopsearch_tools.vorsearch_runner import run_vorsearch

        run = run_of_result(run_vorsearch(m))
    else:
        run = simulate_config(x, m.agents.count, m.seed)
    wall = time.perf_counter() - t0
    u_max = params.rule.u_max
    reach = 2.0 * params.r_gamma_m
    near = _nearest(run.positions[:-1]) < reach if run.n_agents > 1 else None
    if near is None:
        near = np.zeros(run.u_norm.shape, dtype=bool)
    start_d = pair_distances(run.start_positions)
    start_min = float(start_d.min()) if start_d.size else math.inf
    times = {f'{f:g}': _finite(run.time_to(f)) for f in FRACTIONS}
    row = {
        'group': group,
        'n_agents': int(run.n_agents),
        'variant': label_of(group, run.n_agents),
        'seed': int(seed),
        'scenario': run.scenario,
        'starts': run.starts,
        'mass_scale': float(x.mass_scale),
        'k_u': float(x.k_u),
        'safety': x.safety,
        'governed_fraction': float(run.governed.mean()) if run.governed.size else 0.0,
        'infeasible_steps': int(run.infeasible.sum()),
        'cap_s': float(x.cap_s),
        'e0': float(run.e0),
        'error_final': float(run.error[-1]),
        'reached_zero': run.reached_zero,
        'end_t_s': float(run.t_s[-1]),
        'time_to_s': times,
        'min_distance_m': float(run.min_distance.min()),
        'start_min_distance_m': start_min,
        'starts_inside_band': bool(start_min < reach),
        'below_2ro': bool(run.min_distance.min() <= 2.0 * params.r_o_m),
        'collision_pairs': int(run.collisions.sum()),
        'collision_scans': int(np.count_nonzero(run.collisions)),
        'clamps': int(run.clamps.sum()),
        'mode_switches': [int(v) for v in run.mode_switches],
        'conflict_redraws': int(run.stalled.sum()),
        'mean_u': float(run.u_norm.mean()) if run.u_norm.size else 0.0,
        'mean_v': float(run.v_norm.mean()) if run.v_norm.size else 0.0,
        'saturation': saturation(run.u_norm, run.saturated, run.modes, run.stalled, near, u_max),
        'invariants': invariants(run.error, run.phi_min, run.u_norm, u_max),
        'centres': np.asarray(run.centres).tolist(),
        'start_positions': np.asarray(run.start_positions).tolist(),
        'wall_time_s': wall,
        'steps': int(len(run.t_s) - 1),
        # curves (kept out of results.json: they are in the CSVs)
        'error': np.asarray(run.error),
        'u_mean': run.u_norm.mean(axis=1) if run.u_norm.size else np.zeros(0),
        'v_mean': run.v_norm.mean(axis=1) if run.v_norm.size else np.zeros(0),
        'dt_s': float(run.dt_s),
        'csv': _csv_text(run),
        'snapshot': _snapshot(run, params, x, exp.snapshot_times_s) if snap else None,
    }
    return row


def run_of_result(result):
    """A :class:`~coopsearch_sim.core.vorsearch_world.VorSearchRun` read from the records of
    :func:`coopsearch_tools.vorsearch_runner.run_vorsearch` (``coopsearch run``'s engine): the
    scans' truth from its :class:`~coopsearch_sim.vorsearch_mission.ScanRecord` rows, the
    commands from its agent rows (per step, in id order).  A team of double integrators gives
    the run of :func:`~coopsearch_sim.core.vorsearch_world.simulate_config` to the bit."""
    from coopsearch_agent.core.types import readonly
    from coopsearch_sim.core.vorsearch_world import VorSearchRun

    m, recs = result.mission, result.records
    x = m.vorsearch
    n = m.agents.count
    steps = len(recs) - 1
    rows = sorted(result.agent_records, key=lambda r: (r.step, r.agent_id))
    if len(rows) != steps * n:
        raise ValueError(f'{len(rows)} agent rows for {steps} steps of {n} agents')

    def per_agent(name, dtype):
        values = np.asarray([getattr(r, name) for r in rows], dtype=dtype)
        return readonly(values.reshape(steps, n))

    u = np.asarray([(r.ux, r.uy) for r in rows], dtype=float).reshape(steps, n, 2)
    v = np.asarray([(r.vx, r.vy) for r in recs[:-1]], dtype=float).reshape(steps, 2, n)
    scans = np.asarray([r.step for r in recs])
    return VorSearchRun(
        scenario=x.scenario,
        starts=x.starts,
        n_agents=n,
        seed=int(m.seed),
        dt_s=float(x.dt_s),
        e0=float(recs[0].error0),
        t_s=readonly(scans * float(x.dt_s)),
        error=readonly([r.error for r in recs]),
        min_distance=readonly([r.min_distance for r in recs]),
        collisions=readonly([r.collisions for r in recs], dtype=np.int64),
        phi_min=readonly([r.phi_min for r in recs]),
        u_norm=readonly(np.sqrt((u * u).sum(axis=2))),
        v_norm=readonly(np.sqrt((v * v).sum(axis=1))),
        modes=per_agent('mode', np.int8),
        saturated=per_agent('saturated', bool),
        stalled=per_agent('stalled', bool),
        governed=per_agent('governed', bool),
        infeasible=per_agent('infeasible', bool),
        clamps=readonly([r.clamps for r in recs[1:]], dtype=np.int64),
        positions=readonly(np.stack([np.stack([r.x, r.y], axis=1) for r in recs])),
        start_positions=readonly(np.asarray(result.start_positions, dtype=float)),
        centres=readonly(np.asarray(result.centres, dtype=float).reshape(-1, 2)),
    )


# ---- statistics ----------------------------------------------------------------------------

_CURVES = ('error', 'u_mean', 'v_mean')


def _padded(rows, key: str, length: int, fill_last: bool) -> np.ndarray:
    """(R, length): each run's curve, padded by its last value (``fill_last``: E stays at 0
    after a run stops at E = 0, and a run that hit the cap has every step) or by NaN."""
    out = np.full((len(rows), length), np.nan)
    for k, r in enumerate(rows):
        c = np.asarray(r[key], dtype=float)[:length]
        out[k, : c.size] = c
        if fill_last and c.size:
            out[k, c.size :] = c[-1]
    return out


def active_band(curves: np.ndarray, confidence: float = statistics.CONFIDENCE) -> dict:
    """Mean over the runs still running (non-NaN entries) step by step, its Student t 95 %
    interval (None where fewer than two runs run) and the number of runs."""
    from scipy import stats

    c = np.asarray(curves, dtype=float)
    n = np.sum(np.isfinite(c), axis=0)
    with np.errstate(invalid='ignore', divide='ignore'):
        s = np.nansum(c, axis=0)
        mean = np.where(n > 0, s / np.maximum(n, 1), np.nan)
        dev = np.where(np.isfinite(c), c - mean, 0.0)
        var = np.where(n > 1, (dev * dev).sum(axis=0) / np.maximum(n - 1, 1), np.nan)
        q = np.where(n > 1, stats.t.ppf(0.5 + confidence / 2.0, np.maximum(n - 1, 1)), np.nan)
        half = q * np.sqrt(var) / np.sqrt(np.maximum(n, 1))
    return {
        'mean': [_finite(v) for v in mean],
        'low': [_finite(v) for v in mean - half],
        'high': [_finite(v) for v in mean + half],
        'runs': n.astype(int).tolist(),
    }


def _median(values) -> float | None:
    """Median with unreached (None) counted as +inf; None when the median is unreached."""
    a = np.array([math.inf if v is None else v for v in values], dtype=float)
    med = float(np.median(a)) if a.size else math.inf
    return _finite(med)


def _sum_saturation(rows) -> dict:
    keys = [k for k in rows[0]['saturation'] if not k.endswith('fraction')]
    out = {k: int(sum(r['saturation'][k] for r in rows)) for k in keys}
    c = out['commands']
    out['fraction'] = out['saturated'] / c if c else 0.0
    rest = out['near_teammate'] + out['other']
    out['outside_switch_fraction'] = rest / c if c else 0.0
    out['at_max_fraction'] = out['at_max'] / c if c else 0.0
    return out


def _distances(rows, r_o_m: float) -> dict:
    def part(rs):
        return {
            'runs': len(rs),
            'runs_at_or_below_2ro': sum(1 for r in rs if r['below_2ro']),
            'min_m': min((r['min_distance_m'] for r in rs), default=None),
            'median_of_run_minima_m': float(np.median([r['min_distance_m'] for r in rs]))
            if rs
            else None,
        }

    inside = [r for r in rows if r['starts_inside_band']]
    outside = [r for r in rows if not r['starts_inside_band']]
    return {
        'all': part(rows),
        'starts_inside_band': part(inside),
        'starts_outside_band': part(outside),
        'collision_pairs': int(sum(r['collision_pairs'] for r in rows)),
        'collision_scans': int(sum(r['collision_scans'] for r in rows)),
        'two_r_o_m': 2.0 * r_o_m,
    }


def summarise_variant(rows: list, cap_s: float, dt_s: float, r_o_m: float) -> dict:
    """One variant's runs (one seed each): times, distances, saturation, invariants, curves."""
    rows = sorted(rows, key=lambda r: r['seed'])
    k_n = int(round(cap_s / dt_s)) + 1
    times = {}
    for f in FRACTIONS:
        key = f'{f:g}'
        vals = [r['time_to_s'][key] for r in rows]
        reached = [v for v in vals if v is not None]
        times[key] = {
            'median_s': _median(vals),
            'reached': len(reached),
            'mean_reached_s': float(np.mean(reached)) if reached else None,
        }
    error = _padded(rows, 'error', k_n, True)
    e0 = np.array([r['e0'] for r in rows])
    mean, low, high = statistics.band(error)
    rmean, rlow, rhigh = statistics.band(error / e0[:, None])
    inv = [r['invariants'] for r in rows]
    switches = [np.mean(r['mode_switches']) for r in rows]
    return {
        'runs': len(rows),
        'seeds': [r['seed'] for r in rows],
        'reached_zero': sum(1 for r in rows if r['reached_zero']),
        'hit_cap': sum(1 for r in rows if not r['reached_zero']),
        'time_to': times,
        'distance': _distances(rows, r_o_m),
        'clamps': int(sum(r['clamps'] for r in rows)),
        'runs_with_clamps': sum(1 for r in rows if r['clamps']),
        'mode_switches_per_agent_mean': float(np.mean(switches)),
        'conflict_redraws': int(sum(r['conflict_redraws'] for r in rows)),
        'governed_fraction': float(np.mean([r['governed_fraction'] for r in rows])),
        'infeasible_steps': int(sum(r['infeasible_steps'] for r in rows)),
        'saturation': _sum_saturation(rows),
        'mean_u': float(np.mean([r['mean_u'] for r in rows])),
        'mean_v': float(np.mean([r['mean_v'] for r in rows])),
        'invariants': {
            'runs_held': {k: sum(1 for v in inv if v['held'][k]) for k in inv[0]['held']},
            'error_rise_max': max(v['error_rise_max'] for v in inv),
            'phi_min': min(v['phi_min'] for v in inv),
            'u_norm_max': max(v['u_norm_max'] for v in inv),
        },
        'curves': {
            'time_s': (np.arange(k_n) * dt_s).tolist(),
            'error_mean': mean.tolist(),
            'error_low': [_finite(v) for v in low],
            'error_high': [_finite(v) for v in high],
            'ratio_mean': rmean.tolist(),
            'ratio_low': [_finite(v) for v in rlow],
            'ratio_high': [_finite(v) for v in rhigh],
            'u_mean': active_band(_padded(rows, 'u_mean', k_n - 1, False)),
            'v_mean': active_band(_padded(rows, 'v_mean', k_n - 1, False)),
        },
    }


def paired_times(rows_a: list, rows_b: list, fraction: float = 0.01) -> dict | None:
    """Paired difference ``t_a - t_b`` of ``t(E <= fraction E0)`` over the seeds where both
    reached it (95 % interval, :func:`statistics.paired_difference`)."""
    key = f'{fraction:g}'
    b = {r['seed']: r['time_to_s'][key] for r in rows_b}
    pairs = [
        (r['time_to_s'][key], b[r['seed']])
        for r in rows_a
        if r['seed'] in b and r['time_to_s'][key] is not None and b[r['seed']] is not None
    ]
    if not pairs:
        return None
    d = statistics.paired_difference([p[0] for p in pairs], [p[1] for p in pairs])
    return {
        'mean_s': d.mean,
        'low_s': _finite(d.low),
        'high_s': _finite(d.high),
        'method': d.method,
        'n': d.n,
    }


def summarise(exp: VorExperiment, rows: list, cap_s: float, dt_s: float, r_o_m: float) -> dict:
    """Variant label -> :func:`summarise_variant`, plus ``'paired'``: 5 - 3 agents and the
    ablation - full law in t(E <= 1 %), by seed."""
    out = {}
    by: dict = {}
    for r in rows:
        by.setdefault(r['variant'], []).append(r)
    for group in exp.all_groups():
        for n in exp.teams:
            label = label_of(group, n)
            if label in by:
                out[label] = summarise_variant(by[label], cap_s, dt_s, r_o_m)
                out[label]['group'] = group
                out[label]['n_agents'] = n
    paired = {}
    for group in exp.groups:
        a, b = label_of(group, exp.teams[-1]), label_of(group, exp.teams[0])
        if a in by and b in by:
            paired[f'{a} - {b}'] = paired_times(by[a], by[b])
    for n in exp.teams:
        a, b = label_of(exp.ablation, n), label_of(exp.main, n)
        if a in by and b in by:
            paired[f'{a} - {b}'] = paired_times(by[a], by[b])
    return {'variants': out, 'paired_t1': paired}


def sensitivity(exp: VorExperiment, rows: list, cap_s, dt_s, r_o_m, seeds) -> dict:
    """The mass-scale rows: each sensitivity group and the full law (mass_scale 10) on the
    same seeds, per team."""
    out = {}
    seeds = set(seeds)
    for n in exp.teams:
        for group in [*exp.sensitivity, exp.main]:
            rs = [
                r
                for r in rows
                if r['group'] == group and r['n_agents'] == n and r['seed'] in seeds
            ]
            if not rs:
                continue
            scale = rs[0]['mass_scale']
            s = summarise_variant(rs, cap_s, dt_s, r_o_m)
            s['mass_scale'] = scale
            s['n_agents'] = n
            s['group'] = group
            s['reference'] = dict(
                zip(REFERENCE_FIELDS, REFERENCE.get((exp.scenario, n, scale), ()))
            )
            out[f'mass_scale {scale:g}, {n} agents'] = s
    return dict(sorted(out.items(), key=lambda kv: (kv[1]['n_agents'], kv[1]['mass_scale'])))


# ---- acceptance ----------------------------------------------------------------------------


def _faster(e5, e3, t, after_s: float) -> tuple[bool, dict]:
    """5 agents' mean E strictly below 3 agents' at every t > after_s where the 3-agent mean
    is still > 0 (where both are 0 the search is over: nothing to be below)."""
    e5, e3, t = (np.asarray(a, dtype=float) for a in (e5, e3, t))
    sel = (t > after_s + 1e-9) & (e3 > 0.0)
    bad = sel & ~(e5 < e3)
    worst = float(np.max((e5 - e3)[sel])) if sel.any() else None
    return not bool(bad.any()), {
        'times_checked': int(sel.sum()),
        'times_violated': int(bad.sum()),
        'first_violation_s': float(t[bad][0]) if bad.any() else None,
        'largest_e5_minus_e3': worst,
        'checked_until_s': float(t[sel][-1]) if sel.any() else None,
    }


def acceptance(exp: VorExperiment, summary: Mapping, extra: Sequence = ()) -> list:
    """The bars of spec 3.7, each ``{check, variant, met, value}``.

    ``summary`` is :func:`summarise`'s ``'variants'`` mapping (label -> variant summary); the
    keys read: ``curves.time_s``, ``curves.error_mean``, ``runs``, ``reached_zero``,
    ``saturation.fraction``, ``saturation.outside_switch_fraction``,
    ``distance.all.runs_at_or_below_2ro``, ``distance.starts_outside_band.runs`` and
    ``.runs_at_or_below_2ro``, ``time_to['0.01'].median_s``, ``invariants.runs_held``.
    ``extra``: more variant summaries (the mass-scale runs) whose runs count in the invariant
    checks only.
    """
    checks = []
    lo, hi = exp.teams[0], exp.teams[-1]
    bar_groups = [exp.main] + ([exp.spaced] if exp.spaced else []) + list(exp.governed)
    for group in bar_groups:
        a, b = summary.get(label_of(group, hi)), summary.get(label_of(group, lo))
        if a is None or b is None:
            continue
        ok, info = _faster(
            a['curves']['error_mean'], b['curves']['error_mean'], a['curves']['time_s'],
            FASTER_AFTER_S,
        )  # fmt: skip
        checks.append(
            {
                'check': f'mean E(t), {hi} agents below {lo} agents at every t > '
                f'{FASTER_AFTER_S:g} s (while the {lo}-agent mean is > 0)',
                'variant': group,
                'met': ok,
                'value': info,
            }
        )
    for group in bar_groups:
        for n in exp.teams:
            s = summary.get(label_of(group, n))
            if s is None:
                continue
            share = s['reached_zero'] / s['runs']
            checks.append(
                {
                    'check': f'E reaches 0 within the cap in >= {ZERO_SHARE:.0%} of runs',
                    'variant': label_of(group, n),
                    'met': share >= ZERO_SHARE,
                    'value': f'{s["reached_zero"]} of {s["runs"]} ({share:.0%})',
                }
            )
    for group in bar_groups:
        for n in exp.teams:
            s = summary.get(label_of(group, n))
            if s is None:
                continue
            f = s['saturation']['fraction']
            checks.append(
                {
                    'check': f'saturated steps <= {SATURATED_SHARE:.0%} (spec 3.7: commands '
                    'scaled to u_max / all commands)',
                    'variant': label_of(group, n),
                    'met': f <= SATURATED_SHARE,
                    'value': f,
                }
            )
            g = s['saturation']['outside_switch_fraction']
            checks.append(
                {
                    'check': f'diagnostic, not the bar: time at |u| >= u_max outside the bursts '
                    f'a switch of law starts <= {SATURATED_SHARE:.0%}',
                    'variant': label_of(group, n),
                    'met': g <= SATURATED_SHARE,
                    'value': g,
                }
            )
    for group in bar_groups:
        for n in exp.teams:
            s = summary.get(label_of(group, n))
            if s is None:
                continue
            d = s['distance']
            if exp.scenario == 'uniform' or group in exp.governed:
                bad, runs, scope = d['all']['runs_at_or_below_2ro'], s['runs'], 'every run'
            else:
                o = d['starts_outside_band']
                bad, runs = o['runs_at_or_below_2ro'], o['runs']
                scope = 'runs whose starts are >= 2 r_gamma apart'
            checks.append(
                {
                    'check': f'no run with min distance <= 2 r_o ({scope})',
                    'variant': label_of(group, n),
                    'met': bad == 0 if runs else None,
                    'value': f'{bad} of {runs} runs' if runs else 'no such runs',
                }
            )
    for n in exp.teams:
        full = summary.get(label_of(exp.main, n))
        pm = summary.get(label_of(exp.ablation, n))
        if full is None or pm is None:
            continue
        a, b = pm['time_to']['0.01']['median_s'], full['time_to']['0.01']['median_s']
        rel = None if a is None or b is None or b == 0 else a / b - 1.0
        checks.append(
            {
                'check': f'point mass (k_u = 0) within {ABLATION_TOLERANCE:.0%} of the full '
                'law in median t(E <= 1 %)',
                'variant': f'{n} agents',
                'met': rel is not None and abs(rel) <= ABLATION_TOLERANCE,
                'value': {'point_mass_s': a, 'full_s': b, 'relative': rel},
            }
        )
    for key, text in (
        ('error_non_increasing', 'E non-increasing'),
        ('phi_non_negative', 'phi >= 0'),
        ('u_bounded', f'|u| <= u_max + {U_SLACK:g}'),
    ):
        every = [*summary.values(), *extra]
        held = sum(s['invariants']['runs_held'][key] for s in every)
        runs = sum(s['runs'] for s in every)
        checks.append(
            {
                'check': f'invariant in every run: {text}',
                'variant': 'all variants',
                'met': held == runs,
                'value': f'{held} of {runs} runs',
            }
        )
    return checks


# ---- figures -------------------------------------------------------------------------------

#: The thesis's figure styles (L2324: red dashed = 3 agents, blue solid = 5).
TEAM_STYLE = {3: ('tab:red', '--'), 5: ('tab:blue', '-')}


def _style(n: int):
    return TEAM_STYLE.get(n, ('k', '-'))


def _arr(values) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], dtype=float)


def plot_error(exp: VorExperiment, summary: Mapping, path: pathlib.Path) -> None:
    """Figs 6-3 / 6-9: mean E(t) with 95 % bands, 3 vs 5 agents, every group (the main one
    bold); linear (left) and E/E0 on a log scale (right)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 4.0), layout='constrained')
    FigureCanvasAgg(fig)
    ax_e, ax_r = fig.subplots(1, 2)
    widths = {exp.main: 1.6}
    alphas = {exp.main: 0.25}
    markers = {exp.main: None, exp.ablation: ':', exp.spaced: '-.'}
    for label, s in summary.items():
        if s['group'] not in exp.groups:
            continue
        colour, style = _style(s['n_agents'])
        style = markers.get(s['group']) or style
        t = np.asarray(s['curves']['time_s'])
        lw = widths.get(s['group'], 0.9)
        for ax, key in ((ax_e, 'error'), (ax_r, 'ratio')):
            ax.plot(t, s['curves'][f'{key}_mean'], color=colour, linestyle=style, linewidth=lw,
                    label=f'{label} (n={s["runs"]})')  # fmt: skip
            ax.fill_between(
                t,
                _arr(s['curves'][f'{key}_low']),
                _arr(s['curves'][f'{key}_high']),
                color=colour,
                alpha=alphas.get(s['group'], 0.1),
                linewidth=0,
            )
    ax_e.set_xlabel('time [s]')
    ax_e.set_ylabel('E(t) = sum_cells max(0, phi - phi*)')
    ax_e.set_title(f'{exp.figures["error"]}: mean error, 95 % t bands', fontsize=9)
    ax_r.set_yscale('log')
    ax_r.set_ylim(1e-4, 1.5)
    ax_r.set_xlabel('time [s]')
    ax_r.set_ylabel('E(t) / E0')
    ax_r.set_title('the same, relative, log scale (E = 0 not drawn)', fontsize=9)
    for ax in (ax_e, ax_r):
        ax.grid(alpha=0.3)
    ax_e.legend(fontsize=7)
    fig.suptitle(exp.title, fontsize=9)
    fig.savefig(path, dpi=100)


def plot_control(exp: VorExperiment, summary: Mapping, path: pathlib.Path) -> None:
    """Figs 6-4 to 6-7 / 6-10 to 6-13: the agents' mean |u| and |v| over time (rows), per team
    (columns), full law; mean over the runs still running, 95 % t bands."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    main = [s for s in summary.values() if s['group'] == exp.main]
    if not main:
        return
    fig = Figure(figsize=(4.4 * len(main), 6.4), layout='constrained')
    FigureCanvasAgg(fig)
    axes = np.atleast_2d(fig.subplots(2, len(main), squeeze=False))
    for col, s in enumerate(main):
        colour, style = _style(s['n_agents'])
        for row, (key, name) in enumerate((('u_mean', '|u| [m/s^2]'), ('v_mean', '|v| [m/s]'))):
            ax = axes[row, col]
            band = s['curves'][key]
            times = s['curves']['time_s']
            t = np.asarray(times[: len(band['mean'])])  # command k is held over [k dt, ...)
            ax.plot(t, _arr(band['mean']), color=colour, linestyle=style, linewidth=1.0)
            ax.fill_between(t, _arr(band['low']), _arr(band['high']), color=colour, alpha=0.2,
                            linewidth=0)  # fmt: skip
            if key == 'u_mean':
                ax.axhline(0.5, color='0.4', linewidth=0.7, linestyle=':')
            ax.set_ylabel(f'mean over agents of {name}')
            ax.set_xlabel('time [s]')
            ax.grid(alpha=0.3)
            ax.set_title(f'{s["n_agents"]} agents, n = {s["runs"]} runs', fontsize=9)
    fig.suptitle(
        f'{exp.figures["control"]}: control input and speed (full law), mean over the runs '
        'still searching, 95 % bands',
        fontsize=9,
    )
    fig.savefig(path, dpi=100)


def _edge_cmap():
    from matplotlib.colors import ListedColormap

    return ListedColormap(['tab:green'])


def plot_snapshots(exp: VorExperiment, snapshots: Sequence, path: pathlib.Path) -> None:
    """Figs 6-2 / 6-8: the first run's paths over the uncertainty map (darker: more
    uncertain), the Voronoi cells, the sensing discs (r_gamma, dashed) and safety discs
    (r_o), per team (rows) at the snapshot times (columns)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    from coopsearch_agent.core.coverage.voronoi import GridSpec
    from coopsearch_agent.core.vorsearch import geometry

    snapshots = [s for s in snapshots if s and s['frames']]
    if not snapshots:
        return
    edge_cmap = _edge_cmap()
    ncol = max(len(s['frames']) for s in snapshots)
    fig = Figure(figsize=(2.7 * ncol, 2.9 * len(snapshots)), layout='constrained')
    FigureCanvasAgg(fig)
    axes = np.atleast_2d(fig.subplots(len(snapshots), ncol, squeeze=False))
    for row, snap in enumerate(snapshots):
        w, h = snap['extent_m']
        vmax = float(np.max(snap['phi0'])) or 1.0
        rows_, cols_ = snap['phi0'].shape
        grid = GridSpec(rows_, cols_, w / cols_)
        for col, fr in enumerate(snap['frames']):
            ax = axes[row, col]
            ax.imshow(fr['phi'], origin='lower', extent=(0, w, 0, h), cmap='Greys', vmin=0,
                      vmax=vmax)  # fmt: skip
            p = fr['positions']
            owner = geometry.owners(p[-1], grid).reshape(rows_, cols_)
            edge = np.zeros(owner.shape, dtype=bool)
            edge[:, 1:] |= owner[:, 1:] != owner[:, :-1]
            edge[1:, :] |= owner[1:, :] != owner[:-1, :]
            ax.imshow(np.ma.masked_where(~edge, edge), origin='lower', extent=(0, w, 0, h),
                      cmap=edge_cmap, vmin=0, vmax=1, interpolation='nearest')  # fmt: skip
            for i in range(p.shape[1]):
                colour = f'C{i}'
                ax.plot(p[:, i, 0], p[:, i, 1], color=colour, linewidth=0.8)
                ax.add_patch(Circle(p[-1, i], snap['r_gamma_m'], fill=False, color=colour,
                                    linestyle='--', linewidth=0.7))  # fmt: skip
                ax.add_patch(Circle(p[-1, i], snap['r_o_m'], fill=False, color=colour,
                                    linewidth=0.7))  # fmt: skip
            if len(snap['centres']):
                c = np.asarray(snap['centres'])
                ax.plot(c[:, 0], c[:, 1], 'x', color='tab:red', markersize=5)
            ended = '' if fr['run_t_s'] == fr['t_s'] else f' (ended {fr["run_t_s"]:g} s)'
            ax.set_title(
                f'{snap["n_agents"]} agents, t = {fr["t_s"]:g} s{ended}\nE/E0 = '
                f'{fr["error_fraction"]:.3f}',
                fontsize=8,
            )
            ax.set_xlim(0, w)
            ax.set_ylim(0, h)
            ax.set_aspect('equal')
            ax.tick_params(labelsize=6)
        for col in range(len(snap['frames']), ncol):
            axes[row, col].set_axis_off()
    fig.suptitle(
        f'{exp.figures["snapshots"]}: paths of the first run (seed {snapshots[0]["seed"]}) '
        'over phi (darker: more uncertain), Voronoi cells (green), r_gamma (dashed), r_o',
        fontsize=9,
    )
    fig.savefig(path, dpi=100)


def plot_sensitivity(exp: VorExperiment, sens: Mapping, path: pathlib.Path) -> None:
    """E(t)/E0 by mass scale (colours) and team (line styles)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if not sens:
        return
    fig = Figure(figsize=(6.5, 4.0), layout='constrained')
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    scales = sorted({s['mass_scale'] for s in sens.values()})
    for label, s in sens.items():
        colour = f'C{scales.index(s["mass_scale"])}'
        style = _style(s['n_agents'])[1]
        t = np.asarray(s['curves']['time_s'])
        ax.plot(t, s['curves']['ratio_mean'], color=colour, linestyle=style,
                label=f'{label} (n={s["runs"]})')  # fmt: skip
    ax.set_yscale('log')
    ax.set_ylim(1e-4, 1.5)
    ax.set_xlabel('time [s]')
    ax.set_ylabel('mean E(t) / E0')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(f'{exp.name}: mass-scale sensitivity (O6-1, E44)', fontsize=9)
    fig.savefig(path, dpi=100)


# ---- table ---------------------------------------------------------------------------------


def _s(v, spec='.1f', none='-'):
    return none if v is None else format(v, spec)


def _t(entry: Mapping, cap_s: float) -> str:
    med = entry['median_s']
    return f'> {cap_s:g}' if med is None else f'{med:.1f}'


def _row_cells(s: Mapping, cap_s: float) -> list:
    tt = s['time_to']
    d = s['distance']['all']
    sat = s['saturation']
    return [
        str(s['runs']),
        *(_t(tt[f'{f:g}'], cap_s) for f in FRACTIONS),
        f'{s["reached_zero"]}/{s["runs"]}',
        str(s['hit_cap']),
        _s(d['min_m'], '.2f'),
        _s(d['median_of_run_minima_m'], '.2f'),
        str(d['runs_at_or_below_2ro']),
        str(s['distance']['collision_scans']),
        f'{sat["fraction"]:.3f}',
        f'{sat["outside_switch_fraction"]:.3f}',
        f'{s["mean_u"]:.3f}',
        f'{s["mean_v"]:.3f}',
        str(s['clamps']),
        f'{s["mode_switches_per_agent_mean"]:.1f}',
        str(s['conflict_redraws']),
        f'{s["governed_fraction"]:.4f}',
        str(s['infeasible_steps']),
    ]


_HEAD = (
    '| variant | runs | median t(E<=50 %) [s] | t(10 %) | t(1 %) | t(E=0) | runs at 0 | hit cap '
    '| min dist [m] | median run min [m] | runs <= 2 r_o | collision scans | saturated | '
    'at bound outside switch bursts | mean abs u | mean abs v | clamps | switches / agent | '
    'redraws | governed | governor infeasible |'
)


def table(exp: VorExperiment, summary: Mapping, sens: Mapping, paired: Mapping, checks: list,
          cap_s: float, sensitivity_runs: int) -> str:  # fmt: skip
    """The markdown table of the experiment."""
    lines = [f'### {exp.title}', '', _HEAD, '|---' * 22 + '|']
    for label, s in summary.items():
        if s['group'] in exp.groups:
            lines.append(f'| {label} | ' + ' | '.join(_row_cells(s, cap_s)) + ' |')
    lines += [
        '',
        'Starts inside the repulsion band (some pair < 2 r_gamma = 2 m at t = 0) and outside:',
        '',
        '| variant | runs inside | of them <= 2 r_o | min dist inside [m] | runs outside | '
        'of them <= 2 r_o | min dist outside [m] |',
        '|---|---|---|---|---|---|---|',
    ]
    for label, s in summary.items():
        if s['group'] not in exp.groups:
            continue
        i, o = s['distance']['starts_inside_band'], s['distance']['starts_outside_band']
        lines.append(
            f'| {label} | {i["runs"]} | {i["runs_at_or_below_2ro"]} | {_s(i["min_m"], ".2f")} '
            f'| {o["runs"]} | {o["runs_at_or_below_2ro"]} | {_s(o["min_m"], ".2f")} |'
        )
    lines += [
        '',
        'Saturated commands by cause (steps at |u| >= u_max, pooled over runs and agents):',
        '',
        '| variant | commands | saturated | after a switch to (6-35) | after a switch back '
        'to (6-34) | teammate within 2 r_gamma | other | switches to (6-35) / back |',
        '|---|---|---|---|---|---|---|---|',
    ]
    for label, s in summary.items():
        if s['group'] not in exp.groups:
            continue
        t = s['saturation']
        lines.append(
            f'| {label} | {t["commands"]} | {t["saturated"]} ({t["fraction"]:.3f}) | '
            f'{t["after_switch_to_perturb"]} | {t["after_switch_to_nominal"]} | '
            f'{t["near_teammate"]} | {t["other"]} | {t["switches_to_perturb"]} / '
            f'{t["switches_to_nominal"]} |'
        )
    lines += ['', 'Paired differences of t(E <= 1 %) by seed (both reached; 95 % CI):', '']
    for k, d in paired.items():
        if d is None:
            lines.append(f'- {k}: no seed where both reached 1 %')
        else:
            ci = '' if d['low_s'] is None else f' [{d["low_s"]:+.1f}, {d["high_s"]:+.1f}]'
            lines.append(f'- {k}: {d["mean_s"]:+.1f} s{ci} ({d["method"]}, n = {d["n"]})')
    if sens:
        lines += [
            '',
            f'Mass-scale sensitivity (O6-1, E44): {sensitivity_runs} runs per row (seeds as '
            'the main runs\' first), beside spec 3.5\'s reference (5 seeds, cap 300 s):',
            '',
            '| row | runs | t(50 %) | t(10 %) | t(1 %) | t(0) | runs at 0 | min dist [m] | '
            'runs <= 2 r_o | saturated | mean abs u | mean abs v | spec 3.5: t50 / t10 / t1 / '
            't0, at 0 of 5, min dist, < 2 r_o, sat, abs u, abs v |',
            '|---' * 13 + '|',
        ]
        for label, s in sens.items():
            c = _row_cells(s, cap_s)
            ref = s['reference']
            if ref:
                r = [
                    ' / '.join(_s(ref[k], '.1f', '>300') for k in REFERENCE_FIELDS[:4]),
                    str(ref['runs_at_zero_of_5']),
                    f'{ref["min_distance_m"]:.2f}',
                    str(ref['runs_below_2ro']),
                    f'{ref["saturated_fraction"]:.2f}',
                    f'{ref["mean_u"]:.3f}',
                    f'{ref["mean_v"]:.3f}',
                ]
                ref_text = ', '.join(r)
            else:
                ref_text = '-'
            lines.append(
                f'| {label} | {c[0]} | {c[1]} | {c[2]} | {c[3]} | {c[4]} | {c[5]} | {c[7]} | '
                f'{c[9]} | {c[11]} | {c[13]} | {c[14]} | {ref_text} |'
            )
    every = [*summary.values(), *(s for s in sens.values() if s['group'] in exp.sensitivity)]
    inv = {}
    for s in every:
        for k, v in s['invariants']['runs_held'].items():
            inv[k] = inv.get(k, 0) + v
    runs = sum(s['runs'] for s in every)
    lines += [
        '',
        f'Invariants over all {runs} runs: '
        + ', '.join(f'{k} {v}/{runs}' for k, v in inv.items())
        + '; largest E rise '
        + f'{max(s["invariants"]["error_rise_max"] for s in every):.3g}, smallest phi '
        + f'{min(s["invariants"]["phi_min"] for s in every):.3g}, largest |u| '
        + f'{max(s["invariants"]["u_norm_max"] for s in every):.17g}.',
        '',
        'Acceptance (spec 3.7):',
        '',
    ]
    for c in checks:
        verdict = {True: 'met', False: 'NOT met', None: 'n/a'}[c['met']]
        lines.append(f'- {verdict} ({c["variant"]}): {c["check"]}: {c["value"]}')
    return '\n'.join(lines)


# ---- the experiment ------------------------------------------------------------------------


def _jsonable(row: dict) -> dict:
    drop = set(_CURVES) | {'csv', 'snapshot'}
    return {k: v for k, v in row.items() if k not in drop}


def _json_default(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f'not JSON-able: {type(x).__name__}')


def run_vorsearch_experiment(
    name: str,
    runs: int | None,
    jobs: int,
    out: pathlib.Path,
    seed: int = 0,
    *,
    sensitivity_runs: int | None = None,
    cap_s: float | None = None,
    teams: Sequence[int] | None = None,
    stream=sys.stderr,
) -> dict:
    """Run chapter 6 experiment ``name`` and write its outputs to ``out``.

    Parameters
    ----------
    runs : int or None
        Paired runs per variant of the main groups (None: 50); seeds ``seed`` ..
        ``seed + runs - 1``.
    jobs : int
        Worker processes.
    sensitivity_runs : int or None
        Runs of each mass-scale variant (None: 10, at most ``runs``; 0: none), on the first
        seeds.
    cap_s : float, optional
        Another cap [s] (short test runs); default the mission's 400 s.
    teams : sequence of int, optional
        Other team sizes (default 3 and 5).
    """
    from coopsearch_tools.experiments.run import slug

    exp = get(name)
    if teams is not None:
        exp = dataclasses.replace(exp, teams=tuple(int(n) for n in teams))
    runs = exp.runs if runs is None else int(runs)
    sens_runs = min(exp.sensitivity_runs, runs) if sensitivity_runs is None else sensitivity_runs
    if runs < 1 or jobs < 1 or sens_runs < 0:
        raise ValueError(
            f'runs and jobs must be >= 1 and sensitivity_runs >= 0, got {runs}, {jobs}, '
            f'{sens_runs}'
        )
    if sens_runs > runs:
        raise ValueError(f'sensitivity_runs must be <= runs = {runs}, got {sens_runs}')
    job_list = [
        (name, group, n, seed + r, group == exp.main and r == 0, cap_s)
        for group in exp.groups
        for n in exp.teams
        for r in range(runs)
    ] + [
        (name, group, n, seed + r, False, cap_s)
        for group in exp.sensitivity
        for n in exp.teams
        for r in range(sens_runs)
    ]
    out = pathlib.Path(out)
    (out / 'runs').mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    stream.write(
        f'experiment {name}: {len(exp.groups)} groups x {len(exp.teams)} teams x {runs} runs'
        f' + {len(exp.sensitivity)} mass scales x {len(exp.teams)} teams x {sens_runs} runs on '
        f'{jobs} job(s)\n'
    )
    rows = run_jobs(run_one, job_list, jobs, name, stream)
    for row in rows:
        (out / 'runs' / f'{slug(row["variant"])}_seed{row["seed"]}.csv').write_text(row.pop('csv'))
    base = read_mission_file(exp.mission_file)
    m = mission_for(exp, exp.main, exp.teams[0], seed, cap_s)
    cap, dt, r_o = m.vorsearch.cap_s, m.vorsearch.dt_s, m.vorsearch.r_o_m
    main_rows = [r for r in rows if r['group'] in exp.groups]
    summ = summarise(exp, main_rows, cap, dt, r_o)
    summary, paired = summ['variants'], summ['paired_t1']
    sens = sensitivity(exp, rows, cap, dt, r_o, range(seed, seed + sens_runs)) if sens_runs else {}
    checks = acceptance(exp, summary, [s for s in sens.values() if s['group'] in exp.sensitivity])
    snaps = [r['snapshot'] for r in rows if r['snapshot'] is not None]
    command = (
        f'coopsearch experiment {name} --runs {runs} --jobs {jobs} --seed {seed} '
        f'--sensitivity-runs {sens_runs} --out {out}'
    )

    def strip(s):  # the curves are in the figures and the CSVs, not the JSON's tables
        return {k: v for k, v in s.items() if k != 'curves'}

    result = {
        'experiment': name,
        'title': exp.title,
        'thesis_reports': exp.thesis,
        'scenario': exp.scenario,
        'runs_per_variant': runs,
        'sensitivity_runs_per_variant': sens_runs,
        'first_seed': seed,
        'teams': list(exp.teams),
        'cap_s': cap,
        'mission_file': f'missions/{exp.mission_file}',
        'base_mission': base,
        'groups': {k: dict(v) for k, v in exp.groups.items()},
        'sensitivity_groups': {k: dict(v) for k, v in exp.sensitivity.items()},
        'pairing': 'run r of every variant: seed first_seed + r; the world draws starts and '
        'Gaussian centres from [seed, stream] streams, so every variant of a seed has the same '
        "density and a 5-agent team's first three agents start where the 3-agent team does",
        'saturation_counting': 'fraction = commands scaled to u_max / all (step, agent) '
        'commands (spec 3.7, the verdict); outside_switch_fraction = steps at |u| >= u_max '
        'outside the saturated bursts that start at a switch of law (to (6-35) incl. conflict '
        'redraws, or back to (6-34)) / all commands (a diagnostic)',
        'curves_note': 'E(t) curves are padded with their last value after a run stops (E = 0); '
        '|u| and |v| curves average the runs still searching at t',
        'reference_spec_3_5': {
            f'{sc}, {n} agents, mass_scale {ms:g}': dict(zip(REFERENCE_FIELDS, v))
            for (sc, n, ms), v in REFERENCE.items()
            if sc == exp.scenario
        },
        'summary': {k: strip(v) for k, v in summary.items()},
        'curves': {k: v['curves'] for k, v in summary.items()},
        'paired_t1': paired,
        'sensitivity': {k: strip(v) for k, v in sens.items()},
        'acceptance': checks,
        'snapshot_replay_matches': [s['replay_matches'] for s in snaps],
        'runs': [_jsonable(r) for r in rows],
        'run_wall_time_s_mean': float(np.mean([r['wall_time_s'] for r in rows])),
        'wall_time_s': time.monotonic() - t0,
        'jobs': jobs,
        'command': command,
    }
    (out / 'results.json').write_text(
        json.dumps(result, indent=1, allow_nan=False, default=_json_default) + '\n'
    )
    stem = slug(name)
    plot_error(exp, summary, out / f'{stem}.png')
    plot_control(exp, summary, out / f'{stem}_control.png')
    plot_snapshots(exp, sorted(snaps, key=lambda s: s['n_agents']), out / f'{stem}_snapshots.png')
    plot_sensitivity(exp, sens, out / f'{stem}_sensitivity.png')
    text = table(exp, summary, sens, paired, checks, cap, sens_runs)
    text += f'\n\nCommand: `{command}`\n'
    (out / 'table.md').write_text(text)
    stream.write(text)
    return result
