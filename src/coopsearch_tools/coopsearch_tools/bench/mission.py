"""``coopsearch bench mission``: how fast a whole mission steps as the team grows.

For each team size the same mission runs twice in the same benchmark: distributed
(``coopsearch launch``: the sim, one process per agent and the recorder, over DDS in lockstep)
and in-process (``coopsearch run``: the same cores, no DDS), which is the reference.  The
distributed rate is the stepping itself (the recorder's stamps of the first and last mission
status); "whole launch" adds start-up, discovery, shutdown and rebuilding the results from the
bag.  The in-process time is the median of ``--repeats`` runs
(:func:`coopsearch_tools.bench.timing.median_time`); a launch is timed once (it takes seconds
and its rate comes from the bag).  Prints a table and writes JSON.  The two runs also have to
agree step for step, which the benchmark checks (exit 1 if not).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import sys
import tempfile
import time

import yaml

from coopsearch_tools.argtypes import non_negative_int, positive_int
from coopsearch_tools.bench.timing import median_time, write_results


def _mission(n_agents: int, steps: int, seed: int) -> dict:
    # a large terrain and an unreachable step limit: every run takes exactly `steps` steps
    width = 30 + 10 * n_agents
    return {
        'name': f'bench-{n_agents}',
        'seed': seed,
        'steps': steps,
        'grid': {'width': width, 'height': 40},
        'targets': {'count': 3, 'region_size': 8},
        'agents': {'count': n_agents, 'speed': 2.0},
        'belief': {'threshold': 0.999999},
        'planner': {'kind': 'dp', 'T': 4, 'cooperation': 'geometric'},
        'record': {'belief_every': 10},
    }


def run(args) -> dict:
    from coopsearch_agent import topics
    from coopsearch_agent.core.mission.schema import parse_mission
    from coopsearch_agent.core.mission.world import resolve
    from coopsearch_tools.launcher import launch
    from coopsearch_tools.outputs import steps_csv_text
    from coopsearch_tools.results import read_topic
    from coopsearch_tools.runner import run_mission

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.agents:
            path = pathlib.Path(tmp) / f'bench_{n}.yaml'
            path.write_text(yaml.safe_dump(_mission(n, args.steps, args.seed)))
            mission = resolve(parse_mission(_mission(n, args.steps, args.seed)))
            runs = []  # every timed run gives the same records (same seed): keep the last
            timing = median_time(
                lambda m: runs.append(run_mission(m)),
                [(mission,)],
                min_time_s=0.0,
                min_repeats=args.repeats,
                max_repeats=args.repeats,
            )
            result, t_run = runs[-1], timing.median_s
            out = pathlib.Path(tmp) / f'launch_{n}'
            t0 = time.perf_counter()
            with open(os.devnull, 'w') as sink:
                code = launch(path, out, stream=sink)
            t_launch = time.perf_counter() - t0
            if code != 0:
                raise RuntimeError(f'the distributed run with {n} agents failed (exit {code})')
            metrics = json.loads((out / 'metrics.json').read_text())
            agree = (out / 'steps.csv').read_text() == steps_csv_text(result.records, n)
            steps = result.records[-1].step
            # the stepping itself, from the recorder's receive stamps of the first and last status
            stamps = [t for t, _ in read_topic(out / 'bag', topics.STATUS)]
            stepping_s = (stamps[-1] - stamps[0]) * 1e-9
            rows.append(
                {
                    'agents': n,
                    'steps': steps,
                    'run_s': t_run,
                    'run_repeats': timing.repeats,
                    'launch_total_s': t_launch,
                    'launch_stepping_s': stepping_s,
                    'run_steps_per_s': steps / t_run,
                    'launch_steps_per_s': steps / stepping_s,
                    'bag_messages': sum(metrics['bag_message_counts'].values()),
                    'bag_message_counts': metrics['bag_message_counts'],
                    'agree': agree,
                }
            )
    return {
        'benchmark': 'mission',
        'machine': {
            'python': platform.python_version(),
            'cpus': os.cpu_count(),
            'platform': platform.platform(),
        },
        'steps': args.steps,
        'rows': rows,
    }


def format_table(results: dict) -> str:
    lines = [
        '| agents | steps | in-process [steps/s] | distributed [steps/s] | distributed / '
        'in-process | '
        'whole launch [s] | bag messages | same steps.csv |',
        '|---:|---:|---:|---:|---:|---:|---:|---|',
    ]
    for r in results['rows']:
        lines.append(
            f"| {r['agents']} | {r['steps']} | {r['run_steps_per_s']:.1f} | "
            f"{r['launch_steps_per_s']:.1f} | "
            f"{r['launch_steps_per_s'] / r['run_steps_per_s']:.2f} | {r['launch_total_s']:.1f} | "
            f"{r['bag_messages']} | {'yes' if r['agree'] else 'NO'} |"
        )
    return '\n'.join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        '--agents', type=positive_int, nargs='+', default=[2, 4, 8], help='team sizes'
    )
    parser.add_argument('--steps', type=positive_int, default=40, help='steps per mission')
    parser.add_argument(
        '--repeats',
        type=positive_int,
        default=3,
        help='in-process runs per team size; their median time is the reference (default 3)',
    )
    parser.add_argument('--seed', type=non_negative_int, default=0)
    parser.add_argument(
        '--json', type=pathlib.Path, default=None, help='write the results to this JSON file'
    )


def main(args) -> int:
    results = run(args)
    print(format_table(results))
    write_results(args.json, results, indent=2)
    if not all(r['agree'] for r in results['rows']):
        print(
            'coopsearch bench mission: distributed and in-process runs disagree', file=sys.stderr
        )
        return 1
    return 0
