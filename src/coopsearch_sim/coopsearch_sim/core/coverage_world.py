"""The simulated world of a chapter 4 mission: a search team and a service team in one clock.

Time advances in control steps ("ticks") of ``coverage.dt_s`` (0.1 s, L1606).  The search team
is the chapter 3 world (:class:`~coopsearch_sim.core.world.MissionSim`, unchanged): from
``coverage.search_start_s`` on, one search step every ``coverage.decision_period_s`` (5 s,
L1618).  The service agents are double integrators (exact zero-order hold, 4-9) or unicycles
integrated exactly along their arcs, one arc per DFL substep (4.3.4).  Per tick (spec 1.3):

1. a search step when one is due: the search agents decide, the search world moves them and
   draws their next readings; the snapshot of the lowest-id live search agent's maps is the
   one the service agents get (every decision period, L1719);
2. every service agent computes its command from the maps and the agents it hears
   (``heard``: a link where ``||p_i - p_j|| <= min(R_i, R_j)``, O4-6);
3. :meth:`CoverageWorld.advance` integrates the commands;
4. the metrics: the true coverage cost H (4-3) of the true Voronoi partition of all service
   agents under the exact density of the real targets (L1647, L1653), and the found targets.

Service agent ids follow the search agents': ``agents.count + 1 .. agents.count + n``.
Random draws (heterogeneous ranges) come from the mission seed's own stream.

**Mission control** (:mod:`coopsearch_sim.core.control`; beyond the thesis).  An abort
(:meth:`CoverageWorld.abort`) ends the mission at the current tick, both teams where they are.
A recall (:meth:`CoverageWorld.recall`, then :meth:`CoverageWorld.return_tick` once per tick)
takes both teams' laws out of the loop and flies everybody home, the mission going on past
``coverage.duration_s`` if it must:

* the search agents fly to their start positions by chapter 3's recall
  (:mod:`coopsearch_sim.core.recall`: the greedy turn towards the start at the planner's
  kinematics, landing within one step of it, at most
  :func:`~coopsearch_sim.core.recall.recall_step_limit` steps), one step at each of the
  search team's decision instants (every ``coverage.decision_period_s``), whether their
  search was still on or over;
* the service agents fly to their bases (their start positions) by the laws of
  :mod:`coopsearch_sim.core.homing`: a double integrator by the saturated PD law, a wheeled
  robot by the polar law evaluated at every DFL substep and integrated along its arcs, and
  each lands (at rest) once within ``grid.resolution_m`` (one search cell) of its base and
  slower than a tenth of the cruise speed.  Chapter 4 states no bound on ``|u|`` (spec 1.2:
  no saturation is stated), so the recall sets its own from the mission's one stated ground
  speed, the search team's ``v_s = agents.speed * grid.resolution_m /
  coverage.decision_period_s`` (4 m/s in Table 4-1, the QBot case's 20 cm/s, L1717): the
  double integrators cruise at ``v_s`` (``u_max = 6 lam v_s``: 8 m/s^2 and 0.4 m/s^2), the
  wheeled robots at ``min(v_s, coverage.wmr.v_max)`` with ``|w| <= coverage.wmr.w_max``.  No
  collision can happen: the service UAVs fly at their own levels (L1610) and the world has no
  collision model;
* the recall ends (``RECALLED``) at the first tick at which every agent of both teams has
  landed, or at its bound: the search team's step limit at its decision period or the
  longest :func:`~coopsearch_sim.core.homing.home_steps` of the service agents, whichever is
  later.  :meth:`CoverageWorld.away` names the agents still away.

While the team flies home nothing is sensed, no search decision is taken and no message
relayed; the metrics go on (the true H of the team as it returns).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from coopsearch_agent.core.coverage import density, voronoi
from coopsearch_agent.core.mission.schema import Mission
from coopsearch_agent.core.mission.world import resolve
from coopsearch_sim.core import homing, plant, recall
from coopsearch_sim.core.world import MissionSim, MissionState, StepRecord

#: SeedSequence key of the stream that draws the heterogeneous communication ranges.
_STREAM_RANGES = 6

DOUBLE_INTEGRATOR = 'double_integrator'
UNICYCLE = 'unicycle'


@dataclass(frozen=True)
class CoverageRecord:
    """The metrics of one tick (one row of coverage.csv)."""

    tick: int
    t_s: float
    search_step: int
    cost_exact: float  # H (4-3) of the true partition under the exact density
    found_true: int
    found_false: int
    x_m: tuple  # service agents, in id order
    y_m: tuple


def perimeter_bases(n: int, width_m: float, height_m: float) -> np.ndarray:
    """``n`` points evenly spaced along the terrain's border (O4-1), counter-clockwise from
    the south-west corner, at arc lengths ``(k + 1/2) P / n``; ``(n, 2)`` [m]."""
    perimeter = 2.0 * (width_m + height_m)
    s = (np.arange(n) + 0.5) * perimeter / n
    out = np.empty((n, 2))
    for k, d in enumerate(s):
        if d < width_m:
            out[k] = (d, 0.0)
        elif d < width_m + height_m:
            out[k] = (width_m, d - width_m)
        elif d < 2.0 * width_m + height_m:
            out[k] = (width_m - (d - width_m - height_m), height_m)
        else:
            out[k] = (0.0, height_m - (d - 2.0 * width_m - height_m))
    return out


#: A service agent has landed when slower than this share of its cruise speed (module
#: docstring): "slow", and reached in the same few time constants as the position tolerance.
SLOW_SHARE = 0.1


def home_law(mission: Mission) -> homing.HomeLaw:
    """The service team's flight home of a chapter 4 mission (module docstring)."""
    m, c = mission, mission.coverage
    v_s = m.agents.speed * m.grid.resolution_m / c.decision_period_s  # [m/s]
    rate = homing.HOME_RATE_PER_S
    return homing.HomeLaw(
        u_max=v_s * 2.0 * rate / homing.POSITION_SHARE,  # cruise a_p / k_d = v_s
        tol_m=m.grid.resolution_m,
        tol_mps=SLOW_SHARE * v_s,
        v_max=min(v_s, c.wmr.v_max),
        w_max=c.wmr.w_max,
        rate=rate,
    )


def ticks(value_s: float, dt_s: float) -> int:
    """A duration as a whole number of ticks (the schema checks it is one)."""
    return int(round(value_s / dt_s))


class CoverageWorld:
    """Search world, service agents' plants, links and the true coverage cost."""

    def __init__(self, mission: Mission):
        self.mission = m = resolve(mission)
        c = m.coverage
        self.search = MissionSim(m)
        self.dt_s = float(c.dt_s)
        self.tick = 0
        self.n_search = m.agents.count
        n = c.service_count
        self.ids = tuple(range(self.n_search + 1, self.n_search + 1 + n))
        self.kinds = tuple(c.kinds) if c.kinds else (DOUBLE_INTEGRATOR,) * n
        res = m.grid.resolution_m
        self.width_m, self.height_m = m.grid.width * res, m.grid.height * res
        bases = (
            np.asarray(c.bases, dtype=float)
            if c.bases
            else perimeter_bases(n, self.width_m, self.height_m)
        )
        self.pos = bases.reshape(n, 2).copy()
        self.home = bases.reshape(n, 2).copy()  # the service agents' bases [m]
        self.home.flags.writeable = False
        self.vel = np.zeros((n, 2))
        centre = np.array([self.width_m, self.height_m]) / 2.0
        # wheeled robots start at rest facing the terrain's centre
        self.theta = np.arctan2(centre[1] - self.pos[:, 1], centre[0] - self.pos[:, 0])
        self.speed = np.zeros(n)  # unicycles' forward speed v [m/s]
        self.ranges = self._ranges(np.random.default_rng([m.seed, _STREAM_RANGES]))
        self._links, self._links_tick = None, -1
        self.start_tick = ticks(c.search_start_s, self.dt_s)
        self.period_ticks = ticks(c.decision_period_s, self.dt_s)
        self.end_tick = ticks(c.duration_s, self.dt_s)
        self.metric_ticks = max(1, ticks(c.metrics_period_s, self.dt_s))
        self.centres = density.grid_centres_m((m.grid.height, m.grid.width), res)
        self.cell_area = res * res
        truth = np.asarray(self.search.truth, dtype=np.int64)
        rows, cols = np.divmod(truth, m.grid.width)
        self.targets_xy = np.stack([(cols + 0.5) * res, (rows + 0.5) * res], axis=1)
        self.phi_exact = density.exact_density(self.centres, self.targets_xy, c.sigma_m)
        grid = voronoi.GridSpec(m.grid.height, m.grid.width, res)
        self._exact = voronoi.GridDensity(grid, self.phi_exact, self.cell_area)
        #: ABORTED, RETURNING or RECALLED once the operator has stepped in (else None)
        self._control: MissionState | None = None
        self._flight: _SearchFlight | None = None  # the search team's way home
        self._landed = np.zeros(n, dtype=bool)  # service agents, from a recall on
        self._recall_end_tick = 0

    def _ranges(self, rng: np.random.Generator) -> np.ndarray:
        c, n = self.mission.coverage, len(self.ids)
        if c.range_max_m > 0.0:
            return rng.uniform(c.range_min_m, c.range_max_m, n)
        return np.full(n, c.range_m if c.range_m > 0.0 else np.inf)

    # ---- time -----------------------------------------------------------------------------
    @property
    def t_s(self) -> float:
        return self.tick * self.dt_s

    @property
    def done(self) -> bool:
        """The mission's time is up (``coverage.duration_s``)."""
        return self.tick >= self.end_tick

    @property
    def state(self) -> MissionState:
        """The mission's state: RUNNING until its time is up (whatever the search did), then
        the search's; ABORTED, RETURNING or RECALLED once the operator has stepped in."""
        if self._control is not None:
            return self._control
        return MissionState.RUNNING if not self.done else self.search.state

    @property
    def over(self) -> bool:
        """No tick follows: the time is up, the mission was aborted, or its recall is over."""
        return self.done if self._control is None else self._control.final

    @property
    def search_due(self) -> bool:
        """A search step happens at this tick (before the service agents' commands)."""
        k = self.tick - self.start_tick
        return k >= 0 and k % self.period_ticks == 0 and not self.search.done

    @property
    def metrics_due(self) -> bool:
        return self.tick % self.metric_ticks == 0 or self.over

    def map_source(self) -> int | None:
        """The search agent whose maps the service agents get: the lowest-id live one, once
        the search has started (None before: the service agents use the prior)."""
        if self.tick < self.start_tick or self.search.step == 0:
            return None
        live = self.search.live_ids()
        return live[0] if live else None

    # ---- links ----------------------------------------------------------------------------
    def index(self, agent_id: int) -> int:
        return self.ids.index(agent_id)

    def heard(self, agent_id: int) -> tuple:
        """``(ids, positions (K, 2))`` of the service agents ``agent_id`` hears now."""
        i = self.index(agent_id)
        if self._links_tick != self.tick:  # positions change once per tick: links too
            self._links, self._links_tick = voronoi.links(self.pos, self.ranges), self.tick
        link = self._links[i].copy()
        link[i] = False
        idx = np.flatnonzero(link)
        return tuple(self.ids[j] for j in idx), self.pos[idx].copy()

    def odometry(self, agent_id: int) -> tuple:
        """What the agent's odometry reports: ``(x, y, yaw, vx_body, vy_body)``.  A double
        integrator has no heading (yaw 0: its body frame is the map frame); a unicycle moves
        along its heading at ``v``.  Readers go through :mod:`coopsearch_agent.core.frames`."""
        i = self.index(agent_id)
        if self.kinds[i] == UNICYCLE:
            return (
                float(self.pos[i, 0]),
                float(self.pos[i, 1]),
                float(self.theta[i]),
                float(self.speed[i]),
                0.0,
            )
        return (
            float(self.pos[i, 0]),
            float(self.pos[i, 1]),
            0.0,
            float(self.vel[i, 0]),
            float(self.vel[i, 1]),
        )

    # ---- one tick -------------------------------------------------------------------------
    def advance(self, accels: dict, twists: dict) -> None:
        """Integrate one tick: ``accels[id]`` (2,) [m/s^2] for the double integrators,
        ``twists[id]`` (substeps, 2) of (v [m/s], w [rad/s]), each held for dt / substeps,
        for the unicycles.  A missing command is a zero command (the agent coasts or stops)."""
        if self.done or self._control is not None:
            raise RuntimeError(f'the mission is over or recalled ({self.state.name})')
        self._integrate(accels, twists)
        self.tick += 1

    def _integrate(self, accels: dict, twists: dict) -> None:
        for i, agent_id in enumerate(self.ids):
            if self.kinds[i] == UNICYCLE:
                cmds = np.asarray(twists.get(agent_id, np.zeros((1, 2))), dtype=float)
                cmds = cmds.reshape(-1, 2)
                h = self.dt_s / len(cmds)
                x, y, th = self.pos[i, 0], self.pos[i, 1], self.theta[i]
                for v, w in cmds:
                    x, y, th = plant.unicycle_step(x, y, th, v, w, h)
                self.pos[i] = (float(x), float(y))
                self.theta[i] = float(th)
                self.speed[i] = float(cmds[-1, 0])
            else:
                u = np.asarray(accels.get(agent_id, np.zeros(2)), dtype=float).reshape(1, 2)
                p, v = plant.double_integrator_step(
                    self.pos[i : i + 1], self.vel[i : i + 1], u, self.dt_s
                )
                self.pos[i], self.vel[i] = p[0], v[0]

    def finish(self) -> None:
        """The mission's time is up: a search still running ends with it (timed out)."""
        if not self.search.done:
            self.search.state = MissionState.TIMED_OUT

    # ---- mission control (the operator's abort and recall) --------------------------------
    def abort(self) -> None:
        """End the mission now, at the current tick: both teams stay where they are, and the
        state becomes ``ABORTED`` (a flight home stops where it is too)."""
        if self.over:
            raise RuntimeError(f'the mission is over ({self.state.name})')
        self._control = MissionState.ABORTED

    def recall(self) -> int:
        """Fly both teams home from this tick on (module docstring); returns the tick by
        which the recall ends at the latest.  The state becomes ``RETURNING``, or at once
        ``RECALLED`` when everybody has landed already; then :meth:`return_tick` advances."""
        if self.over or self._control is not None:
            raise RuntimeError(f'the mission is over or recalled already ({self.state.name})')
        self._control = MissionState.RETURNING
        s = self.search
        period = self.period_ticks
        # the next decision instant whose search step has not happened yet
        k = max(s.step, math.ceil((self.tick - self.start_tick) / period))
        self._flight = _SearchFlight(s, self.start_tick + k * period)
        law = home_law(self.mission)
        speeds = np.where(self._unicycles, np.abs(self.speed), np.hypot(*self.vel.T))
        self._landed = homing.arrived(law, self.pos, speeds, self.home)
        self._land(self._landed)
        service_ticks = [
            homing.home_steps(law, np.hypot(*(h - p)), v, self.dt_s, unicycle=u)
            for p, h, v, u in zip(self.pos, self.home, speeds, self._unicycles)
        ]
        search_ticks = (self._flight.next_tick - self.tick) + self._flight.limit * period
        self._recall_end_tick = self.tick + max([search_ticks, *service_ticks])
        self._end_recall()
        return self._recall_end_tick

    @property
    def _unicycles(self) -> np.ndarray:
        return np.array([k == UNICYCLE for k in self.kinds], dtype=bool)

    def _land(self, which: np.ndarray) -> None:
        self.vel[which] = 0.0
        self.speed[which] = 0.0

    def return_tick(self) -> bool:
        """One tick of the flight home: the search team's step if this tick is one of its
        decision instants, then the service agents' flight over the tick; ends the mission
        (``RECALLED``) when everybody has landed or at the bound.  Returns whether the search
        team stepped (a new step record)."""
        if self._control is not MissionState.RETURNING:
            raise RuntimeError(f'the mission is not returning ({self.state.name})')
        stepped = self._flight.fly(self.tick, self.period_ticks)
        law = home_law(self.mission)
        uni = self._unicycles
        moving = ~self._landed
        accels, twists = {}, {}
        di = np.flatnonzero(moving & ~uni)
        if len(di):
            u = homing.home_accel(law, self.pos[di], self.vel[di], self.home[di])
            accels = {self.ids[i]: u[k] for k, i in enumerate(di)}
        substeps = self.mission.coverage.wmr.substeps
        h = self.dt_s / substeps
        for i in np.flatnonzero(moving & uni):  # the law at every substep, as a DFL would run
            x, y, th = self.pos[i, 0], self.pos[i, 1], self.theta[i]
            cmds = np.empty((substeps, 2))
            for j in range(substeps):
                v, w = homing.home_twist(law, x, y, th, self.home[i, 0], self.home[i, 1])
                cmds[j] = (v[0], w[0])
                x, y, th = plant.unicycle_step(x, y, th, v[0], w[0], h)
            twists[self.ids[i]] = cmds
        for i in np.flatnonzero(self._landed):  # landed: at rest, nothing to integrate
            if uni[i]:
                twists[self.ids[i]] = np.zeros((1, 2))
        self._integrate(accels, twists)
        self.tick += 1
        speeds = np.where(uni, np.abs(self.speed), np.hypot(*self.vel.T))
        now = moving & homing.arrived(law, self.pos, speeds, self.home)
        self._land(now)
        self._landed |= now
        self._end_recall()
        return stepped

    def _end_recall(self) -> None:
        if (self._landed.all() and self._flight.home) or self.tick >= self._recall_end_tick:
            self._control = MissionState.RECALLED

    def away(self) -> tuple:
        """The agents (search and service ids) a recall has not brought home."""
        search = self._flight.away() if self._flight is not None else ()
        service = tuple(j for j, ok in zip(self.ids, self._landed) if not ok)
        return search + (service if self._flight is not None else ())

    def status_record(self) -> StepRecord:
        """The mission's step record (one ``MissionStatus``): the search team's (flying home
        after a recall) in the mission's :attr:`state`."""
        rec = self.search.record() if self._flight is None else self._flight.record(self.search)
        # RUNNING while the service team covers, even after the search has found every target:
        # a FINISHED status would end the service agents' mission before its time is up
        return replace(rec, state=self.state)

    def cost_exact(self) -> float:
        """H (4-3) of the true Voronoi partition of every service agent, exact density."""
        return float(voronoi.grid_partition(self.pos, self._exact).cost)

    def record(self) -> CoverageRecord:
        s = self.search.score
        return CoverageRecord(
            tick=self.tick,
            t_s=round(self.t_s, 9),
            search_step=self.search.step if self._flight is None else self._flight.step,
            cost_exact=self.cost_exact(),
            found_true=s.found_true,
            found_false=s.found_false,
            x_m=tuple(float(x) for x in self.pos[:, 0]),
            y_m=tuple(float(y) for y in self.pos[:, 1]),
        )


class _SearchFlight:
    """The search team's way home after a recall (module docstring): its live agents' poses,
    flown with :func:`coopsearch_sim.core.recall.fly_home` from the search world's poses at
    the recall, which stays as it was (its score, its trajectories)."""

    def __init__(self, search: MissionSim, next_tick: int):
        self.motion = search.motion
        self.ids = search.live_ids()
        self.x = np.array([search.x[i] for i in self.ids], dtype=float)
        self.y = np.array([search.y[i] for i in self.ids], dtype=float)
        self.h = np.array([search.h[i] for i in self.ids], dtype=np.int64)
        self.hx = np.array([search.home[i][0] for i in self.ids], dtype=float)
        self.hy = np.array([search.home[i][1] for i in self.ids], dtype=float)
        self.landed = recall.arrived(self.motion, self.x, self.y, self.hx, self.hy)
        self.step = self.first = search.step
        self.limit = recall.recall_step_limit(self.motion)
        self.last = search.step + self.limit
        self.next_tick = next_tick

    @property
    def home(self) -> bool:
        """Every search agent has landed, or the flight is at its step limit."""
        return bool(self.landed.all()) or self.step >= self.last

    def fly(self, tick: int, period_ticks: int) -> bool:
        """One step home if ``tick`` is the next decision instant and someone is away."""
        if tick != self.next_tick:
            return False
        self.next_tick += period_ticks
        if self.home:
            return False
        self.x, self.y, self.h, self.landed = recall.fly_home(
            self.motion, self.x, self.y, self.h, self.hx, self.hy, self.landed
        )
        self.step += 1
        return True

    def away(self) -> tuple:
        return tuple(i for i, ok in zip(self.ids, self.landed) if not ok)

    def record(self, search: MissionSim) -> StepRecord:
        """The search world's record of its last step, at this flight's step and poses (no
        sensing on the way home); before the first step home, the search world's own."""
        if self.step == self.first:
            return search.record()
        res = search.mission.grid.resolution_m
        return replace(
            search.record(),
            step=self.step,
            live_agents=len(self.ids),
            positives=0,
            cells_sensed=0,
            agent_ids=self.ids,
            x_m=tuple(float(v) * res for v in self.x),
            y_m=tuple(float(v) * res for v in self.y),
            heading_index=tuple(int(v) for v in self.h),
        )
