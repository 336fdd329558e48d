"""Mission control on every simulator node: the operator's ``std_srvs/Trigger`` services
``/mission/pause``, ``/mission/resume``, ``/mission/abort`` and ``/mission/recall``
(:data:`~coopsearch_sim.core.control.SERVICES`; ``coopsearch mission`` calls them), and the
mission itself on ``/mission/config`` (:meth:`MissionServices._publish_mission`).  Every
simulator also publishes whether it is paused on the latched ``/mission/paused``
(``std_msgs/Bool``; ``MissionStatus`` has no paused state), after every request it takes, so
that ``coopsearch launch`` leaves the paused time out of its own deadline.

:class:`MissionServices` is a mixin of an rclpy ``Node``.  The node calls
:meth:`~MissionServices._offer_mission_control` in its constructor once ``self.monotonic`` (its
injectable monotonic clock) is set, and provides:

* ``started``: the start gate has opened;
* ``_mission_progress() -> (MissionState, step)``: what a request is judged on, the mission's
  state and the step its status shows;
* ``_apply_request(request) -> str``: apply a taken resume, abort or recall to the world (a
  taken pause needs nothing: the node's loop checks ``self.control.paused``), returning text to
  add to the reply.

:class:`~coopsearch_sim.core.control.MissionControl` decides, the node applies.  While paused
the node advances no step, and its watchdog runs on ``self.control.mission_time(now)``, a clock
that stands still while paused.
"""

from __future__ import annotations

from std_msgs.msg import Bool, String
from std_srvs.srv import Trigger

from coopsearch_agent import qos, topics
from coopsearch_agent.mission_io import dump_mission
from coopsearch_sim.core.control import SERVICES, MissionControl, Request

#: Steps (or control ticks) of a recall's flight home per timer period of the chapter 4 to 6
#: simulators: the flight waits for no agent, and ten steps keep a burst of messages on each
#: topic far inside its history (``qos.STEP_DEPTH``), so a recorder misses none; at the 50 ms
#: period that is 200 steps a second (20 s of a 0.1 s control step in one second).
RECALL_STEPS_PER_POLL = 10


class MissionServices:
    """Mixin of a simulator node (module docstring)."""

    def _offer_mission_control(self, recall_refusal: str | None = None) -> None:
        """Create ``self.control`` and the four services.  ``recall_refusal``: why this
        simulator cannot fly its team home (its recall requests are refused with it)."""
        #: The operator's requests; its clock (paused time left out) is the watchdog's.
        self.control = MissionControl(self.monotonic(), recall_refusal)
        self.control_services = [
            self.create_service(
                Trigger, name, lambda _req, response, r=r: self._on_request(r, response)
            )
            for r, name in SERVICES.items()
        ]
        self.pub_paused = qos.publisher(self, Bool, topics.PAUSED, qos.LATCHED)
        self.pub_paused.publish(Bool(data=False))

    def _mission_clock(self) -> float:
        """The mission's clock [s]: monotonic, the paused time left out (the watchdogs')."""
        return self.control.mission_time(self.monotonic())

    def _publish_mission(self, mission) -> None:
        """The mission this simulator runs, as the YAML of ``config.yaml``, on the latched
        ``/mission/config`` (``std_msgs/String``): a bag then describes its own mission, and
        tools (``coopsearch render``) need nothing beside it."""
        self.pub_mission = qos.publisher(self, String, topics.MISSION_CONFIG, qos.LATCHED)
        self.pub_mission.publish(String(data=dump_mission(mission)))

    def _on_request(self, request: Request, response):
        """A mission control service: the core decides, the node applies."""
        state, step = self._mission_progress()
        reply = self.control.request(request, self.monotonic(), self.started, state, step)
        message = reply.message
        if reply.success:
            self.pub_paused.publish(Bool(data=self.control.paused))  # a request may change it
            message += self._apply_request(request)
        # one call site per severity: rclpy refuses a call site that changes its severity
        if reply.success:
            self.get_logger().info(f'{request.value}: {message}')
        else:
            self.get_logger().warning(f'{request.value} refused: {message}')
        response.success, response.message = reply.success, message
        return response
