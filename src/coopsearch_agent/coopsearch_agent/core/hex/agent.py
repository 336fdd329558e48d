"""One chapter 5 agent: its maps, its view of the team, its region and its decision (spec 2.4).

The same object runs inside ``hex_agent_node`` and inside the in-process runner; per step:

1. :meth:`HexAgentCore.sense` takes the world's authoritative :class:`HexState` (cell, heading,
   fuel, refuelling countdown) and its :class:`HexReading`: the probability map (2-1) of the
   current cell, the occupancy map from the cell in front (E27: unknown means free until seen),
   and returns the :class:`HexShare` to send.
2. :meth:`HexAgentCore.decide` takes the teammates' shares delivered for this step: their
   readings and obstacles are fused, and their poses are the team the partition is built from
   (teammates never heard of are not in it, so agents out of range plan on stale views, L1847);
   then the ageing (5-1), the partition (5-12) with the limited range, the density (5-2), and
   the mode logic (L1894-L1914):

   * ``REFUELLING`` while the world counts down at the base (only STAY);
   * ``NORMAL``: the DP (5-5)-(5-7)* over the agent's limited-range cell; if no first action
     has a feasible plan (only the fuel rule can fail: a turn keeps the cell and the range),
     the agent enters ``REFUEL``;
   * ``REFUEL``: the way home ((5-8)-(5-11)), in which the agent's region is its path home;
     arriving at its base, the world starts refuelling, and after ``hex.refuel_steps`` steps
     the fuel is restored and the agent is ``NORMAL`` again.

   Right of way (beyond the thesis, docs/models.md): before the partition,
   :func:`~coopsearch_agent.core.hex.partition.right_of_way` ranks the REFUEL agents by the
   tie rule; each one goes (its way home gets the L1902 costs) unless it stands on a higher
   one's way, where it yields (normal costs this step).  An agent whose cell lies on another
   going agent's way, in any mode, takes that cell out of its region: the planner then leaves
   it at the earliest action (giving way), NORMAL or REFUEL alike.  Every agent computes the
   same from the same shares, so the team agrees who goes.

   The range rule (``hex.comm_constraint``, (5-6)): ``all_printed`` tests every planned cell
   against ``R`` from each teammate's current cell, as printed; ``all`` (beyond the thesis,
   docs/models.md) also keeps the agent's moves one move (``planner.MOVE_LENGTH``, a cell)
   inside ``R`` of every teammate ranked before it by ``hex.ties``, so that of each pair one
   agent keeps that margin and the pair is still within ``R`` after the simultaneous move (the
   planner's "Range margins"); ``any`` is the relay variant.

   The way home (``hex.fuel_estimate``): ``visited`` (the default, beyond the thesis,
   docs/models.md) computes ``d~`` and the REFUEL way over the cells known to be free, the
   bases, the agent's own trail and the teammates' cells heard in their shares
   (:attr:`HexAgentCore.visited`), every step, and the right of way runs the ways over the
   same cells; the DP's fuel rule walks its plans back over their own cells (the planner's
   trail bound).  ``exact`` and ``approximate`` use the known map, rebuilt when a wall is seen.

Ageing (5-1) counts a cell once per step however many agents stand on it; a teammate's visit
learned late (a delayed share) is applied when it arrives: by the closed form
``zeta0 mu^v eta^(t-v)`` that is one factor ``mu / eta`` on that cell, unless the visit was
already counted, so delayed maps converge to the undelayed ones.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from coopsearch_agent.core.hex import fuel as _fuel
from coopsearch_agent.core.hex import maps as _maps
from coopsearch_agent.core.hex import partition as _partition
from coopsearch_agent.core.hex import planner as _planner
from coopsearch_agent.core.hex.graph import action_model, transitions
from coopsearch_agent.core.hex.grid import N_HEADINGS, HexGrid
from coopsearch_agent.core.hex.types import (
    HexAction,
    HexActionKind,
    HexMode,
    HexReading,
    HexShare,
    HexState,
)
from coopsearch_agent.core.mission.schema import Mission

#: ``hex.comm_constraint`` -> the planner's range rule (the margins tell 'all' from
#: 'all_printed', :meth:`HexAgentCore.range_margins`).
PLANNER_RULE = {'none': 'none', 'all': 'all', 'all_printed': 'all', 'any': 'any'}


@dataclasses.dataclass(frozen=True)
class HexParams:
    """What every chapter 5 agent of a mission shares (from the resolved mission)."""

    grid: HexGrid
    n_agents: int
    bases: tuple[int, ...]  # flat base cell per agent (index = agent index)
    model: str
    horizon: int
    lam: float
    gamma: float
    epsilon: float
    threshold: float
    zeta0: float
    mu: float
    eta: float
    sigma: float
    w_e: float
    w_c: float
    coverage_term: str
    vor_w_e: float
    vor_w_f: float
    ties: str
    region_actions: int
    fuel: float
    refuelling: bool
    mu_f: float
    refuel_steps: int
    fuel_estimate: str
    comm_range: float
    comm_constraint: str
    refuel_cost: float
    # delayed shares older than this many steps are too old to correct the ageing
    visit_memory: int


def hex_params(m: Mission) -> HexParams:
    """The agents' parameters of a resolved chapter 5 mission (``hex.bases`` filled in)."""
    x = m.hex
    if not x.enabled:
        raise ValueError('hex_params: not a chapter 5 mission (hex.enabled is false)')
    if len(x.bases) != m.agents.count:
        raise ValueError('hex_params: resolve the mission first (hex.bases is not filled in)')
    grid = HexGrid(m.grid.width, m.grid.height)
    return HexParams(
        grid=grid,
        n_agents=m.agents.count,
        bases=tuple(int(grid.index(c, r)) for c, r in x.bases),
        model=x.action_model,
        horizon=m.planner.T,
        lam=m.planner.lam,
        gamma=m.sensor.gamma,
        epsilon=m.sensor.epsilon,
        threshold=m.belief.threshold,
        zeta0=x.zeta0,
        mu=x.mu,
        eta=x.eta,
        sigma=x.sigma,
        w_e=x.w_e,
        w_c=x.w_c,
        coverage_term=x.coverage_term,
        vor_w_e=x.vor_w_e,
        vor_w_f=x.vor_w_f,
        ties=x.ties,
        region_actions=x.region_actions,
        fuel=x.fuel,
        refuelling=x.refuelling,
        mu_f=x.mu_f,
        refuel_steps=x.refuel_steps,
        fuel_estimate=x.fuel_estimate,
        comm_range=x.comm_range,
        comm_constraint=x.comm_constraint,
        refuel_cost=x.refuel_cost,
        visit_memory=m.comms.delay + 1,
    )


@dataclasses.dataclass(frozen=True)
class HexStep:
    """What the agent decided at one step, and its view behind the decision."""

    action: HexAction
    plan: tuple[int, ...]  # action indices of the chosen sequence (plan[0] applied now)
    value: float  # J of the chosen plan (5-7), 0 when not planning
    region: np.ndarray  # (n_cells,) int64 limited-range owner (agent index, -1 nobody)
    coverage_cost: float  # its term of H (5-3)
    total_uncertainty: float  # sum of its uncertainty map
    newly_found: tuple[int, ...]  # cells declared at this step
    found: tuple[int, ...]  # every cell declared so far, ascending
    known_obstacles: int
    reason: str  # why the mode's choice was made (planner diagnostics)


class HexAgentCore:
    """One chapter 5 agent (index ``agent`` = id - 1)."""

    def __init__(self, params: HexParams, agent: int):
        if not 0 <= int(agent) < params.n_agents:
            raise ValueError(f'agent must be in [0, {params.n_agents - 1}], got {agent!r}')
        self.p = params
        self.agent = int(agent)
        g = params.grid
        self.base = params.bases[self.agent]
        self.costs = action_model(params.model).cost
        self.blocked = np.zeros(g.n_cells, dtype=bool)  # occupancy map, 0 = free (E27)
        self.prob = _maps.HexProbabilityMap(
            g, params.gamma, params.epsilon, threshold=params.threshold
        )
        self.zeta = np.full(g.n_cells, params.zeta0)
        self.density = _maps.CoverageDensity(g, params.sigma)
        self.density.reset(self.prob.probabilities())
        self._centres = g.centres()
        self.mode = HexMode.NORMAL
        self.state: HexState | None = None
        self.known: dict[int, HexShare] = {}  # teammate index -> its latest share
        self._visits: dict[int, set] = {}  # step -> cells counted as visited at that step
        self._found: list[int] = []
        self._new_obstacles: tuple[int, ...] = ()
        # cells certainly free (hex.fuel_estimate visited): the bases, the agent's own trail,
        # the teammates' cells heard in their shares
        self.visited = np.zeros(g.n_cells, dtype=bool)
        self.visited[list(params.bases)] = True
        self._rebuild_graph()

    # ---- step 1 ----

    def sense(self, state: HexState, reading: HexReading) -> HexShare:
        """Take the world's state and reading of this step; return the share to send."""
        if state.step != reading.step or state.cell != reading.cell:
            raise ValueError(
                f'reading (step {reading.step}, cell {reading.cell}) does not match the state '
                f'(step {state.step}, cell {state.cell})'
            )
        self.state = state
        self.visited[state.cell] = True
        if state.refuel_left > 0:
            self.mode = HexMode.REFUELLING
        elif self.mode == HexMode.REFUELLING:
            self.mode = HexMode.NORMAL  # the world restored the fuel
        self.prob.update([reading.cell], [reading.outcome])
        new = ()
        front = reading.front_cell
        if reading.front_blocked and front >= 0 and not self.blocked[front]:
            new = (int(front),)
        self._add_obstacles(new)
        self._new_obstacles = new
        return HexShare(
            sender=self.agent,
            step=state.step,
            cell=state.cell,
            heading=state.heading,
            fuel=state.fuel,
            mode=self.mode,
            readings=((reading.cell, int(reading.outcome)),),
            obstacles=new,
        )

    # ---- steps 2 to 6 ----

    def decide(self, inbox) -> HexStep:
        """Fuse the teammates' shares delivered for this step, then decide (spec 2.4)."""
        s = self.state
        if s is None:
            raise RuntimeError('decide() before sense()')
        k = s.step
        shares = sorted(
            (m for m in inbox if m.sender != self.agent), key=lambda m: (m.step, m.sender)
        )
        for m in shares:
            cells = [c for c, _ in m.readings]
            self.prob.update(cells, [o for _, o in m.readings])
            self._add_obstacles(m.obstacles)
            self.visited[m.cell] = True
            latest = self.known.get(m.sender)
            if latest is None or m.step >= latest.step:
                self.known[m.sender] = m
        self._age(k, [s.cell] + [m.cell for m in shares if m.step == k])
        for m in shares:
            if m.step < k:
                self._late_visit(m.step, m.cell)
        self._forget(k)
        newly = tuple(self.prob.found())
        self._found.extend(newly)
        self.density.update(self.prob.probabilities())

        team = self._team()
        idx = [a for a, _, _ in team]
        states = np.array([st for _, st, _ in team], dtype=np.int64)
        cells = states // N_HEADINGS
        me = idx.index(self.agent)
        refuelling = np.array([mode == HexMode.REFUEL for _, _, mode in team])
        bases = np.array([self.p.bases[a] for a in idx])
        trail = self.p.fuel_estimate == 'visited'
        if trail:
            self._home = _fuel.visited_home_costs(
                self.p.grid, None, self.visited, self.base, self.p.model, graph=self._graph
            )
        way = _partition.right_of_way(
            self.p.grid,
            None,
            states,
            refuelling,
            bases,
            model=self.p.model,
            ties=self.p.ties,
            graph=self._graph,
            free=self.visited if trail else None,
        )
        part = _partition.partition(
            self.p.grid,
            None,
            states,
            model=self.p.model,
            zeta=self.zeta,
            w_e=self.p.vor_w_e,
            w_f=self.p.vor_w_f,
            ties=self.p.ties,
            region_actions=self.p.region_actions,
            refuelling=way.going,
            refuel_cost=self.p.refuel_cost,
            home=bases,
            graph=self._graph,
            paths=way.paths,
        )
        phi = self.density.phi
        _, per_agent = _maps.coverage_cost(self.p.grid, part.owner, cells, phi)
        others = np.delete(cells, me)
        margins = self.range_margins(np.delete(np.asarray(idx, dtype=np.int64), me))
        region = part.limited == me
        if way.claim[s.cell] not in (-1, me):
            region[s.cell] = False  # on a going teammate's way home: give way (step aside)
        decision = self._choose(s, region, part.owner == me, others, margins, phi)
        self.mode = decision.mode
        action = HexAction(agent=self.agent, step=k, action=decision.action, mode=decision.mode)
        ids = np.asarray(idx)
        return HexStep(
            action=action,
            plan=decision.plan,
            value=decision.value,
            region=np.where(part.limited >= 0, ids[np.maximum(part.limited, 0)], -1),
            coverage_cost=float(per_agent[me]),
            total_uncertainty=float(self.zeta.sum()),
            newly_found=newly,
            found=tuple(sorted(self._found)),
            known_obstacles=int(self.blocked.sum()),
            reason=decision.reason,
        )

    # ---- the mode logic ----

    def range_margins(self, mates) -> np.ndarray:
        """``(m,)`` the planner's range margin [cells] towards the teammates ``mates``
        (indices): with ``hex.comm_constraint: all``, one move towards each teammate ranked
        before this agent by ``hex.ties`` (so of each pair exactly one agent keeps it), else 0."""
        mates = np.asarray(mates, dtype=np.int64).reshape(-1)
        if self.p.comm_constraint != 'all':
            return np.zeros(mates.size)
        first = mates < self.agent if self.p.ties == 'lowest_id' else mates > self.agent
        return np.where(first, _planner.MOVE_LENGTH, 0.0)

    def _choose(self, s: HexState, region, own, others, margins, phi) -> _Choice:
        p = self.p
        stay = (int(HexActionKind.STAY),)
        if self.mode == HexMode.REFUELLING:
            return _Choice(HexActionKind.STAY, HexMode.REFUELLING, stay, 0.0, 'refuelling')
        if self.mode == HexMode.REFUEL and s.cell == self.base:
            return _Choice(HexActionKind.STAY, HexMode.REFUEL, stay, 0.0, 'at the base')
        s0 = s.cell * N_HEADINGS + s.heading
        common = dict(
            grid=p.grid,
            costs=self.costs,
            region=region,
            teammates=others,
            comm_range=p.comm_range,
            constraint=PLANNER_RULE[p.comm_constraint],
            range_margins=margins,
            forbidden=others,
        )
        if self.mode == HexMode.NORMAL:
            gc = _planner.coverage_terms(
                p.grid, own, phi, normalised=p.coverage_term == 'normalised'
            )
            d = _planner.decide(
                self.succ,
                s0,
                fuel=s.fuel,
                zeta=self.zeta,
                gc=gc,
                w_e=p.w_e,
                w_c=p.w_c,
                lam=p.lam,
                mu=p.mu,
                horizon=p.horizon,
                home=self._home if p.refuelling else None,
                mu_f=p.mu_f,
                t_ref=p.refuel_steps,
                trail=p.fuel_estimate == 'visited',
                **common,
            )
            if d.mode == HexMode.NORMAL or not p.refuelling:
                return self._choice(d, HexMode.NORMAL)
            if s.cell == self.base:  # REFUEL begins at the base: start refuelling, pay nothing
                return _Choice(HexActionKind.STAY, HexMode.REFUEL, stay, 0.0, 'at the base')
        return self._choice(
            _planner.refuel_step(self.succ, s0, home=self._home, **common), HexMode.REFUEL
        )

    @staticmethod
    def _choice(d, mode: HexMode) -> _Choice:
        if d.action == _planner.NO_ACTION:  # boxed in (model B): wait; the world refuses it
            stay = (int(HexActionKind.STAY),)
            return _Choice(HexActionKind.STAY, mode, stay, 0.0, str(d.reason))
        plan = tuple(int(a) for a in d.plan)
        return _Choice(HexActionKind(d.action), mode, plan, float(d.value), str(d.reason))

    # ---- the team and the maps ----

    def _team(self):
        """``[(agent index, state, mode)]`` of every agent this one knows of, by index.

        Two agents are never in one cell, so a teammate last heard of in this agent's cell, or
        in the cell of a teammate heard of more recently (ties: the lower index), has left it
        (its share came late, ``comms.delay``, or its later ones were lost): it is left out of
        the team, which would otherwise put two generators in one cell.
        """
        s = self.state
        team = {self.agent: (s.cell * N_HEADINGS + s.heading, self.mode)}
        taken = {s.cell}
        for a, m in sorted(self.known.items(), key=lambda am: (-am[1].step, am[0])):
            if m.cell in taken:
                continue
            taken.add(m.cell)
            team[a] = (m.cell * N_HEADINGS + m.heading, m.mode)
        return [(a, st, mode) for a, (st, mode) in sorted(team.items())]

    def _age(self, step: int, cells) -> None:
        visited = np.unique(np.asarray(cells, dtype=np.int64))
        self.zeta = _maps.age(self.zeta, visited, self.p.mu, self.p.eta)
        self._visits[step] = set(visited.tolist())

    def _late_visit(self, step: int, cell: int) -> None:
        seen = self._visits.get(step)
        if seen is None or cell in seen:
            return  # already counted, or too old to know
        seen.add(cell)
        self.zeta[cell] *= self.p.mu / self.p.eta

    def _forget(self, step: int) -> None:
        for old in [t for t in self._visits if t <= step - self.p.visit_memory]:
            del self._visits[old]

    def _add_obstacles(self, cells) -> None:
        cells = [c for c in cells if not self.blocked[c]]
        if cells:
            self.blocked[cells] = True
            self._rebuild_graph()

    def _rebuild_graph(self) -> None:
        p = self.p
        self.succ = transitions(p.grid, self.blocked, p.model)
        self._graph = _partition.prepare(p.grid, self.blocked, p.model)
        if p.fuel_estimate == 'exact':
            self._home = _fuel.home_costs(p.grid, self.blocked, self.base, p.model)
        elif p.fuel_estimate == 'visited':  # the visited cells change every step: decide()
            self._home = None
        else:
            self._home = _fuel.approximate_home_costs(p.grid, self.blocked, self.base)


@dataclasses.dataclass(frozen=True)
class _Choice:
    action: HexActionKind
    mode: HexMode
    plan: tuple[int, ...]
    value: float
    reason: str
