"""``coopsearch bench coverage [--peer coveragecontrol]``: Lloyd/CVT, ours beside the peer's.

Measures, in one run on this machine, centralised Lloyd/CVT with single integrators on
CoverageControl's default world (KumarRobotics CoverageControl, ``Parameters``: 1024 x 1024
cells of 1 m, 32 circular Gaussian features with means uniform in the world, sigma uniform in
[40, 50] m, weight uniform in [6, 10], each the pixel integral of ``weight * N(mean, sigma^2 I)``,
zero beyond ``pTruncationBND = 2`` sigma of the pixel centre, the sum scaled to a maximum of 1
and stored as float32), robots started uniformly in the world:

* **ours**: each iteration every robot goes to the centroid (4-5) of its discrete Voronoi cell
  (``p <- C``; a robot with an empty cell stays), with
  :func:`coopsearch_agent.core.coverage.voronoi.grid_partition` on the density built once
  (:class:`~coopsearch_agent.core.coverage.voronoi.GridDensity`; the density is fixed, as on
  the peer's side), and the same run again through the one-shot
  :func:`~coopsearch_agent.core.coverage.voronoi.partition` (which sets the density up on every
  call); the two must give the same positions bit for bit, else the command exits 1;
* **the peer** (``--peer coveragecontrol``): ``scripts/peers/coveragecontrol_cvt.py`` run by
  ``.venv-peers/bin/python`` (``make bench-peers`` builds that venv; CoverageControl is GPL and
  pulls torch, so it is never a dependency of the project) on the SAME raster (float32, as its
  maps are), the same starts and the same number of iterations: ``CentralizedCVT`` with full
  knowledge of the density, the speed cap lifted so that every iteration is one whole Lloyd
  step, the oscillation check off (that script's docstring says what each setting does).

Reported per robot count: the median time of one iteration over ``iterations x repeats``
iterations (:mod:`coopsearch_tools.bench.timing`'s rule; the peer's iteration is
``ComputeActions() + StepActions()``) and the minimum (the figure least disturbed by other
processes on a shared machine), the ratios ours / peer (< 1: ours is faster), and the
coverage cost H (4-3), ``1/2 sum_c phi_c A_c ||q_c - p_i||^2`` over the Voronoi cells,
evaluated with OUR cost function on BOTH trajectories (like for like), beside the peer's own
objective (``GetObjectiveValue()``, which is 2 H at 1 m cells: no 1/2).

Known difference, counted not hidden: a robot whose cell holds no density stays put in ours
(its centroid is defined as its position) but goes to its cell polygon's geometric centroid in
CoverageControl, which also counts a cell lighter than 1e-10 (its ``kEps``, in density units
of a maximum of 1 per cell) as empty.  With the default 2-sigma truncation about half the
default world has zero density, so cells can be empty.  ``zero_mass_robots`` counts them per
iteration on both sides (ours: mass exactly 0); such robots own nothing, so H is the same
while their positions differ.  ``--truncation inf`` with wide features (``--sigma-range``)
gives a world without them.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy.special import ndtr

from coopsearch_agent.core.coverage import density as D
from coopsearch_agent.core.coverage import voronoi as V
from coopsearch_tools.argtypes import non_negative_int, positive_float, positive_int
from coopsearch_tools.bench.timing import write_results

#: The repository root (this file is src/coopsearch_tools/coopsearch_tools/bench/coverage.py).
ROOT = pathlib.Path(__file__).resolve().parents[4]
PEER_PYTHON = ROOT / '.venv-peers' / 'bin' / 'python'
PEER_SCRIPT = ROOT / 'scripts' / 'peers' / 'coveragecontrol_cvt.py'
PEERS = ('coveragecontrol',)
#: A peer run that takes longer than this is stuck [s] (1024^2, 32 robots: about 10 s).
PEER_TIMEOUT_S = 1800.0

#: CoverageControl's default world (``Parameters``): pWorldMapSize, pNumGaussianFeatures,
#: pMinSigma/pMaxSigma [m] at 1024 cells (scaled with the world for smaller ones),
#: pMinPeak/pMaxPeak, pTruncationBND [sigma]; robots start in (kLargeEps, size - kLargeEps).
DEFAULT_SIZE = 1024
DEFAULT_FEATURES = 32
SIGMA_RANGE_AT_1024 = (40.0, 50.0)
WEIGHT_RANGE = (6.0, 10.0)
DEFAULT_TRUNCATION = 2.0
LARGE_EPS_M = 1e-4
CELL_M = 1.0  # the peer handles 1 m cells only (see coveragecontrol_cvt.py)
DEFAULT_ROBOTS = (10, 16, 32)
#: Largest |H_ours / H_peer - 1| at which the two ends count as "the same H".
SAME_H_RTOL = 1e-3


def positive_or_inf(text: str) -> float:
    """An argparse type: a float > 0, ``inf`` allowed (no truncation)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'must be > 0 or inf, got {text!r}') from None
    if math.isnan(value) or value <= 0:
        raise argparse.ArgumentTypeError(f'must be > 0 or inf, got {text}')
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``coopsearch bench coverage``."""
    parser.add_argument(
        '--json', type=pathlib.Path, default=None, help='write the results to this JSON file'
    )
    parser.add_argument(
        '--peer',
        choices=PEERS,
        default=None,
        help='also run the peer on the same world (needs `make bench-peers`)',
    )
    parser.add_argument(
        '--robots',
        type=positive_int,
        nargs='+',
        default=list(DEFAULT_ROBOTS),
        help=f'robot counts to measure (default {" ".join(map(str, DEFAULT_ROBOTS))})',
    )
    parser.add_argument(
        '--size',
        type=positive_int,
        default=DEFAULT_SIZE,
        help=f'world side [cells of {CELL_M:g} m] (default {DEFAULT_SIZE})',
    )
    parser.add_argument(
        '--features',
        type=positive_int,
        default=DEFAULT_FEATURES,
        help=f'Gaussian features of the density (default {DEFAULT_FEATURES})',
    )
    parser.add_argument(
        '--sigma-range',
        type=positive_float,
        nargs=2,
        default=None,
        metavar=('LO', 'HI'),
        help='feature sigmas uniform in [LO, HI] m (default 40 50, scaled by size / 1024)',
    )
    parser.add_argument(
        '--truncation',
        type=positive_or_inf,
        default=DEFAULT_TRUNCATION,
        help='features are zero beyond this many sigmas (default 2; inf: no truncation)',
    )
    parser.add_argument(
        '--iterations', type=positive_int, default=10, help='Lloyd iterations (default 10)'
    )
    parser.add_argument(
        '--repeats',
        type=positive_int,
        default=3,
        help='each run is repeated this often; the times are pooled (default 3)',
    )
    parser.add_argument('--seed', type=non_negative_int, default=0)
    parser.add_argument(
        '--peer-threads',
        type=positive_int,
        default=None,
        help="cap the peer's OpenMP threads (OMP_THREAD_LIMIT; default: the library's own)",
    )
    parser.add_argument(
        '--peer-python',
        type=pathlib.Path,
        default=PEER_PYTHON,
        help='the interpreter of the peer venv (default .venv-peers/bin/python)',
    )


# -- the world -------------------------------------------------------------------------------


def world(
    size: int, n_features: int, truncation: float, rng, sigma_range_m=None
) -> tuple[dict, np.ndarray]:
    """CoverageControl's default world: Gaussian features and their density raster.

    Parameters
    ----------
    size : int
        World side [cells of 1 m], >= 8.
    n_features : int
        Number of features, >= 1.
    truncation : float
        A feature is zero in every cell whose centre is farther than ``truncation * sigma``
        from its mean (``inf``: never).
    rng : numpy.random.Generator
    sigma_range_m : (2,) sequence, optional
        Sigmas are uniform in it [m], ``0 < lo <= hi``; default CoverageControl's [40, 50] m
        scaled by ``size / 1024`` (the same world shape at every size).

    Returns
    -------
    features : dict
        ``means`` (k, 2) [m], ``sigmas`` (k,) [m], ``weights`` (k,), ``truncation_sigmas``.
    phi : (size, size) ndarray
        The density at the cells, row ``r`` = y, column ``c`` = x (the project's layout), the
        float32 rounding (the peer's map type) of ``sum_k weight_k * int_cell N(mean_k,
        sigma_k^2 I)``, scaled to a maximum of 1; float64, read-only.
    """
    if size < 8:
        raise ValueError(f'size must be >= 8 cells, got {size}')
    if n_features < 1:
        raise ValueError(f'features must be >= 1, got {n_features}')
    if math.isnan(truncation) or truncation <= 0:
        raise ValueError(f'truncation must be > 0 or inf, got {truncation}')
    lo, hi = sigma_range(size, sigma_range_m)
    means = rng.uniform(LARGE_EPS_M, size * CELL_M - LARGE_EPS_M, (n_features, 2))
    sigmas = rng.uniform(lo, hi, n_features)
    weights = rng.uniform(*WEIGHT_RANGE, n_features)
    edges = np.arange(size + 1) * CELL_M
    centres = (np.arange(size) + 0.5) * CELL_M
    total = np.zeros((size, size))
    for (mx, my), sigma, weight in zip(means, sigmas, weights):
        # A circular Gaussian's cell integral is the product of two 1-D ones.
        px = np.diff(ndtr((edges - mx) / sigma))
        py = np.diff(ndtr((edges - my) / sigma))
        bump = weight * py[:, None] * px[None, :]
        if math.isfinite(truncation):
            d2 = (centres[:, None] - my) ** 2 + (centres[None, :] - mx) ** 2
            bump[d2 > (truncation * sigma) ** 2] = 0.0
        total += bump
    phi = (total / total.max()).astype(np.float32).astype(np.float64)
    phi.setflags(write=False)
    features = {
        'means': means.tolist(),
        'sigmas': sigmas.tolist(),
        'weights': weights.tolist(),
        'truncation_sigmas': truncation,
    }
    return features, phi


def sigma_range(size: int, sigma_range_m=None) -> tuple[float, float]:
    """The features' sigma range [m]: the one given, else the default scaled to ``size``."""
    if sigma_range_m is None:
        return tuple(s * size / DEFAULT_SIZE for s in SIGMA_RANGE_AT_1024)
    lo, hi = (float(v) for v in sigma_range_m)
    if not (math.isfinite(hi) and 0.0 < lo <= hi):
        raise ValueError(f'sigma_range_m must be finite with 0 < lo <= hi [m], got {lo}, {hi}')
    return lo, hi


def starts_for(size: int, n_robots: int, seed: int) -> np.ndarray:
    """(n_robots, 2) robot starts [m], uniform in the world, one stream per (seed, n_robots)."""
    rng = np.random.default_rng([seed, n_robots])
    return rng.uniform(LARGE_EPS_M, size * CELL_M - LARGE_EPS_M, (n_robots, 2))


# -- ours ------------------------------------------------------------------------------------


def _lloyd(step, starts: np.ndarray, iterations: int, repeats: int):
    """``repeats`` runs of ``iterations`` Lloyd steps ``p <- step(p)``, each step timed.

    The steps change state, so their number is fixed (no time budget as in
    :func:`coopsearch_tools.bench.timing.median_time`); the figure is the same rule's median.

    Returns the positions after each iteration of the first run, every step's duration [s]
    and whether every run gave the same positions.
    """
    runs, times = [], []
    for _ in range(repeats):
        p, run = starts, []
        for _ in range(iterations):
            t0 = time.perf_counter()
            p = step(p)
            times.append(time.perf_counter() - t0)
            run.append(p)
        runs.append(run)
    same = all(all(np.array_equal(a, b) for a, b in zip(run, runs[0])) for run in runs[1:])
    return runs[0], times, same


def _ms(times) -> tuple[float, float]:
    """(median, minimum) of durations [s], in ms.  The minimum is the least disturbed by the
    other processes of a shared machine; the median is the headline figure."""
    return 1e3 * float(np.median(times)), 1e3 * float(np.min(times))


def _costs(trajectory, dens: V.GridDensity):
    """H (4-3) and the number of robots with an empty cell, at each configuration."""
    h, empty = [], []
    for p in trajectory:
        part = V.grid_partition(p, dens)
        h.append(part.cost)
        empty.append(int(np.count_nonzero(part.mass == 0.0)))
    return h, empty


def run_ours(starts: np.ndarray, phi: np.ndarray, iterations: int, repeats: int) -> dict:
    """Our Lloyd run on the raster ``phi`` (1 m cells) from ``starts``."""
    size = phi.shape[0]
    grid = V.GridSpec(size, size, CELL_M)
    dens = V.GridDensity(grid, phi, CELL_M * CELL_M)
    centres = D.grid_centres_m((size, size), CELL_M)
    flat = phi.ravel()

    def step_grid(p):
        return np.array(V.grid_partition(p, dens).centroid)

    def step_partition(p):
        return np.array(V.partition(p, centres, flat, CELL_M * CELL_M).centroid)

    traj, times, same = _lloyd(step_grid, starts, iterations, repeats)
    traj_p, times_p, same_p = _lloyd(step_partition, starts, iterations, repeats)
    apis_agree = all(np.array_equal(a, b) for a, b in zip(traj, traj_p))
    h, empty = _costs([starts, *traj], dens)
    median_ms, min_ms = _ms(times)
    return {
        'ms_per_iteration': median_ms,
        'min_ms_per_iteration': min_ms,
        'iterations_timed': len(times),
        'iteration_s': [times[k : k + iterations] for k in range(0, len(times), iterations)],
        'partition_ms_per_iteration': _ms(times_p)[0],
        'repeats_identical': same and same_p,
        'apis_agree': apis_agree,
        'H_initial': h[0],
        'H': h[1:],
        'zero_mass_robots': empty[:-1],  # the cells each step used
        'positions': [p.tolist() for p in traj],
        'final_positions': traj[-1].tolist(),
    }


# -- the peer --------------------------------------------------------------------------------


class PeerMissing(RuntimeError):
    """The peer venv is not there: the message says how to make it."""


def run_peer(
    features: dict,
    phi: np.ndarray,
    starts: np.ndarray,
    iterations: int,
    repeats: int,
    seed: int,
    python: pathlib.Path,
    threads: int | None,
) -> dict:
    """CoverageControl's CentralizedCVT on the same world, in its own venv (a subprocess)."""
    if not pathlib.Path(python).is_file():
        raise PeerMissing(
            f'--peer coveragecontrol needs the benchmark venv ({python} is missing): run '
            '`make bench-peers` (scripts/peers/setup_peers.sh) first'
        )
    env = dict(os.environ)
    env.pop('PYTHONPATH', None)  # the peer venv must not see the project's packages
    if threads is not None:
        env['OMP_THREAD_LIMIT'] = env['OMP_NUM_THREADS'] = str(threads)
    with tempfile.TemporaryDirectory() as tmp:
        raster = pathlib.Path(tmp) / 'density.npy'
        np.save(raster, np.asarray(phi))
        spec = {
            'world_cells': phi.shape[0],
            'resolution_m': CELL_M,
            'starts': np.asarray(starts).tolist(),
            'iterations': iterations,
            'repeats': repeats,
            'seed': seed,
            'algorithm': 'centralized',
            'density_npy': str(raster),
            'features': features,
        }
        proc = subprocess.run(
            [str(python), str(PEER_SCRIPT)],
            input=json.dumps(spec),
            capture_output=True,
            text=True,
            env=env,
            timeout=PEER_TIMEOUT_S,
            check=False,
        )
    if proc.returncode != 0:
        tail = '\n'.join(proc.stderr.strip().splitlines()[-10:])
        raise RuntimeError(f'the peer exited with status {proc.returncode}:\n{tail}')
    out = json.loads(proc.stdout)
    times = [t for run in out['iteration_s'] for t in run]
    out['ms_per_iteration'], out['min_ms_per_iteration'] = _ms(times)
    out['compute_ms_per_iteration'] = _ms([t for run in out['compute_s'] for t in run])[0]
    out['iterations_timed'] = len(times)
    return out


# -- the comparison --------------------------------------------------------------------------


def _compare(ours: dict, peer: dict, dens: V.GridDensity) -> dict:
    peer_traj = [np.asarray(p, dtype=float) for p in peer['positions']]
    h_peer, empty_peer = _costs(peer_traj, dens)
    h_ours = ours['H'][-1]
    diffs = [
        float(np.max(np.linalg.norm(np.asarray(a) - b, axis=1)))
        for a, b in zip(ours['positions'], peer_traj)
    ]
    # The peer's objective is sum phi ||q - p||^2 (no 1/2, 1 m^2 cells): 2 H on its partition.
    two_h = 2.0 * h_peer[-1]
    return {
        'ratio_ms': ours['ms_per_iteration'] / peer['ms_per_iteration'],
        'ratio_min_ms': ours['min_ms_per_iteration'] / peer['min_ms_per_iteration'],
        'partition_ratio_ms': ours['partition_ms_per_iteration'] / peer['ms_per_iteration'],
        'H_ours_final': h_ours,
        'H_peer_final': h_peer[-1],
        'H_peer': h_peer,
        'H_ratio': h_ours / h_peer[-1] if h_peer[-1] > 0 else None,
        'same_H': abs(h_ours - h_peer[-1]) <= SAME_H_RTOL * abs(h_peer[-1]),
        'peer_objective_final': peer['objective'][-1],
        'peer_objective_over_2H': peer['objective'][-1] / two_h if two_h > 0 else None,
        'zero_mass_robots_after': empty_peer,
        'max_position_diff_m': diffs,
    }


def run(args) -> dict:
    """Measure every robot count; returns the JSON-able results."""
    for n in args.robots:
        if n < 1:
            raise ValueError(f'robots must be >= 1, got {n}')
    load_before = os.getloadavg()[0]  # a shared machine: say how busy it was
    features, phi = world(
        args.size,
        args.features,
        args.truncation,
        np.random.default_rng(args.seed),
        args.sigma_range,
    )
    dens = V.GridDensity(V.GridSpec(args.size, args.size, CELL_M), phi, CELL_M * CELL_M)
    cases = []
    for n in args.robots:
        starts = starts_for(args.size, n, args.seed)
        print(f'  coverage: {n} robots, ours ...', file=sys.stderr, flush=True)
        ours = run_ours(starts, phi, args.iterations, args.repeats)
        case = {'n_robots': n, 'starts': starts.tolist(), 'ours': ours, 'peer': None}
        if args.peer == 'coveragecontrol':
            print(f'  coverage: {n} robots, CoverageControl ...', file=sys.stderr, flush=True)
            peer = run_peer(
                features,
                phi,
                starts,
                args.iterations,
                args.repeats,
                args.seed,
                args.peer_python,
                args.peer_threads,
            )
            case['peer'] = peer
            case['comparison'] = _compare(ours, peer, dens)
        cases.append(case)
    return {
        'benchmark': 'coverage',
        'configuration': {
            'size_cells': args.size,
            'cell_m': CELL_M,
            'features': args.features,
            'sigma_range_m': list(sigma_range(args.size, args.sigma_range)),
            'weight_range': list(WEIGHT_RANGE),
            'truncation_sigmas': args.truncation,
            'robots': list(args.robots),
            'iterations': args.iterations,
            'repeats': args.repeats,
            'seed': args.seed,
            'peer': args.peer,
            'peer_threads': args.peer_threads,
        },
        'machine': {
            'python': platform.python_version(),
            'numpy': np.__version__,
            'cpus': os.cpu_count(),
            'platform': platform.platform(),
            'load_average_1min': [load_before, os.getloadavg()[0]],
        },
        'world': {
            'features': features,
            'density_sum': float(phi.sum()),
            'zero_density_fraction': float(np.mean(phi == 0.0)),
        },
        'cases': cases,
    }


def _fmt(value, spec='.2f'):
    return '-' if value is None else format(value, spec)


def format_table(results: dict) -> str:
    cfg = results['configuration']
    lines = [
        f"Lloyd/CVT, {cfg['size_cells']} x {cfg['size_cells']} cells of {cfg['cell_m']:g} m, "
        f"{cfg['features']} features, {cfg['iterations']} iterations x {cfg['repeats']} "
        f"repeats, seed {cfg['seed']} (ms per iteration, median; H (4-3) by our cost function)",
        'load average (1 min) before/after: '
        + ' / '.join(f'{v:.1f}' for v in results['machine']['load_average_1min']),
        '',
        '| robots | ours [ms] | peer [ms] | ours/peer | ours/peer (min) | '
        'ours, partition() [ms] | H ours | H peer | peer objective / 2H | '
        'steps from an empty cell ours/peer |',
        '|-------:|----------:|----------:|----------:|----------------:|'
        '-----------------------:|-------:|-------:|--------------------:|------:|',
    ]
    for case in results['cases']:
        ours, peer, cmp_ = case['ours'], case['peer'], case.get('comparison', {})
        empty_ours = sum(ours['zero_mass_robots'])
        empty_peer = '-' if peer is None else sum(peer['zero_mass_robots'])
        lines.append(
            f"| {case['n_robots']} | {ours['ms_per_iteration']:.2f} | "
            f"{_fmt(peer and peer['ms_per_iteration'])} | {_fmt(cmp_.get('ratio_ms'))} | "
            f"{_fmt(cmp_.get('ratio_min_ms'))} | {ours['partition_ms_per_iteration']:.2f} | "
            f"{ours['H'][-1]:.6g} | {_fmt(cmp_.get('H_peer_final'), '.6g')} | "
            f"{_fmt(cmp_.get('peer_objective_over_2H'), '.6f')} | {empty_ours}/{empty_peer} |"
        )
    return '\n'.join(lines)


def main(args) -> int:
    """Entry point of ``coopsearch bench coverage``; returns the exit status."""
    try:
        results = run(args)
    except (ValueError, PeerMissing) as exc:
        print(f'coopsearch bench coverage: {exc}', file=sys.stderr)
        return 2
    except (RuntimeError, subprocess.TimeoutExpired) as exc:
        print(f'coopsearch bench coverage: {exc}', file=sys.stderr)
        return 1
    print(format_table(results))
    write_results(args.json, results, indent=1)
    if not all(c['ours']['apis_agree'] for c in results['cases']):
        print(
            'coopsearch bench coverage: grid_partition and partition gave different positions',
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == '__main__':
    _parser = argparse.ArgumentParser(prog='coopsearch bench coverage')
    add_arguments(_parser)
    sys.exit(main(_parser.parse_args()))
