"""The continuous world of a chapter 6 mission and the in-process runner (spec 3.3-3.5).

The world owns the truth: the agents' poses (double integrators, exact zero-order hold,
:func:`coopsearch_sim.core.plant.double_integrator_step`; or wheeled robots, unicycles integrated
exactly along one arc per DFL substep, :func:`coopsearch_sim.core.plant.unicycle_step`, as
chapter 4's) and the REFERENCE uncertainty ``phi``, scanned from the true positions every step
with the agents' own update (:func:`coopsearch_agent.core.vorsearch.sensing.sense`; no
stochastic sensor in chapter 6: the update depends only on poses).  Per step ``n`` (O6-10:
sense before control):

1. :meth:`VorSearchWorld.sense`: ``phi <- phi min_i (1 - mu(., p_i(n)))`` (6-5), then the
   metrics at ``t = n dt``: ``E = sum_cells max(0, phi - phi*)`` (O6-2), the minimum pairwise
   distance and the pairs at ``d <= 2 r_o`` (collisions, O6-9);
2. the agents compute their commands from the positions of step ``n``;
3. :meth:`VorSearchWorld.advance`: ``p+ = p + dt v + dt^2/2 u``, ``v+ = v + dt u`` (a
   unicycle: its ``(v, w)`` substeps, each held over ``dt / substeps``), then the walls (O6-7):
   a coordinate outside ``Q = [0, W] x [0, H]`` is clamped onto the wall and its outward
   velocity component zeroed; each clamped coordinate counts once.

Wheeled robots (issue 10; ``kinds``).  A unicycle's state is its pose ``(x, y, theta)``; its
forward speed ``v`` is an input, the ``v`` of the last substep its DFL compensator commanded
(what wheel odometry reports); its map-frame velocity, in :attr:`VorSearchWorld.velocities`,
is ``v (cos theta, sin theta)``.  It starts at rest facing the domain's centre (chapter 4's
rule).  The wall rule, at the end of the step as for a double integrator: each coordinate
outside ``Q`` is clamped onto the wall (and counted); heading and speed are KEPT.  Zeroing the
"outward velocity" means, for a unicycle, zeroing its speed, whose state ``xi`` lives in the
compensator (``wmr_node``, or the runner's :class:`~coopsearch_agent.core.control.dfl.
DflController`), not in the plant: the simulator cannot reset it (``wmr_node`` resyncs ``xi``
from odometry only when asked, and resyncing every step would drop the last Euler substep of
``xi`` each period), so zeroing only the REPORTED speed hides the push from the agent's damping
term ``-k_p v`` while the compensator keeps driving at ``xi``: with ``u = 0`` (a clean cell) a
robot then presses into a corner for the rest of the mission (missions/ch6_wmr.yaml, seed 5:
517 clamps, against 86 with the speed kept; seed 3 did not reach ``E = 0`` in 60 s).  Kept, the
outward speed is damped by the agent's own law and the robot turns off the wall.

The run stops when ``E = 0`` after a scan or at the cap (O6-8).  A recall (the operator's, beyond
the thesis) flies the team home without sensing: :mod:`coopsearch_sim.core.vorsearch_recall`
drives :meth:`VorSearchWorld.advance`, measures with :meth:`VorSearchWorld.survey` and lands
agents with :meth:`VorSearchWorld.halt`.

Scenarios (spec 3.4, O6-3): ``'uniform'`` (scenario 1: ``phi = total / cells`` everywhere, 1
per cell by default, ``E0 = 9000`` at ``phi* = 0.1``) and ``'gaussians'`` (scenario 2: the sum of
``n_centres`` Gaussians of width ``sigma`` (4-15b, the printed normalisation, which the scaling
removes) with centres uniform in ``Q``, scaled so that ``sum_cells phi = total``).

Starts (O6-5): ``'random'``, uniform in ``Q``, each agent redrawn until it is more than
``2 r_o`` from every earlier one; ``'corner'`` and ``'corner_spaced'`` as
:func:`coopsearch_agent.core.mission.schema.corner_layout`.  Velocities start at 0 (O6-10).

Random streams: every draw comes from ``numpy.random.default_rng([seed, stream, ...])`` with
the stream keys below (starts, density, one conflict stream per agent), so a run is a pure
function of its arguments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from coopsearch_agent.core.coverage.voronoi import GridSpec
from coopsearch_agent.core.mission.schema import VorSearchConfig, corner_layout
from coopsearch_agent.core.types import readonly
from coopsearch_agent.core.vorsearch import geometry as _geo
from coopsearch_agent.core.vorsearch import sensing as _sen
from coopsearch_agent.core.vorsearch.agent import (
    VorSearchAgentCore,
    VorSearchParams,
    vorsearch_params,
)
from coopsearch_sim.core import plant

#: SeedSequence keys of the world's random streams.
STREAM_STARTS = 61
STREAM_DENSITY = 62
STREAM_CONFLICT = 63

#: Draws per agent before the random starts give up (a team that cannot be placed with every
#: pair > 2 r_o in Q is refused, not looped on forever).  At the thesis's density (5 agents,
#: excluded discs of 3 m^2 in 100 m^2) a draw is accepted with probability > 0.8.
MAX_START_DRAWS = 10000

SCENARIOS = ('uniform', 'gaussians')
STARTS = ('random', 'corner', 'corner_spaced')
#: The plants of :class:`VorSearchWorld` (the mission's ``vorsearch.kinds``).
DOUBLE_INTEGRATOR = 'double_integrator'
UNICYCLE = 'unicycle'
KINDS = (DOUBLE_INTEGRATOR, UNICYCLE)


# ----------------------------------------------------------------------------- set-up


def uniform_density(grid: GridSpec, total: float) -> np.ndarray:
    """Scenario 1: ``(rows, cols)`` with ``total / cells`` in every cell (read-only)."""
    grid = _geo.check_grid(grid)
    total = _geo.check_positive(total, 'total')
    return readonly(np.full((grid.rows, grid.cols), total / grid.n_cells))


def gaussian_density(grid: GridSpec, centres_m, sigma_m: float, total: float) -> np.ndarray:
    """Scenario 2: ``sum_j exp(-|q - c_j|^2 / (2 sigma^2)) / (sigma sqrt(2 pi))`` at the cell
    centres, scaled to ``sum_cells phi = total`` (O6-3); ``(rows, cols)``, read-only.

    ``centres_m`` (m, 2) [m]; ``sigma_m`` > 0 [m]; ``total`` > 0.
    """
    grid = _geo.check_grid(grid)
    c = _geo.check_points(centres_m, 'centres_m')
    sigma = _geo.check_positive(sigma_m, 'sigma_m')
    total = _geo.check_positive(total, 'total')
    x, y = grid.x_m(), grid.y_m()
    phi = np.zeros((grid.rows, grid.cols))
    for cx, cy in c:
        gx = np.exp(-((x - cx) ** 2) / (2.0 * sigma * sigma))
        gy = np.exp(-((y - cy) ** 2) / (2.0 * sigma * sigma))
        phi += np.outer(gy, gx) / (sigma * math.sqrt(2.0 * math.pi))
    s = float(phi.sum())
    if not s > 0.0:
        raise ValueError('the Gaussians vanish on every cell (sigma_m too small for the grid)')
    return readonly(phi * (total / s))


def draw_centres(grid: GridSpec, n_centres: int, rng: np.random.Generator) -> np.ndarray:
    """``(n_centres, 2)`` centres uniform in ``Q`` [m] (O6-3)."""
    w, h = grid.cols * grid.h_m, grid.rows * grid.h_m
    return rng.uniform([0.0, 0.0], [w, h], size=(int(n_centres), 2))


def start_positions(
    kind: str,
    n: int,
    grid: GridSpec,
    r_o_m: float,
    rng: np.random.Generator | None = None,
    corner_m: float = 0.5,
    corner_spacing_m: float = 1.1,
    spaced_spacing_m: float = 2.2,
) -> np.ndarray:
    """``(n, 2)`` start positions [m] (O6-5).

    ``'random'`` needs ``rng``; the corner layouts are deterministic and must fit in ``Q``.
    """
    grid = _geo.check_grid(grid)
    if kind not in STARTS:
        raise ValueError(f'kind must be one of {list(STARTS)}, got {kind!r}')
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f'n must be an integer >= 1, got {n!r}')
    w, h = grid.cols * grid.h_m, grid.rows * grid.h_m
    r_o = _geo.check_positive(r_o_m, 'r_o_m')
    if kind == 'random':
        if not isinstance(rng, np.random.Generator):
            raise ValueError('random starts need rng, a numpy.random.Generator')
        out = np.empty((n, 2))
        for k in range(n):
            for _ in range(MAX_START_DRAWS):
                q = rng.uniform([0.0, 0.0], [w, h])
                d = out[:k] - q
                if np.all(np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]) > 2.0 * r_o):
                    break
            else:
                raise ValueError(
                    f'cannot place {n} agents more than 2 r_o = {2 * r_o:g} m apart in the '
                    f'{w:g} x {h:g} m domain'
                )
            out[k] = q
        return out
    spacing = corner_spacing_m if kind == 'corner' else spaced_spacing_m
    out = np.asarray(corner_layout(kind, int(n), float(corner_m), float(spacing)), dtype=float)
    if np.any(out < 0.0) or np.any(out[:, 0] > w) or np.any(out[:, 1] > h):
        raise ValueError(f'{n} {kind!r} starts do not fit in the {w:g} x {h:g} m domain')
    return out


def pair_distances(points: np.ndarray) -> np.ndarray:
    """Distances [m] of every pair ``i < j`` of ``(n, 2)`` points (``triu_indices`` order)."""
    i, j = np.triu_indices(len(points), 1)
    d = points[i] - points[j]
    return np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])


# ----------------------------------------------------------------------------- the world


@dataclass(frozen=True)
class Scan:
    """The world's metrics after the scan of one step."""

    step: int
    t_s: float
    error: float  # E = sum_cells max(0, phi - phi*) (O6-2)
    min_distance: float  # [m]; inf for one agent
    collisions: int  # pairs at d <= 2 r_o (O6-9)
    phi_min: float  # smallest phi over the cells (>= 0)


class VorSearchWorld:
    """Truth of a chapter 6 mission: poses, the reference density, walls, metrics.

    Parameters
    ----------
    params : VorSearchParams
    phi0 : (rows, cols) array_like
        The prior density (copied).
    positions : (n, 2) array_like
        Start positions [m], inside ``Q``.
    velocities : (n, 2) array_like, optional
        Start velocities [m/s]; 0 by default (O6-10).  A unicycle's row must be 0 (it starts
        at rest).
    kinds : sequence of str, optional
        Per agent :data:`DOUBLE_INTEGRATOR` or :data:`UNICYCLE`; all double integrators by
        default.
    headings : (n,) array_like, optional
        Start headings [rad] of the unicycles (ignored for the double integrators, whose
        heading is 0); by default each unicycle faces the domain's centre.
    """

    def __init__(self, params, phi0, positions, velocities=None, *, kinds=None, headings=None):
        if not isinstance(params, VorSearchParams):
            raise ValueError(f'params must be VorSearchParams, got {type(params).__name__}')
        self.params = params
        self.phi = readonly(_geo.check_phi(phi0, params.grid, 'phi0'))
        p = _geo.check_points(positions, 'positions')
        w, h = params.width_m, params.height_m
        if np.any(p < 0.0) or np.any(p[:, 0] > w) or np.any(p[:, 1] > h):
            raise ValueError(f'positions must lie in the {w:g} x {h:g} m domain')
        self.positions = p.copy()
        if velocities is None:
            self.velocities = np.zeros_like(p)
        else:
            v = np.asarray(velocities, dtype=float)
            if v.shape != p.shape or not np.all(np.isfinite(v)):
                raise ValueError(f'velocities must be finite with shape {p.shape}')
            self.velocities = v.copy()
        n = len(p)
        kinds = (DOUBLE_INTEGRATOR,) * n if kinds is None or len(kinds) == 0 else tuple(kinds)
        if len(kinds) != n or not all(k in KINDS for k in kinds):
            raise ValueError(f'kinds must give one of {list(KINDS)} for each of the {n} agents')
        self.kinds = kinds
        self._uni = np.array([k == UNICYCLE for k in kinds], dtype=bool)
        if np.any(self.velocities[self._uni] != 0.0):
            raise ValueError('velocities: a unicycle starts at rest (its row must be 0)')
        if headings is None:
            centre = np.array([w, h]) / 2.0
            headings = np.arctan2(centre[1] - p[:, 1], centre[0] - p[:, 0])
        th = np.asarray(headings, dtype=float)
        if th.shape != (n,) or not np.all(np.isfinite(th)):
            raise ValueError(f'headings must be finite with shape ({n},) [rad]')
        #: Headings [rad] (0 for the double integrators) and the unicycles' forward speeds
        #: [m/s] (0 for the double integrators).
        self.theta = np.where(self._uni, plant.wrap_angle(th), 0.0)
        self.speed = np.zeros(n)
        self.step = 0
        self.e0 = _sen.total_error(self.phi, params.phi_star)
        self._mu0 = params.mu0

    @property
    def n_agents(self) -> int:
        return len(self.positions)

    def error(self) -> float:
        """``E = sum_cells max(0, phi - phi*)`` of the reference density (O6-2)."""
        return _sen.total_error(self.phi, self.params.phi_star)

    def sense(self) -> Scan:
        """The scan of step ``n`` from the true positions (6-5), then its metrics."""
        prm = self.params
        self.phi = _sen._sense(self.phi, prm.grid, self.positions, self._mu0, prm.r_gamma_m)
        return self.survey()

    def survey(self) -> Scan:
        """The metrics of step ``n`` without a scan (``phi`` unchanged: a recall's flight
        home senses nothing)."""
        prm = self.params
        d = pair_distances(self.positions)
        return Scan(
            step=self.step,
            t_s=self.step * prm.dt_s,
            error=self.error(),
            min_distance=float(d.min()) if len(d) else float('inf'),
            collisions=int(np.count_nonzero(d <= 2.0 * prm.r_o_m)),
            phi_min=float(self.phi.min()),
        )

    def odometry(self, k: int) -> tuple:
        """What agent ``k``'s (0-based) odometry reports: ``(x, y, yaw, vx_body, vy_body)``
        (the contract of chapter 4's ``CoverageWorld.odometry``).  A double integrator has yaw
        0 (its body frame is the map frame); a unicycle moves along its heading at ``v``."""
        if self._uni[k]:
            p = self.positions[k]
            return float(p[0]), float(p[1]), float(self.theta[k]), float(self.speed[k]), 0.0
        p, v = self.positions[k], self.velocities[k]
        return float(p[0]), float(p[1]), 0.0, float(v[0]), float(v[1])

    def advance(self, commands, twists=None) -> int:
        """Integrate every agent over one step, clamp to the walls (O6-7); returns the number
        of clamped coordinates.

        Parameters
        ----------
        commands : (n, 2) array_like
            Accelerations held over the step [m/s^2] (the unicycles' rows are not used).
        twists : mapping, optional
            ``{k: (substeps, 2)}`` for every unicycle ``k`` (0-based): rows ``(v [m/s],
            w [rad/s])``, each held over ``dt / substeps``.  Not needed without unicycles.
        """
        u = np.asarray(commands, dtype=float)
        if u.shape != self.positions.shape or not np.all(np.isfinite(u)):
            raise ValueError(f'commands must be finite with shape {self.positions.shape}')
        p, v = plant.double_integrator_step(self.positions, self.velocities, u, self.params.dt_s)
        uni = np.flatnonzero(self._uni)
        speed, theta = self.speed.copy(), self.theta.copy()
        for k in uni:
            cmds = self._twist(twists, int(k))
            h = self.params.dt_s / len(cmds)
            x, y, th = self.positions[k, 0], self.positions[k, 1], self.theta[k]
            for vk, wk in cmds:
                x, y, th = plant.unicycle_step(x, y, th, vk, wk, h)
            p[k] = (float(x), float(y))
            theta[k], speed[k] = float(th), float(cmds[-1, 0])
            v[k] = speed[k] * np.array([math.cos(theta[k]), math.sin(theta[k])])
        hi = np.array([self.params.width_m, self.params.height_m])
        low, high = p < 0.0, p > hi
        p = np.clip(p, 0.0, hi)
        out = (low & (v < 0.0)) | (high & (v > 0.0))
        if len(uni):  # a unicycle's speed is its wheels', kept at a wall (module docstring)
            out &= ~self._uni[:, None]
        v = np.where(out, 0.0, v)
        self.positions, self.velocities = p, v
        self.theta, self.speed = theta, speed
        self.step += 1
        return int(np.count_nonzero(low | high))

    def halt(self, which) -> None:
        """Bring the agents ``which`` ((n,) bool) to rest where they are: a landed agent's
        velocity, and a unicycle's speed, become 0."""
        mask = np.asarray(which)
        if mask.dtype != bool or mask.shape != (self.n_agents,):
            raise ValueError(f'which must be a ({self.n_agents},) bool array, got {which!r}')
        self.velocities = np.where(mask[:, None], 0.0, self.velocities)
        self.speed = np.where(mask, 0.0, self.speed)

    def _twist(self, twists, k: int) -> np.ndarray:
        if twists is None or k not in twists:
            raise ValueError(f'twists must give the (v, w) substeps of unicycle {k}')
        cmds = np.asarray(twists[k], dtype=float)
        if cmds.ndim != 2 or cmds.shape[1] != 2 or len(cmds) < 1 or not np.all(np.isfinite(cmds)):
            raise ValueError(
                f'twists[{k}] must be finite (substeps, 2) rows of (v, w), got shape {cmds.shape}'
            )
        return cmds


# ----------------------------------------------------------------------------- the runner


@dataclass(frozen=True, eq=False)
class VorSearchRun:
    """One in-process run (all arrays read-only).

    Scans are indexed ``k = 0 .. K-1`` (``t = k dt``), control steps ``s = 0 .. S-1`` with
    ``S = K - 1`` (no command after the last scan); agents in id order (ids ``1 .. n``).

    Attributes
    ----------
    scenario, starts : str
        ``starts`` is ``'given'`` when the positions were passed in.
    n_agents, seed : int
    dt_s : float
    e0 : float
        ``E`` of the prior, before the first scan.
    t_s, error, min_distance, collisions, phi_min : (K,) ndarray
        Per scan (:class:`Scan`).
    u_norm, v_norm : (S, n) ndarray
        ``|u|`` applied [m/s^2] and ``|v|`` at the step's start [m/s].
    modes : (S, n) ndarray of int8
        :class:`~coopsearch_agent.core.vorsearch.control.Mode` values.
    saturated, stalled : (S, n) ndarray of bool
    governed, infeasible : (S, n) ndarray of bool
        The braking governor replaced the command / found no command within every limit
        (``safety = 'brake'``; all False otherwise).
    clamps : (S,) ndarray of int64
        Wall clamps of each step (O6-7).
    positions : (K, n, 2) ndarray
        Positions at every scan [m].
    start_positions : (n, 2) ndarray
    centres : (m, 2) ndarray
        Scenario 2's Gaussian centres [m] (empty for scenario 1).
    """

    scenario: str
    starts: str
    n_agents: int
    seed: int
    dt_s: float
    e0: float
    t_s: np.ndarray
    error: np.ndarray
    min_distance: np.ndarray
    collisions: np.ndarray
    phi_min: np.ndarray
    u_norm: np.ndarray
    v_norm: np.ndarray
    modes: np.ndarray
    saturated: np.ndarray
    stalled: np.ndarray
    governed: np.ndarray
    infeasible: np.ndarray
    clamps: np.ndarray
    positions: np.ndarray
    start_positions: np.ndarray
    centres: np.ndarray = field(default_factory=lambda: readonly(np.zeros((0, 2))))

    @property
    def reached_zero(self) -> bool:
        return bool(self.error[-1] == 0.0)

    def time_to(self, fraction: float) -> float:
        """First ``t`` [s] with ``E <= fraction * E0`` (``fraction = 0``: ``E = 0``); nan if the
        run never got there."""
        hit = np.flatnonzero(self.error <= float(fraction) * self.e0)
        return float(self.t_s[hit[0]]) if len(hit) else float('nan')

    @property
    def mode_switches(self) -> np.ndarray:
        """(n,) changes of mode per agent."""
        return np.count_nonzero(np.diff(self.modes.astype(np.int64), axis=0), axis=0)

    @property
    def saturated_fraction(self) -> float:
        """Share of (step, agent) commands that were scaled to ``u_max``."""
        return float(self.saturated.mean()) if self.saturated.size else 0.0


def simulate(
    params: VorSearchParams,
    scenario: str = 'uniform',
    n_agents: int = 3,
    seed: int = 0,
    cap_s: float = 400.0,
    *,
    starts: str | None = None,
    sigma_m: float = 1.5,
    n_centres: int = 3,
    total: float = 10000.0,
    corner_m: float = 0.5,
    corner_spacing_m: float = 1.1,
    spaced_spacing_m: float = 2.2,
    phi0=None,
    positions=None,
) -> VorSearchRun:
    """Run a chapter 6 team in process: each agent a :class:`VorSearchAgentCore` hearing every
    pose, the world as above, until ``E = 0`` or ``cap_s``.

    Parameters
    ----------
    params : VorSearchParams
    scenario : {'uniform', 'gaussians'}
    n_agents : int
        Team size (ids ``1 .. n_agents``).
    seed : int
        Seeds the start, density and conflict streams.
    cap_s : float
        Cap [s], > 0 (rounded to whole steps).
    starts : {'random', 'corner', 'corner_spaced'}, optional
        Default: ``'random'`` for scenario 1, ``'corner'`` for scenario 2 (spec 3.4).
    sigma_m, n_centres, total
        The scenario's density (O6-3).
    corner_m, corner_spacing_m, spaced_spacing_m
        The corner layouts (O6-5).
    phi0 : (rows, cols) array_like, optional
        A density to use instead of the scenario's (the tests' small cases).
    positions : (n, 2) array_like, optional
        Starts to use instead of ``starts``.

    Returns
    -------
    VorSearchRun
    """
    if scenario not in SCENARIOS:
        raise ValueError(f'scenario must be one of {list(SCENARIOS)}, got {scenario!r}')
    if starts is None:
        starts = 'random' if scenario == 'uniform' else 'corner'
    cap = _geo.check_positive(cap_s, 'cap_s')
    steps = int(round(cap / params.dt_s))
    grid = params.grid
    centres = np.zeros((0, 2))
    if phi0 is None:
        if scenario == 'uniform':
            phi0 = uniform_density(grid, total)
        else:
            centres = draw_centres(grid, n_centres, np.random.default_rng([seed, STREAM_DENSITY]))
            phi0 = gaussian_density(grid, centres, sigma_m, total)
    given = positions is not None
    if not given:
        positions = start_positions(
            starts,
            n_agents,
            grid,
            params.r_o_m,
            np.random.default_rng([seed, STREAM_STARTS]),
            corner_m,
            corner_spacing_m,
            spaced_spacing_m,
        )
    world = VorSearchWorld(params, phi0, positions)
    n = world.n_agents
    ids = list(range(1, n + 1))
    agents = [
        VorSearchAgentCore(i, params, phi0, np.random.default_rng([seed, STREAM_CONFLICT, i]))
        for i in ids
    ]
    scans, pos = [], []
    u_norm, v_norm, modes, sat, stalled, clamps = [], [], [], [], [], []
    governed, infeasible = [], []
    while True:
        scan = world.sense()
        scans.append(scan)
        pos.append(world.positions.copy())
        if scan.error == 0.0 or world.step >= steps:
            break
        p, v = world.positions, world.velocities
        outs = [
            a.step(p[k], v[k], {ids[j]: p[j] for j in range(n) if j != k})
            for k, a in enumerate(agents)
        ]
        u = np.stack([o.command for o in outs])
        u_norm.append(np.sqrt((u * u).sum(axis=1)))
        v_norm.append(np.sqrt((v * v).sum(axis=1)))
        modes.append([int(o.mode) for o in outs])
        sat.append([o.saturated for o in outs])
        stalled.append([o.stalled for o in outs])
        governed.append([o.governed for o in outs])
        infeasible.append([o.infeasible for o in outs])
        clamps.append(world.advance(u))

    def col(name, dtype=float):
        return readonly([getattr(s, name) for s in scans], dtype=dtype)

    def steps_array(rows, dtype):
        return readonly(np.asarray(rows, dtype=dtype).reshape(len(rows), n))

    return VorSearchRun(
        scenario=scenario,
        starts='given' if given else starts,
        n_agents=n,
        seed=int(seed),
        dt_s=params.dt_s,
        e0=world.e0,
        t_s=col('t_s'),
        error=col('error'),
        min_distance=col('min_distance'),
        collisions=col('collisions', np.int64),
        phi_min=col('phi_min'),
        u_norm=steps_array(u_norm, float),
        v_norm=steps_array(v_norm, float),
        modes=steps_array(modes, np.int8),
        saturated=steps_array(sat, bool),
        stalled=steps_array(stalled, bool),
        governed=steps_array(governed, bool),
        infeasible=steps_array(infeasible, bool),
        clamps=readonly(clamps, dtype=np.int64),
        positions=readonly(np.stack(pos)),
        start_positions=readonly(np.asarray(positions, dtype=float)),
        centres=readonly(centres),
    )


def simulate_config(config: VorSearchConfig, n_agents: int, seed: int, **overrides):
    """:func:`simulate` with every setting from a mission's ``vorsearch`` section."""
    if not isinstance(config, VorSearchConfig):
        raise ValueError(f'config must be a VorSearchConfig, got {type(config).__name__}')
    kwargs = dict(
        scenario=config.scenario,
        n_agents=n_agents,
        seed=seed,
        cap_s=config.cap_s,
        starts=config.starts,
        sigma_m=config.sigma_m,
        n_centres=config.n_centres,
        total=config.total,
        corner_m=config.corner_m,
        corner_spacing_m=config.corner_spacing_m,
        spaced_spacing_m=config.spaced_spacing_m,
    )
    kwargs.update(overrides)
    return simulate(vorsearch_params(config), **kwargs)
