"""``coopsearch run MISSION.yaml [--out DIR]``: the same mission in one process, no DDS.

The cores the nodes use, called in the nodes' order (:mod:`coopsearch_tools.runner`), so a
lockstep launch of the same seed writes the same ``steps.csv``.
"""

from __future__ import annotations

import argparse
import pathlib

from coopsearch_tools.argtypes import existing_file

HELP = 'run a mission in one process with the same cores'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('mission', type=existing_file)
    parser.add_argument('--out', type=pathlib.Path, default=pathlib.Path('runs/latest-run'))


def main(args) -> int:
    from coopsearch_agent.core.mission.world import resolve
    from coopsearch_agent.mission_io import dump_mission, load_mission
    from coopsearch_tools.launcher import Progress
    from coopsearch_tools.runner import run_mission, write_run

    mission = resolve(load_mission(args.mission))
    if mission.hex.enabled:
        return _hex(mission, args.out)
    if mission.vorsearch.enabled:
        return _vorsearch(mission, args.out)
    if mission.coverage.service_count:
        return _coverage(mission, args.out)
    result = run_mission(mission, progress=Progress(mission.steps))
    write_run(result, args.out, dump_mission(mission))
    last = result.records[-1]
    print(
        f'run: {last.state.name} at step {last.step}: {last.found_true}/{last.n_targets} targets '
        f'found ({last.found_false} falsely), wall time {result.wall_time_s:.2f} s; results in '
        f'{args.out}/'
    )
    return 0


def _coverage(mission, out: pathlib.Path) -> int:
    """A chapter 4 mission: the search and the service team (`coverage_runner`)."""
    from tqdm import tqdm

    from coopsearch_agent.mission_io import dump_mission
    from coopsearch_tools.coverage_runner import run_coverage, write_coverage_run

    c = mission.coverage
    with tqdm(
        total=round(c.duration_s / c.dt_s), desc='coverage', unit='step', mininterval=2.0
    ) as bar:
        result = run_coverage(mission, progress=lambda world: bar.update())
    summary = write_coverage_run(result, out, dump_mission(mission))
    last = result.records[-1]
    print(
        f'run: {last.t_s:g} s, H = {last.cost_exact:.6g} (from {result.records[0].cost_exact:.6g}'
        f'), {summary["found_true"]}/{summary["n_targets"]} targets found '
        f'({summary["found_false"]} falsely), wall time {result.wall_time_s:.2f} s; results in '
        f'{out}/'
    )
    return 0


def _hex(mission, out: pathlib.Path) -> int:
    """A chapter 5 mission: the hex team (`hex_runner`)."""
    from tqdm import tqdm

    from coopsearch_agent.mission_io import dump_mission
    from coopsearch_tools.hex_outputs import run_extra, write_hex_outputs
    from coopsearch_tools.hex_runner import run_hex

    with tqdm(total=mission.steps, desc='hex', unit='step', mininterval=2.0) as bar:
        result = run_hex(mission, progress=lambda step: bar.update())
    out.mkdir(parents=True, exist_ok=True)
    (out / 'config.yaml').write_text(dump_mission(mission))
    extra = {'mode': 'run', 'wall_time_s': result.wall_time_s}
    summary = write_hex_outputs(
        out,
        result.records,
        result.agent_records,
        mission.agents.count,
        {**extra, **run_extra(mission, len(result.targets))},
    )
    print(
        f'run: step {summary["steps"]}: {summary["found_true_final"]}/{summary["n_targets"]} '
        f'targets found on agent 1 map ({summary["found_false_final"]} falsely), '
        f'{summary["fuel_outs"]} fuel-outs, {summary["refuel_entries"]} REFUEL entries, wall '
        f'time {result.wall_time_s:.2f} s; results in {out}/'
    )
    return 0


def _vorsearch(mission, out: pathlib.Path) -> int:
    """A chapter 6 mission: the continuous team (`vorsearch_runner`)."""
    from tqdm import tqdm

    from coopsearch_agent.mission_io import dump_mission
    from coopsearch_tools.vorsearch_outputs import run_extra, write_vorsearch_outputs
    from coopsearch_tools.vorsearch_runner import run_vorsearch

    x = mission.vorsearch
    steps = round(x.cap_s / x.dt_s)
    with tqdm(total=steps, desc='vorsearch', unit='step', mininterval=2.0) as bar:
        result = run_vorsearch(mission, progress=lambda rec: bar.update(1 if rec.step else 0))
    out.mkdir(parents=True, exist_ok=True)
    (out / 'config.yaml').write_text(dump_mission(mission))
    summary = write_vorsearch_outputs(
        out,
        result.records,
        result.agent_records,
        mission.agents.count,
        x.dt_s,
        {'mode': 'run', 'wall_time_s': result.wall_time_s, **run_extra(mission)},
    )
    print(
        f'run: {summary["t_final_s"]:g} s, E = {summary["error_final"]:.6g} '
        f'({summary["error_fraction_final"]:.2%} of E0 = {summary["e0"]:.6g}), smallest distance '
        f'{summary["min_distance"]} m, {summary["clamps"]} wall clamps, wall time '
        f'{result.wall_time_s:.2f} s; results in {out}/'
    )
    return 0
