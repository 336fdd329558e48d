"""``coopsearch experiment NAME [--runs N] [--jobs J] [--seed S] [--out DIR]``.

A thesis experiment (:mod:`coopsearch_tools.experiments`): every variant for seeds ``S`` ..
``S + N - 1``, then ``results.json``, one CSV per run, a plot and a table in ``DIR`` (default
``runs/NAME``).
"""

from __future__ import annotations

import argparse
import os
import pathlib

from coopsearch_tools.argtypes import non_negative_int, positive_int
from coopsearch_tools.experiments import ch4
from coopsearch_tools.experiments.registry import EXPERIMENTS

#: Every experiment: chapter 3's registry and chapter 4's (coverage runs of their own shape).
NAMES = sorted([*EXPERIMENTS, *(e.name for e in ch4.EXPERIMENTS)])

HELP = "reproduce one of the thesis's experiments"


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


def main(args) -> int:
    from coopsearch_tools.experiments.run import run_experiment

    out = args.out or pathlib.Path('runs') / args.name
    if args.name in EXPERIMENTS:
        run_experiment(args.name, args.runs, args.jobs, out, args.seed)
    else:
        ch4.run_coverage_experiment(args.name, args.runs, args.jobs, out, args.seed)
    return 0
