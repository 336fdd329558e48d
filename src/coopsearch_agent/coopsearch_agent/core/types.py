"""Plain data exchanged between the cores (ROS-free mirrors of coopsearch_msgs)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Reading:
    """One sensor reading: the footprint cells covered during step ``step`` and their outcomes."""

    agent_id: int
    step: int
    seq: int
    x: float  # sensor position [cells]
    y: float
    heading_index: int
    cells: np.ndarray  # (N,) int64 flat indices, sorted, distinct
    outcomes: (
        np.ndarray
    )  # (N,) int64: 0/1 or the reported class per cell; (1,) for a whole footprint
    whole: bool = False  # one outcome for the whole footprint (single-sensor scenarios 3 and 8)

    def __eq__(self, other):
        return (
            isinstance(other, Reading)
            and (
                self.agent_id,
                self.step,
                self.seq,
                self.x,
                self.y,
                self.heading_index,
                self.whole,
            )
            == (
                other.agent_id,
                other.step,
                other.seq,
                other.x,
                other.y,
                other.heading_index,
                other.whole,
            )
            and np.array_equal(self.cells, other.cells)
            and np.array_equal(self.outcomes, other.outcomes)
        )


@dataclass(frozen=True)
class Found:
    """A target declared found (1-based ``target_id``) at ``cell``."""

    target_id: int
    cell: int
    probability: float
    step: int
    agent_id: int


@dataclass(frozen=True)
class Share:
    """What an agent shares with its teammates at one step."""

    agent_id: int
    step: int
    x: float
    y: float
    heading_index: int
    readings: tuple = ()  # tuple[Reading, ...]
    found: tuple = ()  # tuple[Found, ...]
    intent: tuple = ()  # ((x, y), ...) planned positions for steps k+1..k+T [cells]
    plan: tuple = ()  # the chosen turns for steps k..k+T-1; plan[0] is executed
    # the readings the sender has fused, ((agent_id, ((lo, hi), ...)), ...) by sender: its
    # teammates answer with the readings it lacks (core.search.resync); () when not resyncing
    digest: tuple = ()


@dataclass(frozen=True)
class Decision:
    """What an agent decided at one step."""

    step: int
    turn: int
    plan: tuple  # turns, plan[0] == turn
    plan_positions: tuple  # ((x, y), ...) [cells]
    expected_gain: float
    newly_found: tuple  # tuple[Found, ...]
    share: Share
    decision_time_s: float = field(default=0.0, compare=False)


def readonly(a, dtype=None) -> np.ndarray:
    """A read-only copy of ``a``: frozen results cannot be changed by a caller."""
    out = np.array(a, dtype=dtype)
    out.setflags(write=False)
    return out
