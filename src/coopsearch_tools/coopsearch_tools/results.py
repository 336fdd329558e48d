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
import copy
import dataclasses
import itertools
import json
import math
import pathlib
import sys
from collections import Counter

from rosbags.highlevel import AnyReader

from coopsearch_agent import topics
from coopsearch_agent.core.belief.base import KNOWN_NUMBER
from coopsearch_agent.core.mission.schema import MissionError
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.core.search.agent import action_problem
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
    'after the end',  # a step beyond the final one (FINISHED, TIMED_OUT, ...)
    'a second status of its step',  # not in the simulator's sequence of statuses
)
_FINAL = FINAL_STATES
#: The states of a recall's flight home (and of an abort during it), which may go on past
#: the mission's ``steps`` by up to the recall's step limit.
_HOMEWARD = (MissionState.RETURNING, MissionState.RECALLED, MissionState.ABORTED)
#: The states a status of step k + 1 may have after one of step k, for each state of step k:
#: the simulator's world advances (``MissionSim.advance``: running, finished, timed out) or
#: flies home (``return_step``: returning, recalled).  An abort, and a recall or a chapter 4
#: end that finds nothing left to do, come as a second status of the step they end.
_NEXT = {
    MissionState.RUNNING: frozenset(
        {
            MissionState.RUNNING,
            MissionState.FINISHED,
            MissionState.TIMED_OUT,
            MissionState.RETURNING,
            MissionState.RECALLED,
        }
    ),
    MissionState.RETURNING: frozenset({MissionState.RETURNING, MissionState.RECALLED}),
}
#: The states of a step after which the step before it was the world's advance: the agents'
#: actions of that step were applied.
_ADVANCED = (MissionState.RUNNING, MissionState.FINISHED, MissionState.TIMED_OUT)
#: How much farther [m] than one step of the mission's speed an agent may lie from its
#: position in the status before: only rounding (a move is ``speed`` exactly, or less when the
#: simulator clips it at a wall).
MOVE_SLACK_M = 1e-6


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


@dataclasses.dataclass(frozen=True)
class _Team:
    """What the simulator's statuses must keep to of a mission's team: each agent's start pose
    ``(x_m, y_m, heading)`` (the same float products the simulator takes), the step it joins at
    (``agents.join_steps``; 0 for all by default) and one step's travel ``step_m`` [m]."""

    starts: dict
    joins: dict
    step_m: float
    #: agent -> {(step, x_m, y_m), ...}: where each agent is in the candidate statuses, for
    #: one that failed and rejoins (its process restarted: it comes back where it left)
    seen: dict = dataclasses.field(default_factory=dict)

    @classmethod
    def of(cls, mission) -> _Team:
        a, res = mission.agents, mission.grid.resolution_m
        ids = range(1, a.count + 1)
        joins = tuple(getattr(a, 'join_steps', ()) or (0,) * a.count)  # late joiners
        return cls(
            starts={
                i: (float(s[0]) * res, float(s[1]) * res, int(s[2])) for i, s in zip(ids, a.start)
            },
            joins=dict(zip(ids, (int(k) for k in joins))),
            step_m=float(a.speed) * res,
        )

    def back_where_it_left(self, rec, ids) -> bool:
        """Whether agents ``ids`` are, in ``rec``, where some earlier status had them (a
        rejoin, :meth:`MissionSim.rejoin_agent`, comes back at the position it failed at)."""
        pose = {i: (x, y) for i, x, y in zip(rec.agent_ids, rec.x_m, rec.y_m)}
        return all(
            any(s < rec.step and (x, y) == pose[i] for s, x, y in self.seen.get(i, ()))
            for i in ids
        )

    def at_start(self, rec, ids) -> bool:
        """Whether agents ``ids`` are at their start poses in ``rec``."""
        pose = {
            i: (x, y, h) for i, x, y, h in zip(rec.agent_ids, rec.x_m, rec.y_m, rec.heading_index)
        }
        return all(pose[i] == self.starts[i] for i in ids)


def _first_status(rec, team: _Team) -> bool:
    """Whether ``rec`` is the simulator's status of step 0: running, nothing found, every
    agent that joins at step 0 at its start, no other."""
    return (
        rec.step == 0
        and rec.state is MissionState.RUNNING
        and (rec.found_true, rec.found_false) == (0, 0)
        and rec.agent_ids == tuple(i for i, k in sorted(team.joins.items()) if k == 0)
        and team.at_start(rec, rec.agent_ids)
    )


def _follows(prev, rec, team: _Team) -> bool:
    """Whether the simulator can publish ``rec`` right after ``prev`` (not a final one): the
    same step again, ending the mission and otherwise equal; or the next step in a state
    :data:`_NEXT` allows, with no fewer found, an agent that joins at that step at its start,
    one back from a failure where an earlier status had it, and every agent at most one step
    (``team.step_m``) from where it was (the number of targets: :func:`status_problem`)."""
    if rec.step == prev.step:
        return rec.state in _FINAL and dataclasses.replace(rec, state=prev.state) == prev
    if rec.step != prev.step + 1 or rec.state not in _NEXT.get(prev.state, ()):
        return False
    new = set(rec.agent_ids) - set(prev.agent_ids)
    joining = {i for i in new if team.joins[i] == rec.step}
    if not team.at_start(rec, joining) or not team.back_where_it_left(rec, new - joining):
        return False
    if rec.found_true < prev.found_true or rec.found_false < prev.found_false:
        return False
    was = {i: (x, y) for i, x, y in zip(prev.agent_ids, prev.x_m, prev.y_m)}
    return all(
        math.hypot(x - was[i][0], y - was[i][1]) <= team.step_m + MOVE_SLACK_M
        for i, x, y in zip(rec.agent_ids, rec.x_m, rec.y_m)
        if i in was
    )


@dataclasses.dataclass(frozen=True)
class StatusSequence:
    """The simulator's statuses of one mission as the rebuild takes them
    (:func:`status_sequence`).

    ``records``: one per step, from step 0 to the final one (the second status of a step that
    ends it replaces the first); ``times_ns``: the receive time of each step's first status
    [ns]; ``advanced``: the steps whose agents' actions the simulator applied (the world
    advanced from them: the next step's first status is running, finished or timed out);
    ``found``: the declarations it accepted (:class:`Found`, by step then agent) when the
    actions were given, else None.
    """

    records: tuple
    times_ns: tuple
    advanced: frozenset
    found: tuple | None = None


#: At most this many combinations of candidate actions are tried for one step (one candidate
#: per agent; far more than a step ever has unless someone floods the agents' topics).
MAX_COMBINATIONS = 4096


def _action_candidates(actions: dict, mission=None) -> dict:
    """``{(agent, step): [(t_ns, declarations), ...]}`` in bag order: agent ``i``'s valid
    actions (a turn of -1, 0, +1, finite probabilities, and with ``mission`` declarations it
    has, :func:`~coopsearch_agent.core.search.agent.action_problem`) on its own topic with its
    own id, the only ones the simulator takes; the declarations as :class:`Found` of that step
    and agent."""
    out = {}
    for i, msgs in sorted(actions.items()):
        for t_ns, msg in msgs:
            try:
                agent_id, step, _, newly = action_from_msg(msg)
            except ConversionError:
                continue
            if agent_id != i:
                continue
            if mission is not None and action_problem(mission, i, step, newly) is not None:
                continue
            found = tuple(
                Found(
                    target_id=f.target_id,
                    cell=f.cell,
                    probability=f.probability,
                    step=step,
                    agent_id=i,
                )
                for f in newly
            )
            out.setdefault((i, step), []).append((t_ns, found))
    return out


def _ranked(candidates, lo_ns, hi_ns) -> list:
    """One agent's candidate declarations of a step, each once, in the order the simulator
    most likely took them: the actions received between the step's status (``lo_ns``) and
    the next one's (``hi_ns``, None: no end) first, then the others, each group in bag order;
    nothing applied (``()``) last."""
    inside = [f for t, f in candidates if _within(t, lo_ns, hi_ns)]
    outside = [f for t, f in candidates if not _within(t, lo_ns, hi_ns)]
    kept, seen = [], set()
    for found in inside + outside + [()]:
        what = tuple(sorted((f.target_id, f.cell) for f in found))
        if what not in seen:
            seen.add(what)
            kept.append(found)
    return kept


def _within(t_ns, lo_ns, hi_ns) -> bool:
    return lo_ns is not None and lo_ns <= t_ns and (hi_ns is None or t_ns < hi_ns)


def _step_options(by_agent, ids, k, lo_ns, hi_ns) -> list:
    """Per agent of ``ids`` (live in step ``k`` and after it), ascending, its ranked
    declarations."""
    return [_ranked(by_agent.get((i, k), ()), lo_ns, hi_ns) for i in sorted(ids)]


def _search(cands, by_step, mission, by_agent=None, score=None):
    """The first sequence the simulator could have published, as ``[(index into cands,
    declarations applied before it), ...]`` from step 0 to a final state, or None.

    ``cands``: the well-formed statuses of the mission, ``[(t_ns, rec), ...]`` in bag order.
    Step 0 is at the mission's starts; each status comes after the one before in the bag and
    :func:`_follows` it.  With ``score`` (a fresh Scoreboard of the truth) and ``by_agent``
    (:func:`_action_candidates`), every status the world advanced to must also count the
    targets found truly and falsely that the agents' declarations of the step before give
    (one candidate of each agent live after it, :func:`_ranked`): the simulator's own count of
    what it accepted, so a forged status or action that does not fit it is not taken.

    Depth first, earliest candidates first, a step's next step before a status ending it (a
    forged end of a running step wins only when no sequence goes on from it to an end), each
    (status, targets declared) abandoned once it has led nowhere."""
    seen: dict = {}
    for _, rec in cands:
        for i, x, y in zip(rec.agent_ids, rec.x_m, rec.y_m):
            seen.setdefault(i, set()).add((rec.step, x, y))
    team = dataclasses.replace(_Team.of(mission), seen=seen)

    def successors(i, board):
        t_i, rec = cands[i]
        k = rec.step
        later = [j for j in by_step.get(k + 1, ()) if j > i]
        for j in later + [j for j in by_step.get(k, ()) if j > i]:
            t_j, nxt = cands[j]
            if not _follows(rec, nxt, team):
                continue
            if board is None:
                yield j, (), None
                continue
            counts = (nxt.found_true, nxt.found_false)
            if nxt.step == k or nxt.state not in _ADVANCED:  # nothing applied
                if counts == (board.found_true, board.found_false):
                    yield j, (), board
                continue
            both = set(rec.agent_ids) & set(nxt.agent_ids)  # live in the step and after it
            options = _step_options(by_agent, both, k, t_i, t_j)
            for combination in itertools.islice(itertools.product(*options), MAX_COMBINATIONS):
                found = tuple(f for fs in combination for f in fs)
                trial = board
                if found:
                    trial = copy.deepcopy(board)
                    trial.declare(found)
                if (trial.found_true, trial.found_false) == counts:
                    yield j, found, trial

    def state(i, board):
        return i if board is None else (i, frozenset(board.declared), frozenset(board.false_cells))

    board0 = None if score is None else copy.deepcopy(score)
    dead = set()
    for first in by_step.get(0, ()):
        if not _first_status(cands[first][1], team):
            continue
        stack = [(first, (), board0, successors(first, board0))]
        while stack:
            i, _, board, nexts = stack[-1]
            if cands[i][1].state in _FINAL:
                return [(j, found) for j, found, _, _ in stack]
            for j, found, trial in nexts:
                if state(j, trial) not in dead:
                    stack.append((j, found, trial, successors(j, trial)))
                    break
            else:
                dead.add(state(i, board))
                stack.pop()
    return None


def status_sequence(status, bag_dir, mission, dropped=None, actions=None, truth=None):
    """The mission's :class:`StatusSequence` from its ``/mission/status`` messages
    ``[(t_ns, msg), ...]`` (bag order), and with ``actions`` (``{agent_id: [(t_ns,
    AgentAction), ...]}``) and ``truth`` (the targets' cells) the declarations the simulator
    accepted.

    Only well-formed statuses of ``mission`` count (:func:`status_problem`); among them, the
    ones that make the simulator's own sequence: one status per step in the order the
    recorder received them (one publisher's messages arrive in the order they were sent), step
    0 at the mission's starts, each next one consistent with the one before (:func:`_follows`:
    kinematics, found counts, the team), up to a final state (FINISHED, TIMED_OUT, ABORTED or
    RECALLED), and with the actions, counting what they declared (:func:`_search`).  rclpy
    tells a subscriber no publisher's identity (Jazzy's message info has no publisher GID), so
    the sequence is the simulator's by these fields, which a message published into the
    mission by anyone else does not keep consistent.  A repeat of a status taken is no news;
    the others are counted by reason into ``dropped`` (a Counter, if given), so such a message
    neither breaks nor rewrites the rebuild.  Raises ``RuntimeError`` naming ``bag_dir`` when
    the mission's own steps are missing: no final status, a gap before it, or no sequence the
    simulator could have published (with the actions: none its counts of found targets fit)."""
    dropped = Counter() if dropped is None else dropped
    cands, seen = [], set()
    for t_ns, msg in status:
        try:
            rec = status_from_msg(msg)
        except ConversionError:
            dropped['malformed'] += 1
            continue
        why = status_problem(rec, mission)
        if why is not None:
            dropped[why] += 1
        elif rec not in seen:  # a repeat of a status is no news
            seen.add(rec)
            cands.append((t_ns, rec))
    by_step = {}
    for i, (_, rec) in enumerate(cands):
        by_step.setdefault(rec.step, []).append(i)
    finals = [rec.step for _, rec in cands if rec.state in _FINAL]
    if not finals:
        raise RuntimeError(
            f'the bag {bag_dir} misses mission status steps: no FINISHED or TIMED_OUT status '
            '(nor an ABORTED or RECALLED one) '
            f'among steps {sorted(by_step)[:10]}...'
        )
    got = sorted(k for k in by_step if k <= min(finals))
    if got != list(range(min(finals) + 1)):
        raise RuntimeError(
            f'the bag {bag_dir} misses mission status steps: got {got[:10]}... '
            f'up to the final step {min(finals)}'
        )
    score = None
    if actions is not None and truth is not None:
        score = Scoreboard(truth, mission.belief.scenario in KNOWN_NUMBER)
    chain = _search(cands, by_step, mission, _action_candidates(actions or {}, mission), score)
    if chain is None:
        raise RuntimeError(
            f'the bag {bag_dir} misses mission status steps: no sequence of statuses the '
            'simulator could have published (each step after the one before, from the '
            f"mission's starts to a final state{', counting the actions found' if score else ''})"
            f' among steps 0..{max(finals)}'
        )
    final = cands[chain[-1][0]][1].step
    on_chain = {i for i, _ in chain}
    for i, (_, rec) in enumerate(cands):
        if i not in on_chain:
            dropped['after the end' if rec.step > final else 'a second status of its step'] += 1
    records, times, advanced = {}, {}, set()
    for i, _ in chain:
        t_ns, rec = cands[i]
        if rec.step not in records:
            times[rec.step] = t_ns
            before = records.get(rec.step - 1)
            if before is not None and before.state in _NEXT and rec.state in _ADVANCED:
                advanced.add(rec.step - 1)
        records[rec.step] = rec  # the second status of a step ends it
    return StatusSequence(
        records=tuple(records[k] for k in range(final + 1)),
        times_ns=tuple(times[k] for k in range(final + 1)),
        advanced=frozenset(advanced),
        found=None if score is None else tuple(f for _, found in chain for f in found),
    )


def step_records(status, bag_dir, mission, dropped=None) -> list:
    """The mission's step records from its ``/mission/status`` messages ``[(t_ns, msg), ...]``:
    one per step, in step order, from step 0 to the first final one
    (:attr:`StatusSequence.records` of :func:`status_sequence`, which says which statuses count
    and when it raises ``RuntimeError``)."""
    return list(status_sequence(status, bag_dir, mission, dropped).records)


def accepted_found(records, actions: dict, *, advanced=None, times_ns=None, mission=None) -> list:
    """The found declarations the simulator accepted, from the agents' actions in the bag
    (``{agent_id: [(t_ns, AgentAction), ...]}``) and its own step records, by step then agent.

    The simulator applies at step k the first valid action for k of each agent that is still
    live after it (in the record of k + 1), sent on the agent's own topic with its own id,
    provided the world advanced from step k (``advanced``: :attr:`StatusSequence.advanced`;
    without it, the steps whose next record is running, finished or timed out, or aborted
    after a running one: a recall's flight home applies no action); everything else it refused
    (a stale, duplicated or future step, another agent's id, a bad turn, a non-finite
    probability).  Which action of a step came first is the bag's word only: the one received
    between the statuses of the step and the next (``times_ns``:
    :attr:`StatusSequence.times_ns`) is taken first.  This is the rule without the
    simulator's counts; :func:`status_sequence` with the actions also checks the declarations
    against them (what the results rebuild uses).  ``mission``: also refuse the actions the
    simulator refuses for their declarations (:func:`_action_candidates`)."""
    if advanced is None:
        advanced = {
            r.step
            for r, nxt in zip(records, records[1:])
            if nxt.state in _ADVANCED
            or (nxt.state is MissionState.ABORTED and r.state is MissionState.RUNNING)
        }
    times = {} if times_ns is None else dict(zip((r.step for r in records), times_ns))
    by_agent = _action_candidates(actions, mission)
    out = []
    for r, nxt in zip(records, records[1:]):
        if r.step in advanced:
            both = set(r.agent_ids) & set(nxt.agent_ids)  # live in the step and after it
            options = _step_options(by_agent, both, r.step, times.get(r.step), times.get(nxt.step))
            for ranked in options:
                out.extend(ranked[0])
    return out


def outputs_from_bag(
    mission, bag_dir: pathlib.Path, out: pathlib.Path, extra: dict, dropped=None
) -> dict:
    """Write steps.csv, metrics.json (with ``extra``) and summary.png into ``out`` from the
    mission's bag; returns the mission summary.  Raises ``RuntimeError`` if the bag misses a
    step of ``/mission/status`` or the actions the simulator accepted; the statuses left out
    are counted into ``dropped`` (:func:`status_sequence`)."""
    actions = {
        i: f'{topics.agent_ns(i)}/{topics.ACTION}' for i in range(1, mission.agents.count + 1)
    }
    belief_topic = f'{topics.agent_ns(1)}/{topics.BELIEF}'
    bag = read_topics(bag_dir, [topics.STATUS, topics.TARGETS, belief_topic, *actions.values()])
    res, w = mission.grid.resolution_m, mission.grid.width
    targets = bag[topics.TARGETS]
    truth = (
        [int(p.position.y / res) * w + int(p.position.x / res) for p in targets[-1][1].poses]
        if targets
        else []
    )
    by_agent = {i: bag[name] for i, name in actions.items()}
    # the simulator's counts of what it found check the declarations where the truth is known
    seq = status_sequence(
        bag[topics.STATUS], bag_dir, mission, dropped, by_agent, truth if targets else None
    )
    records = list(seq.records)
    found = seq.found
    if found is None:
        found = accepted_found(
            records, by_agent, advanced=seq.advanced, times_ns=seq.times_ns, mission=mission
        )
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


# ---- chapters 4 to 6: the simulators' own metrics (and statuses, and the agents') ----------

#: Why a chapter 4-6 rebuild left a message out (the keys of each topic's Counter in the
#: ``dropped`` of :func:`metrics_chain`, :func:`team_sequence` and :func:`agent_sequence`):
#: a fixed set, the offending values are not kept.
SEQUENCE_DROPS = (
    'malformed',  # arrays of the wrong length, a non-finite value, an unknown state or mode
    'not this mission',  # another team or agent, a cell or a position outside its world
    'after the end',  # a step past the final one (an agent's: past the last one applied)
    'out of sequence',  # not in the publisher's sequence: a second one of its step, ...
)


def _first_path(starts, successors, is_end):
    """The first path ``[node, ...]`` from a node of ``starts`` to one ``is_end`` accepts, or
    None: depth first in the order ``starts`` and ``successors(node)`` give, a node's
    successors before ending at it (a sequence goes on while it can reach an end: the last
    metrics of a recall need not differ from the ones before), each node abandoned for good
    once it has led nowhere (``successors`` and ``is_end`` depend on the node alone).
    Iterative: a chapter 4 mission has thousands of metrics steps."""
    dead = set()
    for start in starts:
        if start in dead:
            continue
        stack = [(start, iter(successors(start)))]
        while stack:
            node, nexts = stack[-1]
            nxt = next((n for n in nexts if n not in dead), None)
            if nxt is not None:
                stack.append((nxt, iter(successors(nxt))))
            elif is_end(node):
                return [n for n, _ in stack]
            else:
                dead.add(node)
                stack.pop()
    return None


def sequence_candidates(messages, convert, problem, dropped: Counter) -> list:
    """``[(t_ns, record), ...]``, bag order, of ``messages`` ``[(t_ns, msg), ...]``: each that
    ``convert(msg)`` takes (a ValueError: ``'malformed'``) and ``problem(record, msg)`` finds
    no fault with (else its reason, an entry of :data:`SEQUENCE_DROPS`), counted into
    ``dropped``; a repeat of a record taken is no news (neither taken again nor counted)."""
    out, seen = [], set()
    for t_ns, msg in messages:
        try:
            rec = convert(msg)
        except ValueError:
            dropped['malformed'] += 1
            continue
        why = problem(rec, msg)
        if why is not None:
            dropped[why] += 1
        elif rec not in seen:
            seen.add(rec)
            out.append((t_ns, rec))
    return out


def _by_step(cands, step) -> dict:
    out = {}
    for i, (_, rec) in enumerate(cands):
        out.setdefault(step(rec), []).append(i)
    return out


def _count_left_out(cands, taken, step, last, dropped: Counter) -> None:
    for i, (_, rec) in enumerate(cands):
        if i not in taken:
            dropped['after the end' if step(rec) > last else 'out of sequence'] += 1


def metrics_chain(cands, *, step, first, follows, next_steps, ends, dropped=None):
    """One metrics topic's sequence as its publisher sent it: the records of ``cands``
    (:func:`sequence_candidates`) from one ``first`` accepts to one ``ends`` accepts, each
    later in the bag than the one before (a publisher's messages arrive in the order it sent
    them), of a step ``next_steps(prev)`` names and one ``follows(prev, rec)`` accepts
    (:func:`_first_path`); the indices into ``cands``, or None.  With a path, the candidates
    left out are counted into ``dropped`` (a Counter, if given): past the last step taken
    ``'after the end'``, the others ``'out of sequence'``."""
    by_step = _by_step(cands, step)

    def successors(i):
        rec = cands[i][1]
        for k in next_steps(rec):
            for j in by_step.get(k, ()):
                if j > i and follows(rec, cands[j][1]):
                    yield j

    starts = [i for i, (_, rec) in enumerate(cands) if first(rec)]
    path = _first_path(starts, successors, lambda i: ends(cands[i][1]))
    if path is not None and dropped is not None:
        _count_left_out(cands, set(path), step, step(cands[path[-1]][1]), dropped)
    return path


@dataclasses.dataclass(frozen=True)
class TeamSequence:
    """A chapter 5 or 6 simulator's own sequence (:func:`team_sequence`).

    ``records``: its metrics records of steps 0 .. K, one per step; ``final``: the status
    that ended the mission (a final state, at step K); ``applied``: the agents' decisions of
    steps 0 .. applied - 1 are the ones it applied (the steps after which its world advanced:
    the next step's status is running, finished or timed out; an abort ends a step whose
    decisions are not applied, and a recall's flight home asks no agent)."""

    records: tuple
    final: object  # a coopsearch_sim.core.world.StepRecord
    applied: int


#: The states of a chapter 5 or 6 simulator's second status of a step, the operator's end of it
#: (the world's own ends, FINISHED and TIMED_OUT, come as the step's first status).
_OPERATOR_ENDS = (MissionState.ABORTED, MissionState.RECALLED)


def team_sequence(metrics, status, rules, bag_dir, topic: str, dropped: dict) -> TeamSequence:
    """The simulator's own :class:`TeamSequence` of a chapter 5 or 6 mission from its
    metrics (on ``topic``) and ``/mission/status`` messages (``[(t_ns, msg), ...]``, bag
    order).

    ``rules`` tells the simulator's messages: ``record(msg)`` (a ValueError: malformed),
    ``step(record)``, ``problem(record, msg)`` and ``status_problem(status, msg)`` (an entry of
    :data:`SEQUENCE_DROPS` or None), ``first(record)``, ``follows(prev, record)`` and
    ``agrees(record, status)`` (the status of a step says what its metrics say).  The
    sequence: one metrics record and one status per step from step 0, each later in the bag
    than the one of the step before, each record following the one before, each status in a
    state :data:`_NEXT` allows after the one before and agreeing with its step's record, up
    to a status in a final state or a second status of the step that ends it (ABORTED or
    RECALLED, otherwise equal).  A step's next step goes before an end, and a status going on
    before one ending the mission (:func:`_first_path`).
    The messages left out are counted by reason into ``dropped[topic]`` and
    ``dropped['/mission/status']`` (Counters, created if missing).  Raises ``RuntimeError``
    naming ``bag_dir`` when there is no such sequence."""
    d_m = dropped.setdefault(topic, Counter())
    d_s = dropped.setdefault(topics.STATUS, Counter())
    mets = sequence_candidates(metrics, rules.record, rules.problem, d_m)
    stats = sequence_candidates(status, status_from_msg, rules.status_problem, d_s)
    m_step = _by_step(mets, rules.step)
    s_step = _by_step(stats, lambda r: r.step)
    second = {}  # a node -> the status after its own that ends the step

    def successors(node):
        mi, si = node
        rec, st = mets[mi][1], stats[si][1]
        out = [
            (mj, sj)
            for mj in m_step.get(st.step + 1, ())
            if mj > mi and rules.follows(rec, mets[mj][1])
            for sj in s_step.get(st.step + 1, ())
            if sj > si
            and stats[sj][1].state in _NEXT.get(st.state, ())
            and rules.agrees(mets[mj][1], stats[sj][1])
        ]
        # a status that goes on before one that ends the mission (a forged end of a step
        # wins only when nothing goes on from the step to an end), each group in bag order
        return sorted(out, key=lambda n: stats[n[1]][1].state in _FINAL)

    def is_end(node):
        mi, si = node
        st = stats[si][1]
        if st.state in _FINAL:
            return True
        for sj in s_step[st.step]:
            end = stats[sj][1]
            if sj > si and end.state in _OPERATOR_ENDS:
                if dataclasses.replace(end, state=st.state) == st:
                    second[node] = sj
                    return True
        return False

    starts = [
        (mi, si)
        for mi in m_step.get(0, ())
        if rules.first(mets[mi][1])
        for si in s_step.get(0, ())
        if stats[si][1].state in _ADVANCED and rules.agrees(mets[mi][1], stats[si][1])
    ]
    path = _first_path(starts, successors, is_end)
    if path is None:
        steps = sorted(m_step)
        raise RuntimeError(
            f'the bag {bag_dir} misses {topic} steps: no sequence the simulator could have '
            f'published (steps 0, 1, ... each after the one before, with its {topics.STATUS}, '
            f'up to a final one) among {len(mets)} messages of steps {steps[:3]}...{steps[-3:]}'
        )
    firsts = [stats[si][1] for _, si in path]
    last = len(path) - 1
    ended = second.get(path[-1], path[-1][1])
    _count_left_out(mets, {mi for mi, _ in path}, rules.step, last, d_m)
    _count_left_out(stats, {si for _, si in path} | {ended}, lambda r: r.step, last, d_s)
    applied = next((k for k in range(last) if firsts[k + 1].state not in _ADVANCED), last)
    return TeamSequence(
        records=tuple(mets[mi][1] for mi, _ in path), final=stats[ended][1], applied=applied
    )


def agent_sequence(messages, steps: int, convert, problem, bag_dir, topic, dropped) -> list:
    """One agent's records of steps 0 .. ``steps`` - 1 from its status messages on ``topic``
    (``[(t_ns, msg), ...]``, bag order): the sequence it published, one per step, each later
    in the bag than the one before (``convert``, ``problem``: :func:`sequence_candidates`'s;
    ``problem`` names another agent's record).  Its records of step ``steps`` are left out
    uncounted: the decisions of the step an abort or a recall ended, which the simulator never
    applied (how many agents had sent theirs is a matter of timing).  The others are counted
    by reason into ``dropped[topic]`` (a Counter, created if missing).  Raises
    ``RuntimeError`` naming ``bag_dir`` when a step is missing."""
    d = dropped.setdefault(topic, Counter())
    cands = [
        (t, r) for t, r in sequence_candidates(messages, convert, problem, d) if r.step != steps
    ]
    if not steps:
        _count_left_out(cands, set(), lambda r: r.step, -1, d)
        return []
    path = metrics_chain(
        cands,
        step=lambda r: r.step,
        first=lambda r: r.step == 0,
        follows=lambda prev, r: True,
        next_steps=lambda r: (r.step + 1,),
        ends=lambda r: r.step == steps - 1,
        dropped=d,
    )
    if path is None:
        got = sorted({r.step for _, r in cands})
        raise RuntimeError(
            f'{topic} in {bag_dir} misses steps: got {got[:3]}...{got[-3:]} '
            f'({len(cands)} messages), not 0..{steps - 1}'
        )
    return [cands[i][1] for i in path]


def operator_end(final) -> dict:
    """What a chapter 5 or 6 ``metrics.json`` adds when the operator ended the mission (an
    abort, a recall): ``{'outcome': 'ABORTED'}`` or ``'RECALLED'``, the final status's state;
    nothing for a mission that ran its course, whose file has the keys of the in-process
    run's (``coopsearch run`` of the same seed writes the same numbers)."""
    if final.state in _OPERATOR_ENDS:
        return {'outcome': final.state.name}
    return {}


def _ended(summary: dict) -> str:
    return f'{summary["outcome"]} at ' if 'outcome' in summary else ''


def _left_out_lines(dropped: dict) -> list:
    """What the rebuild tells the user of the messages it left out, one line per topic."""
    lines = []
    for topic, count in sorted(dropped.items()):
        if count:
            why = ', '.join(f'{n} {reason}' for reason, n in sorted(count.items()))
            lines.append(f'left out {sum(count.values())} {topic} messages ({why})')
    return lines


def mission_outputs(mission, bag_dir: pathlib.Path, out: pathlib.Path, extra: dict):
    """Every chapter's outputs of a launched mission from its bag: ``(summary, lines)``, the
    summary written to ``out/metrics.json`` and what to tell the user.

    Chapter 6 and chapter 5 missions have their own files (``steps.csv``, ``agents.csv``,
    ``metrics.json``); the search of chapters 2-4 writes ``steps.csv``, ``metrics.json`` and
    ``summary.png``, and a chapter 4 mission adds ``coverage.csv`` and ``coverage.png``.  Each
    holds the steps the mission ran, whether it ran its course or the operator ended it (an
    abort at its step, a recall with the flight home); the messages left out as not the
    simulator's are counted in the lines, by topic and reason.  Raises ``RuntimeError`` when
    the bag misses what the outputs need.
    """
    out = pathlib.Path(out)
    if mission.vorsearch.enabled:
        from coopsearch_tools.vorsearch_outputs import vorsearch_outputs_from_bag

        dropped = {}
        summary = vorsearch_outputs_from_bag(mission, bag_dir, out, extra, dropped)
        return summary, [
            *_left_out_lines(dropped),
            f'{_ended(summary)}{summary["t_final_s"]:g} s: '
            f'E = {summary["error_final"]:.6g} '
            f'({summary["error_fraction_final"]:.2%} of E0), smallest distance '
            f'{summary["min_distance"]} m, {summary["clamps"]} wall clamps',
            f'results in {out}/ (steps.csv, agents.csv, metrics.json, bag/)',
        ]
    if mission.hex.enabled:
        from coopsearch_tools.hex_outputs import hex_outputs_from_bag

        dropped = {}
        summary = hex_outputs_from_bag(mission, bag_dir, out, extra, dropped)
        return summary, [
            *_left_out_lines(dropped),
            f'{_ended(summary)}step {summary["steps"]}: '
            f'{summary["found_true_final"]}/{summary["n_targets"]} '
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
        from coopsearch_tools.coverage_outputs import coverage_from_bag, write_coverage_outputs

        left_out = {}
        records = coverage_from_bag(mission, bag_dir, summary, left_out)
        lines += _left_out_lines(left_out)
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
