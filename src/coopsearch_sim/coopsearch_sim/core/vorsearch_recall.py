"""Recall (``/mission/recall``) of a chapter 6 team: every agent flies back to its start
position (beyond the thesis, which has no recall).

"Home" is the agent's start position (O6-5: drawn from the mission's seed, where it stood at
rest at ``t = 0``).  On a recall the simulator stops asking the agents and drives each double
integrator itself, at the mission's step and plant (:meth:`VorSearchWorld.advance`, walls
included):

* **The law**: the saturated PD law of :mod:`coopsearch_sim.core.homing` at the chapter's bound
  ``|u| <= vorsearch.u_max`` (L2361), cruising at ``u_max / 2`` (0.25 m/s at 0.5 m/s^2, the
  speeds of the thesis's agents: mean 0.1 to 0.2 m/s, peaks 0.5 m/s, docs/results.md).
* **Collisions**: the law's command then goes through the braking governor (beyond the thesis:
  :func:`coopsearch_agent.core.vorsearch.collision.braking_limits` for every teammate and
  :func:`~coopsearch_agent.core.vorsearch.collision.wall_limits`, solved by
  :func:`coopsearch_agent.core.vorsearch.control.govern`) at the mission's ``brake_mps2`` (or
  ``3 u_max / 8``) and ``brake_margin_m``, whatever ``vorsearch.safety`` says, with the
  teammates' TRUE velocities (the simulator knows them: no slack): the flight home is the
  simulator's, and agents heading for their homes cross each other's ways.  The governor keeps
  every pair able to stop short of ``2 r_o + margin``; an agent whose way a teammate blocks
  slides along it (the governor keeps the law's component along the half-plane).  The
  potential (6-32) is left out: it pushes apart agents closer than ``2 r_gamma``, and homes may
  be that close (the corner layout's 1.1 m), so it would hold them off their homes.
* **Going round**: a governor only brakes, so two agents meeting head on (or one flying at a
  landed one on its way) would stop nose to nose for good.  Before the governor, an agent with
  teammates ahead of it (nearer than its home and than ``2 r_gamma``, within
  :data:`AHEAD_COS` of its way home) adds ``u_max / 3`` across their directions, then the
  command is scaled back to ``u_max``: round each teammate on the side its home lies (the
  shorter way), and to its right when the teammate is dead ahead (within :data:`HEAD_ON_SIN`),
  so that both of a head-on pair veer to their right and pass each other, as ships do.
* **Landing**: within ``vorsearch.cell_m`` of its start and slower than ``vorsearch.v_tol``
  (O6-4: stopped), an agent lands: at rest (:meth:`VorSearchWorld.halt`), an obstacle at rest
  for the others' governors.
* **End**: the recall ends (``RECALLED``) when every agent has landed, or after the longest of
  the agents' :func:`~coopsearch_sim.core.homing.home_steps` from their state at the recall;
  agents still away (held back by a teammate) are named by :meth:`VorSearchRecall.away`.
* Nothing is sensed on the way home (``phi`` stays as the recall found it; the metrics come from
  :meth:`VorSearchWorld.survey`).
* **Wheeled robots** are not recalled: the governor steers accelerations and the unicycle law
  has no collision guard, so a team with one is refused (:data:`WHEELED_REFUSAL`).

Nothing here reads a clock or draws a random number.
"""

from __future__ import annotations

import numpy as np

from coopsearch_agent.core.vorsearch import collision as _col
from coopsearch_agent.core.vorsearch import control as _ctl
from coopsearch_agent.core.vorsearch.agent import VorSearchParams
from coopsearch_sim.core import homing
from coopsearch_sim.core.vorsearch_world import VorSearchWorld

#: A teammate is ahead when the angle between it and the way home has a cosine above this
#: (within 60 degrees): the keep-right rule's cone (module docstring).
AHEAD_COS = 0.5
#: A teammate ahead is dead ahead when the sine of its angle to the way home is below this
#: (about 6 degrees): then the agent goes round it to its right (module docstring).
HEAD_ON_SIN = 0.1

#: Why a chapter 6 team with wheeled robots cannot be recalled (the simulator's reply).
WHEELED_REFUSAL = (
    'the team has wheeled robots (vorsearch.kinds); the flight home steers double integrators '
    'under the braking governor that keeps them apart, and a wheeled robot has no such guard'
)


def home_law(params: VorSearchParams) -> homing.HomeLaw:
    """The flight home of a chapter 6 mission (module docstring)."""
    if not isinstance(params, VorSearchParams):
        raise ValueError(f'params must be VorSearchParams, got {type(params).__name__}')
    return homing.HomeLaw(
        u_max=params.rule.u_max, tol_m=params.grid.h_m, tol_mps=params.rule.v_tol
    )


class VorSearchRecall:
    """The flight home of one world's team (module docstring).

    Parameters
    ----------
    world : VorSearchWorld
        Double integrators only (ValueError naming :data:`WHEELED_REFUSAL` otherwise).
    homes : (n, 2) array_like
        The start positions [m].
    """

    def __init__(self, world: VorSearchWorld, homes):
        if not isinstance(world, VorSearchWorld):
            raise ValueError(f'world must be a VorSearchWorld, got {type(world).__name__}')
        if any(k != 'double_integrator' for k in world.kinds):
            raise ValueError(f'world: {WHEELED_REFUSAL}')
        h = np.asarray(homes, dtype=float)
        if h.shape != world.positions.shape or not np.all(np.isfinite(h)):
            raise ValueError(f'homes must be finite with shape {world.positions.shape} [m]')
        self.world = world
        self.homes = h.copy()
        self.law = home_law(world.params)
        self.landed = self._arrived()
        world.halt(self.landed)
        dt = world.params.dt_s
        steps = [
            homing.home_steps(self.law, float(np.hypot(*(q - p))), float(np.hypot(*v)), dt)
            for p, v, q in zip(world.positions, world.velocities, self.homes)
        ]
        #: The step by which the recall ends at the latest.
        self.last_step = world.step + max(steps)

    def _arrived(self) -> np.ndarray:
        w = self.world
        return homing.arrived(self.law, w.positions, np.hypot(*w.velocities.T), self.homes)

    @property
    def over(self) -> bool:
        """Every agent has landed, or the recall is at its bound."""
        return bool(self.landed.all()) or self.world.step >= self.last_step

    def step(self) -> int:
        """One step home: every agent not landed takes the law's command through the governor,
        the world integrates it; those then home land.  Returns the wall clamps (O6-7)."""
        if self.over:
            raise RuntimeError('the recall is over')
        w, prm, law = self.world, self.world.params, self.law
        p, v = w.positions, w.velocities
        moving = np.flatnonzero(~self.landed)
        nominal = homing.home_accel(law, p[moving], v[moving], self.homes[moving])
        u = np.zeros_like(p)
        for k, i in enumerate(moving):
            nominal[k] = self._go_round(int(i), nominal[k])
            normals, bounds = _col.braking_limits(
                int(i), p, v, prm.r_o_m, prm.brake_margin_m, prm.brake_mps2, prm.dt_s
            )
            wall_n, wall_b = _col.wall_limits(
                p[i], v[i], prm.width_m, prm.height_m, prm.brake_mps2, prm.dt_s
            )
            governed = _ctl.govern(
                nominal[k], np.vstack([normals, wall_n]), np.concatenate([bounds, wall_b]),
                law.u_max,
            )  # fmt: skip
            u[i] = governed.u
        clamps = w.advance(u)
        now = ~self.landed & self._arrived()
        w.halt(now)
        self.landed |= now
        return clamps

    def _go_round(self, i: int, u: np.ndarray) -> np.ndarray:
        """``u`` with the push round the teammates ahead of agent ``i`` (module docstring)."""
        w = self.world
        p = w.positions
        e = self.homes[i] - p[i]
        dist = float(np.hypot(*e))
        ahead = np.delete(p, i, axis=0) - p[i]
        d = np.hypot(*ahead.T)
        near = (d > 0.0) & (d < min(dist, 2.0 * w.params.r_gamma_m))
        near &= ahead @ e > AHEAD_COS * d * dist
        if not near.any():
            return u
        n = ahead[near] / d[near, None]  # unit directions of the teammates ahead
        sine = (n[:, 0] * e[1] - n[:, 1] * e[0]) / dist  # > 0: the home lies to their left
        side = np.where(np.abs(sine) < HEAD_ON_SIN, -1.0, np.sign(sine))  # dead ahead: right
        across = (side[:, None] * np.stack([-n[:, 1], n[:, 0]], axis=1)).sum(axis=0)
        norm = float(np.hypot(*across))
        if norm == 0.0:  # teammates ahead on both sides in balance: no side to take
            return u
        pushed = u + (self.law.a_p / norm) * across
        size = float(np.hypot(*pushed))
        return pushed * min(1.0, self.law.u_max / size) if size > 0.0 else pushed

    def away(self) -> tuple:
        """The agents (ids ``1 .. n``) not landed."""
        return tuple(int(k) + 1 for k in np.flatnonzero(~self.landed))
