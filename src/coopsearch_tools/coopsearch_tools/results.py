"""Rebuild a distributed run's results from its bag (read with rosbags, independently of rclpy)."""

from __future__ import annotations

import pathlib

from rosbags.rosbag2 import Reader

from coopsearch_agent import topics
from coopsearch_agent.conversions import belief_layers
from coopsearch_agent.core.belief.base import KNOWN_NUMBER
from coopsearch_agent.core.types import Found
from coopsearch_sim.conversions import status_from_msg
from coopsearch_sim.core.truth import Scoreboard
from coopsearch_tools.bag import typestore
from coopsearch_tools.outputs import mission_summary, summary_png, write_outputs


def read_topics(bag_dir: pathlib.Path, names, store=None) -> dict:
    """Every message on each topic of ``names`` as ``(timestamp_ns, message)``, in bag order,
    in one pass over the bag: ``{topic: [...]}`` (empty lists for topics not recorded)."""
    store = store or typestore()
    out = {name: [] for name in names}
    with Reader(bag_dir) as reader:
        conns = [c for c in reader.connections if c.topic in out]
        for conn, t_ns, data in reader.messages(connections=conns):
            out[conn.topic].append((t_ns, store.deserialize_cdr(data, conn.msgtype)))
    return out


def read_topic(bag_dir: pathlib.Path, topic: str, store=None) -> list:
    """Every message on ``topic`` as ``(timestamp_ns, message)``, in bag order."""
    return read_topics(bag_dir, [topic], store)[topic]


def bag_counts(bag_dir: pathlib.Path) -> dict:
    with Reader(bag_dir) as reader:
        return {c.topic: c.msgcount for c in reader.connections}


def outputs_from_bag(mission, bag_dir: pathlib.Path, out: pathlib.Path, extra: dict) -> dict:
    actions = [f'{topics.agent_ns(i)}/{topics.ACTION}' for i in range(1, mission.agents.count + 1)]
    belief_topic = f'{topics.agent_ns(1)}/{topics.BELIEF}'
    bag = read_topics(bag_dir, [topics.STATUS, topics.TARGETS, belief_topic, *actions])
    by_step = {}
    for _, msg in bag[topics.STATUS]:
        by_step[int(msg.step)] = status_from_msg(msg)
    records = [by_step[k] for k in sorted(by_step)]
    if not records or [r.step for r in records] != list(range(records[-1].step + 1)):
        raise RuntimeError(
            f'the bag {bag_dir} misses mission status steps: got {sorted(by_step)[:10]}...'
        )
    res, w = mission.grid.resolution_m, mission.grid.width
    targets = bag[topics.TARGETS]
    truth = (
        [int(p.position.y / res) * w + int(p.position.x / res) for p in targets[-1][1].poses]
        if targets
        else []
    )
    found = []
    for name in actions:
        for _, msg in bag[name]:
            found.extend(
                Found(
                    target_id=int(f.target_id),
                    cell=int(f.cell),
                    probability=float(f.probability),
                    step=int(msg.step),
                    agent_id=int(msg.agent_id),
                )
                for f in msg.newly_found
            )
    score = Scoreboard(truth, mission.belief.scenario in KNOWN_NUMBER)
    for step in sorted({f.step for f in found}):  # step by step, as the simulator scored them
        score.declare([f for f in found if f.step == step])
    declared = score.as_list()
    summary = mission_summary(records, truth, w)
    counts = bag_counts(bag_dir)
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
            'bag_message_counts': counts,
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
