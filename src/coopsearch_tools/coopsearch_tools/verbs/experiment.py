"""``coopsearch experiment NAME [--runs N] [--jobs J] [--seed S] [--out DIR] [--grid WxH]
[--engine local|dask] [--scheduler ADDRESS]``.

A thesis experiment (:mod:`coopsearch_tools.experiments`): every variant for seeds ``S`` ..
``S + N - 1``, then ``results.json``, one CSV per run, a plot and a table in ``DIR`` (default
``runs/NAME``).  ``--grid`` changes the hex grid of the chapter 5 experiments (the 20 x 20
sensitivity run of O5-1).  ``--sensitivity-runs`` sets the runs of each mass-scale variant of
the chapter 6 experiments (default 10).

``--engine local`` (the default) runs the runs on ``--jobs`` worker processes of this machine;
``--engine dask --scheduler ADDRESS`` sends them to the workers of a running Dask distributed
cluster (:func:`coopsearch_tools.experiments.jobs.dask_engine`), which run as many at once as
they have threads.  The runs are seeded missions, so both engines write the same results; the
experiment records the cluster's thread count as its ``jobs``.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import re
import sys

from coopsearch_tools.argtypes import non_negative_int, positive_float, positive_int
from coopsearch_tools.experiments import ch4, ch5, ch6
from coopsearch_tools.experiments import jobs as jobs_module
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


#: The transports a Dask scheduler address may name (``tcp`` when it names none).
SCHEDULER_PROTOCOLS = ('tcp', 'tls', 'ws', 'wss', 'ucx')


def scheduler_address(text: str) -> str:
    """A Dask scheduler address, ``[PROTOCOL://]HOST:PORT`` (``tcp://10.0.0.5:8786``); only its
    form is checked here, whether a scheduler answers when the experiment starts."""
    m = re.fullmatch(r'(?:([a-z]+)://)?(\[[0-9A-Fa-f:.]+\]|[^\s:/\[\]]+):(\d{1,5})', text)
    protocol = m.group(1) if m else None
    if not m or (protocol or 'tcp') not in SCHEDULER_PROTOCOLS or not 1 <= int(m.group(3)) < 2**16:
        raise argparse.ArgumentTypeError(
            f'must be [PROTOCOL://]HOST:PORT with PROTOCOL one of {list(SCHEDULER_PROTOCOLS)} and '
            f'PORT in [1, 65535] (e.g. tcp://10.0.0.5:8786), got {text!r}'
        )
    return text if protocol else f'tcp://{text}'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('name', choices=NAMES, help='which experiment')
    parser.add_argument(
        '--runs', type=positive_int, default=None, help="runs per variant (default: the thesis's)"
    )
    parser.add_argument(
        '--jobs',
        type=positive_int,
        default=None,
        help=f'--engine local: worker processes (default {default_jobs()})',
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
    parser.add_argument(
        '--engine',
        choices=('local', 'dask'),
        default='local',
        help='where the runs run: local worker processes, or an existing Dask cluster',
    )
    parser.add_argument(
        '--scheduler',
        type=scheduler_address,
        default=None,
        help='--engine dask: the Dask scheduler, [PROTOCOL://]HOST:PORT (e.g. tcp://host:8786)',
    )
    parser.add_argument(
        '--connect-timeout',
        type=positive_float,
        default=None,
        help='--engine dask: seconds to wait for the scheduler, then for a first worker '
        f'(default {jobs_module.CONNECT_TIMEOUT_S:g})',
    )


def default_jobs() -> int:
    """Local worker processes when ``--jobs`` is not given: 2, or 1 on a one-core machine."""
    return max(1, min(2, os.cpu_count() or 1))


def _engine_problem(args) -> str | None:
    """Why the engine options do not fit together, naming the option, or None."""
    dask = args.engine == 'dask'
    if dask and args.scheduler is None:
        return '--scheduler: required with --engine dask'
    if not dask and args.scheduler is not None:
        return '--scheduler: only with --engine dask (--engine local runs on this machine)'
    if not dask and args.connect_timeout is not None:
        return '--connect-timeout: only with --engine dask'
    if dask and args.jobs is not None:
        return (
            '--jobs: only with --engine local (a Dask cluster runs as many runs at once as its '
            'workers have threads)'
        )
    return None


def main(args) -> int:
    grid = getattr(args, 'grid', None)
    if grid is not None and args.name not in CH5_NAMES:
        raise SystemExit(f'--grid: only for {sorted(CH5_NAMES)}, not {args.name}')
    sensitivity_runs = getattr(args, 'sensitivity_runs', None)
    if sensitivity_runs is not None and args.name not in CH6_NAMES:
        raise SystemExit(f'--sensitivity-runs: only for {sorted(CH6_NAMES)}, not {args.name}')
    problem = _engine_problem(args)
    if problem:
        print(f'coopsearch experiment: error: {problem}', file=sys.stderr)
        return 2
    if args.engine == 'local':
        _run(args, args.jobs or default_jobs(), grid, sensitivity_runs)
        return 0
    timeout_s = args.connect_timeout or jobs_module.CONNECT_TIMEOUT_S
    try:
        with jobs_module.dask_engine(args.scheduler, timeout_s) as client:
            _run(args, jobs_module.cluster_threads(client), grid, sensitivity_runs)
    except jobs_module.EngineError as exc:
        print(f'coopsearch experiment: error: --scheduler: {exc}', file=sys.stderr)
        return 2
    return 0


def _run(args, jobs: int, grid, sensitivity_runs) -> None:
    """The experiment of ``args.name`` on ``jobs`` (its chapter's entry point)."""
    from coopsearch_tools.experiments.run import run_experiment

    out = args.out or pathlib.Path('runs') / args.name
    if args.name in EXPERIMENTS:
        run_experiment(args.name, args.runs, jobs, out, args.seed)
    elif args.name in CH5_NAMES:
        ch5.run_hex_experiment(args.name, args.runs, jobs, out, args.seed, grid=grid)
    elif args.name in CH6_NAMES:
        ch6.run_vorsearch_experiment(
            args.name, args.runs, jobs, out, args.seed, sensitivity_runs=sensitivity_runs
        )
    else:
        ch4.run_coverage_experiment(args.name, args.runs, jobs, out, args.seed)
