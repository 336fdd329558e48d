"""The ``coopsearch`` command: one verb per task.

coopsearch launch MISSION.yaml [--out DIR]   distributed run: sim + one process per agent, recorded
coopsearch run MISSION.yaml [--out DIR]      the same mission in one process (no DDS)
coopsearch replay BAG [--rate R]             republish a recorded bag with its timing
coopsearch validate MISSION.yaml             check a mission file and print it resolved
coopsearch experiment NAME [--runs N]        a thesis experiment (ch3-geometric, ch3-table31, ...)
coopsearch kernel MISSION --out K.npz        learn the probabilistic kernel offline
coopsearch figure 2-2 [--out PNG]            Figure 2-2 of the thesis
coopsearch bench belief|planner|mission      benchmarks (--json F)
"""

from __future__ import annotations

import argparse
import importlib
import pathlib
import sys

from coopsearch_agent.core.mission.schema import MissionError
from coopsearch_tools.argtypes import domain_id, existing_file, positive_int


def cmd_launch(args) -> int:
    from coopsearch_tools.launcher import launch

    return launch(args.mission, args.out, domain_id=args.domain_id, record=not args.no_record)


def cmd_run(args) -> int:
    from coopsearch_agent.core.mission.world import resolve
    from coopsearch_agent.mission_io import dump_mission, load_mission
    from coopsearch_tools.launcher import Progress
    from coopsearch_tools.runner import run_mission, write_run

    mission = resolve(load_mission(args.mission))
    result = run_mission(mission, progress=Progress(mission.steps))
    write_run(result, args.out, dump_mission(mission))
    last = result.records[-1]
    print(
        f'run: {last.state.name} at step {last.step}: {last.found_true}/{last.n_targets} targets '
        f'found '
        f'({last.found_false} falsely), wall time {result.wall_time_s:.2f} s; results in '
        f'{args.out}/'
    )
    return 0


def cmd_validate(args) -> int:
    from coopsearch_agent.core.mission.world import resolve
    from coopsearch_agent.mission_io import dump_mission, load_mission

    print(dump_mission(resolve(load_mission(args.mission))), end='')
    return 0


def cmd_replay(args) -> int:
    from coopsearch_tools.replay import run

    return run(args)


def cmd_kernel(args) -> int:
    """Learn the probabilistic method's transition kernel offline (thesis 3.4.2.2) and save it."""
    import numpy as np

    from coopsearch_agent.core.mission.world import resolve
    from coopsearch_agent.core.search.kernel import learn_transition_kernel, save_kernel
    from coopsearch_agent.core.search.motion import motion_model
    from coopsearch_agent.mission_io import load_mission

    mission = resolve(load_mission(args.mission))
    kernel = learn_transition_kernel(
        motion_model(mission), np.random.default_rng(args.seed), n_samples=args.samples
    )
    save_kernel(args.out, kernel)
    print(
        f'kernel: {args.samples} samples per heading, {kernel.n_headings} headings, radius '
        f'{kernel.radius} cells '
        f'-> {args.out} (use it with planner.kernel_file)'
    )
    return 0


def cmd_figure(args) -> int:
    from coopsearch_tools.figures import figure_2_2

    path = figure_2_2(args.out)
    print(f'figure: {path}')
    return 0


BENCHES = {
    'belief': 'coopsearch_tools.bench.belief',
    'planner': 'coopsearch_tools.bench.planner',
    'mission': 'coopsearch_tools.bench.mission',
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='coopsearch', description='cooperative multi-robot search and coverage'
    )
    sub = parser.add_subparsers(dest='verb', required=True)

    p = sub.add_parser('launch', help='run a mission as separate ROS 2 processes, recorded')
    p.add_argument('mission', type=existing_file)
    p.add_argument('--out', type=pathlib.Path, default=pathlib.Path('runs/latest'))
    p.add_argument(
        '--domain-id',
        type=domain_id,
        default=None,
        help='ROS_DOMAIN_ID (default: from env or pid)',
    )
    p.add_argument('--no-record', action='store_true', help='do not record a bag')
    p.set_defaults(func=cmd_launch)

    p = sub.add_parser('run', help='run a mission in one process with the same cores')
    p.add_argument('mission', type=existing_file)
    p.add_argument('--out', type=pathlib.Path, default=pathlib.Path('runs/latest-run'))
    p.set_defaults(func=cmd_run)

    p = sub.add_parser('validate', help='check a mission file and print it resolved')
    p.add_argument('mission', type=existing_file)
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser('replay', help='republish a recorded bag')
    from coopsearch_tools.replay import add_arguments

    add_arguments(p)
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser('experiment', help="reproduce one of the thesis's experiments")
    from coopsearch_tools import experiments

    experiments.add_arguments(p)
    p.set_defaults(func=experiments.main)

    p = sub.add_parser('kernel', help='learn the probabilistic transition kernel offline')
    p.add_argument(
        'mission', type=existing_file, help='mission whose kinematics the kernel is for'
    )
    p.add_argument('--out', type=pathlib.Path, required=True, help='.npz file to write')
    p.add_argument(
        '--samples', type=positive_int, default=2000, help='Monte Carlo samples per heading'
    )
    p.add_argument('--seed', type=int, default=0)
    p.set_defaults(func=cmd_kernel)

    p = sub.add_parser(
        'figure', help="draw a figure of the thesis (2-2: scenario 1 vs 6 after a miss and a hit)"
    )
    p.add_argument('name', choices=['2-2'])
    p.add_argument('--out', type=pathlib.Path, default=pathlib.Path('docs/img/figure_2_2.png'))
    p.set_defaults(func=cmd_figure)

    p = sub.add_parser('bench', help='benchmarks')
    bench = p.add_subparsers(dest='bench', required=True)
    for name, module in BENCHES.items():
        bp = bench.add_parser(name)
        try:
            mod = importlib.import_module(module)
        except ImportError:
            continue
        mod.add_arguments(bp)
        bp.set_defaults(func=mod.main)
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
