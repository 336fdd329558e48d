"""``coopsearch kernel MISSION --out K.npz``: learn the probabilistic transition kernel offline.

Thesis 3.4.2.2: Monte Carlo samples of the mission's kinematics per heading; the file is read
back through ``planner.kernel_file``.
"""

from __future__ import annotations

import argparse
import pathlib

from coopsearch_tools.argtypes import existing_file, non_negative_int, positive_int

HELP = 'learn the probabilistic transition kernel offline'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        'mission', type=existing_file, help='mission whose kinematics the kernel is for'
    )
    parser.add_argument('--out', type=pathlib.Path, required=True, help='.npz file to write')
    parser.add_argument(
        '--samples', type=positive_int, default=2000, help='Monte Carlo samples per heading'
    )
    parser.add_argument('--seed', type=non_negative_int, default=0)


def main(args) -> int:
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
        f'{kernel.radius} cells -> {args.out} (use it with planner.kernel_file)'
    )
    return 0
