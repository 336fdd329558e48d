"""What the chapter 5 and chapter 6 simulator nodes share: the start gate's state, the drop
counter of refused inputs and the agents' READY on their ``agent_state`` topics.

A node using :class:`GatedSim` sets ``self.gate`` (a
:class:`~coopsearch_agent.core.lockstep.StartGate` of the team's ids), ``self.dropped`` (a
``Counter``) and ``self.drop_count`` (0) before its first callback.
"""

from __future__ import annotations

from coopsearch_agent.core.lockstep import Start
from coopsearch_msgs.msg import AgentState

#: Drop warnings are throttled to one per this many seconds.
WARN_PERIOD_S = 5.0


class GatedSim:
    """Mixin of an rclpy ``Node`` (module docstring)."""

    @property
    def started(self) -> bool:
        return self.gate.state is Start.OPEN

    def _drop(self, why: str) -> None:
        self.drop_count += 1
        self.dropped[why] += 1
        self.get_logger().warning(
            f'dropped input: {why} ({self.drop_count} dropped so far)',
            throttle_duration_sec=WARN_PERIOD_S,
        )

    def _on_agent_state(self, i: int, msg: AgentState) -> None:
        if msg.agent_id != i:
            return self._drop(f'state on /agent_{i} claims agent {msg.agent_id}')
        if msg.mode == AgentState.MODE_READY and self.gate.ready(i):
            self.get_logger().info(
                f'agent {i} ready ({len(self.gate.ready_ids)}/{len(self.gate.ids)})'
            )
