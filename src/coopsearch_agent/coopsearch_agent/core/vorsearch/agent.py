"""One chapter 6 agent: its own uncertainty map, its limited-range cell and its command (spec 3.3).

The same object runs inside the agent node and inside the in-process runner
(:func:`coopsearch_sim.core.vorsearch_world.simulate`).  Per step ``n`` (dt = 0.1 s, L2313),
:meth:`VorSearchAgentCore.step` takes the agent's own position and velocity and the teammates'
positions it knows at step ``n``, and:

1. **senses** (6-5): its copy of phi is scanned from every known position (the phi update
   depends only on poses, so each agent holds the team's map as the thesis's agents do; with
   every pose known every copy equals the world's reference bit for bit; with poses missing
   the copies diverge);
2. computes its **cell** among the known agents, in id order (ties to the lower id):
   ``V'_i``, ``M'_i`` (with the mass scale, O6-1), ``C'_i``, ``e'_i``; ``e_i`` and ``q*_i`` when
   the switch needs them (:mod:`.geometry`);
3. the **potential** ``G_i`` (and ``G'_i`` with ``r_gamma'``, L2266) from the known teammates,
   with the collision clip of O6-9 (:mod:`.collision`);
4. the **switch** with the latch and the **command**, saturated to ``u_max``
   (:func:`.control.command`).

Sense before control (O6-10): the command of step ``n`` sees the map after the scan from the
positions of step ``n``.  Random conflict draws (O6-6) come from the generator given at
construction (one stream per agent), never a global one.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from coopsearch_agent.core.coverage.voronoi import GridSpec
from coopsearch_agent.core.mission.schema import BRAKE_SHARE, Mission, VorSearchConfig
from coopsearch_agent.core.types import readonly
from coopsearch_agent.core.vorsearch import collision as _col
from coopsearch_agent.core.vorsearch import control as _ctl
from coopsearch_agent.core.vorsearch import geometry as _geo
from coopsearch_agent.core.vorsearch import sensing as _sen
from coopsearch_agent.core.vorsearch.control import Mode

#: The safety layers after the law (VorSearchParams.safety).
SAFETY = ('none', 'brake')


@dataclass(frozen=True)
class VorSearchParams:
    """What every chapter 6 agent of a mission shares (units as in the mission section).

    Attributes
    ----------
    grid : GridSpec
        The domain's cells (``rows = height / cell``, ``cols = width / cell``).
    r_o_m, r_gamma_m, r_gamma_prime_m : float
        Safety radius, sensing radius, and the radius of the potential in (6-35) [m].
    gamma0, phi_star : float
        Sensor rate at the agent (6-1) and the accepted uncertainty (6-23).
    gains : Gains
    rule : SwitchRule
        Tolerances, latch, conflict rule and ``u_max``.
    mass_scale : float
        O6-1.
    dt_s : float
        Step [s].
    safety : str
        ``'none'`` (the thesis's law) or ``'brake'`` (the braking governor after the law,
        :func:`.collision.braking_limits` and :func:`.control.govern`; beyond the thesis).
    brake_mps2, brake_margin_m : float
        The governor's braking ``a`` [m/s^2], in (0, 3 u_max / 8] (one pair can always brake
        when ``a <= u_max / 2``; ``u_max / 8`` covers the error of the teammates' differenced
        velocities), and the gap it keeps beyond ``2 r_o`` [m], >= 0.
    """

    grid: GridSpec
    r_o_m: float = 0.5
    r_gamma_m: float = 1.0
    r_gamma_prime_m: float = 1.0
    gamma0: float = 0.9
    phi_star: float = 0.1
    gains: _ctl.Gains = _ctl.Gains()
    rule: _ctl.SwitchRule = _ctl.SwitchRule()
    mass_scale: float = 10.0
    dt_s: float = 0.1
    safety: str = 'none'
    brake_mps2: float = 0.1875
    brake_margin_m: float = 0.05

    def __post_init__(self):
        _geo.check_grid(self.grid)
        r_o, rg = _col.check_radii(self.r_o_m, self.r_gamma_m)
        rgp = float(self.r_gamma_prime_m)
        if not r_o < rgp <= rg:
            raise ValueError(
                f'r_gamma_prime_m must be in (r_o_m = {r_o:g}, r_gamma_m = {rg:g}] [m], got '
                f'{self.r_gamma_prime_m!r}'
            )
        _sen.mu0(self.gamma0, rg)  # checks gamma0
        _geo.check_nonnegative(self.phi_star, 'phi_star')
        _geo.check_positive(self.mass_scale, 'mass_scale')
        _geo.check_positive(self.dt_s, 'dt_s')
        if not isinstance(self.gains, _ctl.Gains) or not isinstance(self.rule, _ctl.SwitchRule):
            raise ValueError('gains must be a Gains and rule a SwitchRule')
        if self.safety not in SAFETY:
            raise ValueError(f'safety must be one of {list(SAFETY)}, got {self.safety!r}')
        a = _geo.check_positive(self.brake_mps2, 'brake_mps2')
        if a > BRAKE_SHARE * self.rule.u_max:
            raise ValueError(
                f'brake_mps2 must be in (0, 3 u_max / 8 = {BRAKE_SHARE * self.rule.u_max:g}] '
                f'[m/s^2], got {self.brake_mps2!r}'
            )
        _geo.check_nonnegative(self.brake_margin_m, 'brake_margin_m')

    @property
    def mu0(self) -> float:
        """``2 (gamma0 - 0.5) / r_gamma^2`` [1/m^2] (6-4)."""
        return _sen.mu0(self.gamma0, self.r_gamma_m)

    @property
    def width_m(self) -> float:
        return self.grid.cols * self.grid.h_m

    @property
    def height_m(self) -> float:
        return self.grid.rows * self.grid.h_m


def vorsearch_params(config) -> VorSearchParams:
    """The agents' parameters of a chapter 6 mission (a :class:`Mission` or its
    :class:`VorSearchConfig` section, which the schema has checked)."""
    x = config.vorsearch if isinstance(config, Mission) else config
    if not isinstance(x, VorSearchConfig):
        raise ValueError(f'expected a Mission or a VorSearchConfig, got {type(config).__name__}')
    grid = GridSpec(round(x.height_m / x.cell_m), round(x.width_m / x.cell_m), x.cell_m)
    return VorSearchParams(
        grid=grid,
        r_o_m=x.r_o_m,
        r_gamma_m=x.r_gamma_m,
        r_gamma_prime_m=x.r_gamma_prime_m or x.r_gamma_m,
        gamma0=x.gamma0,
        phi_star=x.phi_star,
        gains=_ctl.Gains(x.k_c, x.k_p, x.k_u, x.k_c_prime, x.k_p_prime, x.k_u_prime),
        rule=_ctl.SwitchRule(x.u_tol, x.v_tol, x.e_tol, x.latch, x.conflict, x.u_max),
        mass_scale=x.mass_scale,
        dt_s=x.dt_s,
        safety=x.safety,
        brake_mps2=x.brake_mps2 or BRAKE_SHARE * x.u_max,
        brake_margin_m=x.brake_margin_m,
    )


@dataclass(frozen=True, eq=False)
class VorSearchStep:
    """One agent's step: the command and what its status reports.

    Attributes
    ----------
    agent_id, step : int
    command : (2,) ndarray
        Acceleration to apply over the step [m/s^2], ``|command| <= u_max`` (read-only).
    command_raw : (2,) ndarray
        The law before saturation [m/s^2].
    saturated : bool
    mode : Mode
    q_star : (2,) ndarray or None
        The latched target of (6-35) [m] (None in NOMINAL).
    stalled : bool
        Cbar' held: the conflict rule ran this step.
    cell : LimitedCell
        ``V'_i`` and its aggregates (``mass`` M', ``centroid`` C', ``error_inner`` e').
    collisions : int
        Known teammates at ``d <= 2 r_o``.
    min_distance : float
        To the nearest known teammate [m] (inf when alone).
    governed : bool
        The braking governor replaced the law's saturated command (``safety = 'brake'``).
    infeasible : bool
        No command within ``u_max`` met every braking limit; the command minimises the
        largest excess.
    """

    agent_id: int
    step: int
    command: np.ndarray
    command_raw: np.ndarray
    saturated: bool
    mode: Mode
    q_star: np.ndarray | None
    stalled: bool
    cell: _geo.LimitedCell
    collisions: int
    min_distance: float
    governed: bool = False
    infeasible: bool = False

    @property
    def mass(self) -> float:
        """``M'_i`` [phi m^2] (with the mass scale)."""
        return self.cell.mass

    @property
    def centroid(self) -> np.ndarray:
        """``C'_i`` [m]."""
        return self.cell.centroid

    @property
    def error_inner(self) -> float:
        """``e'_i`` [phi m^2]."""
        return self.cell.error_inner

    @property
    def error_total(self) -> float:
        """``e_i`` [phi m^2] (computed over all of ``V_i`` on first read)."""
        return self.cell.error_total


def _check_xy(a, name: str) -> np.ndarray:
    out = np.asarray(a, dtype=float)
    if out.shape != (2,) or not np.all(np.isfinite(out)):
        raise ValueError(f'{name} must be a finite (2,) [x, y], got {np.shape(a)}')
    return out


class VorSearchAgentCore:
    """One chapter 6 agent (spec 3.3), ROS-free.

    Parameters
    ----------
    agent_id : int
        The agent's id (teammates' ids order the ties: lower first).
    params : VorSearchParams
    phi0 : (rows, cols) or (rows * cols,) array_like
        The prior density (copied), finite, >= 0.
    rng : numpy.random.Generator
        The agent's own stream for the random conflict rule.
    """

    def __init__(self, agent_id, params, phi0, rng):
        if isinstance(agent_id, (bool, np.bool_)) or not isinstance(agent_id, (int, np.integer)):
            raise ValueError(f'agent_id must be an integer, got {agent_id!r}')
        if not isinstance(params, VorSearchParams):
            raise ValueError(f'params must be VorSearchParams, got {type(params).__name__}')
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f'rng must be a numpy.random.Generator, got {type(rng).__name__}')
        self.agent_id = int(agent_id)
        self.params = params
        self._phi = readonly(_geo.check_phi(phi0, params.grid, 'phi0'))
        self._rng = rng
        self._state = _ctl.LatchState()
        self._mu0 = params.mu0
        self._heard: dict = {}  # teammates' positions at the last step (the governor's velocities)
        self.steps = 0

    @property
    def phi(self) -> np.ndarray:
        """(rows, cols) the agent's current density (read-only)."""
        return self._phi

    @property
    def mode(self) -> Mode:
        return self._state.mode

    def step(self, position, velocity, teammates: Mapping) -> VorSearchStep:
        """Sense, then the command of this step.

        Parameters
        ----------
        position : (2,) array_like
            ``p_i`` at step n [m].
        velocity : (2,) array_like
            ``p_i'`` at step n [m/s].
        teammates : mapping of int to (2,) array_like
            Known teammates' positions at step n [m] by id (the agent's own id is refused).

        Returns
        -------
        VorSearchStep
        """
        p = _check_xy(position, 'position')
        v = _check_xy(velocity, 'velocity')
        ids = [self.agent_id]
        pts = [p]
        for tid, q in teammates.items():
            if isinstance(tid, (bool, np.bool_)) or not isinstance(tid, (int, np.integer)):
                raise ValueError(f'teammate ids must be integers, got {tid!r}')
            if int(tid) == self.agent_id:
                raise ValueError(f'teammates must not include the agent itself ({tid})')
            ids.append(int(tid))
            pts.append(_check_xy(q, f'teammates[{tid}]'))
        order = np.argsort(ids, kind='stable')
        pts = np.stack(pts)[order]
        k = int(np.flatnonzero(order == 0)[0])
        ids = [ids[j] for j in order]
        heard = {i: pts[j] for j, i in enumerate(ids) if j != k}
        vel = np.zeros_like(pts)
        if self.params.safety == 'brake':
            vel[k] = v
            for j, i in enumerate(ids):  # a teammate heard at the last step: its mean velocity
                if j != k and i in self._heard:
                    vel[j] = (pts[j] - self._heard[i]) / self.params.dt_s
        out = self._step(k, pts, v, vel)
        self._heard = heard
        return out

    def _step(self, k: int, pts: np.ndarray, v: np.ndarray, vel: np.ndarray) -> VorSearchStep:
        prm = self.params
        self._phi = _sen._sense(self._phi, prm.grid, pts, self._mu0, prm.r_gamma_m)
        cell = _geo._limited_cell(
            k, pts, self._phi, prm.grid, prm.r_gamma_m, prm.phi_star, prm.mass_scale
        )
        rep = _col._repulsion(k, pts, prm.r_o_m, prm.r_gamma_m)
        if prm.r_gamma_prime_m == prm.r_gamma_m:
            rep_prime = rep
        else:
            rep_prime = _col._repulsion(k, pts, prm.r_o_m, prm.r_gamma_prime_m)
        outranked = bool(len(rep_prime.interacting) and rep_prime.interacting[0] < k)
        cmd = _ctl._command(
            self._state,
            cell,
            v,
            rep.gradient,
            rep_prime.gradient,
            prm.gains,
            prm.rule,
            self._rng,
            outranked,
        )
        self._state = cmd.state
        u, governed, infeasible = cmd.u, False, False
        if prm.safety == 'brake':
            # a differenced velocity is the mean over the last step: off by <= u_max dt / 2
            slack = 0.5 * prm.rule.u_max * prm.dt_s
            normals, bounds = _col._braking_limits(
                k, pts, vel, prm.r_o_m, prm.brake_margin_m, prm.brake_mps2, prm.dt_s, slack
            )
            walls, wall_bounds = _col._wall_limits(
                pts[k], v, prm.width_m, prm.height_m, prm.brake_mps2, prm.dt_s
            )
            normals = np.concatenate([normals, walls])
            bounds = np.concatenate([bounds, wall_bounds])
            gov = _ctl._govern(np.asarray(u), normals, bounds, prm.rule.u_max)
            u, governed, infeasible = gov.u, gov.changed, not gov.feasible
        out = VorSearchStep(
            agent_id=self.agent_id,
            step=self.steps,
            command=u,
            command_raw=cmd.u_raw,
            saturated=cmd.saturated,
            mode=cmd.mode,
            q_star=cmd.q_star,
            stalled=cmd.stalled,
            cell=cell,
            collisions=rep.collisions,
            min_distance=rep.min_distance,
            governed=governed,
            infeasible=infeasible,
        )
        self.steps += 1
        return out
