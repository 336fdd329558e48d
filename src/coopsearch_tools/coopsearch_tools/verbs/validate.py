"""``coopsearch validate MISSION.yaml``: check a mission file and print it resolved.

Resolved: the regions and start poses drawn from the seed are written out, so the printed
mission runs the same as the file.
"""

from __future__ import annotations

import argparse

from coopsearch_tools.argtypes import existing_file

HELP = 'check a mission file and print it resolved'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('mission', type=existing_file)


def main(args) -> int:
    from coopsearch_agent.core.mission.world import resolve
    from coopsearch_agent.mission_io import dump_mission, load_mission

    print(dump_mission(resolve(load_mission(args.mission))), end='')
    return 0
