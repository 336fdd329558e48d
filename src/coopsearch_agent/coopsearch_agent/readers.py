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


def _finite(name: str, *values: float) -> None:
    for v in values:
        if not math.isfinite(v):
            raise ConversionError(f'{name} is not finite ({v!r})')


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

    ``turn`` must be -1, 0 or +1; ``newly_found`` is a tuple of :class:`Found`.
    """
    if msg.turn not in (-1, 0, 1):
        raise ConversionError(f'turn must be -1, 0 or +1, got {msg.turn}')
    return (
        int(msg.agent_id),
        int(msg.step),
        int(msg.turn),
        tuple(found_from_msg(f) for f in msg.newly_found),
    )
