"""Readers of coopsearch messages that touch attributes only: they work for rclpy messages and
for messages a bag reader (``rosbags``) deserialised alike, and import no message class, so
results can be rebuilt from a bag without a sourced workspace."""

from __future__ import annotations

import enum
import math

import numpy as np

from coopsearch_agent.core.types import Found


class ConversionError(ValueError):
    """A message the cores must not see; the text says which field is wrong."""


class Refused(enum.Enum):
    """Why a node refused a message before its core saw it.  With the lockstep's ``Why`` and
    the core's ``Rejected`` these are the only keys of the nodes' drop counters: a fixed set,
    so a hostile peer cannot grow them; the values that made a message bad go to the log."""

    MALFORMED = 'malformed (a ConversionError)'
    WRONG_AGENT = 'addressed to or claiming another agent'
    STALE_STATUS = 'a mission status of a step before the last one decided'
    NOT_THIS_MISSION = "agents, targets, positions or a step this mission has not"
    INCONSISTENT = 'at odds with what the node holds (a second prior, a stamp off its step)'


def count_drop(node, kind: str, why: enum.Enum, detail: str, warn_period_s: float) -> None:
    """Count one input refused by ``node`` as ``(kind, why)`` in ``node.dropped`` (a
    ``Counter``; ``why`` a member of :class:`Refused`, ``lockstep.Why`` or a core's reasons: a
    fixed set of keys), keep ``detail`` (which says what was wrong, values and all) in
    ``node.last_drop`` under the same key, bump ``node.drop_count`` and log ``detail``
    (throttled to one warning per ``warn_period_s``)."""
    node.dropped[(kind, why)] += 1
    node.last_drop[(kind, why)] = detail
    node.drop_count = sum(node.dropped.values())
    node.get_logger().warning(
        f'dropped input: {detail} ({node.drop_count} dropped so far)',
        throttle_duration_sec=warn_period_s,
    )


def final_status_problem(
    msg, n_agents: int, n_targets: int, next_step: int, first_step: int = 0
) -> Refused | None:
    """Why a status that says the mission is over cannot be the simulator's (any process can
    publish one): a target count or agent ids the mission has not, or a step before the last
    one the agent took part in (the simulator's statuses never go back).  ``next_step`` is the
    step the agent expects next, ``first_step`` its first (a late joiner's join step).  A
    well-formed final status of a plausible step is taken: plain DDS cannot tell who sent it.
    (The chapter 2-3 agent checks the positions and the last step a mission can reach first.)"""
    if int(msg.n_targets) != int(n_targets) or not all(
        1 <= int(i) <= n_agents for i in msg.agent_ids
    ):
        return Refused.NOT_THIS_MISSION
    if next_step > first_step and int(msg.step) < next_step - 1:
        return Refused.STALE_STATUS
    return None


def drop_summary(dropped, last_drop: dict) -> str:
    """``'; refused: 2 inbox (MALFORMED, last: ...), ...'`` for a node's final log line, from
    its ``{(input, reason): count}`` and ``{(input, reason): last detail}``; '' if none."""
    if not dropped:
        return ''
    parts = [
        f'{n} {kind} ({why.name}, last: {last_drop.get((kind, why), "?")})'
        for (kind, why), n in sorted(dropped.items(), key=lambda kv: (kv[0][0], kv[0][1].name))
    ]
    return '; refused: ' + ', '.join(parts)


def belief_layers(msg) -> np.ndarray:
    """``(n_layers, height, width)`` maps of a ``coopsearch_msgs/msg/BeliefMap``: float32, or
    float64 when it carries ``data64`` (``record.belief_precision: double``; bags written
    before the field existed have none)."""
    data64 = getattr(msg, 'data64', ())
    if len(data64):
        data = np.asarray(data64, dtype=np.float64)
    else:
        data = np.asarray(msg.data, dtype=np.float32)
    return data.reshape(len(msg.layer_names), msg.height, msg.width)


#: The longest plan an action may carry [steps]: the planners' horizon bound
#: (``coopsearch_agent.core.search.planner.MAX_HORIZON``) with room to spare, so that a forged
#: plan of 1e5 turns is refused without being walked.
MAX_PLAN = 64


def _finite(name: str, *values: float) -> None:
    for v in values:
        if not math.isfinite(v):
            raise ConversionError(f'{name} is not finite ({v!r})')


def status_arrays(msg) -> tuple:
    """``(agent_ids, x_m, y_m, heading_index)`` of a ``coopsearch_msgs/msg/MissionStatus``, as
    tuples; a ConversionError unless each is ``live_agents`` long, the ids distinct and
    ascending and the positions finite (the simulator never publishes others)."""
    n = int(msg.live_agents)
    sizes = [len(a) for a in (msg.agent_ids, msg.x, msg.y, msg.heading_index)]
    if sizes != [n] * 4:
        # steps.csv zips these arrays: a short one would silently drop an agent's columns
        raise ConversionError(
            'agent_ids ({}), x ({}), y ({}) and heading_index ({}) must each have '.format(*sizes)
            + f'live_agents ({n}) entries'
        )
    ids = tuple(int(i) for i in msg.agent_ids)
    x_m, y_m = tuple(float(v) for v in msg.x), tuple(float(v) for v in msg.y)
    heading = tuple(int(v) for v in msg.heading_index)
    if list(ids) != sorted(set(ids)):
        raise ConversionError(f'agent_ids must be distinct and ascending, got {list(ids)}')
    if not all(math.isfinite(v) for v in x_m + y_m):
        raise ConversionError('agent positions x and y must be finite')
    return ids, x_m, y_m, heading


def found_from_msg(msg) -> Found:
    """The :class:`Found` of a ``coopsearch_msgs/msg/FoundTarget``."""
    _finite('found.probability', msg.probability)
    return Found(
        target_id=int(msg.target_id),
        cell=int(msg.cell),
        probability=float(msg.probability),
        step=int(msg.step),
        agent_id=int(msg.agent_id),
    )


def action_from_msg(msg) -> tuple:
    """``(agent_id, step, turn, newly_found)`` of a ``coopsearch_msgs/msg/AgentAction``: what
    the simulator applies (and the results rebuild re-reads from a bag).

    ``turn`` must be -1, 0 or +1; ``newly_found`` is a tuple of :class:`Found`.  The fields the
    simulator does not apply must be what a planner sends too (a plan of turns -1, 0, +1 at
    most :data:`MAX_PLAN` long that starts with ``turn``, finite numbers): an action that breaks
    its own definition is not taken for its turn either.
    """
    if msg.turn not in (-1, 0, 1):
        raise ConversionError(f'turn must be -1, 0 or +1, got {msg.turn}')
    plan = msg.plan
    if len(plan) > MAX_PLAN or len(msg.plan_positions) > MAX_PLAN:
        raise ConversionError(
            f'plan ({len(plan)}) and plan_positions ({len(msg.plan_positions)}) must have at '
            f'most {MAX_PLAN} entries'
        )
    if any(t not in (-1, 0, 1) for t in plan) or (len(plan) and plan[0] != msg.turn):
        raise ConversionError(f'plan must be turns -1, 0 or +1 from turn {msg.turn}')
    _finite('expected_gain', msg.expected_gain)
    _finite('decision_time_s', msg.decision_time_s)
    for p in msg.plan_positions:
        _finite('plan_positions', p.x, p.y)
    return (
        int(msg.agent_id),
        int(msg.step),
        int(msg.turn),
        tuple(found_from_msg(f) for f in msg.newly_found),
    )
