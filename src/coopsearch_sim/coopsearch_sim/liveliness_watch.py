"""Which agents a lockstep simulator declares failed (``timing.failure``), for every simulator.

``liveliness`` (the default): each agent's node holds a writer on ``/agent_<id>/alive``
(``coopsearch_agent.node_main.offer_liveliness``) that never publishes; its DDS liveliness,
asserted by the middleware's own threads whatever the planner does, and its matching tell the
simulator the process lives.  An agent is failed once fewer writers than its processes (two
for a wheeled robot: its agent and its ``wmr_node``) have been alive for
``timing.liveliness_lease_s`` of the mission clock
(:class:`~coopsearch_agent.core.lockstep.Liveliness`), never for a slow decision.  An agent
whose nodes offer no such writer (a node of the user's own) is held to the ``silence`` rule,
which the mission may also choose for all: failed when silent for ``timing.agent_timeout_s``.
"""

from __future__ import annotations

from rclpy.event_handler import SubscriptionEventCallbacks
from std_msgs.msg import Empty

from coopsearch_agent import qos, topics
from coopsearch_agent.core.lockstep import Liveliness


class AgentLiveliness:
    """A simulator's watch over its agents' processes.

    Parameters
    ----------
    node : rclpy.node.Node
        The simulator node (the subscriptions are its).
    processes : dict
        ``{agent id: how many nodes offer its liveliness}`` (1, or 2 for a wheeled robot).
    timing : TimingConfig
        The mission's timing section (``failure``, ``liveliness_lease_s``, ``agent_timeout_s``).
    clock : callable
        The mission clock [s] (monotonic, paused time left out).
    """

    def __init__(self, node, processes: dict, timing, clock):
        self.by_liveliness = timing.failure == 'liveliness'
        self.lease_s = timing.liveliness_lease_s
        self.timeout_s = timing.agent_timeout_s
        self.core = Liveliness(self.lease_s)
        self._processes = {int(i): int(n) for i, n in processes.items()}
        self._counts: dict[int, list] = {}  # agent -> [alive writers, matched writers]
        self._clock = clock
        if not self.by_liveliness:
            return
        for i in self._processes:
            qos.subscription(
                node,
                Empty,
                f'{topics.agent_ns(i)}/{topics.ALIVE}',
                lambda _msg: None,  # nothing is sent
                qos.with_liveliness(qos.CLOCK, self.lease_s),
                event_callbacks=SubscriptionEventCallbacks(
                    liveliness=lambda info, i=i: self.changed(i, alive=info.alive_count),
                    matched=lambda info, i=i: self.changed(i, matched=info.current_count),
                ),
            )

    def changed(self, i: int, alive: int | None = None, matched: int | None = None) -> None:
        """Agent ``i``'s ``alive`` writers changed: how many are alive (a killed or stopped
        process loses it within the lease) or matched (one that exits takes its writer away at
        once).  Fewer live than its processes counts as none."""
        counts = self._counts.setdefault(i, [0, 0])
        if alive is not None:
            counts[0] = int(alive)
        if matched is not None:
            counts[1] = int(matched)
        live = min(counts)
        self.core.update(i, live if live >= self._processes.get(i, 1) else 0, self._clock())

    def failed(self, live_ids, silent) -> list:
        """``[(agent id, why), ...]`` ascending: the agents of ``live_ids`` to declare failed
        now, given those a barrier finds ``silent`` (after ``timing.agent_timeout_s``)."""
        gone = self.core.gone(live_ids, self._clock()) if self.by_liveliness else ()
        offered = self.core.seen if self.by_liveliness else frozenset()
        out = set(gone) | {i for i in silent if i not in offered}
        return [
            (
                i,
                f'without a live process for {self.lease_s} s'
                if i in gone
                else f'silent for {self.timeout_s} s',
            )
            for i in sorted(out)
        ]
