"""Mission control without ROS: the operator's pause, resume, abort and recall requests.

The simulator node offers each request as a ``std_srvs/Trigger`` service
(:data:`SERVICES`); ``coopsearch mission pause|resume|abort|recall`` calls them.
:class:`MissionControl` decides whether a request is taken, with a message saying why not,
and keeps the time the mission has spent paused:

============  ===============================================  =============================
request       taken when the mission is                        effect
============  ===============================================  =============================
``pause``     running (started, not recalled, not over)        no step advances
``resume``    paused                                           the lockstep goes on
``abort``     running or paused, or returning from a recall    ends now (``ABORTED``)
``recall``    running or paused                                flies home (``RETURNING``),
                                                               then ends (``RECALLED``)
============  ===============================================  =============================

Every request is refused before the start (the team is still coming up: the start gate has
its own timeout) and after the end.  A simulator that cannot fly its team home creates its
control with ``recall_refusal``, the reason its recall requests are refused (and nothing else
changes: a paused mission stays paused).  A paused mission holds its lockstep: the simulator
neither advances nor declares a silent agent failed, because its watchdog runs on
:meth:`MissionControl.mission_time`, a monotonic clock that stands still while paused (so
an agent's ``timing.agent_timeout_s`` counts only the time the mission ran).

Nothing here reads a clock: the node passes its monotonic time in.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from coopsearch_sim.core.world import MissionState


class Request(enum.Enum):
    """An operator's request, by its service's last name component."""

    PAUSE = 'pause'
    RESUME = 'resume'
    ABORT = 'abort'
    RECALL = 'recall'


#: Request -> the simulator's service name (``std_srvs/srv/Trigger``).
SERVICES = {r: f'/mission/{r.value}' for r in Request}


@dataclass(frozen=True)
class Reply:
    """What a service answers: ``success`` and a message for the operator."""

    success: bool
    message: str


class MissionControl:
    """The operator's side of one mission (module docstring).

    Parameters
    ----------
    now_s : float
        The caller's monotonic time at creation [s].
    recall_refusal : str, optional
        Why this mission cannot be recalled (None: it can): the message of a refused recall.
    """

    def __init__(self, now_s: float, recall_refusal: str | None = None):
        self._check_now(now_s)
        if recall_refusal is not None and (
            not isinstance(recall_refusal, str) or not recall_refusal.strip()
        ):
            raise ValueError(
                f'recall_refusal must be None or a non-empty reason, got {recall_refusal!r}'
            )
        self.recall_refusal = recall_refusal
        self.paused_at_s: float | None = None  # the caller's time the pause began
        self.paused_total_s = 0.0  # time spent in pauses that have ended [s]
        self.pauses = 0

    @staticmethod
    def _check_now(now_s) -> float:
        if isinstance(now_s, bool) or not isinstance(now_s, (int, float)):
            raise ValueError(f'now_s must be a finite number [s], got {now_s!r}')
        if not math.isfinite(now_s):
            raise ValueError(f'now_s must be a finite number [s], got {now_s!r}')
        return float(now_s)

    @property
    def paused(self) -> bool:
        return self.paused_at_s is not None

    def mission_time(self, now_s: float) -> float:
        """Monotonic time without the pauses [s]: it stands still while paused."""
        now_s = self._check_now(now_s)
        held = self.paused_total_s + (now_s - self.paused_at_s if self.paused else 0.0)
        return now_s - held

    def request(
        self, request: Request, now_s: float, started: bool, state: MissionState, step: int
    ) -> Reply:
        """Take or refuse ``request`` at ``now_s`` for a mission in ``state`` at ``step``
        (``started``: the start gate has opened).  A taken pause or resume changes
        :attr:`paused`; a taken abort or recall ends any pause, and the caller applies it to
        the world (:meth:`MissionSim.abort`, :meth:`MissionSim.recall`).  A refused request
        changes nothing."""
        request = Request(request)
        now_s = self._check_now(now_s)
        state = MissionState(state)
        if not started:
            return Reply(False, 'the mission has not started (the team is still coming up)')
        if state.final:
            return Reply(False, f'the mission is over ({state.name} at step {step})')
        returning = state is MissionState.RETURNING
        if request is Request.PAUSE:
            if returning:
                return Reply(
                    False, f'the team is returning to base (step {step}): only abort stops it'
                )
            if self.paused:
                return Reply(False, f'already paused at step {step}')
            self.paused_at_s = now_s
            self.pauses += 1
            return Reply(True, f'paused at step {step}')
        if request is Request.RESUME:
            if not self.paused:
                what = 'returning to base' if returning else 'running'
                return Reply(False, f'not paused ({what} at step {step})')
            held = self._end_pause(now_s)
            return Reply(True, f'resumed at step {step} after {held:.1f} s paused')
        if request is Request.RECALL and returning:
            return Reply(False, f'already returning to base (step {step})')
        if request is Request.RECALL and self.recall_refusal is not None:
            return Reply(False, f'this mission cannot be recalled: {self.recall_refusal}')
        if self.paused:
            self._end_pause(now_s)
        if request is Request.ABORT:
            return Reply(True, f'aborted at step {step}: the agents stay where they are')
        return Reply(True, f'recalled at step {step}: the agents fly back to their starts')

    def _end_pause(self, now_s: float) -> float:
        held = now_s - self.paused_at_s
        self.paused_total_s += held
        self.paused_at_s = None
        return held
