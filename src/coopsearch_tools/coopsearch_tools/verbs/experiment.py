"""``coopsearch experiment NAME [--runs N] [--jobs J] [--seed S] [--out DIR] [--grid WxH]``.

A thesis experiment (:mod:`coopsearch_tools.experiments`): every variant for seeds ``S`` ..
``S + N - 1``, then ``results.json``, one CSV per run, a plot and a table in ``DIR`` (default
``runs/NAME``).  ``--grid`` changes the hex grid of the chapter 5 experiments (the 20 x 20
sensitivity run of O5-1).  ``--sensitivity-runs`` sets the runs of each mass-scale variant of
the chapter 6 experiments (default 10).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import re

from coopsearch_tools.argtypes import non_negative_int, positive_int
from coopsearch_tools.experiments import ch4, ch5, ch6
from coopsearch_tools.experiments.registry import EXPERIMENTS

#: Every experiment: chapter 3's registry, chapter 4's and chapter 5's (runs of their own
#: shape).
NAMES = sorted(
    [*EXPERIMENTS, *(e.name for e in ch4.EXPERIMENTS), *(e.name for e in ch5.EXPERIMENTS)]
    + [e.name for e in ch6.EXPERIMENTS]
)
CH5_NAMES = frozenset(e.name for e in ch5.EXPERIMENTS)
CH6_NAMES = frozenset(e.name for e in ch6.EXPERIMENTS)

HELP = "reproduce one of the thesis's experiments"


def grid_size(text: str) -> tuple[int, int]:
    """``WxH`` (two positive integers, e.g. ``20x20``)."""
    m = re.fullmatch(r'\s*(\d+)\s*[xX]\s*(\d+)\s*', text)
    if not m or int(m.group(1)) < 1 or int(m.group(2)) < 1:
        raise argparse.ArgumentTypeError(f'must be WxH with positive integers, got {text!r}')
    return int(m.group(1)), int(m.group(2))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('name', choices=NAMES, help='which experiment')
    parser.add_argument(
        '--runs', type=positive_int, default=None, help="runs per variant (default: the thesis's)"
    )
    parser.add_argument(
        '--jobs',
        type=positive_int,
        default=max(1, min(2, os.cpu_count() or 1)),
        help='worker processes',
    )
    parser.add_argument('--seed', type=non_negative_int, default=0, help='seed of the first run')
    parser.add_argument(
        '--out', type=pathlib.Path, default=None, help='output folder (default runs/<name>)'
    )
    parser.add_argument(
        '--grid',
        type=grid_size,
        default=None,
        help='chapter 5 only: hex grid WxH instead of the mission file\'s (e.g. 20x20)',
    )
    parser.add_argument(
        '--sensitivity-runs',
        type=non_negative_int,
        default=None,
        help='chapter 6 only: runs of each mass-scale variant (default 10, at most --runs; '
        '0: none)',
    )


def main(args) -> int:
    from coopsearch_tools.experiments.run import run_experiment

    grid = getattr(args, 'grid', None)
    if grid is not None and args.name not in CH5_NAMES:
        raise SystemExit(f'--grid: only for {sorted(CH5_NAMES)}, not {args.name}')
    sensitivity_runs = getattr(args, 'sensitivity_runs', None)
    if sensitivity_runs is not None and args.name not in CH6_NAMES:
        raise SystemExit(f'--sensitivity-runs: only for {sorted(CH6_NAMES)}, not {args.name}')
    out = args.out or pathlib.Path('runs') / args.name
    if args.name in EXPERIMENTS:
        run_experiment(args.name, args.runs, args.jobs, out, args.seed)
    elif args.name in CH5_NAMES:
        ch5.run_hex_experiment(args.name, args.runs, args.jobs, out, args.seed, grid=grid)
    elif args.name in CH6_NAMES:
        ch6.run_vorsearch_experiment(
            args.name, args.runs, args.jobs, out, args.seed, sensitivity_runs=sensitivity_runs
        )
    else:
        ch4.run_coverage_experiment(args.name, args.runs, args.jobs, out, args.seed)
    return 0
