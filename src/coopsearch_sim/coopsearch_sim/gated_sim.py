"""What the simulator nodes of chapters 4 to 6 share: the start gate's state, the drop counter
of refused inputs and the agents' READY on their ``agent_state`` topics (chapters 5 and 6,
:class:`GatedSim`), and the robots' commands in lockstep (chapters 4 and 6,
:class:`CommandInput`).

A node using :class:`GatedSim` sets ``self.gate`` (a
:class:`~coopsearch_agent.core.lockstep.StartGate` of the team's ids), ``self.dropped`` (a
``Counter`` of ``(input, reason)``), ``self.last_drop`` (a dict) and ``self.drop_count`` (0)
before its first callback (:func:`~coopsearch_agent.readers.count_drop`).
"""

from __future__ import annotations

from coopsearch_agent import conversions as conv
from coopsearch_agent import wmr_conversions as wconv
from coopsearch_agent.core.lockstep import Start
from coopsearch_agent.readers import Refused, count_drop
from coopsearch_msgs.msg import AgentState

#: Drop warnings are throttled to one per this many seconds.
WARN_PERIOD_S = 5.0


class GatedSim:
    """Mixin of an rclpy ``Node`` (module docstring)."""

    @property
    def started(self) -> bool:
        return self.gate.state is Start.OPEN

    def _drop(self, kind: str, why, detail: str) -> None:
        count_drop(self, kind, why, detail, WARN_PERIOD_S)

    def _on_agent_state(self, i: int, msg: AgentState) -> None:
        if msg.agent_id != i:
            return self._drop(
                'state', Refused.WRONG_AGENT, f'state on /agent_{i} claims agent {msg.agent_id}'
            )
        if msg.mode == AgentState.MODE_READY and self.gate.ready(i):
            self.get_logger().info(
                f'agent {i} ready ({len(self.gate.ready_ids)}/{len(self.gate.ids)})'
            )


class CommandInput:
    """Mixin of a simulator node that takes its robots' commands in lockstep: ``cmd_vel`` of a
    wheeled robot (through its ``wmr_node``) or a double integrator's ``accel_cmd`` (the node's
    own ``_on_accel``), gathered in ``self.commands`` (a
    :class:`~coopsearch_agent.core.lockstep.CommandBarrier`); when all have come in the phase
    ``COMMAND_PHASE``, ``self._integrate()``, unless the operator has paused the mission
    (``self.control``, :mod:`coopsearch_sim.mission_services`: the node integrates on resume).
    Refused inputs go to ``self._drop(kind, why, detail)``."""

    #: The value of ``self.phase`` in which the step waits for its commands.
    COMMAND_PHASE = 'commands'

    def _on_cmd_vel(self, i: int, msg) -> None:
        try:
            stamp_ns, v, w = wconv.twist_from_msg(msg)
        except conv.ConversionError as exc:
            return self._drop('cmd_vel', Refused.MALFORMED, f'cmd_vel on /agent_{i}: {exc}')
        self._add_command(i, stamp_ns, (v, w))

    def _add_command(self, i: int, stamp_ns: int, value) -> None:
        drop = self.commands.add(i, stamp_ns, value)
        if drop is not None:
            return self._drop('command', drop.why, str(drop))
        if self.phase == self.COMMAND_PHASE and self.commands.complete and not self.control.paused:
            self._integrate()
