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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coopsearch_agent.core.coverage import density, voronoi
from coopsearch_agent.core.mission.schema import Mission
from coopsearch_agent.core.mission.world import resolve
from coopsearch_sim.core import plant
from coopsearch_sim.core.world import MissionSim, MissionState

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
        return self.tick >= self.end_tick

    @property
    def search_due(self) -> bool:
        """A search step happens at this tick (before the service agents' commands)."""
        k = self.tick - self.start_tick
        return k >= 0 and k % self.period_ticks == 0 and not self.search.done

    @property
    def metrics_due(self) -> bool:
        return self.tick % self.metric_ticks == 0 or self.done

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
        if self.done:
            raise RuntimeError('the mission is over')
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
        self.tick += 1

    def finish(self) -> None:
        """The mission's time is up: a search still running ends with it (timed out)."""
        if not self.search.done:
            self.search.state = MissionState.TIMED_OUT

    def cost_exact(self) -> float:
        """H (4-3) of the true Voronoi partition of every service agent, exact density."""
        return float(voronoi.grid_partition(self.pos, self._exact).cost)

    def record(self) -> CoverageRecord:
        s = self.search.score
        return CoverageRecord(
            tick=self.tick,
            t_s=round(self.t_s, 9),
            search_step=self.search.step,
            cost_exact=self.cost_exact(),
            found_true=s.found_true,
            found_false=s.found_false,
            x_m=tuple(float(x) for x in self.pos[:, 0]),
            y_m=tuple(float(y) for y in self.pos[:, 1]),
        )
