"""``coopsearch bench belief|planner|mission|coverage [--json F]``: the benchmarks.

Each benchmark is a module of :mod:`coopsearch_tools.bench` with ``add_arguments(parser)`` and
``main(args) -> int`` (also runnable as ``python -m coopsearch_tools.bench.NAME``).
"""

from __future__ import annotations

import argparse
import importlib

HELP = 'benchmarks'

#: Benchmark name -> module.
BENCHES = {
    'belief': 'coopsearch_tools.bench.belief',
    'planner': 'coopsearch_tools.bench.planner',
    'mission': 'coopsearch_tools.bench.mission',
    'coverage': 'coopsearch_tools.bench.coverage',
    'hex': 'coopsearch_tools.bench.hex',
    'continuous': 'coopsearch_tools.bench.continuous',
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest='bench', required=True)
    for name, module_name in BENCHES.items():
        module = importlib.import_module(module_name)
        bench_parser = sub.add_parser(name, help=(module.__doc__ or '').split('\n')[0])
        module.add_arguments(bench_parser)
        bench_parser.set_defaults(bench_main=module.main)


def main(args) -> int:
    return args.bench_main(args)
