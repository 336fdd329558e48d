"""The simulated world of a chapter 5 mission: truth, sensing, radio, actions, fuel, metrics.

One step ``k`` (spec 2.4), driven by the runner or the simulator node:

1. :meth:`HexWorld.observe`: every agent's :class:`HexState` and :class:`HexReading`.  The
   target sensor looks at the agent's own cell: outcome 1 with probability ``sensor.gamma`` at a
   target, ``sensor.epsilon`` elsewhere (L1948), from one uniform draw per agent per step, agents
   in id order, on the sensing stream (a refuelling agent senses too, O5-11).  The cell in front
   (one step along the heading) and whether it is an obstacle or off the grid are exact (L1853).
2. :meth:`HexWorld.route`: the teammates' :class:`HexShare` per receiving agent.  A share sent at
   step ``k`` is in the inbox of step ``k + comms.delay`` (``delay = 0``: the same step); it is
   lost with probability ``comms.drop`` (one draw per (share, receiver), senders then receivers
   in id order, on the radio stream, whatever the range; none when ``drop = 0``) or when the
   Euclidean distance between the two agents' cell centres exceeds ``hex.comm_range`` cells at
   send time (``0``: unlimited, O5-13).
   :class:`~coopsearch_sim.core.channel.Channel` does this with delivery at ``k + 1 + delay``;
   its clock runs one step ahead of the world's (shares of step ``k`` are sent at channel step
   ``k`` and the inbox of step ``k`` is the channel's delivery of step ``k + 1``).  Call it once
   per step: the shares due at a step without a call are never delivered.
3. :meth:`HexWorld.apply`: every agent's :class:`HexAction` at once, then the step advances.

Rules of :meth:`HexWorld.apply` (O5-11, O5-14):

* An action is refused (the agent stays, its heading and fuel unchanged) when it is missing, for
  another agent, of another step, not an action; while the agent is refuelling and it is not
  ``STAY``; ``STAY`` outside refuelling (unless the agent is at its base in ``REFUEL`` mode, which
  starts refuelling); a move off the grid or into an obstacle; more fuel than is left (a
  fuel-out: fuel never goes negative); a collision.  Geometry is checked before fuel: a move
  that could not happen anyway is an obstacle or off-grid refusal, not a fuel-out.
* Costs ``c_o`` of :data:`coopsearch_agent.core.hex.graph.MODELS` (model A: F 1, L/R 0.5;
  model B: F 1, LF/RF 1.5); ``STAY`` costs 0.
* Collisions: a move is refused when its cell is occupied by another agent after the moves, or
  when two agents would swap cells (they meet on the shared edge).  Every agent in a shared cell
  that moved there is refused (all of them, ids play no part), refused agents stay where they
  were, and this repeats until no cell is shared (a chain of followers into a refused agent's
  cell is refused link by link).  Moving into a cell its agent leaves in the same step is fine.
  Each refused agent counts one collision violation.
* Refuelling (``hex.refuelling``): an agent whose action's mode is ``REFUEL`` and that ends the
  step on its own base (or is there already) refuels for the next ``hex.refuel_steps`` steps
  (``refuel_left`` counts them down; only ``STAY`` is accepted, and the countdown runs whatever
  the agent sends); when it reaches 0, fuel := ``hex.fuel``.  A ``REFUEL`` entry is an action in
  mode ``REFUEL`` after one that was not.

Reference uncertainty (5-1): the world ages its own map with the true cells at the start of each
step, ``zeta(q, t + 1) = mu zeta(q, t)`` when some agent is on ``q`` (once, however many),
``eta zeta(q, t)`` otherwise, from ``zeta(q, 0) = hex.zeta0``; so ``zeta(q, t) = zeta0 mu^v
eta^(t - v)`` with ``v`` the steps an agent was on ``q``.  ``U(t)`` sums it over the free cells
(obstacles are not searchable area; :attr:`HexMetrics.uncertainty_all` includes them).

Truth: obstacles and bases from :func:`~coopsearch_sim.core.hex_structures.hex_truth_layout`;
targets at ``targets.positions``, else ``targets.count`` distinct cells uniform over the free
non-base cells (O5-2).  Agents start at their bases facing the grid's centre (the heading closest
to the direction of the mean of all cell centres, ties to the lower heading; 0 on the centre),
with ``hex.fuel``.  Agents are indexed ``0 .. n - 1``.

Mission control (:mod:`coopsearch_sim.core.control`; beyond the thesis): :attr:`HexWorld.state`
is RUNNING until the mission's ``steps`` (then TIMED_OUT: a chapter 5 mission always runs its
steps, L1989), ABORTED after :meth:`HexWorld.abort` (the agents stay where they are), RETURNING
after :meth:`HexWorld.recall` and RECALLED once :meth:`HexWorld.return_step` has brought every
agent to its base or reached its bound (:mod:`coopsearch_sim.core.hex_recall`: the way home,
landing, collisions, the bound); a recall may go on past ``steps``.

Random streams (SeedSequence keys, as :mod:`coopsearch_sim.core.world` numbers them):
``[seed, 2]`` targets, ``[seed, 3]`` sensing, ``[seed, 4]`` radio; given ``rng``, the three are
``rng.spawn(3)`` in that order.  Everything else is exact, so a run is a function of the mission
and the agents' actions.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from coopsearch_agent.core.grid import RANGE_RTOL
from coopsearch_agent.core.hex.graph import action_model
from coopsearch_agent.core.hex.grid import N_HEADINGS, HexGrid
from coopsearch_agent.core.hex.types import (
    HexAction,
    HexActionKind,
    HexMode,
    HexReading,
    HexShare,
    HexState,
)
from coopsearch_agent.core.mission.schema import Mission, MissionError
from coopsearch_agent.core.mission.world import resolve
from coopsearch_sim.core.channel import Channel
from coopsearch_sim.core.hex_recall import hex_recall_limit, home_actions
from coopsearch_sim.core.hex_structures import hex_truth_layout
from coopsearch_sim.core.world import MissionState

# SeedSequence keys of the world's independent random streams (as in core/world.py)
_STREAM_TRUTH, _STREAM_SENSOR, _STREAM_COMMS = 2, 3, 4

#: A start cell this close to the grid's centre [centre spacings] has no direction to face.
CENTRE_ATOL = 1e-9

#: Directions this close [rad] are a tie (the centre often lies exactly 30 degrees between two
#: headings, e.g. from a corner of a grid whose rows and columns are in ratio 2 : sqrt(3)).
ANGLE_ATOL = 1e-9


class HexReason(IntEnum):
    """Why :meth:`HexWorld.apply` accepted or refused an agent's action."""

    ACCEPTED = 0
    NO_ACTION = 1  # nothing was sent for the agent (it stays)
    WRONG_AGENT = 2  # the action names another agent
    STALE = 3  # the action is of an earlier step
    WRONG_STEP = 4  # the action is of a later step
    INVALID = 5  # not an action kind or not a mode
    REFUELLING = 6  # only STAY while refuelling
    STAY_NOT_ALLOWED = 7  # STAY outside refuelling (and not starting it)
    OFF_GRID = 8  # a move off the grid (a violation)
    OBSTACLE = 9  # a move into an obstacle (a violation)
    NO_FUEL = 10  # the action costs more fuel than is left (a fuel-out)
    COLLISION = 11  # a cell shared after the moves, or a swap (a violation)


class HexOutcome(NamedTuple):
    """What :meth:`HexWorld.apply` did with one agent's action at ``step``."""

    agent: int
    step: int
    accepted: bool
    reason: HexReason
    cell: int  # after the step
    heading: int
    fuel: float
    refuel_left: int


class HexScore(NamedTuple):
    """Declared finds against the truth (O5-12): agent 0's map and the union over agents."""

    true_first: int  # true target cells agent 0 declared
    false_first: int  # cells agent 0 declared that hold no target
    true_union: int  # true target cells some agent declared
    false_union: int  # empty cells some agent declared


@dataclass(frozen=True)
class HexMetrics:
    """The world at the start of ``step`` (counters: everything before it)."""

    step: int
    cells: tuple[int, ...]  # per agent
    headings: tuple[int, ...]
    fuel: tuple[float, ...]
    refuel_left: tuple[int, ...]
    min_fuel: float
    fuel_outs: int  # actions refused for lack of fuel
    off_grid: int  # violations: moves off the grid
    obstacle: int  # violations: moves into an obstacle
    collision: int  # violations: refused for a shared cell or a swap
    refused: int  # every refused action, violations included
    refuel_entries: int  # actions in REFUEL mode after one that was not
    refuels: int  # completed refuels (fuel restored)
    connected: bool  # the communication graph (links within hex.comm_range) is connected
    range_violations: int  # agent pairs farther apart than hex.comm_range (0: unlimited)
    uncertainty: float  # U(t): the reference zeta summed over the free cells
    uncertainty_all: float  # ... over every cell
    shares_sent: int
    shares_lost: int  # dropped or out of range
    shares_refused: int  # shares of a wrong sender or step, never sent


class HexRecord(NamedTuple):
    """One step's record: the world at the start of the step and the finds declared before it
    (one row of ``steps.csv``, one ``/metrics/hex`` message)."""

    metrics: HexMetrics
    score: HexScore


def _read_only(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def start_headings(grid: HexGrid, cells) -> np.ndarray:
    """Headings facing the grid's centre from ``cells``: the heading ``h`` whose direction
    ``60 h`` degrees is closest to that of the mean cell centre (ties within
    :data:`ANGLE_ATOL`: the lower ``h``; 0 at the centre itself)."""
    xy = grid.centres()
    d = xy.mean(axis=0)[None, :] - xy[np.asarray(cells, dtype=np.int64)]
    angle = np.arctan2(d[:, 1], d[:, 0])
    h = np.arange(N_HEADINGS) * (math.pi / 3.0)
    gap = np.abs((angle[:, None] - h[None, :] + math.pi) % (2.0 * math.pi) - math.pi)
    tied = gap <= gap.min(axis=1, keepdims=True) + ANGLE_ATOL
    out = np.argmax(tied, axis=1).astype(np.int64)  # the first (lowest) tied heading
    out[np.hypot(d[:, 0], d[:, 1]) <= CENTRE_ATOL] = 0
    return out


def _draw_targets(m: Mission, grid: HexGrid, blocked, bases, rng) -> np.ndarray:
    t = m.targets
    if t.positions:
        cells = np.array([grid.index(c, r) for c, r in t.positions], dtype=np.int64)
        hit = np.flatnonzero(blocked[cells])
        if hit.size:
            i = int(hit[0])
            raise MissionError(
                f'targets.positions[{i}]: cell {list(t.positions[i])} is an obstacle of '
                f'hex.structure = {m.hex.structure!r} / hex.obstacles; a target must be free'
            )
        return cells
    candidates = np.flatnonzero(~blocked)
    candidates = candidates[~np.isin(candidates, bases)]
    if t.count > candidates.size:
        raise MissionError(
            f'targets.count: must be in [0, {candidates.size}] (the free non-base cells), '
            f'got {t.count}'
        )
    return np.sort(rng.choice(candidates, size=t.count, replace=False)).astype(np.int64)


class HexWorld:
    """The whole simulated chapter 5 world of one mission, advanced one step at a time.

    Parameters
    ----------
    mission : Mission
        With ``hex.enabled`` (resolved here).
    rng : numpy.random.Generator, optional
        Source of the three random streams (targets, sensing, radio) in place of the
        mission's seed.
    """

    def __init__(self, mission: Mission, rng: np.random.Generator | None = None):
        if not mission.hex.enabled:
            raise ValueError('mission: a HexWorld needs hex.enabled = true')
        if rng is not None and not isinstance(rng, np.random.Generator):
            raise ValueError(f'rng must be a numpy.random.Generator, got {type(rng).__name__}')
        self.mission = m = resolve(mission)
        x = m.hex
        layout = hex_truth_layout(m)
        self.grid = g = layout.grid
        self.blocked = layout.blocked
        self.bases = layout.bases
        if rng is None:
            truth_rng, self._sensor_rng, comms_rng = (
                np.random.default_rng([m.seed, k])
                for k in (_STREAM_TRUTH, _STREAM_SENSOR, _STREAM_COMMS)
            )
        else:
            truth_rng, self._sensor_rng, comms_rng = rng.spawn(3)
        self.targets = _read_only(_draw_targets(m, g, self.blocked, self.bases, truth_rng))
        self.is_target = np.zeros(g.n_cells, dtype=bool)
        self.is_target[self.targets] = True
        _read_only(self.is_target)
        self.n_agents = n = m.agents.count
        self.model = action_model(x.action_model)
        self._neighbours = g.neighbours()
        self._centres = g.centres()
        self.channel = Channel(n, m.comms.delay, m.comms.drop, x.comm_range, comms_rng)
        self.step = 0
        self.cell = self.bases.copy()
        self.heading = start_headings(g, self.bases)
        self.fuel = np.full(n, float(x.fuel))
        self.refuel_left = np.zeros(n, dtype=np.int64)
        self._last_mode = [HexMode.NORMAL] * n
        self.zeta = np.full(g.n_cells, float(x.zeta0))
        self._count = dict.fromkeys(
            (
                'fuel_outs',
                'off_grid',
                'obstacle',
                'collision',
                'refused',
                'refuel_entries',
                'refuels',
                'shares_refused',
            ),
            0,
        )
        self._observed: tuple[int, list] | None = None
        self._routed_step = -1
        self.state = MissionState.RUNNING
        self._landed = np.zeros(n, dtype=bool)  # on the base for good, from a recall on
        self._recall_end: int | None = None  # the step a recall ends at the latest

    # ---- sensing --------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        """The mission is over (:attr:`state` is final)."""
        return self.state.final

    def states(self) -> list[HexState]:
        """Every agent's :class:`HexState` at the current step, in id order."""
        return [
            HexState(
                i,
                self.step,
                int(self.cell[i]),
                int(self.heading[i]),
                float(self.fuel[i]),
                int(self.refuel_left[i]),
            )
            for i in range(self.n_agents)
        ]

    def observe(self) -> list[tuple[HexState, HexReading]]:
        """Each agent's state and reading at the current step (drawn once per step: a second
        call returns the same readings)."""
        if self._observed is not None and self._observed[0] == self.step:
            return list(self._observed[1])
        s = self.mission.sensor
        u = self._sensor_rng.random(self.n_agents)  # one draw per agent, in id order
        p = np.where(self.is_target[self.cell], s.gamma, s.epsilon)
        outcome = (u < p).astype(np.int64)
        front = self._neighbours[self.cell, self.heading]
        front_blocked = (front < 0) | self.blocked[np.maximum(front, 0)]
        out = [
            (
                st,
                HexReading(
                    i,
                    self.step,
                    st.cell,
                    int(outcome[i]),
                    int(front[i]),
                    bool(front_blocked[i]),
                ),
            )
            for i, st in enumerate(self.states())
        ]
        self._observed = (self.step, out)
        return list(out)

    # ---- radio ----------------------------------------------------------------------------
    def route(self, shares: Sequence[HexShare]) -> list[list[HexShare]]:
        """Send this step's shares and return every agent's inbox (call once per step).

        A share whose sender is not an agent, that is of another step or that repeats its
        sender's share of this step is not sent (counted in ``shares_refused``).

        Returns
        -------
        list of list of HexShare
            ``inbox[i]``: the shares agent ``i`` receives at this step, by (send step, sender).
        """
        if self._routed_step == self.step:
            raise RuntimeError(f'route: already called at step {self.step}')
        self._routed_step = self.step
        positions = {i: tuple(self._centres[c]) for i, c in enumerate(self.cell)}
        senders = set()
        for share in sorted(shares, key=lambda sh: (int(sh.sender), int(sh.step))):
            i = int(share.sender)
            if not 0 <= i < self.n_agents or int(share.step) != self.step or i in senders:
                self._count['shares_refused'] += 1
                continue
            senders.add(i)
            self.channel.send(self.step, i, share, positions)
        delivered = self.channel.deliver(self.step + 1)  # the channel's clock: one ahead
        return [list(delivered.get(i, [])) for i in range(self.n_agents)]

    def links(self) -> np.ndarray:
        """``(n, n)`` bool: agents within ``hex.comm_range`` of each other now (all when
        unlimited), the diagonal False."""
        n, r = self.n_agents, self.mission.hex.comm_range
        xy = self._centres[self.cell]
        d = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
        link = np.ones((n, n), dtype=bool) if r == 0 else d <= r * (1.0 + RANGE_RTOL)
        np.fill_diagonal(link, False)
        return link

    # ---- actions --------------------------------------------------------------------------
    def _check(self, i: int, a) -> tuple[HexReason, HexActionKind | None, HexMode | None]:
        if a is None:
            return HexReason.NO_ACTION, None, None
        if int(a.agent) != i:
            return HexReason.WRONG_AGENT, None, None
        if int(a.step) < self.step:
            return HexReason.STALE, None, None
        if int(a.step) > self.step:
            return HexReason.WRONG_STEP, None, None
        try:
            return HexReason.ACCEPTED, HexActionKind(a.action), HexMode(a.mode)
        except ValueError:
            return HexReason.INVALID, None, None

    def apply(self, actions: Sequence[HexAction | None]) -> list[HexOutcome]:
        """Apply every agent's action of this step at once, age the reference map, advance.

        Parameters
        ----------
        actions : sequence of HexAction or None, length n_agents
            ``actions[i]`` is agent ``i``'s (None: nothing sent).

        Returns
        -------
        list of HexOutcome
            In id order.
        """
        n = self.n_agents
        if len(actions) != n:
            raise ValueError(f'actions must have one entry per agent ({n}), got {len(actions)}')
        if self.state is not MissionState.RUNNING:
            raise RuntimeError(f'the mission is over or recalled ({self.state.name})')
        self.observe()  # the sensing stream advances one block per step, observed or not
        out = self._apply(actions, np.zeros(n, dtype=bool))
        if self.step >= self.mission.steps:
            self.state = MissionState.TIMED_OUT
        return out

    def _apply(self, actions, hold: np.ndarray) -> list[HexOutcome]:
        """The rules of :meth:`apply`; agents of ``hold`` take no action (they stay, nothing
        is refused or counted; a refuelling one counts down)."""
        n, x = self.n_agents, self.mission.hex
        reason = [HexReason.ACCEPTED] * n
        modes: list[HexMode | None] = [None] * n
        target = self.cell.copy()
        new_heading = self.heading.copy()
        cost = np.zeros(n)
        moving = np.zeros(n, dtype=bool)
        for i, a in enumerate(actions):
            if hold[i]:
                continue
            why, kind, mode = self._check(i, a)
            modes[i] = mode
            if why is not HexReason.ACCEPTED:
                reason[i] = why
                continue
            refuelling = self.refuel_left[i] > 0
            if refuelling:
                if kind is not HexActionKind.STAY:
                    reason[i] = HexReason.REFUELLING
                continue
            if kind is HexActionKind.STAY:
                starts = x.refuelling and mode is HexMode.REFUEL and self.cell[i] == self.bases[i]
                if not starts:
                    reason[i] = HexReason.STAY_NOT_ALLOWED
                continue
            a_idx = int(kind)
            h2 = (self.heading[i] + self.model.turn[a_idx]) % N_HEADINGS
            if self.model.moves[a_idx]:
                c2 = int(self._neighbours[self.cell[i], h2])
                if c2 < 0:
                    reason[i] = HexReason.OFF_GRID
                    continue
                if self.blocked[c2]:
                    reason[i] = HexReason.OBSTACLE
                    continue
                target[i], moving[i] = c2, True
            if self.model.cost[a_idx] > self.fuel[i]:
                reason[i] = HexReason.NO_FUEL
                target[i], moving[i] = self.cell[i], False
                continue
            new_heading[i], cost[i] = h2, self.model.cost[a_idx]
        self._resolve_collisions(target, moving, reason)
        for i in np.flatnonzero([r is HexReason.COLLISION for r in reason]):
            target[i], new_heading[i], cost[i] = self.cell[i], self.heading[i], 0.0
        # (5-1) with the cells of this step, before anyone moves
        visited = np.zeros(self.grid.n_cells, dtype=bool)
        visited[self.cell] = True
        self.zeta = np.where(visited, x.mu * self.zeta, x.eta * self.zeta)
        was_refuelling = self.refuel_left > 0
        self.cell, self.heading = target, new_heading
        self.fuel = self.fuel - cost
        self._count_outcomes(reason, modes)
        for i in range(n):
            if was_refuelling[i]:
                self.refuel_left[i] -= 1
                if self.refuel_left[i] == 0:
                    self.fuel[i] = float(x.fuel)
                    self._count['refuels'] += 1
            elif (
                x.refuelling
                and modes[i] is HexMode.REFUEL
                and reason[i] not in _INVALID
                and self.cell[i] == self.bases[i]
            ):
                self.refuel_left[i] = x.refuel_steps
        step = self.step
        self.step += 1
        return [
            HexOutcome(
                i,
                step,
                reason[i] is HexReason.ACCEPTED,
                reason[i],
                int(self.cell[i]),
                int(self.heading[i]),
                float(self.fuel[i]),
                int(self.refuel_left[i]),
            )
            for i in range(n)
        ]

    # ---- mission control (the operator's abort and recall) --------------------------------
    def abort(self) -> None:
        """End the mission now, at the current step: the agents stay where they are, and the
        state becomes ``ABORTED``."""
        if self.done:
            raise RuntimeError(f'the mission is over ({self.state.name})')
        self.state = MissionState.ABORTED

    def recall(self) -> int:
        """Fly every agent to its base from the current step on
        (:mod:`coopsearch_sim.core.hex_recall`); returns the step by which the recall ends at
        the latest.  The state becomes ``RETURNING``, or at once ``RECALLED`` when every agent
        is on its base; then :meth:`return_step` advances."""
        if self.state is not MissionState.RUNNING:
            raise RuntimeError(f'the mission is over or recalled already ({self.state.name})')
        self.state = MissionState.RETURNING
        m = self.mission.hex
        limit = hex_recall_limit(
            self.grid, self.blocked, self.cell, self.heading, self.bases, m.action_model
        )
        self._recall_end = self.step + limit
        self._landed = self.cell == self.bases
        self._end_recall()
        return self._recall_end

    def return_step(self) -> list[HexOutcome]:
        """One step of the flight home: the agents not yet landed take their next action home
        (:func:`~coopsearch_sim.core.hex_recall.home_actions`, mode ``REFUEL``) under the rules
        of :meth:`apply`, nothing is sensed nor routed, the reference map ages (5-1); those on
        their base then land.  Ends the mission (``RECALLED``) when every agent has landed or at
        the recall's bound."""
        if self.state is not MissionState.RETURNING:
            raise RuntimeError(f'the mission is not returning ({self.state.name})')
        kinds = home_actions(
            self.grid,
            self.blocked,
            self.cell,
            self.heading,
            self.bases,
            self._landed,
            self.mission.hex.action_model,
        )
        actions = [
            None if k is None else HexAction(i, self.step, int(k), int(HexMode.REFUEL))
            for i, k in enumerate(kinds)
        ]
        hold = np.array([a is None for a in actions], dtype=bool)
        out = self._apply(actions, hold)
        self._landed |= self.cell == self.bases
        self._end_recall()
        return out

    def _end_recall(self) -> None:
        if self._landed.all() or self.step >= self._recall_end:
            self.state = MissionState.RECALLED

    def away(self) -> tuple:
        """The agents (ids ``1 .. n``) not on their base."""
        return tuple(int(i) + 1 for i in np.flatnonzero(self.cell != self.bases))

    def _resolve_collisions(self, target, moving, reason) -> None:
        """Refuse moves into a shared cell or swaps until no cell is shared (in place)."""
        while True:
            refuse = np.zeros(self.n_agents, dtype=bool)
            counts = np.bincount(target, minlength=self.grid.n_cells)
            refuse |= moving & (counts[target] > 1)
            # a swap: i moves into j's cell while j moves into i's
            start_of = {int(c): j for j, c in enumerate(self.cell)}
            for i in np.flatnonzero(moving):
                j = start_of.get(int(target[i]))
                if j is not None and moving[j] and target[j] == self.cell[i]:
                    refuse[i] = refuse[j] = True
            if not refuse.any():
                return
            for i in np.flatnonzero(refuse):
                reason[i] = HexReason.COLLISION
                target[i], moving[i] = self.cell[i], False

    def _count_outcomes(self, reason, modes) -> None:
        c = self._count
        for i, r in enumerate(reason):
            if r is not HexReason.ACCEPTED:
                c['refused'] += 1
            key = _COUNTED.get(r)
            if key:
                c[key] += 1
            if modes[i] is not None:
                if modes[i] is HexMode.REFUEL and self._last_mode[i] is not HexMode.REFUEL:
                    c['refuel_entries'] += 1
                self._last_mode[i] = modes[i]

    # ---- metrics --------------------------------------------------------------------------
    def metrics(self) -> HexMetrics:
        """The frozen record of the world at the start of the current step."""
        r = self.mission.hex.comm_range
        link = self.links()
        n_parts, _ = connected_components(csr_matrix(link), directed=False)
        beyond = 0 if r == 0 else int(np.count_nonzero(np.triu(~link, 1)))
        c = self._count
        free = ~self.blocked
        return HexMetrics(
            step=self.step,
            cells=tuple(int(v) for v in self.cell),
            headings=tuple(int(v) for v in self.heading),
            fuel=tuple(float(v) for v in self.fuel),
            refuel_left=tuple(int(v) for v in self.refuel_left),
            min_fuel=float(self.fuel.min()),
            fuel_outs=c['fuel_outs'],
            off_grid=c['off_grid'],
            obstacle=c['obstacle'],
            collision=c['collision'],
            refused=c['refused'],
            refuel_entries=c['refuel_entries'],
            refuels=c['refuels'],
            connected=n_parts == 1,
            range_violations=beyond,
            uncertainty=float(self.zeta[free].sum()),
            uncertainty_all=float(self.zeta.sum()),
            shares_sent=self.channel.sent,
            shares_lost=self.channel.dropped,
            shares_refused=c['shares_refused'],
        )

    def score(self, declared_by_agent: Sequence) -> HexScore:
        """Score the agents' declared finds (sets of flat cells, one per agent) (O5-12)."""
        if len(declared_by_agent) != self.n_agents:
            raise ValueError(
                f'declared_by_agent must have one set per agent ({self.n_agents}), '
                f'got {len(declared_by_agent)}'
            )
        sets = []
        for i, cells in enumerate(declared_by_agent):
            s = {int(c) for c in cells}
            if any(not 0 <= c < self.grid.n_cells for c in s):
                raise ValueError(
                    f'declared_by_agent[{i}]: cells must be in [0, {self.grid.n_cells - 1}], '
                    f'got {sorted(s)}'
                )
            sets.append(s)
        truth = {int(c) for c in self.targets}
        union = set().union(*sets)
        return HexScore(
            len(sets[0] & truth), len(sets[0] - truth), len(union & truth), len(union - truth)
        )


#: Refusals that say nothing about the agent's mode (its action was not read).
_INVALID = frozenset(
    {
        HexReason.NO_ACTION,
        HexReason.WRONG_AGENT,
        HexReason.STALE,
        HexReason.WRONG_STEP,
        HexReason.INVALID,
    }
)

#: The counter each refusal adds to.
_COUNTED = {
    HexReason.NO_FUEL: 'fuel_outs',
    HexReason.OFF_GRID: 'off_grid',
    HexReason.OBSTACLE: 'obstacle',
    HexReason.COLLISION: 'collision',
}
