"""``coopsearch bench belief``: time of one observation's update, every scenario.

Measures, in one run on this machine, the median time of ``model.update(cells, outcomes)``
for the ten scenarios of thesis chapter 2 (:mod:`coopsearch_agent.core.belief`):

* against the grid size (``--sizes``, default 100 .. 2000 cells a side; ``--quick``: 50 .. 200)
  and the footprint (``--footprints``, k x k cells; single-cell scenarios use 1 x 1);
* the ``relative`` form (O(footprint)) and, for the known-number scenarios 6-10, the
  ``full`` form (every cell updated), against a plain ``reference``: the straightforward
  dense update of every cell of the grid written directly from the printed rule, timed in
  the same run (up to ``--ref-max-size``).

Every figure is the median of repeated timings (:func:`coopsearch_tools.bench.timing.median_time`,
at least ``MIN_REPS`` calls and ``MEASURE_S`` seconds) over seeded random readings (footprints
at random positions, random outcomes, gamma = 0.9, epsilon = 0.1, confusion diagonal 0.8 for
two target types).  The unknown-number models have one form,
listed as ``relative``.  Before timing, each model is checked against the reference on the
smallest grid (maximum absolute difference, reported in the JSON).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import sys

import numpy as np

from coopsearch_agent.core import sensors as S
from coopsearch_agent.core.belief import base as B
from coopsearch_agent.core.belief.factory import make_model
from coopsearch_agent.core.belief.priors import uniform_prior
from coopsearch_tools.argtypes import int_in, non_negative_int, positive_int
from coopsearch_tools.bench.timing import Timing, median_time

#: Goals on the project's 2-core machine at 1000 x 1000 with a 2 x 2 footprint.
GOAL_RELATIVE_US = 50.0
GOAL_FULL_MS = 5.0
#: Time spent measuring one configuration [s], and repetition bounds.
MEASURE_S = 0.25
MIN_REPS = 5
MAX_REPS = 2000
DEFAULT_SIZES = (100, 200, 500, 1000, 2000)
QUICK_SIZES = (50, 100, 200)
GAMMA, EPSILON, CORRECT = 0.9, 0.1, 0.8
N_TYPES = 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``coopsearch bench belief``."""
    parser.add_argument(
        '--json', type=pathlib.Path, default=None, help='write the results to this JSON file'
    )
    parser.add_argument('--quick', action='store_true', help=f'small grids only {QUICK_SIZES}')
    parser.add_argument(
        '--sizes',
        type=positive_int,
        nargs='+',
        default=None,
        help=f'grid sides to measure (default {DEFAULT_SIZES})',
    )
    parser.add_argument(
        '--footprints',
        type=positive_int,
        nargs='+',
        default=[2, 5],
        help='k for the k x k footprints of the multi-cell scenarios (default 2 5)',
    )
    parser.add_argument(
        '--scenarios',
        type=int_in(1, 10),
        nargs='+',
        default=list(range(1, 11)),
        help='scenarios to measure (default all)',
    )
    parser.add_argument(
        '--ref-max-size',
        type=positive_int,
        default=1000,
        help='largest grid side for the plain reference (default 1000)',
    )
    parser.add_argument('--seed', type=non_negative_int, default=0)


# -- setup ------------------------------------------------------------------------------


def _sensor(scenario):
    if scenario in B.CATEGORICAL:
        k = N_TYPES + 1
        conf = np.full((k, k), (1 - CORRECT) / (k - 1))
        np.fill_diagonal(conf, CORRECT)
        return S.CategoricalSensor(conf)
    return S.BernoulliSensor(GAMMA, EPSILON)


def _prior(scenario, side):
    shape = (side, side)
    if scenario in (1, 2, 3):
        return np.full(shape, 0.3)
    if scenario in (4, 5):
        return np.full((N_TYPES,) + shape, 0.3)
    if scenario in (6, 7, 8):
        return uniform_prior(shape, mass=0.8)
    return np.stack([uniform_prior(shape, mass=0.4)] * N_TYPES)


def _readings(scenario, side, k, n, rng):
    """``n`` random k x k footprints (distinct cells) with random outcomes."""
    out = []
    for _ in range(n):
        i0, j0 = rng.integers(0, side - k + 1, 2)
        ii, jj = np.meshgrid(np.arange(i0, i0 + k), np.arange(j0, j0 + k), indexing='ij')
        cells = (ii * side + jj).ravel().astype(np.int64)
        if scenario in B.WHOLE_FOOTPRINT:
            outcomes = int(rng.integers(2))
        else:
            n_classes = N_TYPES + 1 if scenario in B.CATEGORICAL else 2
            outcomes = rng.integers(0, n_classes, cells.size)
        out.append((cells, outcomes))
    return out


# -- the plain reference: dense, every cell, straight from the printed rules ------------------


class Reference:
    """Straightforward full-grid update of each scenario (probabilities in linear space)."""

    def __init__(self, scenario, prior, sensor):
        self.scenario = scenario
        self.sensor = sensor
        p = np.array(prior, dtype=np.float64)
        self.p = p.reshape(1 if p.ndim == 2 else p.shape[0], -1)
        if scenario in B.KNOWN_NUMBER:
            self.absent = 1.0 - self.p.sum(axis=1)
        self.n = self.p.shape[1]

    def probabilities(self):
        return self.p

    def update(self, cells, outcomes):
        s = self.scenario
        g, e = GAMMA, EPSILON
        if s in (1, 2):  # (2-1), (2-2) on every cell, likelihood 1 outside the footprint
            l1 = np.ones(self.n)
            l0 = np.ones(self.n)
            hit = np.asarray(outcomes) == 1
            l1[cells] = np.where(hit, g, 1 - g)
            l0[cells] = np.where(hit, e, 1 - e)
            p = self.p[0]
            self.p[0] = p * l1 / (p * l1 + (1 - p) * l0)
        elif s == 3:  # ERRATA 1 closed form on every cell
            p = self.p[0]
            inside = np.zeros(self.n, dtype=bool)
            inside[cells] = True
            miss = np.where(inside, (1 - g) * p + (1 - e) * (1 - p), 1.0)
            if outcomes == 0:
                l1 = np.where(inside, 1 - g, 1.0)
                l0 = np.where(inside, 1 - e, 1.0)
            else:
                x = np.prod(miss) / miss
                l1 = np.where(inside, 1 - (1 - g) * x, 1.0)
                l0 = np.where(inside, 1 - (1 - e) * x, 1.0)
            self.p[0] = p * l1 / (p * l1 + (1 - p) * l0)
        elif s in (4, 5):  # (2-12), (2-16)
            conf = self.sensor.confusion
            lik = np.ones((N_TYPES + 1, self.n))
            lik[:, cells] = conf[:, np.asarray(outcomes)]
            full = np.vstack([1 - self.p.sum(axis=0), self.p]) * lik
            self.p = full[1:] / full.sum(axis=0)
        elif s in (6, 7):  # (2-20), (2-24): one virtual sensor after the other
            for q, o in zip(cells, outcomes):
                l_in, l_out = (g, e) if o == 1 else (1 - g, 1 - e)
                lik = np.full(self.n, l_out)
                lik[q] = l_in
                self.p = self.p * lik
                self.absent = self.absent * l_out
                z = self.p.sum(axis=1) + self.absent
                self.p /= z[:, None]
                self.absent /= z
        elif s == 8:  # (2-27) with the OR likelihoods of ERRATA 1
            n = len(cells)
            if outcomes == 0:
                l_in = np.full(n, (1 - g) * (1 - e) ** (n - 1))
                l_out = (1 - e) ** n
            else:
                l_in = np.full(n, 1 - (1 - g) * (1 - e) ** (n - 1))
                l_out = 1 - (1 - e) ** n
            lik = np.full(self.n, l_out)
            lik[cells] = l_in
            self.p = self.p * lik
            self.absent = self.absent * l_out
            z = self.p.sum(axis=1) + self.absent
            self.p /= z[:, None]
            self.absent /= z
        else:  # (2-37), (2-41): dense factors, one virtual sensor after the other
            conf = self.sensor.confusion
            for q, o in zip(cells, outcomes):
                eta = conf[:, o]
                pq = self.p[:, q].copy()
                z = eta[0] * max(1 - pq.sum(), 0.0) + eta[1:] @ pq
                for j in range(self.p.shape[0]):
                    other = (z - eta[j + 1] * pq[j]) / ((1 - pq[j]) * z)
                    self.p[j] *= other
                    self.absent[j] *= other
                    self.p[j, q] = pq[j] * eta[j + 1] / z


# -- timing ----------------------------------------------------------------------------------


def _time_updates(target, reads) -> Timing:
    """Median time of ``target.update(cells, outcomes)`` over the readings, in order."""
    return median_time(
        target.update, reads, min_time_s=MEASURE_S, min_repeats=MIN_REPS, max_repeats=MAX_REPS
    )


def _check_against_reference(scenario, side, k, rng):
    sensor = _sensor(scenario)
    prior = _prior(scenario, side)
    kk = 1 if scenario in B.SINGLE_CELL else k
    reads = _readings(scenario, side, kk, 30, rng)
    worst = 0.0
    forms = ('relative', 'full') if scenario in B.KNOWN_NUMBER else ('relative',)
    for form in forms:
        model = make_model(scenario, (side, side), prior, sensor, form)
        ref = Reference(scenario, prior, sensor)
        for cells, outcomes in reads:
            model.update(cells, outcomes)
            ref.update(cells, outcomes)
        got = model.probabilities().reshape(ref.p.shape)
        worst = max(worst, float(np.abs(got - ref.p).max()))
    return worst


def run(args) -> dict:
    """Measure everything; returns the JSON-able results."""
    sizes = args.sizes or (QUICK_SIZES if args.quick else DEFAULT_SIZES)
    rng = np.random.default_rng(args.seed)
    rows = []
    checks = {}
    for scenario in args.scenarios:
        if not 1 <= scenario <= 10:
            raise ValueError(f'scenario must be in [1, 10], got {scenario}')
        checks[scenario] = _check_against_reference(
            scenario, min(sizes), max(args.footprints), rng
        )
        sensor = _sensor(scenario)
        ks = [1] if scenario in B.SINGLE_CELL else sorted(set(args.footprints))
        forms = ['relative', 'full'] if scenario in B.KNOWN_NUMBER else ['relative']
        for side in sizes:
            prior = _prior(scenario, side)
            for k in ks:
                if k > side:
                    continue
                reads = _readings(scenario, side, k, 256, rng)
                targets = [
                    (form, make_model(scenario, (side, side), prior, sensor, form))
                    for form in forms
                ]
                if side <= args.ref_max_size:
                    targets.append(('reference', Reference(scenario, prior, sensor)))
                for form, target in targets:
                    timing = _time_updates(target, reads)
                    rows.append(
                        {
                            'scenario': scenario,
                            'side': side,
                            'cells': side * side,
                            'footprint': k,
                            'form': form,
                            'median_us': timing.median_us,
                            'reps': timing.repeats,
                        }
                    )
                    print(
                        f'  scenario {scenario:2d}  {side:5d}^2  {k}x{k}  {form:9s}'
                        f' {timing.median_us:12.1f} us'
                        f'  ({timing.repeats} reps)',
                        file=sys.stderr,
                        flush=True,
                    )
                del targets
    return {
        'machine': {
            'python': platform.python_version(),
            'numpy': np.__version__,
            'cpus': os.cpu_count(),
            'platform': platform.platform(),
        },
        'settings': {
            'gamma': GAMMA,
            'epsilon': EPSILON,
            'confusion_diagonal': CORRECT,
            'n_types': N_TYPES,
            'measure_s': MEASURE_S,
            'sizes': list(sizes),
            'footprints': list(args.footprints),
        },
        'goals': {
            'relative_us_at_1000_2x2': GOAL_RELATIVE_US,
            'full_ms_at_1000_2x2': GOAL_FULL_MS,
        },
        'max_abs_diff_vs_reference': {str(s): v for s, v in checks.items()},
        'rows': rows,
    }


def format_table(results) -> str:
    """Median microseconds per update: one line per (scenario, footprint, form), one column
    per size."""
    rows = results['rows']
    sizes = sorted({r['side'] for r in rows})
    keys = sorted(
        {(r['scenario'], r['footprint'], r['form']) for r in rows},
        key=lambda t: (t[0], t[1], ['relative', 'full', 'reference'].index(t[2])),
    )
    cell = {(r['scenario'], r['footprint'], r['form'], r['side']): r['median_us'] for r in rows}
    head = f'{"scen":>4} {"fp":>4} {"form":<9}' + ''.join(f'{s:>9}^2' for s in sizes)
    lines = ['median time of one update [us]', head, '-' * len(head)]
    for s, k, form in keys:
        vals = ''.join(
            f'{cell[(s, k, form, z)]:11.1f}' if (s, k, form, z) in cell else f'{"-":>11}'
            for z in sizes
        )
        lines.append(f'{s:>4} {f"{k}x{k}":>4} {form:<9}{vals}')
    return '\n'.join(lines)


def goal_report(results) -> list[str]:
    """Lines checking the goals at 1000 x 1000 with a 2 x 2 footprint (1 x 1 where single-cell)."""
    out = []
    rows = results['rows']
    for s in sorted({r['scenario'] for r in rows}):
        k = 1 if s in B.SINGLE_CELL else 2
        by = {
            (r['form'], r['side']): r['median_us']
            for r in rows
            if r['scenario'] == s and r['footprint'] == k
        }
        rel = by.get(('relative', 1000))
        if rel is not None:
            out.append(
                f'scenario {s:2d} relative {rel:8.1f} us  (goal <= {GOAL_RELATIVE_US:g} us: '
                f'{"ok" if rel <= GOAL_RELATIVE_US else "MISSED"})'
            )
        full = by.get(('full', 1000))
        if full is not None:
            out.append(
                f'scenario {s:2d} full     {full / 1000:8.2f} ms  (goal <= {GOAL_FULL_MS:g} ms: '
                f'{"ok" if full / 1000 <= GOAL_FULL_MS else "MISSED"})'
            )
        sides = sorted(z for f, z in by if f == 'relative')
        if len(sides) >= 2:
            growth = by[('relative', sides[-1])] / by[('relative', sides[0])]
            out.append(f'scenario {s:2d} relative {sides[-1]}^2 / {sides[0]}^2 = {growth:.2f}x')
    return out


def main(args) -> int:
    """Entry point of ``coopsearch bench belief``; returns the exit status."""
    try:
        results = run(args)
    except ValueError as exc:
        print(f'coopsearch bench belief: {exc}', file=sys.stderr)
        return 2
    print(format_table(results))
    print()
    for line in goal_report(results):
        print(line)
    print(
        'max |model - reference| on the smallest grid:',
        ', '.join(f'{s}: {v:.1e}' for s, v in results['max_abs_diff_vs_reference'].items()),
    )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == '__main__':
    _parser = argparse.ArgumentParser(prog='coopsearch bench belief')
    add_arguments(_parser)
    sys.exit(main(_parser.parse_args()))
