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

The start gate waits for every agent's liveliness (:meth:`AgentLiveliness.waiting`), at most
``timing.liveliness_lease_s`` once the team is otherwise ready, so that on a loaded machine a
slow first decision is not judged by silence only because discovery had not yet reported the
agent's writer.  An agent still unheard then is one whose nodes offer none: the mission starts
and holds it to the silence rule (logged).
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
        self._waiting_since: float | None = None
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

    def unheard(self) -> list:
        """The agents (ascending) whose liveliness has not been heard yet (none under the
        ``silence`` rule)."""
        if not self.by_liveliness:
            return []
        seen = self.core.seen
        return sorted(i for i in self._processes if i not in seen)

    def waiting(self, now_s: float) -> bool:
        """Start gate: should the mission still wait for an agent's liveliness?

        Call it once the team is otherwise ready, with the gate's clock [s].  True while an
        agent is :meth:`unheard`, for at most ``liveliness_lease_s`` from the first call that
        found one; False at once when every agent has been heard or the rule is ``silence``.
        """
        if not self.unheard():
            return False
        if self._waiting_since is None:
            self._waiting_since = float(now_s)
        return now_s - self._waiting_since < self.lease_s

    def start_note(self) -> str | None:
        """At the start: the agents held to the silence rule because none of their nodes
        offered liveliness in time (a warning for the log), or None."""
        missing = self.unheard()
        if not missing:
            return None
        return (
            f'no liveliness heard from agent(s) {missing} within {self.lease_s} s: '
            f'they are held to the silence rule ({self.timeout_s} s)'
        )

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


def start_waits(now_s: float, *watches: AgentLiveliness) -> bool:
    """Start gate: does any watch still wait for an agent's liveliness
    (:meth:`AgentLiveliness.waiting`)?  Every watch is asked, so that each one's wait starts."""
    return any([w.waiting(now_s) for w in watches])


def warn_unheard(logger, *watches: AgentLiveliness) -> None:
    """At the start: log the agents held to the silence rule
    (:meth:`AgentLiveliness.start_note`)."""
    for w in watches:
        note = w.start_note()
        if note:
            logger.warning(note)
