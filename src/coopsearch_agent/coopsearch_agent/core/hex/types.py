"""What a chapter 5 agent and the hex world exchange each step (frozen, ROS-free).

One step ``k`` (spec 2.4): the world sends each agent its :class:`HexState` and
:class:`HexReading`; the agent answers with its :class:`HexShare`; the channel delivers to each
agent the shares of its teammates in range; the agent answers with its :class:`HexAction`; the
world applies every action at once.  Cells are flat indices ``row * width + col``, headings
0..5 (:mod:`coopsearch_agent.core.hex.grid`).
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple


class HexMode(IntEnum):
    """The agent's mode (L1894-L1914)."""

    NORMAL = 0  # the multi-objective DP (5-5)-(5-7)
    REFUEL = 1  # on the way home: (5-8)/(5-9), else (5-10)/(5-11)
    REFUELLING = 2  # at the base, counting down hex.refuel_steps


class HexActionKind(IntEnum):
    """Actions 0, 1, 2 of the action model (F, L, R or F, LF, RF), and STAY at the base."""

    FORWARD = 0
    LEFT = 1
    RIGHT = 2
    STAY = 3  # only while refuelling; costs no fuel


class HexState(NamedTuple):
    """The world's authoritative state of one agent at the start of a step."""

    agent: int
    step: int
    cell: int
    heading: int
    fuel: float
    refuel_left: int  # steps of refuelling still to wait at the base (0: not refuelling)


class HexReading(NamedTuple):
    """What the agent senses at a step: its own cell for targets, the cell in front for walls."""

    agent: int
    step: int
    cell: int
    outcome: int  # 1: the target sensor reported a target in `cell`
    front_cell: int  # the cell one step along the heading, -1 off the grid
    front_blocked: bool  # an obstacle (or the grid's edge) is in front


class HexShare(NamedTuple):
    """What an agent tells its teammates in range after sensing (spec 2.4, step 2)."""

    sender: int
    step: int
    cell: int
    heading: int
    fuel: float
    mode: HexMode
    readings: tuple[tuple[int, int], ...]  # (cell, outcome) sensed at `step`
    obstacles: tuple[int, ...]  # obstacle cells newly seen at `step`


class HexAction(NamedTuple):
    """The agent's decision for a step."""

    agent: int
    step: int
    action: HexActionKind
    mode: HexMode
