"""``coopsearch deviations``: the approximate chapter 2 rules against the exact posterior.

The arguments and the measurement are :mod:`coopsearch_tools.model_deviations`'s.
"""

from __future__ import annotations

import argparse

from coopsearch_tools import model_deviations

HELP = 'measure how far the approximate map rules are from the exact posterior'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    model_deviations.add_arguments(parser)


def main(args) -> int:
    model_deviations.run(args)
    return 0
