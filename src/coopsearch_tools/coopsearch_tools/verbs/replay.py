"""``coopsearch replay BAG [--rate R]``: republish a recorded bag with its timing.

The arguments and the work are :mod:`coopsearch_tools.replay`'s (also the ``replay`` script).
"""

from __future__ import annotations

import argparse

from coopsearch_tools import replay

HELP = 'republish a recorded bag'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    replay.add_arguments(parser)


def main(args) -> int:
    return replay.run(args)
