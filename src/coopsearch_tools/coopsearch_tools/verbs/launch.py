"""``coopsearch launch MISSION.yaml [--out DIR]``: the distributed run, recorded.

The sim, one process per agent and the recorder, over DDS (:mod:`coopsearch_tools.launcher`).
"""

from __future__ import annotations

import argparse
import pathlib
import sys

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
    parser.add_argument(
        '--param',
        action='append',
        default=[],
        metavar='NODE.PARAMETER=VALUE',
        help="a node's ROS parameter, e.g. agent_2.min_decision_s=0.5 (repeatable)",
    )


def main(args) -> int:
    from coopsearch_tools.launcher import launch, parse_node_params, process_specs

    try:
        params = parse_node_params(args.param)
        if params:  # a node the mission has not is refused before anything starts
            from coopsearch_agent.core.mission.world import resolve
            from coopsearch_agent.mission_io import load_mission

            process_specs(resolve(load_mission(args.mission)), args.mission, None, params)
    except ValueError as exc:
        print(f'coopsearch launch: {exc}', file=sys.stderr)
        return 2
    return launch(
        args.mission,
        args.out,
        domain_id=args.domain_id,
        record=not args.no_record,
        node_params=params,
    )
