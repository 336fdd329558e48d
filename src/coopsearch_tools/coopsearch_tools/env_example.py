"""The thesis's planners as policies in the PettingZoo environment (:mod:`coopsearch_tools.env`).

``python -m coopsearch_tools.env_example MISSION.yaml [--cooperation MODE ...] [--policy
planner|random] [--seed S] [--value-weight W] [--out DIR]``

With ``--policy planner`` (the default) every agent's action is its own :class:`AgentCore`'s
decision (``infos[agent]['planner_action']``), so an episode is the mission `coopsearch run`
runs: the same line is printed (outcome, step, targets found truly and falsely, wall time), and
``--out DIR`` writes the same ``steps.csv`` and ``metrics.json`` (wall and decision times
aside; its ``summary.png`` differs in agent 1's map, which holds the last step's readings: the
environment's last observation fuses them).  ``--cooperation`` runs the episode once per
chapter 3 cooperation mode instead of the mission's (``--out DIR/<mode>`` each).  ``--policy
random`` (uniform turns from a generator seeded by ``--seed``) is the floor a learned policy
should clear.  Each agent's return is printed after the run's line.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np

from coopsearch_agent.core.search.cooperation import MODES
from coopsearch_tools import runner
from coopsearch_tools.argtypes import existing_file, non_negative_int
from coopsearch_tools.env import SearchEnv


def planner_policy(observations: dict, infos: dict) -> dict:
    """Each agent's own planner: the action its AgentCore decided this step."""
    return {a: infos[a]['planner_action'] for a in observations}


def random_policy(rng: np.random.Generator):
    """Uniform turns drawn from ``rng``, agents in name order."""

    def policy(observations: dict, infos: dict) -> dict:
        return {a: int(rng.integers(3)) for a in sorted(observations)}

    return policy


def run_episode(env: SearchEnv, policy, seed: int | None = None):
    """One episode of ``policy(observations, infos) -> actions`` from ``env.reset(seed=seed)``
    to its end: ``(RunResult, {agent: return})`` (the result as :func:`runner.write_run`
    writes it)."""
    t0 = time.perf_counter()
    observations, infos = env.reset(seed=seed)
    returns = dict.fromkeys(env.possible_agents, 0.0)
    while env.agents:
        observations, rewards, _, _, infos = env.step(policy(observations, infos))
        for a, r in rewards.items():
            returns[a] += r
    result = runner.mission_result(
        env.sim, env.cores, env.records, time.perf_counter() - t0, env.decision_times_s
    )
    return result, returns


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='python -m coopsearch_tools.env_example', description=__doc__.splitlines()[0]
    )
    parser.add_argument('mission', type=existing_file, help='a chapter 2-3 mission file')
    parser.add_argument(
        '--cooperation',
        nargs='+',
        choices=MODES,
        default=None,
        help="run once per cooperation mode (default: the mission's)",
    )
    parser.add_argument('--policy', choices=('planner', 'random'), default='planner')
    parser.add_argument(
        '--seed',
        type=non_negative_int,
        default=None,
        help="the episode's mission seed (default: the mission's); the random policy's too",
    )
    parser.add_argument(
        '--value-weight', type=float, default=1.0, help='weight of the swept value in the reward'
    )
    parser.add_argument('--out', type=pathlib.Path, default=None, help='write each run here')
    return parser


def main(argv=None) -> int:
    from coopsearch_agent.core.mission.schema import MissionError, replace
    from coopsearch_agent.mission_io import dump_mission, load_mission

    args = build_parser().parse_args(argv)
    try:
        mission = load_mission(args.mission)
        modes = args.cooperation or [mission.planner.cooperation]
        missions = [replace(mission, planner={'cooperation': mode}) for mode in modes]
        envs = [SearchEnv(m, value_weight=args.value_weight) for m in missions]
    except (MissionError, ValueError) as exc:
        print(f'env_example: {exc}', file=sys.stderr)
        return 2
    seed = mission.seed if args.seed is None else args.seed
    for mode, env in zip(modes, envs):
        if args.policy == 'planner':
            policy = planner_policy
        else:
            policy = random_policy(np.random.default_rng(seed))
        result, returns = run_episode(env, policy, seed)
        last = result.records[-1]
        where = ''
        if args.out is not None:
            out = args.out / mode if args.cooperation and len(modes) > 1 else args.out
            runner.write_run(result, out, dump_mission(result.mission))
            where = f'; results in {out}/'
        print(
            f'[{mode}, {args.policy}] run: {last.state.name} at step {last.step}: '
            f'{last.found_true}/{last.n_targets} targets found ({last.found_false} falsely), '
            f'wall time {result.wall_time_s:.2f} s{where}'
        )
        print('  return: ' + ', '.join(f'{a} {r:.3f}' for a, r in returns.items()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
