"""CoverageControl's centralised Lloyd/CVT on a given world; runs INSIDE .venv-peers only.

The peer half of ``coopsearch bench coverage --peer coveragecontrol``.  It imports
``coverage_control`` (KumarRobotics CoverageControl, GPL-3.0), which the project never
imports: the benchmark starts this script with ``.venv-peers/bin/python`` as a subprocess and
talks to it in JSON.  Standard library, numpy and coverage_control only.

Usage::

    .venv-peers/bin/python scripts/peers/coveragecontrol_cvt.py [SPEC.json]   (or spec on stdin)

Input (one JSON object; positions in the ``map`` frame [m], x east, y north, origin at the
south-west corner):

    world_cells     int >= 8, the world is world_cells x world_cells cells
    resolution_m    1.0 (the only value CoverageControl 1.3.1 handles: its Voronoi clips the
                    cells to a box of pWorldMapSize METRES whatever pResolution is)
    starts          [[x, y], ...] robot starts [m], strictly inside the world
    iterations      int >= 1, Lloyd iterations
    seed            any JSON value, echoed (the runs themselves draw no random numbers)
    repeats         int >= 1 (default 1): the whole run is repeated, times are pooled
    algorithm       "centralized" (default) or "clairvoyant"
    density_npy     path of a (rows, cols) .npy raster, row r = y index, column c = x index
                    (the project's layout), cell (r, c) centred at ((c + .5) h, (r + .5) h)
    density         the same raster inline, a list of rows (small worlds)
    features        {"means": [[x, y]...], "sigmas": [...], "weights": [...],
                     "truncation_sigmas": 2.0}: circular Gaussian features, built by
                    CoverageControl itself (pixel integrals of weight * N(mean, sigma^2 I),
                    zero beyond truncation_sigmas * sigma, scaled so that the maximum is 1)

A raster (``density_npy`` or ``density``) is the world used; ``features`` alone makes
CoverageControl build it.  With both, the raster is used and the native one built from the
features is compared with it (``native_density``), which shows whether the raster is the world
CoverageControl itself would make.

What one iteration is, configured for a like-for-like Lloyd step (read from the library's
headers, ``algorithms/centralized_cvt.h`` and ``coverage_system.h``):

* ``CentralizedCVT.ComputeActions()`` computes the Voronoi partition of the current positions
  (CGAL Delaunay + arrangement, then each cell's pixels by their centres, OpenMP over the
  robots) on ``GetSystemExploredIDFMap()``: the density the robots' 64 x 64 sensors have SEEN
  so far, not the world.  Full knowledge: the explored map is set to the world map once, and
  the map updates after a step are switched off (``UpdateSystemMap`` etc. false), so it stays
  the world.  ``ClairvoyantCVT`` is the same code on ``GetWorldMap()``; both give the same
  positions bit for bit.
* The action is ``min(MaxRobotSpeed, dist / TimeStep)`` toward the centroid.  ``MaxRobotSpeed``
  is set to the world's diagonal per step, so every robot moves the whole way: one Lloyd step
  ``p <- C`` per iteration (the default 5 m/s would make it a capped step).
* ``CheckOscillations`` is switched off (it freezes a robot whose recent positions repeat).
* A robot whose cell has zero mass goes to the GEOMETRIC centroid of its cell polygon; the
  project's rule keeps it where it is.  ``zero_mass_robots`` counts them per iteration.
* ``StepActions()`` moves the robots (clamped 1e-4 m inside the world) and does the
  bookkeeping; both calls are timed, separately and together.
* The objective, after every iteration, is ``GetObjectiveValue()``: the sum over cells of
  ``phi_c ||q_c - p_i||^2`` over each robot's Voronoi cell, with no 1/2 and no cell area (it is
  2 H of (4-3) at 1 m cells on the same partition), computed untimed.

Output (one JSON object on stdout; everything the C++ library prints goes to stderr):
``iteration_s``, ``compute_s``, ``step_s`` (lists per repeat), ``objective_initial``,
``objective`` (after each iteration), ``positions`` (after each iteration), ``final_positions``,
``zero_mass_robots``, ``parameters_toml`` (what the library was given), versions, threads.
"""

from __future__ import annotations

import json
import math
import os
import pathlib
import sys
import tempfile
import time

# coverage_control's C++ code prints to the C-level stdout (config echo, CUDA probing): keep
# fd 1 for the JSON answer only and send everything else to stderr, before the import.
_ANSWER = os.fdopen(os.dup(1), 'w')
os.dup2(2, 1)

import numpy as np  # noqa: E402

ALGORITHMS = ('centralized', 'clairvoyant')
#: CoverageControl's kEps: a cell lighter than this gets its polygon's geometric centroid.
ZERO_MASS = 1e-10
#: Smallest world accepted (CoverageControl's local maps and CGAL box need some room).
MIN_WORLD_CELLS = 8


class SpecError(ValueError):
    """A bad world spec; the message names the key and its allowed range."""


def _int(spec, key, low, default=None):
    value = spec.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise SpecError(f'{key} must be an integer >= {low}, got {value!r}')
    return value


def _raster(spec, n):
    """The density raster in the project's (rows = y, cols = x) layout, or None."""
    if 'density_npy' in spec and 'density' in spec:
        raise SpecError('give one of density_npy and density, not both')
    if 'density_npy' in spec:
        arr = np.load(pathlib.Path(spec['density_npy']), allow_pickle=False)
    elif 'density' in spec:
        arr = np.asarray(spec['density'], dtype=float)
    else:
        return None
    if arr.shape != (n, n):
        raise SpecError(f'density must have shape ({n}, {n}) (world_cells), got {arr.shape}')
    arr = np.asarray(arr, dtype=np.float64)
    if not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
        raise SpecError('density must be finite and >= 0')
    return arr


def _features(spec):
    feats = spec.get('features')
    if feats is None:
        return None
    means = np.asarray(feats.get('means'), dtype=float)
    sigmas = np.asarray(feats.get('sigmas'), dtype=float)
    weights = np.asarray(feats.get('weights'), dtype=float)
    k = len(sigmas)
    if means.shape != (k, 2) or weights.shape != (k,) or k == 0:
        raise SpecError(
            'features: means must be (k, 2), sigmas and weights (k,) with k >= 1, got '
            f'{means.shape}, {sigmas.shape}, {weights.shape}'
        )
    if not (np.all(np.isfinite(means)) and np.all(sigmas > 0) and np.all(weights > 0)):
        raise SpecError('features: means finite, sigmas and weights > 0')
    trunc = float(feats.get('truncation_sigmas', 2.0))
    if not trunc > 0:
        raise SpecError(f'features.truncation_sigmas must be > 0, got {trunc!r}')
    return means, sigmas, weights, trunc


def read_spec(spec):
    """Validate the world spec; returns a dict of checked values."""
    if not isinstance(spec, dict):
        raise SpecError('the spec must be a JSON object')
    n = _int(spec, 'world_cells', MIN_WORLD_CELLS)
    res = float(spec.get('resolution_m', 1.0))
    if res != 1.0:
        raise SpecError(
            f'resolution_m must be 1.0 (CoverageControl 1.3.1 clips Voronoi cells to a box of '
            f'pWorldMapSize metres), got {res!r}'
        )
    starts = np.asarray(spec.get('starts'), dtype=float)
    if starts.ndim != 2 or starts.shape[1] != 2 or len(starts) < 1:
        raise SpecError(f'starts must be an (n, 2) list with n >= 1, got shape {starts.shape}')
    if not np.all((starts > 0.0) & (starts < n * res)):
        raise SpecError(f'starts must lie strictly inside (0, {n * res}) m on both axes')
    algorithm = spec.get('algorithm', 'centralized')
    if algorithm not in ALGORITHMS:
        raise SpecError(f'algorithm must be one of {ALGORITHMS}, got {algorithm!r}')
    raster = _raster(spec, n)
    feats = _features(spec)
    if raster is None and feats is None:
        raise SpecError('give the density: density_npy, density or features')
    return {
        'n': n,
        'res': res,
        'starts': starts,
        'iterations': _int(spec, 'iterations', 1),
        'repeats': _int(spec, 'repeats', 1, 1),
        'algorithm': algorithm,
        'raster': raster,
        'features': feats,
        'seed': spec.get('seed'),
    }


def toml_config(n, n_robots, truncation):
    """CoverageControl's parameters for a full-knowledge, one-step-per-iteration Lloyd run."""
    diagonal_m = math.sqrt(2.0) * n  # any move inside the world fits in one step
    return '\n'.join(
        [
            f'NumRobots = {n_robots}',
            '[Environment.Maps]',
            'Resolution = 1.0',
            f'WorldMapSize = {n}',
            f'RobotMapSize = {n}',
            f'LocalMapSize = {min(256, n)}',
            '[Environment.Maps.UpdateSettings]',
            'UpdateRobotMap = false',
            'UpdateSensorView = false',
            'UpdateExplorationMap = false',
            'UpdateSystemMap = false',
            '[Environment.IDF]',
            f'TruncationBND = {truncation!r}',
            'Norm = 1.0',
            '[RobotModel]',
            f'MaxRobotSpeed = {diagonal_m!r}',
            'TimeStep = 1.0',
            f'RobotInitDist = {float(n)!r}',
            '[Algorithm]',
            'CheckOscillations = false',
            '',
        ]
    )


def _native_map(cc, params, feats):
    """CoverageControl's own raster of the features, in ITS layout [x index, y index]."""
    means, sigmas, weights, _ = feats
    idf = cc.WorldIDF(params)
    for mean, sigma, weight in zip(means, sigmas, weights):
        idf.AddNormalDistribution(
            cc.BivariateNormalDistribution(mean.reshape(2, 1), float(sigma), float(weight))
        )
    idf.GenerateMap()
    return np.array(idf.GetWorldMap(), dtype=np.float32)


def _one_run(cc, ca, params, world_map, starts, iterations, algorithm):
    idf = cc.WorldIDF(params, world_map)
    env = cc.CoverageSystem(params, idf, cc.PointVector([p for p in starts]))
    if algorithm == 'centralized':
        explored = env.GetSystemExploredIDFMapMutable()  # a view of the library's matrix
        explored[...] = world_map
        ctrl = ca.CentralizedCVT(params, env)
    else:
        ctrl = ca.ClairvoyantCVT(params, env)
    known = np.array(env.GetSystemExploredIDFMap() if algorithm == 'centralized' else world_map)
    out = {
        'knowledge_max_abs_diff': float(np.max(np.abs(known - world_map))),
        'objective_initial': float(env.GetObjectiveValue()),
        'compute_s': [],
        'step_s': [],
        'objective': [],
        'positions': [],
        'zero_mass_robots': [],
    }
    for _ in range(iterations):
        # The cells this step uses: those of the current positions on the world map, which
        # GetObjectiveValue() just computed (the controller's own Voronoi is not exposed to
        # Python; with full knowledge its map is the world map).
        cells = env.GetVoronoiCells()
        out['zero_mass_robots'].append(int(sum(1 for c in cells if c.mass < ZERO_MASS)))
        t0 = time.perf_counter()
        ctrl.ComputeActions()
        t1 = time.perf_counter()
        failed = env.StepActions(ctrl.GetActions())
        t2 = time.perf_counter()
        if failed:
            raise RuntimeError('CoverageControl refused a step (StepActions returned 1)')
        out['compute_s'].append(t1 - t0)
        out['step_s'].append(t2 - t1)
        out['objective'].append(float(env.GetObjectiveValue()))
        out['positions'].append(np.array(env.GetRobotPositions()).tolist())
    return out


def run(spec):
    """Run the peer on a checked spec; returns the JSON-able answer."""
    import coverage_control as cc
    from coverage_control import algorithms as ca

    n, starts = spec['n'], spec['starts']
    truncation = spec['features'][3] if spec['features'] is not None else 2.0
    config = toml_config(n, len(starts), truncation)
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / 'params.toml'
        path.write_text(config)
        params = cc.Parameters(str(path))
    answer = {
        'peer': 'coverage_control',
        'version': cc.__version__,
        'algorithm': 'CentralizedCVT' if spec['algorithm'] == 'centralized' else 'ClairvoyantCVT',
        'seed': spec['seed'],
        'parameters_toml': config,
        'omp_thread_limit': os.environ.get('OMP_THREAD_LIMIT'),
        'cpus': os.cpu_count(),
    }
    native = _native_map(cc, params, spec['features']) if spec['features'] is not None else None
    if spec['raster'] is not None:
        # The project's (rows = y, cols = x) raster; CoverageControl indexes [x, y] and stores
        # float32 (its MapType), so the world is the float32 rounding of the raster.
        world_map = np.ascontiguousarray(spec['raster'].T, dtype=np.float32)
        if native is not None:
            diff = np.abs(native.astype(float) - world_map)
            answer['native_density'] = {
                'max_abs_diff': float(diff.max()),
                'cells_over_1e-4': int(np.count_nonzero(diff > 1e-4)),
                'max': float(native.max()),
            }
    else:
        world_map = native
    runs = [
        _one_run(cc, ca, params, world_map, starts, spec['iterations'], spec['algorithm'])
        for _ in range(spec['repeats'])
    ]
    first = runs[0]
    answer.update(
        {
            'world_cells': n,
            'n_robots': len(starts),
            'iterations': spec['iterations'],
            'repeats': spec['repeats'],
            'density_sum': float(world_map.astype(float).sum()),
            'knowledge_max_abs_diff': first['knowledge_max_abs_diff'],
            'compute_s': [r['compute_s'] for r in runs],
            'step_s': [r['step_s'] for r in runs],
            'iteration_s': [[c + s for c, s in zip(r['compute_s'], r['step_s'])] for r in runs],
            'objective_initial': first['objective_initial'],
            'objective': first['objective'],
            'zero_mass_robots': first['zero_mass_robots'],
            'positions': first['positions'],
            'final_positions': first['positions'][-1],
            'repeats_identical': all(r['positions'] == first['positions'] for r in runs),
        }
    )
    return answer


def main(argv) -> int:
    try:
        if len(argv) > 2:
            raise SpecError('usage: coveragecontrol_cvt.py [SPEC.json]  (or the spec on stdin)')
        text = pathlib.Path(argv[1]).read_text() if len(argv) == 2 else sys.stdin.read()
        spec = read_spec(json.loads(text))
    except (OSError, json.JSONDecodeError, SpecError) as exc:
        print(f'coveragecontrol_cvt: {exc}', file=sys.stderr)
        return 2
    answer = run(spec)
    _ANSWER.write(json.dumps(answer))
    _ANSWER.write('\n')
    _ANSWER.flush()
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
