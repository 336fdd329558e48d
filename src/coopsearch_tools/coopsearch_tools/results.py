"""Rebuild a distributed run's results (steps.csv, metrics.json, summary.png) from its bag.

The bag is read with ``rosbags.highlevel.AnyReader``, which takes every message definition
from the bag itself (the ``ros2msg`` schemas the recorder writes into the MCAP file), so this
module needs neither rclpy nor a sourced workspace nor ``coopsearch_msgs``: a bag copied off a
robot team is analysed with numpy, matplotlib, rosbags and the coopsearch sources::

    python -m coopsearch_tools.results runs/demo                 # rewrite runs/demo's outputs
    python -m coopsearch_tools.results runs/demo --out runs/re   # or write them elsewhere

Messages come back as rosbags dataclasses with the fields of the ``.msg`` files (numeric
arrays as numpy arrays), not as rclpy messages.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
from collections import Counter

from rosbags.highlevel import AnyReader

from coopsearch_agent import topics
from coopsearch_agent.core.belief.base import KNOWN_NUMBER
from coopsearch_agent.core.mission.schema import MissionError
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.core.search.motion import motion_model
from coopsearch_agent.core.types import Found
from coopsearch_agent.mission_io import load_mission
from coopsearch_agent.readers import ConversionError, action_from_msg, belief_layers
from coopsearch_sim.core.recall import recall_step_limit
from coopsearch_sim.core.truth import Scoreboard
from coopsearch_sim.core.world import FINAL_STATES, MissionState
from coopsearch_sim.readers import status_from_msg
from coopsearch_tools.outputs import mission_summary, summary_png, write_outputs

#: metrics.json keys a bag cannot tell (how the run was launched); a rebuild keeps them
LAUNCH_KEYS = ('mode', 'wall_time_s', 'domain_id', 'exit_codes')


def read_topics(bag_dir: pathlib.Path, names) -> dict:
    """Every message on each topic of ``names`` as ``(timestamp_ns, message)``, in bag order,
    in one pass over the bag: ``{topic: [...]}`` (empty lists for topics not recorded).

    ``timestamp_ns`` is the recorder's receive time [ns, wall clock].
    """
    out = {name: [] for name in names}
    with AnyReader([pathlib.Path(bag_dir)]) as reader:
        conns = [c for c in reader.connections if c.topic in out]
        if conns:  # an empty selection would mean "every topic" to AnyReader
            for conn, t_ns, data in reader.messages(connections=conns):
                out[conn.topic].append((t_ns, reader.deserialize(data, conn.msgtype)))
    return out


def read_topic(bag_dir: pathlib.Path, topic: str) -> list:
    """Every message on ``topic`` as ``(timestamp_ns, message)``, in bag order."""
    return read_topics(bag_dir, [topic])[topic]


def bag_counts(bag_dir: pathlib.Path) -> dict:
    """``{topic: message count}`` from the bag's metadata."""
    with AnyReader([pathlib.Path(bag_dir)]) as reader:
        return {c.topic: c.msgcount for c in reader.connections}


#: Why the rebuild left a /mission/status message out (the keys of :func:`step_records`'s
#: count): a fixed set, the offending values are not kept.
STATUS_DROPS = (
    'malformed',  # an unknown state, per-agent arrays of the wrong length, ...
    'not this mission',  # agents, targets, positions or step outside the mission
    'after the end',  # a step beyond the first final one (FINISHED, TIMED_OUT, ...)
    'a second status of its step',  # not the first well-formed one, nor one ending it
)
_FINAL = FINAL_STATES
#: The states of a recall's flight home (and of an abort during it), which may go on past
#: the mission's ``steps`` by up to the recall's step limit.
_HOMEWARD = (MissionState.RETURNING, MissionState.RECALLED, MissionState.ABORTED)


def status_problem(rec, mission) -> str | None:
    """Why a well-formed step record cannot be one of ``mission``'s (an entry of
    :data:`STATUS_DROPS`), or None: more steps than the mission runs, another number of
    targets, agents it has not, positions outside its grid, heading indices out of range (a
    recall's flight home may run past ``steps`` by its step limit,
    :func:`coopsearch_sim.core.recall.recall_step_limit`).
    Chapter 5 and 6 missions are not judged here: their simulators' statuses have positions
    in hex and continuous coordinates and a time cap of their own (their rebuilds do not read
    step records)."""
    if mission.hex.enabled or mission.vorsearch.enabled:
        return None
    g, a = mission.grid, mission.agents
    last = mission.steps
    if rec.state in _HOMEWARD:
        last += recall_step_limit(motion_model(mission))
    ok = (
        rec.step <= last
        and rec.n_targets == mission.targets.count
        and all(1 <= i <= a.count for i in rec.agent_ids)
        and all(0 <= x < g.width * g.resolution_m for x in rec.x_m)
        and all(0 <= y < g.height * g.resolution_m for y in rec.y_m)
        and all(0 <= h < a.n_headings for h in rec.heading_index)
    )
    return None if ok else 'not this mission'


def step_records(status, bag_dir, mission, dropped=None) -> list:
    """The mission's step records from its ``/mission/status`` messages ``[(t_ns, msg), ...]``:
    one per step, in step order, from step 0 to the first final one (FINISHED, TIMED_OUT,
    ABORTED or RECALLED).

    Only well-formed statuses of ``mission`` count (:func:`status_problem`), the first of
    each step (or a later one of it that ends the mission), none after the end; the others
    are counted by reason into ``dropped`` (a Counter, if given), so a message published into
    the mission by anyone else neither breaks nor rewrites the rebuild.  Raises
    ``RuntimeError`` naming ``bag_dir`` when the mission's own steps are missing: no final
    status, or a gap before it."""
    dropped = Counter() if dropped is None else dropped
    by_step = {}
    for _, msg in status:
        try:
            rec = status_from_msg(msg)
        except ConversionError:
            dropped['malformed'] += 1
            continue
        why = status_problem(rec, mission)
        if why is not None:
            dropped[why] += 1
        elif rec.step not in by_step:
            by_step[rec.step] = rec
        elif rec.state in _FINAL and by_step[rec.step].state not in _FINAL:
            # the chapter 4 simulator ends a search still running at its last step: the same
            # step again, timed out; an abort (or a recall that finds everyone home) ends the
            # step it comes in
            by_step[rec.step] = rec
        elif rec != by_step[rec.step]:  # a repeat of the same status is no news
            dropped['a second status of its step'] += 1
    final = min((k for k, r in by_step.items() if r.state in _FINAL), default=None)
    if final is None:
        raise RuntimeError(
            f'the bag {bag_dir} misses mission status steps: no FINISHED or TIMED_OUT status '
            '(nor an ABORTED or RECALLED one) '
            f'among steps {sorted(by_step)[:10]}...'
        )
    late = sum(1 for k in by_step if k > final)
    if late:
        dropped['after the end'] += late
    got = sorted(k for k in by_step if k <= final)
    if got != list(range(final + 1)):
        raise RuntimeError(
            f'the bag {bag_dir} misses mission status steps: got {got[:10]}... '
            f'up to the final step {final}'
        )
    return [by_step[k] for k in got]


def accepted_found(records, actions: dict) -> list:
    """The found declarations the simulator accepted, from the agents' actions in the bag
    (``{agent_id: [(t_ns, AgentAction), ...]}``) and its own step records.

    The simulator applies at step k, k < the final step, the first valid action for k of each
    agent that is still live after it (in the record of k + 1), sent on the agent's own topic
    with its own id; everything else it refused (a stale, duplicated or future step, another
    agent's id, a bad turn, a non-finite probability), and so does this rebuild."""
    after = {r.step - 1: set(r.agent_ids) for r in records[1:]}
    taken = {}
    for i, msgs in sorted(actions.items()):
        for _, msg in msgs:
            try:
                agent_id, step, _, newly = action_from_msg(msg)
            except ConversionError:
                continue
            if agent_id == i and i in after.get(step, ()) and (i, step) not in taken:
                taken[(i, step)] = [
                    Found(
                        target_id=f.target_id,
                        cell=f.cell,
                        probability=f.probability,
                        step=step,
                        agent_id=i,
                    )
                    for f in newly
                ]
    return [f for _, fs in sorted(taken.items(), key=lambda kv: (kv[0][1], kv[0][0])) for f in fs]


def outputs_from_bag(
    mission, bag_dir: pathlib.Path, out: pathlib.Path, extra: dict, dropped=None
) -> dict:
    """Write steps.csv, metrics.json (with ``extra``) and summary.png into ``out`` from the
    mission's bag; returns the mission summary.  Raises ``RuntimeError`` if the bag misses a
    step of ``/mission/status``; the statuses left out are counted into ``dropped``
    (:func:`step_records`)."""
    actions = {
        i: f'{topics.agent_ns(i)}/{topics.ACTION}' for i in range(1, mission.agents.count + 1)
    }
    belief_topic = f'{topics.agent_ns(1)}/{topics.BELIEF}'
    bag = read_topics(bag_dir, [topics.STATUS, topics.TARGETS, belief_topic, *actions.values()])
    records = step_records(bag[topics.STATUS], bag_dir, mission, dropped)
    res, w = mission.grid.resolution_m, mission.grid.width
    targets = bag[topics.TARGETS]
    truth = (
        [int(p.position.y / res) * w + int(p.position.x / res) for p in targets[-1][1].poses]
        if targets
        else []
    )
    found = accepted_found(records, {i: bag[name] for i, name in actions.items()})
    score = Scoreboard(truth, mission.belief.scenario in KNOWN_NUMBER)
    for step in sorted({f.step for f in found}):  # step by step, as the simulator scored them
        score.declare([f for f in found if f.step == step])
    declared = score.as_list()
    summary = mission_summary(records, truth, w)
    write_outputs(
        out,
        records,
        mission.agents.count,
        summary,
        {
            **extra,
            'mission': mission.name,
            'seed': mission.seed,
            'found': declared,
            'bag_message_counts': bag_counts(bag_dir),
        },
    )
    beliefs = bag[belief_topic]
    belief, names = None, []
    if beliefs:
        names = list(beliefs[-1][1].layer_names)
        belief = belief_layers(beliefs[-1][1])
    traj = {}
    for r in records:
        for a, x, y in zip(r.agent_ids, r.x_m, r.y_m):
            traj.setdefault(a, []).append((x, y))
    summary_png(
        out / 'summary.png',
        mission,
        belief,
        names,
        truth,
        traj,
        declared,
        f'{mission.name} (launch, seed {mission.seed}): '
        f'{summary["found_true"]}/{summary["n_targets"]} '
        f'found in {summary["steps"]} steps',
    )
    return summary


def mission_outputs(mission, bag_dir: pathlib.Path, out: pathlib.Path, extra: dict):
    """Every chapter's outputs of a launched mission from its bag: ``(summary, lines)``, the
    summary written to ``out/metrics.json`` and what to tell the user.

    Chapter 6 and chapter 5 missions have their own files (``steps.csv``, ``agents.csv``,
    ``metrics.json``); the search of chapters 2-4 writes ``steps.csv``, ``metrics.json`` and
    ``summary.png``, and a chapter 4 mission adds ``coverage.csv`` and ``coverage.png``.  Raises
    ``RuntimeError`` when the bag misses what the outputs need.
    """
    out = pathlib.Path(out)
    if mission.vorsearch.enabled:
        from coopsearch_tools.vorsearch_outputs import vorsearch_outputs_from_bag

        summary = vorsearch_outputs_from_bag(mission, bag_dir, out, extra)
        return summary, [
            f'{summary["t_final_s"]:g} s: E = {summary["error_final"]:.6g} '
            f'({summary["error_fraction_final"]:.2%} of E0), smallest distance '
            f'{summary["min_distance"]} m, {summary["clamps"]} wall clamps',
            f'results in {out}/ (steps.csv, agents.csv, metrics.json, bag/)',
        ]
    if mission.hex.enabled:
        from coopsearch_tools.hex_outputs import hex_outputs_from_bag

        summary = hex_outputs_from_bag(mission, bag_dir, out, extra)
        return summary, [
            f'step {summary["steps"]}: {summary["found_true_final"]}/{summary["n_targets"]} '
            f'targets found on agent 1 map ({summary["found_false_final"]} falsely), '
            f'{summary["fuel_outs"]} fuel-outs',
            f'results in {out}/ (steps.csv, agents.csv, metrics.json, bag/)',
        ]
    dropped = Counter()
    summary = outputs_from_bag(mission, bag_dir, out, extra, dropped)
    lines = []
    if dropped:
        why = ', '.join(f'{n} {reason}' for reason, n in sorted(dropped.items()))
        lines.append(f'left out {sum(dropped.values())} /mission/status messages ({why})')
    if mission.coverage.service_count:
        from coopsearch_tools.coverage_outputs import records_from_metrics, write_coverage_outputs

        records = records_from_metrics(
            [m for _, m in read_topic(bag_dir, topics.METRICS_COVERAGE)]
        )
        if not records or abs(records[-1].t_s - mission.coverage.duration_s) > 1e-6:
            raise RuntimeError(f'the bag has no coverage metrics up to the end in {bag_dir}')
        first = mission.agents.count + 1
        ids = range(first, first + mission.coverage.service_count)
        write_coverage_outputs(out, records, list(ids), {**summary, **extra})
        lines.append(
            f'coverage cost H {records[0].cost_exact:.6g} at 0 s -> '
            f'{records[-1].cost_exact:.6g} at {records[-1].t_s:g} s (coverage.csv, coverage.png)'
        )
    lines += [
        f'{summary["outcome"]} at step {summary["steps"]}: '
        f'{summary["found_true"]}/{summary["n_targets"]} targets found '
        f'({summary["found_false"]} falsely)',
        f'results in {out}/ (steps.csv, metrics.json, summary.png, bag/)',
    ]
    return summary, lines


def rebuild(run_dir: pathlib.Path, out: pathlib.Path | None = None):
    """Rebuild a launched run's outputs (any chapter, :func:`mission_outputs`) from
    ``run_dir/bag`` and ``run_dir/config.yaml`` into ``out`` (default: ``run_dir``), keeping
    the :data:`LAUNCH_KEYS` of ``run_dir/metrics.json`` (a bag does not hold them).  Returns
    ``(summary, lines)``."""
    run_dir = pathlib.Path(run_dir)
    bag_dir = run_dir / 'bag'
    if not (bag_dir / 'metadata.yaml').is_file():
        raise FileNotFoundError(f'{bag_dir} is not a rosbag2 folder (no metadata.yaml)')
    mission = resolve(load_mission(run_dir / 'config.yaml'))
    old = run_dir / 'metrics.json'
    kept = json.loads(old.read_text()) if old.is_file() else {}
    extra = {k: kept[k] for k in LAUNCH_KEYS if k in kept}
    return mission_outputs(mission, bag_dir, pathlib.Path(out or run_dir), extra)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog='python -m coopsearch_tools.results',
        description="rebuild a launched run's outputs (steps.csv, metrics.json and the rest, any "
        'chapter) from its bag (no ROS needed)',
    )
    parser.add_argument('run_dir', type=pathlib.Path, help='a `coopsearch launch --out` folder')
    parser.add_argument('--out', type=pathlib.Path, default=None, help='default: RUN_DIR')
    args = parser.parse_args(argv)
    try:
        _, lines = rebuild(args.run_dir, args.out)
    except (FileNotFoundError, MissionError, RuntimeError) as exc:
        print(f'results: {exc}', file=sys.stderr)
        return 2
    for line in lines:
        print(f'results: {line}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
