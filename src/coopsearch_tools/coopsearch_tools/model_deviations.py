"""``coopsearch deviations``: how far the approximate chapter 2 rules are from the exact posterior.

Four of the ten scenario models (:mod:`coopsearch_agent.core.belief`) are exact only in special
cases (docs/models.md, "Exactness"); this command measures them against brute-force
enumeration of the joint hypotheses (:class:`coopsearch_tools.oracle.JointOracle`):

* scenario 3 (unknown number, one outcome per footprint): a detection makes the footprint's
  cells dependent, which an independent-cell map cannot store;
* scenario 8 (known number, one outcome per footprint) with several maps: a detection couples
  the targets whose regions the footprint meets (exact for the first reading only);
* scenarios 9 and 10 (known number of each of m types): the thesis's marginal rules, whose
  types share cells (ERRATA 4).

Each case runs ``trials`` independent trials on a 3 x 3 grid: random priors, the exact joint
prior built from them (at most one target per cell) and the model given that prior's
marginals, a true placement drawn from the joint, then ``readings`` readings emulated from it
by the simulator's sensor emulation (:mod:`coopsearch_sim.core.emulation`): a random cell for
the single-cell scenario 9, a random 2 x 2 block otherwise.  After every reading the model's
maps are compared with the oracle's marginals, every cell of every map: the table gives the
max, 95 % quantile and median of the absolute error and the number of comparisons.  Seeded:
case ``i`` draws from ``numpy.random.default_rng([seed, i])``, so a case's numbers do not depend
on which other cases run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import sys

import numpy as np

from coopsearch_agent.core import sensors as S
from coopsearch_agent.core.belief.factory import make_model
from coopsearch_sim.core import emulation
from coopsearch_tools.argtypes import non_negative_int, positive_int
from coopsearch_tools.oracle import JointOracle

#: Grid of every case: 3 x 3 keeps the joint enumeration small (2^9 placements for scenario 3).
SHAPE = (3, 3)


#: The documented settings (docs/models.md quotes these).
DEFAULT_TRIALS = 200


DEFAULT_READINGS = 5


@dataclasses.dataclass(frozen=True)
class Case:
    """One measured configuration.

    Attributes
    ----------
    name : str
        Stable identifier (``--cases``, JSON key).
    scenario : int
        3, 8, 9 or 10.
    description : str
        One line for the table.
    params : dict
        The case's settings, recorded in the JSON.
    """

    name: str
    scenario: int
    description: str
    params: dict


CASES = (
    Case(
        's3',
        3,
        'independent cells, priors U[0.05, 0.5], gamma 0.9, epsilon 0.1',
        {'prior_low': 0.05, 'prior_high': 0.5, 'gamma': 0.9, 'epsilon': 0.1},
    ),
    Case(
        's8-two-regions',
        8,
        'two targets, disjoint random regions covering the grid, gamma 0.9, epsilon 0.1',
        {'virtual': False, 'gamma': 0.9, 'epsilon': 0.1},
    ),
    Case(
        's8-virtual',
        8,
        'one target in a random region plus the virtual target, gamma 0.9, epsilon 0.1',
        {'virtual': True, 'gamma': 0.9, 'epsilon': 0.1},
    ),
    Case(
        's9-m1.0-c0.85',
        9,
        'prior mass 1.0 per type, diagonal 0.85',
        {'mass': 1.0, 'correct': 0.85},
    ),
    Case(
        's9-m0.6-c0.85',
        9,
        'prior mass 0.6 per type, diagonal 0.85',
        {'mass': 0.6, 'correct': 0.85},
    ),
    Case(
        's10-m1.0-c0.85',
        10,
        'prior mass 1.0 per type, diagonal 0.85',
        {'mass': 1.0, 'correct': 0.85},
    ),
    Case(
        's10-m0.6-c0.85',
        10,
        'prior mass 0.6 per type, diagonal 0.85',
        {'mass': 0.6, 'correct': 0.85},
    ),
    Case(
        's9-m1.0-c0.95',
        9,
        'prior mass 1.0 per type, diagonal 0.95',
        {'mass': 1.0, 'correct': 0.95},
    ),
    Case(
        's10-m1.0-c0.95',
        10,
        'prior mass 1.0 per type, diagonal 0.95',
        {'mass': 1.0, 'correct': 0.95},
    ),
)


CASE_NAMES = tuple(c.name for c in CASES)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``coopsearch deviations``."""
    parser.add_argument(
        '--trials',
        type=positive_int,
        default=DEFAULT_TRIALS,
        help=f'independent trials per case (default {DEFAULT_TRIALS})',
    )
    parser.add_argument(
        '--readings',
        type=positive_int,
        default=DEFAULT_READINGS,
        help=f'readings per trial (default {DEFAULT_READINGS})',
    )
    parser.add_argument('--seed', type=non_negative_int, default=0, help='base seed (default 0)')
    parser.add_argument(
        '--cases',
        nargs='+',
        choices=CASE_NAMES,
        default=list(CASE_NAMES),
        metavar='CASE',
        help=f'cases to measure, among {", ".join(CASE_NAMES)} (default: all)',
    )
    parser.add_argument(
        '--form',
        choices=('relative', 'full'),
        default='relative',
        help='storage form of the known-number models (default relative; both give the same '
        'numbers)',
    )
    parser.add_argument(
        '--json', type=pathlib.Path, default=None, help='write the results to this JSON file'
    )


# -- one trial's set-up ---------------------------------------------------------------------


def _block(rng, shape) -> np.ndarray:
    """Flat cells of a random 2 x 2 block."""
    h, w = shape
    i0, j0 = int(rng.integers(h - 1)), int(rng.integers(w - 1))
    return np.array([i0 * w + j0, i0 * w + j0 + 1, (i0 + 1) * w + j0, (i0 + 1) * w + j0 + 1])


def _two_regions(rng, n) -> np.ndarray:
    """Two disjoint non-empty random regions covering ``n`` cells: a map per region."""
    owner = rng.integers(0, 2, size=n)
    owner[rng.choice(n, size=2, replace=False)] = [0, 1]
    raw = (rng.random((2, n)) + 0.2) * (owner[None, :] == np.arange(2)[:, None])
    return raw / raw.sum(axis=1, keepdims=True)


def _setup(case: Case, rng, form: str):
    """(model, oracle, sensor, marginals(oracle), emulated truth) of one trial."""
    p = case.params
    n = SHAPE[0] * SHAPE[1]
    if case.scenario == 3:
        prior = rng.uniform(p['prior_low'], p['prior_high'], size=n)
        sensor = S.BernoulliSensor(p['gamma'], p['epsilon'])
        oracle = JointOracle.unknown(SHAPE, prior[None])
        model = make_model(3, SHAPE, prior.reshape(SHAPE), sensor)

        def marginals(o):
            return o.cell_marginals(1)

    else:
        if case.scenario == 8:
            sensor = S.BernoulliSensor(p['gamma'], p['epsilon'])
            if p['virtual']:
                region = _two_regions(rng, n)[:1]
                raw = np.vstack([region, np.full((1, n), 1.0 / n)])
            else:
                raw = _two_regions(rng, n)
            typed = False
        else:
            k = 3  # two types plus "no target"
            conf = np.full((k, k), (1 - p['correct']) / (k - 1))
            np.fill_diagonal(conf, p['correct'])
            sensor = S.CategoricalSensor(conf)
            raw = rng.random((2, n)) + 0.2
            raw = raw / raw.sum(axis=1, keepdims=True) * p['mass']
            typed = True
        oracle = JointOracle.known(SHAPE, raw, typed=typed)
        start, _ = oracle.map_marginals()
        model = make_model(case.scenario, SHAPE, start, sensor, form=form)

        def marginals(o):
            return o.map_marginals()[0]

    truth = np.asarray(oracle.labels[rng.choice(len(oracle.weights), p=oracle.weights)])
    return model, oracle, sensor, marginals, truth.reshape(SHAPE)


def measure(case: Case, rng, n_trials: int, n_readings: int, form: str = 'relative') -> dict:
    """Absolute errors of one case against the oracle.

    Returns
    -------
    dict
        ``max``, ``p95``, ``median`` of the absolute error over every cell, map, reading and
        trial, and ``n``, the number of comparisons.
    """
    single = case.scenario in (3, 8)
    errors = []
    for _ in range(n_trials):
        model, oracle, sensor, marginals, truth = _setup(case, rng, form)
        for _ in range(n_readings):
            if case.scenario == 9:
                cells = np.array([rng.integers(truth.size)])
            else:
                cells = _block(rng, SHAPE)
            if single:
                outcomes = emulation.emulate_footprint_outcome(sensor, truth, cells, rng)
            else:
                outcomes = emulation.emulate_cell_outcomes(sensor, truth, cells, rng)
            model.update(cells, outcomes)
            oracle.update(sensor, cells, outcomes, single=single)
            errors.append(np.abs(model.probabilities() - marginals(oracle)).ravel())
    err = np.concatenate(errors)
    return {
        'max': float(err.max()),
        'p95': float(np.quantile(err, 0.95)),
        'median': float(np.median(err)),
        'n': int(err.size),
    }


def format_table(results: dict) -> str:
    """The measured deviations, one line per case."""
    head = f'{"case":<16} {"scenario":>8} {"max":>9} {"p95":>9} {"median":>9} {"n":>7}  setting'
    lines = [
        f'absolute error against the exact joint posterior ({results["config"]["trials"]} '
        f'trials x {results["config"]["readings"]} readings, seed {results["config"]["seed"]})',
        head,
        '-' * len(head),
    ]
    for name, r in results['cases'].items():
        lines.append(
            f'{name:<16} {r["scenario"]:>8} {r["max"]:9.3g} {r["p95"]:9.3g} {r["median"]:9.3g} '
            f'{r["n"]:>7}  {r["description"]}'
        )
    return '\n'.join(lines)


def run(args) -> dict:
    """Measure the selected cases; print the table, write ``--json``; returns the results.

    The result records its configuration (``config``: trials, readings, seed, form, grid and
    each case's settings) next to the numbers (``cases``).
    """
    chosen = [c for c in CASES if c.name in set(args.cases)]
    results = {
        'config': {
            'trials': args.trials,
            'readings': args.readings,
            'seed': args.seed,
            'form': args.form,
            'shape': list(SHAPE),
            'cases': {c.name: {'scenario': c.scenario, **c.params} for c in chosen},
        },
        'cases': {},
    }
    for c in chosen:
        rng = np.random.default_rng([args.seed, CASE_NAMES.index(c.name)])
        got = measure(c, rng, args.trials, args.readings, args.form)
        results['cases'][c.name] = {'scenario': c.scenario, 'description': c.description, **got}
    print(format_table(results))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=1) + '\n')
    return results


if __name__ == '__main__':
    _parser = argparse.ArgumentParser(
        prog='coopsearch deviations', description=__doc__.split('\n', 1)[0]
    )
    add_arguments(_parser)
    run(_parser.parse_args())
    sys.exit(0)
