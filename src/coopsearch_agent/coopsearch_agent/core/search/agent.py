"""One search agent's decision core: fuse readings, detect found targets, plan.

The agent node and the in-process runner both drive this class, so a
distributed run and an in-process run with the same inputs take the same
decisions.  Malformed input is dropped and counted, never applied: :class:`Rejected` names
the reasons (a fixed set, so the counters stay bounded whatever a hostile peer sends).
"""

from __future__ import annotations

import dataclasses
import enum
import time
from collections import Counter

import numpy as np

from coopsearch_agent.core.belief.base import KNOWN_NUMBER
from coopsearch_agent.core.belief.priors import uncertainty_prior
from coopsearch_agent.core.belief.scenario import Belief, detection_rates
from coopsearch_agent.core.mission.schema import Mission
from coopsearch_agent.core.search import tree_kernel
from coopsearch_agent.core.search.cooperation import TEAM_MODES, CoopParams, plan_cooperative
from coopsearch_agent.core.search.delay import DelayEstimate, update_delay_estimate
from coopsearch_agent.core.search.kernel import learn_transition_kernel, load_kernel
from coopsearch_agent.core.search.motion import MotionModel, motion_model
from coopsearch_agent.core.search.planner import (
    MAX_HORIZON,
    dempster_after_look,
    miss_posterior_after_look,
)
from coopsearch_agent.core.search.resync import ReadingLog, check_digest
from coopsearch_agent.core.search.uncertainty import dempster_update
from coopsearch_agent.core.types import Decision, Found, Reading, Share

#: SeedSequence key of the stream that learns the probabilistic transition kernel.
_STREAM_KERNEL = 5

#: How many readings one agent may take per step, for the plausibility window of sequence
#: numbers.  The simulator takes one per step (seq = step + 1); the margin allows a robot's
#: sensor driver a few more.  A reading whose seq jumps further ahead than this many per step
#: since the sender's last reading is refused: accepted, a corrupt seq (2^63, say) would make
#: every later genuine reading of that sender look stale, for good.
MAX_READINGS_PER_STEP = 16
#: How much farther than one step [cells] two consecutive positions of a shared plan may lie:
#: a plan's positions are one move apart exactly (``x + speed cos``, clipped or not, and the
#: metres round trip of the message), so this only absorbs rounding.
PLAN_STEP_SLACK = 1e-6


class Rejected(enum.Enum):
    """Why the core refused an input: the keys of :attr:`AgentCore.dropped`."""

    UNKNOWN_AGENT = 'unknown agent id'
    OWN_AGENT = 'a share with our own agent id'
    NON_FINITE = 'non-finite pose'
    OUTSIDE_GRID = 'pose outside the grid'
    BAD_HEADING = 'heading index out of range'
    FUTURE_STEP = 'a step not reached yet'
    STALE_SEQ = 'duplicate sequence number (a reading already fused)'
    IMPLAUSIBLE_SEQ = 'sequence number beyond the plausible window'
    BAD_READING = 'cells or outcomes that do not fit the maps'
    BAD_FOUND = 'a found target outside the mission'
    BAD_PLAN = "a shared plan the mission's kinematics cannot fly"
    BAD_DIGEST = 'a digest of readings that does not fit the team'


def mission_kernel(mission: Mission, motion: MotionModel):
    """The probabilistic method's transition kernel (3-18): the mission's kernel file, learned
    offline with ``coopsearch kernel``, or else learned here by Monte Carlo from the mission
    seed, so that every agent of the team holds the same one."""
    p = mission.planner
    if p.kernel_file:
        kernel = load_kernel(p.kernel_file)
        kernel.check(motion)
        return kernel
    return learn_transition_kernel(
        motion, np.random.default_rng([mission.seed, _STREAM_KERNEL]), n_samples=p.kernel_samples
    )


def share_problem(
    mission: Mission, s: Share, step: int, belief: Belief | None = None
) -> Rejected | None:
    """Why a share delivered at ``step`` must be dropped whole, or None: an unknown sender, a
    send step not before ``step``, a pose the planner refuses (non-finite, outside the grid, a
    bad heading index), a plan no planner of the mission makes (:func:`_plan_is_flyable`), a
    found target the mission has not (:func:`_declarable`), a reading no agent of the mission
    could have taken (an unknown agent, a step after the share's, a sequence number outside
    ``[1, MAX_READINGS_PER_STEP * (step + 1)]``, a non-finite pose, or with ``belief`` cells
    or outcomes its maps refuse, :meth:`Belief.check`).  A reading is still
    checked against the sequence numbers when it is fused; the intent may leave the grid by a
    step (a plan's forced moves are clipped when it is used).  The simulator relays only
    shares without a problem."""
    g = mission.grid
    if not 1 <= s.agent_id <= mission.agents.count:
        return Rejected.UNKNOWN_AGENT
    if not s.step < step:  # sent at s, delivered at s + 1 + delay
        return Rejected.FUTURE_STEP
    if not (np.isfinite(s.x) and np.isfinite(s.y)):
        return Rejected.NON_FINITE
    if not (0 <= s.x < g.width and 0 <= s.y < g.height):
        return Rejected.OUTSIDE_GRID
    if not 0 <= s.heading_index < mission.agents.n_headings:
        return Rejected.BAD_HEADING
    if not _plan_is_flyable(s, mission.agents.speed):
        return Rejected.BAD_PLAN
    if not all(_declarable(mission, f) for f in s.found):
        return Rejected.BAD_FOUND
    for r in s.readings:
        if not (1 <= r.agent_id <= mission.agents.count and r.step <= s.step):
            return Rejected.BAD_READING
        if not 1 <= r.seq <= MAX_READINGS_PER_STEP * (r.step + 1):
            # numbered from 1, at most MAX_READINGS_PER_STEP a step: a share is refused whole
            # for one beyond, else it would take the place of the genuine share of its step
            return Rejected.IMPLAUSIBLE_SEQ
        if not (np.isfinite(r.x) and np.isfinite(r.y)):
            return Rejected.BAD_READING
        if belief is not None and belief.check(r) is not None:
            return Rejected.BAD_READING
    try:
        check_digest(s.digest, mission.agents.count)
    except (TypeError, ValueError):
        return Rejected.BAD_DIGEST
    return None


#: How far above 1 a declared probability may be: the maps' rounding, not a forgery.
PROBABILITY_SLACK = 1e-9


def _declarable(mission: Mission, f: Found) -> bool:
    """Whether ``f`` could be a declaration of the mission's agents: a target id their belief
    declares (1 to ``targets.count`` when the number of targets is known, else 0: a target of
    unknown kind, ``Belief.detect``), a cell of the grid, a probability in [0, 1] (to
    :data:`PROBABILITY_SLACK`)."""
    g = mission.grid
    if mission.belief.scenario in KNOWN_NUMBER:
        known_id = 1 <= f.target_id <= mission.targets.count
    else:
        known_id = f.target_id == 0
    # a map's probability may round a hair above 1 (a perfect detector: gamma = 1)
    p_ok = 0 <= f.probability <= 1 + PROBABILITY_SLACK
    return known_id and 0 <= f.cell < g.width * g.height and p_ok


def action_problem(mission: Mission, agent_id: int, step: int, found) -> Rejected | None:
    """Why agent ``agent_id``'s action of ``step`` that declares ``found`` (:class:`Found`)
    must be refused whole, or None: a declaration of a target the mission has not, at a cell
    outside its grid (:func:`_declarable`), or not this agent's of this step (its planner
    declares at the step it decides).  The simulator refuses such an action, and the results
    rebuild ignores it."""
    for f in found:
        if not _declarable(mission, f) or f.agent_id != agent_id or f.step != step:
            return Rejected.BAD_FOUND
    return None


def _plan_is_flyable(s: Share, speed: float) -> bool:
    """Whether a share's plan could be a planner's: at most :data:`MAX_HORIZON` turns and
    positions, and every position one step (``speed`` [cells]) from the one before, starting
    at the sender's pose.  A position farther out would make the ``intent`` cooperation sweep
    the segment to it, cell by cell: one at 1e9 cells asks for gigabytes."""
    if len(s.plan) > MAX_HORIZON or len(s.intent) > MAX_HORIZON:
        return False
    if not s.intent:
        return True
    path = np.vstack([[s.x, s.y], np.asarray(s.intent, dtype=float).reshape(-1, 2)])
    return bool(np.all(np.hypot(*np.diff(path, axis=0).T) <= speed + PLAN_STEP_SLACK))


def decision_share(share: Share) -> Share:
    """What a predecessor tells its successors within a step when agents decide in id order
    (``planner.decision_order: sequential``): its pose, its turn and its plan, without the
    readings, found targets and digest its regular share carries through the channel's
    delay."""
    return dataclasses.replace(share, readings=(), found=(), digest=())


def is_decision_share(s: Share) -> bool:
    return not s.readings and not s.found and not s.digest


class AgentCore:
    """The decision core of agent ``agent_id`` (1-based) for one mission."""

    def __init__(self, mission: Mission, agent_id: int):
        if not 1 <= agent_id <= mission.agents.count:
            raise ValueError(f'agent_id must be in [1, {mission.agents.count}], got {agent_id!r}')
        self.mission = mission
        self.agent_id = agent_id
        self.motion = motion_model(mission)
        self.maps = Belief(mission)
        self.n_real = mission.targets.count
        self.found: dict[tuple, Found] = {}  # (target_id, cell if target_id == 0 else -1) -> Found
        c = mission.comms
        #: Every reading fused, by (sender, seq): duplicates are refused, and the readings a
        #: teammate lacks are resent from here (core.search.resync).
        self.log = ReadingLog(c.resync_window)
        self.last_seq_step: dict[int, int] = {}  # the step of each sender's highest seq
        self.resync = c.resync
        #: teammate -> (the step of its share, its digest): what it had fused by then
        self.peer_digests: dict[int, tuple] = {}
        self._resent: dict[tuple, int] = {}  # (sender, seq) -> the step it was last resent
        self.resent = 0  # readings resent so far
        self.step: int | None = None  # the step being decided (None before the first)
        self.teammates: dict[int, Share] = {}
        self.dropped: Counter = Counter()  # Rejected -> count
        self.applied = 0
        p = mission.planner
        self.sequential = p.decision_order == 'sequential'
        self.horizon = 1 if p.kind == 'greedy' else p.T
        self.coop = CoopParams(
            mode=p.cooperation, alpha=p.alpha, beta=p.beta, gain_k=p.K, intent_gain_k=p.K_intent
        )
        b = mission.belief
        self.uncertainty = None
        if b.objective == 'uncertainty':
            # chapter 3.3.1: the uncertainty map zeta, reduced by mu at every look (Dempster, 3-7)
            self.uncertainty = uncertainty_prior(mission).ravel()
            self.after_look = dempster_after_look(b.mu)
        else:
            self.after_look = miss_posterior_after_look(*detection_rates(mission))
        self.kernel = (
            mission_kernel(mission, self.motion) if p.cooperation == 'probabilistic' else None
        )
        self.delay_estimates: dict[int, DelayEstimate] = {}
        #: Plans made with cooperation 'none' because 'full' or 'joint' lacked a teammate's
        #: state.
        self.fallbacks = 0
        #: The teammates whose state the last plan lacked ('full', 'joint'; () when none was).
        self.silent_teammates: tuple = ()
        # Compile the planner's kernel (or load it from the disk cache) now, before the first
        # step: a decision must never pay for it (a lockstep simulator times decisions out).
        tree_kernel.warm_up()

    # ---- input ---------------------------------------------------------------------------
    def check_state(self, x: float, y: float, heading_index: int) -> Rejected | None:
        """Why a pose [cells] must be dropped (non-finite, outside the grid, a heading index
        not in ``[0, n_headings)``), or None: the planner refuses such a pose with an error."""
        if not (np.isfinite(x) and np.isfinite(y)):
            return Rejected.NON_FINITE
        if not (0 <= x < self.motion.width and 0 <= y < self.motion.height):
            return Rejected.OUTSIDE_GRID
        if not 0 <= heading_index < self.motion.n_headings:
            return Rejected.BAD_HEADING
        return None

    def check_reading(self, r: Reading) -> Rejected | None:
        """Why a reading must be dropped, or None if it is acceptable.

        A reading already fused (its ``(agent_id, seq)`` is in :attr:`log`) is a duplicate;
        one not fused yet is taken whatever its place in the sender's sequence (a resent
        reading comes late), provided its sequence number lies within the plausible window
        after the sender's highest one (:data:`MAX_READINGS_PER_STEP` per step since that
        reading).
        """
        if not 1 <= r.agent_id <= self.mission.agents.count:
            return Rejected.UNKNOWN_AGENT
        if not (np.isfinite(r.x) and np.isfinite(r.y)):
            return Rejected.NON_FINITE
        if r.seq < 0 or self.log.holds(r.agent_id, r.seq):
            return Rejected.STALE_SEQ
        held = self.log.held.get(r.agent_id)
        last = max(held.max, 0) if held is not None else 0  # the simulator numbers from 1
        since = max(1, r.step - self.last_seq_step.get(r.agent_id, -1))
        if r.seq > last + MAX_READINGS_PER_STEP * since:
            return Rejected.IMPLAUSIBLE_SEQ
        if self.maps.check(r) is not None:
            return Rejected.BAD_READING
        return None

    def check_share(self, s: Share, step: int) -> Rejected | None:
        """:func:`share_problem` of a teammate's share delivered to this agent at ``step``.

        With ``planner.decision_order: sequential`` a share of this very step is a predecessor's
        decision (:func:`decision_share`): accepted from a lower id only, and without readings
        or found targets (those come with the sender's regular share, through the delay).
        """
        if s.agent_id == self.agent_id:
            return Rejected.OWN_AGENT
        if s.step == step:
            if not (self.sequential and s.agent_id < self.agent_id and is_decision_share(s)):
                return Rejected.FUTURE_STEP
            return share_problem(self.mission, s, step + 1, self.maps)
        return share_problem(self.mission, s, step, self.maps)

    def apply_reading(self, r: Reading) -> bool:
        """Fuse one reading (own or a teammate's) into the maps; False if dropped (also a
        reading of a step later than the one being decided)."""
        reason = self.check_reading(r)
        if reason is None and self.step is not None and r.step > self.step:
            reason = Rejected.FUTURE_STEP
        if reason is not None:
            self.dropped[reason] += 1
            return False
        self.maps.apply(r)
        if self.uncertainty is not None:
            # one look per reading cell; m looks in one step compose to mu^m (3-8)
            self.uncertainty[r.cells] = dempster_update(
                self.uncertainty[r.cells], 1, self.mission.belief.mu
            )
        self.log.add(r)
        if r.seq == self.log.held[r.agent_id].max:
            self.last_seq_step[r.agent_id] = r.step
        self.applied += 1
        return True

    def last_seq(self, agent_id: int) -> int:
        """The highest sequence number of ``agent_id`` fused so far (-1: none)."""
        held = self.log.held.get(agent_id)
        return -1 if held is None else held.max

    def apply_share(self, s: Share) -> None:
        """Fuse a teammate's share (already checked): its readings, its found targets, its
        state."""
        for r in sorted(s.readings, key=lambda r: (r.step, r.agent_id, r.seq)):
            self.apply_reading(r)
        for f in s.found:
            key = (f.target_id, f.cell if f.target_id == 0 else -1)
            if key not in self.found:
                self.found[key] = f
                self.maps.mark_found(f)
        prev = self.teammates.get(s.agent_id)
        if prev is None or s.step >= prev.step:
            self.teammates[s.agent_id] = s
            if s.digest:
                self.peer_digests[s.agent_id] = (s.step, s.digest)

    def resend(self, step: int) -> tuple:
        """The readings to resend in this step's share: those a teammate's latest digest
        lacks although they cannot still be in flight to it (of steps up to its share's step
        minus 1 + d), from teammates heard within the last 2 + d steps (a silent one is not
        served), each resent at most once per round trip of 2 (1 + d) steps, oldest first by
        ``(step, agent_id, seq)``, at most ``comms.resync_batch``."""
        if not self.resync:
            return ()
        c = self.mission.comms
        rtt = 2 * (1 + c.delay)
        self._resent = {k: t for k, t in self._resent.items() if step - t < rtt}
        todo: dict[tuple, Reading] = {}
        for j in sorted(self.peer_digests):
            sj, digest = self.peer_digests[j]
            if step - sj > 2 + c.delay:
                continue
            # the oldest it lacks, past the ones resent and still on their way
            limit = c.resync_batch + len(self._resent)
            lacks = self.log.missing(digest, sj - 1 - c.delay, limit, self.mission.agents.count)
            for r in lacks:
                key = (r.agent_id, r.seq)
                if key not in self._resent:
                    todo[key] = r
        out = sorted(todo.values(), key=lambda r: (r.step, r.agent_id, r.seq))[: c.resync_batch]
        for r in out:
            self._resent[(r.agent_id, r.seq)] = step
        self.resent += len(out)
        return tuple(out)

    def _teammate_inputs(self, step: int):
        """Teammates' states for the planner, the age of that information, and their plans.

        A share sent at step s carries the sender's state at s and its chosen turns, so its
        state at s + 1 is known exactly; the information is then ``step - s - 1`` steps old
        (the channel's delay d).  Delay compensation uses that age ('known': the mission's d,
        'estimated': a running median of the observed ages), else it is taken as current.
        """
        ids = sorted(self.teammates)
        states, ages, starts, plans = [], [], [], []
        mode = self.mission.planner.delay_compensation
        for j in ids:
            s = self.teammates[j]
            if s.plan and s.intent:
                x1, y1 = self.motion.clip(*s.intent[0])  # the simulator clips a forced move
                h1 = (
                    s.heading_index + s.plan[0] * self.motion.turn_steps
                ) % self.motion.n_headings
            else:
                x1, y1, h1 = s.x, s.y, s.heading_index
            states.append((x1, y1, h1))
            age = max(0, step - s.step - 1)
            if mode == 'known':
                ages.append(self.mission.comms.delay)
            elif mode == 'estimated':
                ages.append(
                    int(self.delay_estimates[j].delay) if j in self.delay_estimates else age
                )
            else:
                ages.append(0)
            starts.append((s.x, s.y, s.heading_index))
            plans.append(np.asarray(s.intent, dtype=float).reshape(-1, 2))
        return (
            ids,
            np.asarray(states, dtype=float).reshape(-1, 3),
            np.asarray(ages, dtype=np.int64),
            starts,
            plans,
        )

    # ---- one step ------------------------------------------------------------------------
    def decide(
        self,
        step: int,
        x: float,
        y: float,
        heading_index: int,
        own: list[Reading],
        inbox: list[Share],
    ) -> Decision:
        """Fuse this step's input and choose the next action.

        ``inbox`` is applied in (step, agent_id) order and before the own
        readings, so every process that sees the same input holds the same map.
        """
        t0 = time.perf_counter()
        self.step = step
        for s in sorted(inbox, key=lambda s: (s.step, s.agent_id)):
            reason = self.check_share(s, step)
            if reason is not None:
                self.dropped[reason] += 1
                continue
            if s.step < step:  # a predecessor's decision of this step says nothing of delay
                est = self.delay_estimates.get(s.agent_id, DelayEstimate(()))
                self.delay_estimates[s.agent_id] = update_delay_estimate(est, s.step + 1, step)
            self.apply_share(s)
        for r in own:
            self.apply_reading(r)
        newly = self.maps.detect(step, self.agent_id)
        for f in newly:
            self.found[(f.target_id, f.cell if f.target_id == 0 else -1)] = f
        plan = self.plan(step, x, y, heading_index)
        positions = tuple((float(px), float(py)) for px, py in plan.positions)
        share = Share(
            agent_id=self.agent_id,
            step=step,
            x=x,
            y=y,
            heading_index=heading_index,
            readings=tuple(own) + self.resend(step),
            found=tuple(self.found[k] for k in sorted(self.found)),
            intent=positions,
            plan=tuple(int(t) for t in plan.turns),
            digest=self.log.digest() if self.resync else (),
        )
        return Decision(
            step=step,
            turn=int(plan.turn),
            plan=tuple(int(t) for t in plan.turns),
            plan_positions=positions,
            expected_gain=float(plan.expected_gain),
            newly_found=tuple(newly),
            share=share,
            decision_time_s=time.perf_counter() - t0,
        )

    def plan(self, step: int, x: float, y: float, heading_index: int):
        """One rolling-horizon decision with the mission's cooperation mode."""
        maps = self.value_layers()
        ids, states, ages, starts, plans = self._teammate_inputs(step)
        mode = self.coop.mode
        self.silent_teammates = ()
        if mode in TEAM_MODES:
            # The team's plan needs every teammate's state, in team order.  Until a share from
            # each has arrived (at step 1 on the ideal channel these modes require; never from
            # a teammate that failed before its first share), plan alone: 'none', counted.
            team = range(1, self.mission.agents.count + 1)
            silent = tuple(j for j in team if j != self.agent_id and j not in self.teammates)
            if silent:
                mode = 'none'
                self.fallbacks += 1
                self.silent_teammates = silent
        params = self.coop if mode == self.coop.mode else CoopParams(mode='none')
        if mode == 'intent':
            states_for_mode, delays = (
                np.asarray(starts, dtype=float).reshape(-1, 3),
                # steps since the plan was made: 0 for a predecessor's decision of this step
                np.array([max(0, step - self.teammates[j].step) for j in ids], dtype=np.int64),
            )
        else:
            states_for_mode, delays = states, ages
        self_index = sum(1 for j in ids if j < self.agent_id)
        return plan_cooperative(
            self.motion,
            (x, y, heading_index),
            maps,
            self.horizon,
            after_look=self.after_look,
            params=params,
            teammates=states_for_mode,
            plans=plans,
            kernel=self.kernel,
            delays=delays,
            self_index=self_index,
            discount=self.mission.planner.lam,
        )

    def value_layers(self) -> np.ndarray:
        """What the planner collects, ``(M, H, W)``: the maps of the targets still searched,
        or the uncertainty map when the objective is uncertainty reduction."""
        if self.uncertainty is not None:
            return self.uncertainty.reshape((1,) + self.maps.shape)
        return self.maps.value_layers()
