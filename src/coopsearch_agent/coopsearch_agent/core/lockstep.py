"""The lockstep protocol, without ROS: the agent's step assembly and the simulator's barrier.

In lockstep mode (``timing.mode: lockstep``) a distributed run is deterministic because
every process acts on whole steps only:

1. The simulator publishes, to every live agent, three inputs for step ``k``: the agent's state,
   its sensor reading and its inbox (the teammates' shares the channel delivers at ``k``).
   They travel on three topics, so they arrive in any relative order, and in realtime mode the
   inputs of ``k + 1`` may arrive before those of ``k`` are complete.
   :class:`StepAssembler` buffers them by step and releases complete steps in step order,
   several at once when a late input completes a backlog (catch-up).
2. Each agent answers with an action and a share for ``k``.  :class:`StepBarrier` collects them
   for the live agents and says when all have answered; then the simulator advances to
   ``k + 1``.  An agent silent for longer than ``timing.agent_timeout_s`` since the step began
   is reported by :meth:`StepBarrier.silent`; the simulator declares it failed and goes on
   without it.
3. Before step 0, :class:`StartGate` waits until every agent has reported READY and the
   simulator's publishers are matched, or gives up after ``timing.start_timeout_s``.

An input that does not fit the protocol is refused with a :class:`Drop` saying which input it
was and why (stale, too far ahead, a duplicate, before the start, after the end, from an agent
declared failed); the caller logs and counts it.  Nothing is applied twice and nothing is
applied out of order.

Time: this module never reads a clock.  The callers pass ``now_s``, monotonic seconds from a
clock of their choice (the nodes use :func:`time.monotonic`, tests a fake one), so the
timeouts are testable without waiting.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

#: How far ahead of the step being assembled an agent buffers input.  The simulator never runs
#: ahead in lockstep and a realtime backlog of this many steps means the agent cannot keep up
#: anyway; the bound keeps a corrupt step number from growing the buffer without limit.
MAX_STEPS_AHEAD = 1000

#: The inputs an agent needs for one step, in the order :class:`StepInputs` holds them.
AGENT_INPUTS = ('state', 'reading', 'inbox')
#: What the simulator needs from every live agent at each step.
SIM_INPUTS = ('action', 'share')


class Why(enum.Enum):
    """Why an input was refused."""

    STALE = 'is stale'
    AHEAD = 'is too far ahead'
    DUPLICATE = 'is a duplicate'
    NOT_STARTED = 'arrived before the start'
    OVER = 'arrived after the end'
    FAILED = 'comes from an agent declared failed'


@dataclass(frozen=True)
class Drop:
    """One refused input: ``what`` ('state', 'action from agent 2', ...) for ``step``, and why.

    ``expecting`` is the step the receiver was at (None before the start and after the end).
    """

    what: str
    step: int
    why: Why
    expecting: int | None = None

    def __str__(self) -> str:
        at = '' if self.expecting is None else f' (expecting step {self.expecting})'
        return f'{self.what} for step {self.step} {self.why.value}{at}'


@dataclass(frozen=True)
class StepInputs:
    """Everything an agent needs to decide at ``step``, as the caller added it."""

    step: int
    state: object  # the node's (x, y, heading_index) [cells]
    reading: object  # coopsearch_agent.core.types.Reading
    inbox: object  # tuple of coopsearch_agent.core.types.Share


def _check_step(step) -> int:
    if isinstance(step, bool) or not isinstance(step, int) or step < 0:
        raise ValueError(f'step must be an int >= 0, got {step!r}')
    return step


def _check_kind(kind, allowed: tuple) -> str:
    if kind not in allowed:
        raise ValueError(f'kind must be one of {", ".join(allowed)}, got {kind!r}')
    return kind


class StepAssembler:
    """Agent side: one state, one reading and one inbox per step, released in step order.

    Parameters
    ----------
    first_step : int
        The first step to assemble (0 for a mission from the start).
    max_ahead : int
        Inputs more than this many steps beyond the step being assembled are refused.
    floating : bool
        Start at the earliest step heard (at or after ``first_step``) rather than at
        ``first_step``: a process that subscribes without history (volatile) and starts in a
        running mission first hears the step it is sent then, whichever it is.  Until the
        earliest step buffered is complete, input of any step from ``first_step`` on is
        taken, of at most ``max_ahead`` different steps; then the assembly goes on in order
        from that step (:attr:`next_step` stays ``first_step`` until then).
    """

    def __init__(
        self, first_step: int = 0, max_ahead: int = MAX_STEPS_AHEAD, *, floating: bool = False
    ):
        _check_step(first_step)
        if isinstance(max_ahead, bool) or not isinstance(max_ahead, int) or max_ahead < 1:
            raise ValueError(f'max_ahead must be an int >= 1, got {max_ahead!r}')
        if not isinstance(floating, bool):
            raise ValueError(f'floating must be a bool, got {floating!r}')
        self._next = first_step
        self._max_ahead = max_ahead
        self._floating = floating
        self._pending: dict[int, dict] = {}

    @property
    def floating(self) -> bool:
        """True until the first step of a floating assembler completes."""
        return self._floating

    @property
    def next_step(self) -> int:
        """The step that will be released next."""
        return self._next

    @property
    def pending_steps(self) -> tuple:
        """The steps with buffered input, ascending."""
        return tuple(sorted(self._pending))

    def add(self, kind: str, step: int, value) -> Drop | None:
        """Buffer input ``kind`` (one of :data:`AGENT_INPUTS`) of ``step``; a Drop if refused.

        A refused input leaves the assembler unchanged.
        """
        _check_kind(kind, AGENT_INPUTS)
        _check_step(step)
        if step < self._next:
            return Drop(kind, step, Why.STALE, self._next)
        if self._floating:
            if step not in self._pending and len(self._pending) >= self._max_ahead:
                return Drop(kind, step, Why.AHEAD, self._next)
        elif step > self._next + self._max_ahead:
            return Drop(kind, step, Why.AHEAD, self._next)
        slot = self._pending.setdefault(step, {})
        if kind in slot:
            return Drop(kind, step, Why.DUPLICATE, self._next)
        slot[kind] = value
        return None

    def pop_complete(self) -> list[StepInputs]:
        """The complete steps from :attr:`next_step` on, in order, removed from the buffer.

        Stops at the first step that misses an input, so a step is never released before
        the ones it follows.
        """
        if self._floating:
            earliest = min(self._pending, default=None)
            if earliest is None or len(self._pending[earliest]) < len(AGENT_INPUTS):
                return []
            self._next, self._floating = earliest, False
        out = []
        while len(self._pending.get(self._next, ())) == len(AGENT_INPUTS):
            slot = self._pending.pop(self._next)
            out.append(StepInputs(self._next, slot['state'], slot['reading'], slot['inbox']))
            self._next += 1
        return out


class Start(enum.Enum):
    """What :meth:`StartGate.poll` found."""

    WAITING = 'waiting'
    OPEN = 'open'
    TIMED_OUT = 'timed out'


class StartGate:
    """Simulator side: the mission starts when every agent is READY and the topics are matched.

    Parameters
    ----------
    ids : sequence of int
        The agents of the mission (1-based ids).
    start_timeout_s : float
        Give up when the gate is still shut this long after ``now_s`` [s], > 0.
    now_s : float
        The caller's monotonic time at creation [s].
    """

    def __init__(self, ids, start_timeout_s: float, now_s: float):
        self.ids = tuple(int(i) for i in ids)
        if not self.ids:
            raise ValueError('ids must name at least one agent, got none')
        if not start_timeout_s > 0:
            raise ValueError(f'start_timeout_s must be > 0, got {start_timeout_s!r}')
        if not math.isfinite(now_s):
            raise ValueError(f'now_s must be finite, got {now_s!r}')
        self.start_timeout_s = float(start_timeout_s)
        self._t0 = float(now_s)
        self._ready: set[int] = set()
        self.state = Start.WAITING

    @property
    def ready_ids(self) -> tuple:
        return tuple(sorted(self._ready))

    @property
    def all_ready(self) -> bool:
        return len(self._ready) == len(self.ids)

    def ready(self, agent_id: int) -> bool:
        """Note that ``agent_id`` reported READY; True the first time it does."""
        if agent_id not in self.ids:
            raise ValueError(f'agent_id must be one of {list(self.ids)}, got {agent_id!r}')
        if agent_id in self._ready:
            return False
        self._ready.add(agent_id)
        return True

    def poll(self, now_s: float, matched: bool) -> Start:
        """Open the gate if every agent is ready and ``matched`` (the caller's publishers have
        their subscribers), time out after ``start_timeout_s``; once decided, stays decided."""
        if self.state is Start.WAITING:
            if self.all_ready and matched:
                self.state = Start.OPEN
            elif now_s - self._t0 > self.start_timeout_s:
                self.state = Start.TIMED_OUT
        return self.state


class StepBarrier:
    """Simulator side: each live agent's action and share for the current step.

    Between :meth:`begin` and :meth:`take` the barrier collects the inputs of one step;
    before the first :meth:`begin` and after :meth:`end` it refuses everything.

    Parameters
    ----------
    agent_timeout_s : float
        A live agent that has not delivered every input this long after :meth:`begin` is
        :meth:`silent` [s], > 0 (``math.inf``: never).
    kinds : tuple of str
        The inputs each live agent delivers per step (chapter 3: an action and a share; a
        chapter 5 step has two phases, one barrier each: the shares, then the actions).
    """

    def __init__(self, agent_timeout_s: float, kinds: tuple = SIM_INPUTS):
        if not agent_timeout_s > 0:
            raise ValueError(f'agent_timeout_s must be > 0, got {agent_timeout_s!r}')
        if not kinds or len(set(kinds)) != len(kinds):
            raise ValueError(f'kinds must name distinct inputs, got {kinds!r}')
        self.agent_timeout_s = float(agent_timeout_s)
        self.kinds = tuple(kinds)
        self.step: int | None = None
        self._live: tuple = ()
        self._failed: set[int] = set()
        self._t0 = 0.0
        self._t0_of: dict[int, float] = {}  # agents whose clock started later than the step
        self._got: dict[str, dict] = {kind: {} for kind in self.kinds}
        self._over = False

    def begin(self, step: int, live_ids, now_s: float) -> None:
        """Start collecting ``step`` from ``live_ids`` at ``now_s`` [s]."""
        _check_step(step)
        if not math.isfinite(now_s):
            raise ValueError(f'now_s must be finite, got {now_s!r}')
        self.step = step
        self._live = tuple(sorted(int(i) for i in live_ids))
        self._t0 = float(now_s)
        self._t0_of.clear()
        for got in self._got.values():
            got.clear()

    def start_clock(self, agent_id: int, now_s: float) -> None:
        """Agent ``agent_id``'s wait for this step starts at ``now_s`` [s] instead of at
        :meth:`begin` (its inputs were held back: the sequential decision order); ``math.inf``
        holds it, never silent until its clock is started again."""
        if agent_id not in self._live:
            raise ValueError(f'agent_id must be one of {list(self._live)}, got {agent_id!r}')
        if math.isnan(now_s):
            raise ValueError(f'now_s must be a number, got {now_s!r}')
        self._t0_of[int(agent_id)] = float(now_s)

    def end(self) -> None:
        """The mission is over: refuse every further input."""
        self._over = True

    @property
    def live_ids(self) -> tuple:
        return self._live

    def add(self, kind: str, agent_id: int, step: int, value) -> Drop | None:
        """Keep input ``kind`` (one of :attr:`kinds`) of ``agent_id`` for ``step``; a Drop
        if refused (the barrier is then unchanged)."""
        _check_kind(kind, self.kinds)
        _check_step(step)
        what = f'{kind} from agent {agent_id}'
        if self._over:
            return Drop(what, step, Why.OVER)
        if self.step is None:
            return Drop(what, step, Why.NOT_STARTED)
        if agent_id in self._failed:
            return Drop(what, step, Why.FAILED, self.step)
        if step < self.step:
            return Drop(what, step, Why.STALE, self.step)
        if step > self.step:
            return Drop(what, step, Why.AHEAD, self.step)
        if agent_id not in self._live:
            raise ValueError(f'agent_id must be one of {list(self._live)}, got {agent_id!r}')
        got = self._got[kind]
        if agent_id in got:
            return Drop(what, step, Why.DUPLICATE, self.step)
        got[agent_id] = value
        return None

    @property
    def complete(self) -> bool:
        """Every live agent has delivered every input of the current step."""
        return (
            self.step is not None
            and not self._over
            and all(set(self._live) <= got.keys() for got in self._got.values())
        )

    def silent(self, now_s: float) -> tuple:
        """The live agents still missing an input more than ``agent_timeout_s`` after the step
        began, or after their own clock started (:meth:`start_clock`), ascending."""
        if self.step is None or self._over:
            return ()
        return tuple(
            i
            for i in self._live
            if now_s - self._t0_of.get(i, self._t0) > self.agent_timeout_s
            and any(i not in got for got in self._got.values())
        )

    def retire(self, agent_id: int) -> None:
        """Take a failed agent out: what it delivered for this step is discarded and its later
        inputs are refused."""
        self._failed.add(agent_id)
        self._live = tuple(i for i in self._live if i != agent_id)
        for got in self._got.values():
            got.pop(agent_id, None)

    def take(self) -> tuple:
        """One ``{agent_id: value}`` per kind, in :attr:`kinds` order (``(actions, shares)`` by
        default), ascending by id; the barrier is emptied (call :meth:`begin` for the next
        step)."""
        out = tuple({i: got[i] for i in sorted(got)} for got in self._got.values())
        for got in self._got.values():
            got.clear()
        return out


class CommandBarrier:
    """Simulator side of a chapter 4 control step: every live service agent's commands.

    A control step ``tick`` covers the stamps ``[t_k, t_k + dt)`` [ns].  A double integrator
    sends one ``accel_cmd`` stamped ``t_k``; a wheeled robot's WMR node sends ``n`` ``cmd_vel``
    substeps stamped ``t_k + j dt / n``.  The step is complete when every live agent has sent
    exactly its expected number of distinct stamps.

    Parameters
    ----------
    agent_timeout_s : float
        A live agent still missing commands this long after :meth:`begin` is :meth:`silent`.
    """

    def __init__(self, agent_timeout_s: float):
        if not agent_timeout_s > 0:
            raise ValueError(f'agent_timeout_s must be > 0, got {agent_timeout_s!r}')
        self.agent_timeout_s = float(agent_timeout_s)
        self.tick: int | None = None
        self._expected: dict[int, int] = {}
        self._got: dict[int, dict] = {}
        self._failed: set[int] = set()
        self._window = (0, 0)
        self._t0 = 0.0
        self._over = False

    def begin(self, tick: int, start_ns: int, dt_ns: int, expected: dict, now_s: float) -> None:
        """Collect ``tick`` (stamps in ``[start_ns, start_ns + dt_ns)``) with ``expected``:
        ``{agent_id: number of messages}`` of the live agents."""
        _check_step(tick)
        if dt_ns <= 0 or any(n < 1 for n in expected.values()):
            raise ValueError(f'dt_ns must be > 0 and every count >= 1, got {dt_ns}, {expected}')
        self.tick = tick
        self._window = (int(start_ns), int(start_ns) + int(dt_ns))
        self._expected = {int(i): int(n) for i, n in expected.items() if i not in self._failed}
        self._got = {i: {} for i in self._expected}
        self._t0 = float(now_s)

    def end(self) -> None:
        self._over = True

    def add(self, agent_id: int, stamp_ns: int, value) -> Drop | None:
        what = f'command from agent {agent_id}'
        lo, hi = self._window
        if self._over:
            return Drop(what, self.tick or 0, Why.OVER)
        if self.tick is None:
            return Drop(what, 0, Why.NOT_STARTED)
        if agent_id in self._failed:
            return Drop(what, self.tick, Why.FAILED, self.tick)
        if stamp_ns < lo:
            return Drop(what, self.tick, Why.STALE, self.tick)
        if stamp_ns >= hi:
            return Drop(what, self.tick, Why.AHEAD, self.tick)
        got = self._got.get(agent_id)
        if got is None:
            raise ValueError(f'agent_id must be one of {sorted(self._got)}, got {agent_id!r}')
        if stamp_ns in got or len(got) >= self._expected[agent_id]:
            return Drop(what, self.tick, Why.DUPLICATE, self.tick)
        got[int(stamp_ns)] = value
        return None

    @property
    def complete(self) -> bool:
        return (
            self.tick is not None
            and not self._over
            and all(len(self._got[i]) == n for i, n in self._expected.items())
        )

    def silent(self, now_s: float) -> tuple:
        if self.tick is None or self._over or not now_s - self._t0 > self.agent_timeout_s:
            return ()
        return tuple(i for i, n in sorted(self._expected.items()) if len(self._got[i]) < n)

    def retire(self, agent_id: int) -> None:
        self._failed.add(agent_id)
        self._expected.pop(agent_id, None)
        self._got.pop(agent_id, None)

    def take(self) -> dict:
        """``{agent_id: [value, ...]}`` in stamp order, ascending by id."""
        return {i: [got[s] for s in sorted(got)] for i, got in sorted(self._got.items())}


class PhaseSequencer:
    """Agent side of a step in phases (chapter 5: the observation, then the inbox).

    Each step has one input per phase; an input is released when every earlier (step, phase)
    has been, so the agent senses, shares and decides in order even if its inputs arrive out of
    order.  The simulator only sends a phase after the agents answered the one before, so in
    lockstep the buffer holds at most one input.

    Parameters
    ----------
    phases : tuple of str
        The inputs of one step, in the order they are released.
    first_step, max_ahead : int
        As in :class:`StepAssembler`.
    """

    def __init__(self, phases: tuple, first_step: int = 0, max_ahead: int = MAX_STEPS_AHEAD):
        if not phases or len(set(phases)) != len(phases):
            raise ValueError(f'phases must name distinct inputs, got {phases!r}')
        _check_step(first_step)
        if isinstance(max_ahead, bool) or not isinstance(max_ahead, int) or max_ahead < 1:
            raise ValueError(f'max_ahead must be an int >= 1, got {max_ahead!r}')
        self.phases = tuple(phases)
        self._next = (first_step, 0)
        self._max_ahead = max_ahead
        self._pending: dict[tuple, object] = {}

    @property
    def next_input(self) -> tuple:
        """``(step, phase)`` released next."""
        step, k = self._next
        return step, self.phases[k]

    def add(self, phase: str, step: int, value) -> Drop | None:
        """Buffer input ``phase`` of ``step``; a Drop if refused (then nothing changes)."""
        _check_kind(phase, self.phases)
        _check_step(step)
        key = (step, self.phases.index(phase))
        if key < self._next:
            return Drop(phase, step, Why.STALE, self._next[0])
        if step > self._next[0] + self._max_ahead:
            return Drop(phase, step, Why.AHEAD, self._next[0])
        if key in self._pending:
            return Drop(phase, step, Why.DUPLICATE, self._next[0])
        self._pending[key] = value
        return None

    def pop_ready(self) -> list[tuple]:
        """``[(step, phase, value), ...]`` releasable now, in order, removed from the buffer."""
        out = []
        while self._next in self._pending:
            step, k = self._next
            out.append((step, self.phases[k], self._pending.pop(self._next)))
            self._next = (step, k + 1) if k + 1 < len(self.phases) else (step + 1, 0)
        return out


class Liveliness:
    """Simulator side, ``timing.failure: liveliness``: which agents have lost their process.

    The caller reports, per agent, how many writers of its ``action`` topic are alive (DDS
    liveliness: :meth:`update`).  An agent is :meth:`gone` once none has been alive for longer
    than ``grace_s`` of the caller's clock (the mission time: a pause stops it), so a restarted
    process that is discovered within the grace takes its place unnoticed.  An agent never seen
    alive is never gone (it was READY, so its process exists); one that comes back is alive
    again.  No decision, however slow, makes an agent gone.

    Parameters
    ----------
    grace_s : float
        How long [s] an agent may have no live writer before it is gone, > 0.
    """

    def __init__(self, grace_s: float):
        if not grace_s > 0 or not math.isfinite(grace_s):
            raise ValueError(f'grace_s must be finite and > 0, got {grace_s!r}')
        self.grace_s = float(grace_s)
        self._seen: set[int] = set()
        self._lost_at: dict[int, float | None] = {}  # agent -> since when none alive (None: alive)

    def update(self, agent_id: int, alive_count: int, now_s: float) -> None:
        """Agent ``agent_id`` has ``alive_count`` live writers at ``now_s`` [s]."""
        if isinstance(alive_count, bool) or not isinstance(alive_count, int) or alive_count < 0:
            raise ValueError(f'alive_count must be an int >= 0, got {alive_count!r}')
        if math.isnan(now_s):
            raise ValueError(f'now_s must be a number, got {now_s!r}')
        if alive_count > 0:
            self._seen.add(agent_id)
            self._lost_at[agent_id] = None
        elif agent_id in self._seen and self._lost_at.get(agent_id) is None:
            self._lost_at[agent_id] = float(now_s)

    @property
    def seen(self) -> frozenset:
        """The agents seen alive at least once: their nodes offer liveliness."""
        return frozenset(self._seen)

    def gone(self, ids, now_s: float) -> tuple:
        """The agents of ``ids`` with no live writer for longer than ``grace_s`` at ``now_s``,
        ascending."""
        out = []
        for i in sorted(ids):
            t = self._lost_at.get(i)
            if t is not None and now_s - t > self.grace_s:
                out.append(i)
        return tuple(out)
