"""``coopsearch launch MISSION.yaml [--out DIR]``: the distributed run, recorded.

The sim, one process per agent and the recorder, over DDS (:mod:`coopsearch_tools.launcher`).
"""

from __future__ import annotations

import argparse
import pathlib

from coopsearch_tools.argtypes import domain_id, existing_file

HELP = 'run a mission as separate ROS 2 processes, recorded'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('mission', type=existing_file)
    parser.add_argument('--out', type=pathlib.Path, default=pathlib.Path('runs/latest'))
    parser.add_argument(
        '--domain-id',
        type=domain_id,
        default=None,
        help='ROS_DOMAIN_ID (default: from env or pid)',
    )
    parser.add_argument('--no-record', action='store_true', help='do not record a bag')


def main(args) -> int:
    from coopsearch_tools.launcher import launch

    return launch(args.mission, args.out, domain_id=args.domain_id, record=not args.no_record)
