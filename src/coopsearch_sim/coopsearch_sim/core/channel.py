"""The team's radio as the simulator emulates it: delay, loss and range (thesis 3.5).

A share sent at step ``k`` reaches each teammate at step ``k + 1 + delay`` unless it is lost:
with probability ``drop`` (drawn at send time, receivers in id order, from a caller-supplied
generator) or because sender and receiver are farther apart than ``range_cells`` at send
time, or because an outage (a scripted radio partition, ``outages``) separates them at send
time.  Messages due at one step are delivered in (send step, sender) order.
"""

from __future__ import annotations

import numpy as np

from coopsearch_agent.core.grid import RANGE_RTOL


class Channel:
    """Relays shares to teammates ``delay + 1`` steps later, with drop and range limits.

    Whether a message reaches a receiver is drawn at send time (receivers in id
    order), from the positions at send time.
    """

    def __init__(
        self,
        n_agents: int,
        delay: int,
        drop: float,
        range_cells: float,
        rng: np.random.Generator,
        outages=(),
    ):
        if isinstance(n_agents, bool) or int(n_agents) != n_agents or n_agents < 1:
            raise ValueError(f'n_agents must be an integer >= 1, got {n_agents!r}')
        if isinstance(delay, bool) or int(delay) != delay or delay < 0:
            raise ValueError(f'delay must be an integer >= 0 [steps], got {delay!r}')
        if not 0.0 <= float(drop) <= 1.0:
            raise ValueError(f'drop must be a probability in [0, 1], got {drop!r}')
        if not 0.0 <= float(range_cells) < np.inf:
            raise ValueError(
                f'range_cells must be in [0, inf) [cells] (0 = no limit), got {range_cells!r}'
            )
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f'rng must be a numpy.random.Generator, got {type(rng).__name__}')
        self.n_agents = int(n_agents)
        self.delay = int(delay)
        self.drop = float(drop)
        self.range_cells = float(range_cells)
        # the planners' "within range" (a pair exactly range_cells apart is in range)
        self._range_limit = self.range_cells * (1.0 + RANGE_RTOL)
        self.rng = rng
        #: ((first_step, last_step, group), ...): a message sent at a step of [first, last]
        #: between an agent of ``group`` and one outside it is lost
        self.outages = check_outages(outages, self.n_agents)
        # delivery step -> [(send_step, sender, receiver, payload)]
        self._queue: dict[int, list] = {}
        self.sent = 0
        self.dropped = 0

    def send(self, step: int, sender: int, payload, positions: dict) -> None:
        due = step + 1 + self.delay
        for receiver in self._reached(sender, positions, positions, step):
            self._queue.setdefault(due, []).append((step, sender, receiver, payload))

    def relay_now(self, sender: int, payload, positions: dict, receivers, step: int) -> list:
        """The receivers among ``receivers`` that ``payload`` reaches within the current step
        (a predecessor's decision when agents decide in id order), in id order; each copy is
        lost with probability ``drop`` (drawn in receiver order), beyond ``range_cells`` or
        across an outage of ``step``, as :meth:`send`'s are."""
        return self._reached(sender, receivers, positions, step)

    def cut(self, step: int, a: int, b: int) -> bool:
        """Whether an outage separates agents ``a`` and ``b`` at ``step``."""
        return any(
            first <= step <= last and ((a in group) != (b in group))
            for first, last, group in self.outages
        )

    def _reached(self, sender: int, receivers, positions: dict, step: int) -> list:
        sx, sy = positions[sender]
        reached = []
        for receiver in sorted(receivers):
            if receiver == sender:
                continue
            self.sent += 1
            rx, ry = positions[receiver]
            lost = self.drop > 0.0 and self.rng.random() < self.drop
            if self.range_cells > 0.0 and np.hypot(rx - sx, ry - sy) > self._range_limit:
                lost = True
            if self.outages and self.cut(step, sender, receiver):
                lost = True
            if lost:
                self.dropped += 1
                continue
            reached.append(receiver)
        return reached

    def deliver(self, step: int) -> dict:
        """Messages due at ``step``, ``{receiver: [payload, ...]}``, by (send step, sender)."""
        out: dict[int, list] = {}
        for _, _, receiver, payload in sorted(self._queue.pop(step, []), key=lambda m: m[:3]):
            out.setdefault(receiver, []).append(payload)
        return out


def check_outages(outages, n_agents: int) -> tuple:
    """``comms.outages`` as ``((first_step, last_step, frozenset(group)), ...)``: each a
    ``[first_step, last_step, [agent ids]]`` with ``0 <= first <= last`` and a group of
    distinct ids in ``[1, n_agents]``.  Raises ValueError naming the outage and the bound."""
    out = []
    for k, item in enumerate(outages):
        try:
            first, last, group = item
            first, last = int(first), int(last)
            ids = [int(j) for j in group]
        except (TypeError, ValueError):
            raise ValueError(
                f'comms.outages[{k}] must be [first_step, last_step, [agent ids]], got {item!r}'
            ) from None
        if not 0 <= first <= last:
            raise ValueError(
                f'comms.outages[{k}]: steps must satisfy 0 <= first <= last, got {first}, {last}'
            )
        if not ids or len(set(ids)) != len(ids) or not all(1 <= j <= n_agents for j in ids):
            raise ValueError(
                f'comms.outages[{k}]: the group must be distinct agent ids in [1, {n_agents}], '
                f'got {ids}'
            )
        out.append((first, last, frozenset(ids)))
    return tuple(out)
