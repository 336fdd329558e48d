"""The ``coopsearch`` command: one verb per task, one module per verb.

coopsearch launch MISSION.yaml [--out DIR]   distributed run: sim + one process per agent, recorded
coopsearch run MISSION.yaml [--out DIR]      the same mission in one process (no DDS)
coopsearch replay BAG [--rate R]             republish a recorded bag with its timing
coopsearch render BAG --out F.gif [--fps N]  animate a recorded mission (GIF, or MP4)
coopsearch mission pause --domain-id N       pause, resume, abort or recall a launched mission
coopsearch validate MISSION.yaml             check a mission file and print it resolved
coopsearch experiment NAME [--runs N]        a thesis experiment (ch3-geometric, ch3-table31, ...)
coopsearch kernel MISSION --out K.npz        learn the probabilistic kernel offline
coopsearch figure 2-2 [--out PNG]            Figure 2-2 of the thesis
coopsearch bench belief|planner|mission      benchmarks (--json F)
coopsearch deviations [--cases ...]          approximate map rules vs the exact posterior

Each verb is a module of :mod:`coopsearch_tools.verbs` with ``HELP`` (its line in ``--help``),
``add_arguments(parser)`` (argparse ``type=`` validators, so bad input is refused before
anything runs) and ``main(args) -> int`` (the exit status).  Verb modules import the heavy
parts (rclpy, matplotlib, the cores) inside ``main``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from coopsearch_agent.core.mission.schema import MissionError

#: Verb -> module, in the order of ``coopsearch --help``.
VERBS = {
    'launch': 'coopsearch_tools.verbs.launch',
    'run': 'coopsearch_tools.verbs.run',
    'replay': 'coopsearch_tools.verbs.replay',
    'render': 'coopsearch_tools.verbs.render',
    'viewer': 'coopsearch_tools.verbs.viewer',
    'mission': 'coopsearch_tools.verbs.mission',
    'validate': 'coopsearch_tools.verbs.validate',
    'experiment': 'coopsearch_tools.verbs.experiment',
    'kernel': 'coopsearch_tools.verbs.kernel',
    'figure': 'coopsearch_tools.verbs.figure',
    'bench': 'coopsearch_tools.verbs.bench',
    'deviations': 'coopsearch_tools.verbs.deviations',
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='coopsearch', description='cooperative multi-robot search and coverage'
    )
    sub = parser.add_subparsers(dest='verb', required=True)
    for verb, module_name in VERBS.items():
        module = importlib.import_module(module_name)
        verb_parser = sub.add_parser(verb, help=module.HELP)
        module.add_arguments(verb_parser)
        verb_parser.set_defaults(func=module.main)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except MissionError as exc:
        print(f'coopsearch: invalid mission: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
