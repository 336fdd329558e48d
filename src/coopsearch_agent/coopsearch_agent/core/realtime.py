"""Realtime mode (``timing.mode: realtime``), without ROS: a team that keeps up with the clock.

In realtime the simulator advances every ``1 / rate_hz`` seconds whether or not every agent has
answered.  An agent slower than that must not work through every step it missed (each decision
would come later than the one before, and every action would arrive after its step), and the
simulator must not throw away the actions of an agent that is merely late:

* the agent decides on the NEWEST complete step (:func:`newest`): the readings and inboxes of
  the steps it passes over are fused into that one decision, so nothing it was told is lost,
  and the steps it skipped are counted;
* the simulator keeps, per agent, the newest action that came too late for its step
  (:class:`HeldActions`) and flies the agent along that action's plan: at step ``s`` the turn
  ``plan[s - k]`` of the plan made at step ``k`` (what a real robot does with the last command
  it got), straight once the plan runs out.  Targets declared in a late action are declared
  once, when it is first used.

Lockstep never uses either: there every step is decided and every action is on time.
"""

from __future__ import annotations

from dataclasses import dataclass

from coopsearch_agent.core.lockstep import StepInputs


@dataclass(frozen=True)
class Backlog:
    """What :func:`newest` makes of the complete steps an agent has waiting."""

    step: int  # the newest step: the one to decide
    state: object  # its state (the pose to plan from)
    readings: tuple  # the readings of every waiting step, in step order
    inbox: tuple  # the shares of every waiting step's inbox, in step order
    skipped: int  # how many older steps are passed over without a decision of their own


def newest(ready: list[StepInputs]) -> Backlog:
    """One decision for the complete steps ``ready`` (ascending, as
    :meth:`~coopsearch_agent.core.lockstep.StepAssembler.pop_complete` releases them): the
    newest step's state, with every step's reading and inbox."""
    if not ready:
        raise ValueError('ready must hold at least one complete step, got none')
    steps = [r.step for r in ready]
    if steps != sorted(set(steps)):
        raise ValueError(f'ready must be in ascending step order without repeats, got {steps}')
    last = ready[-1]
    return Backlog(
        step=last.step,
        state=last.state,
        readings=tuple(r.reading for r in ready),
        inbox=tuple(s for r in ready for s in r.inbox),
        skipped=len(ready) - 1,
    )


class HeldActions:
    """Simulator side: each agent's newest action that arrived after its step had passed.

    An action is ``(step, plan, found)``: the step ``k`` it was decided at, its plan of turns
    (``plan[0]`` is the turn at ``k``) and the targets it declares found.
    """

    def __init__(self):
        self._held: dict[int, tuple] = {}
        self._on_time: dict[int, int] = {}  # agent id -> the newest step it answered in time
        #: agent id -> steps flown on a held plan (a turn the agent did send, just late)
        self.applied: dict[int, int] = {}

    def hold(self, agent_id: int, step: int, plan, found) -> bool:
        """Keep agent ``agent_id``'s late action of ``step`` if it is newer than the one held;
        True if kept."""
        if isinstance(step, bool) or not isinstance(step, int) or step < 0:
            raise ValueError(f'step must be an int >= 0, got {step!r}')
        plan = tuple(int(t) for t in plan)
        if any(t not in (-1, 0, 1) for t in plan):
            raise ValueError(f'plan must hold turns -1, 0 or +1, got {list(plan)}')
        held = self._held.get(agent_id)
        if (held is not None and held[0] >= step) or self._on_time.get(agent_id, -1) >= step:
            return False
        self._held[agent_id] = (step, plan, tuple(found))
        return True

    def take(self, agent_id: int, step: int) -> tuple:
        """``(turn, found)`` for agent ``agent_id`` at ``step`` from its held action: the turn
        its plan has for ``step`` (None when nothing is held, or the plan ended before
        ``step``) and the targets that action declares (returned once, then cleared)."""
        held = self._held.get(agent_id)
        if held is None:
            return None, ()
        k, plan, found = held
        if found:
            self._held[agent_id] = (k, plan, ())
        j = step - k
        if not 0 <= j < len(plan):
            return None, found
        self.applied[agent_id] = self.applied.get(agent_id, 0) + 1
        return plan[j], found

    def on_time(self, agent_id: int, step: int) -> None:
        """Agent ``agent_id`` answered ``step`` in time: what is held for it is older, and so
        is every late action still to come for a step up to ``step``."""
        self._on_time[agent_id] = max(step, self._on_time.get(agent_id, -1))
        self._held.pop(agent_id, None)
