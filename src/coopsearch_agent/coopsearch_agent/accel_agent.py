"""What the chapter 4 service agent and the chapter 6 agent node share: both take their own
``odom`` and a per-step ``tick`` from the simulator and answer with ``accel_cmd``.

:class:`AccelAgent` is a mixin of an rclpy ``Node`` holding ``agent_id``, ``mode`` (an
``AgentState`` mode), ``dt_ns``, ``next_tick``, ``odoms`` (stamp -> odometry view),
``dropped`` (a ``Counter`` of ``(input, reason)``), ``last_drop`` (a dict,
:func:`~coopsearch_agent.readers.count_drop`), ``extra`` (subscribers besides the simulator to
wait for), ``sub_odom``, ``sub_tick``, ``pub_accel``, ``pub_state``, ``heartbeat`` and
``_try_tick()``.
"""

from __future__ import annotations

from coopsearch_agent import conversions as conv
from coopsearch_agent import coverage_conversions as cconv
from coopsearch_agent import topics
from coopsearch_agent.core.lockstep import Why
from coopsearch_agent.readers import Refused, count_drop
from coopsearch_msgs.msg import AgentState

#: Drop warnings are throttled to one per this many seconds.
WARN_PERIOD_S = 5.0


class AccelAgent:
    """Mixin (module docstring): drops, odometry, READY heartbeats."""

    #: What the READY log line says the agent waited for.
    READY_NOTE = 'matched with the simulator: READY'

    def _drop(self, kind: str, why, detail: str) -> None:
        count_drop(self, kind, why, detail, WARN_PERIOD_S)

    def _on_odom(self, msg) -> None:
        try:
            view = cconv.odom_view(msg)
        except conv.ConversionError as exc:
            return self._drop('odom', Refused.MALFORMED, f'{topics.ODOM}: {exc}')
        if view.stamp_ns % self.dt_ns or view.stamp_ns < self.next_tick * self.dt_ns:
            why = Refused.INCONSISTENT if view.stamp_ns % self.dt_ns else Why.STALE
            return self._drop(
                'odom', why, f'{topics.ODOM}: stamp {view.stamp_ns} ns is not a pending step'
            )
        self.odoms[view.stamp_ns] = view
        self._try_tick()

    def _ready_to_match(self) -> bool:
        """Anything besides the matched topics the agent needs before READY."""
        return True

    def _matched(self) -> bool:
        subs_ok = all(s.get_publisher_count() >= 1 for s in (self.sub_odom, self.sub_tick))
        return (
            self._ready_to_match()
            and subs_ok
            and self.pub_accel.get_subscription_count() >= 1 + self.extra
            and self.pub_state.get_subscription_count() >= 1 + self.extra
        )

    def _state_msg(self) -> AgentState:
        msg = AgentState(agent_id=self.agent_id, step=self.next_tick, mode=self.mode)
        msg.header.stamp = cconv.ns_to_time(self.next_tick * self.dt_ns)
        msg.header.frame_id = conv.FRAME
        return msg

    def _on_heartbeat(self) -> None:
        if self.mode == AgentState.MODE_STARTING and self._matched():
            self.mode = AgentState.MODE_READY
            self.get_logger().info(self.READY_NOTE)
        if self.mode == AgentState.MODE_READY:
            self.pub_state.publish(self._state_msg())
        elif self.mode != AgentState.MODE_STARTING:
            self.heartbeat.cancel()
