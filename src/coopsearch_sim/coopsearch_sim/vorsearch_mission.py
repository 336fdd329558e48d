"""A chapter 6 mission's start and its per-scan truth, shared by the simulator node and the
in-process runner (ROS-free).

* :func:`vorsearch_setup`: the parameters, prior density, start positions and step cap, drawn
  from the mission's seed exactly as :func:`coopsearch_sim.core.vorsearch_world.
  simulate_config` draws them (a test checks the runner against ``simulate``);
* :class:`ScanRecord` / :func:`scan_record`: one scan's truth, one row of ``steps.csv`` and one
  ``/metrics/vorsearch`` message.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coopsearch_agent.core.mission.schema import Mission
from coopsearch_agent.core.types import readonly
from coopsearch_agent.core.vorsearch.agent import VorSearchParams, vorsearch_params
from coopsearch_sim.core import vorsearch_world as vw


@dataclass(frozen=True, eq=False)
class VorSearchSetup:
    """The start of a chapter 6 mission (arrays read-only).

    Attributes
    ----------
    params : VorSearchParams
    phi0 : (rows, cols) ndarray
        The prior density (O6-3).
    positions : (n, 2) ndarray
        Start positions [m] of the agents ``ids`` (O6-5); the velocities start at 0 (O6-10).
    centres : (m, 2) ndarray
        Scenario 2's Gaussian centres [m] (empty for scenario 1).
    ids : tuple of int
        Agent ids ``1 .. agents.count``.
    steps : int
        The cap in control steps (``cap_s / dt_s``); scans are ``0 .. steps`` at most.
    scenario : str
    seed : int
    kinds : tuple of str
        Per agent ``'double_integrator'`` or ``'unicycle'`` (``vorsearch.kinds``; all double
        integrators when the mission gives none).
    """

    params: VorSearchParams
    phi0: np.ndarray
    positions: np.ndarray
    centres: np.ndarray
    ids: tuple
    steps: int
    scenario: str
    seed: int
    kinds: tuple = ()

    @property
    def unicycles(self) -> tuple:
        """The ids of the wheeled robots, ascending."""
        return tuple(i for i, k in zip(self.ids, self.kinds) if k == vw.UNICYCLE)

    def world(self) -> vw.VorSearchWorld:
        """A fresh world at the start of the mission (unicycles at rest, facing the centre)."""
        return vw.VorSearchWorld(self.params, self.phi0, self.positions, kinds=self.kinds)


def vorsearch_setup(mission: Mission) -> VorSearchSetup:
    """The start of a ``vorsearch.enabled`` mission (ValueError otherwise)."""
    if not isinstance(mission, Mission) or not mission.vorsearch.enabled:
        raise ValueError('mission must be a chapter 6 mission (vorsearch.enabled: true)')
    x, seed, n = mission.vorsearch, int(mission.seed), int(mission.agents.count)
    params = vorsearch_params(x)
    grid = params.grid
    centres = np.zeros((0, 2))
    if x.scenario == 'uniform':
        phi0 = vw.uniform_density(grid, x.total)
    else:
        rng = np.random.default_rng([seed, vw.STREAM_DENSITY])
        centres = vw.draw_centres(grid, x.n_centres, rng)
        phi0 = vw.gaussian_density(grid, centres, x.sigma_m, x.total)
    positions = vw.start_positions(
        x.starts,
        n,
        grid,
        params.r_o_m,
        np.random.default_rng([seed, vw.STREAM_STARTS]),
        x.corner_m,
        x.corner_spacing_m,
        x.spaced_spacing_m,
    )
    return VorSearchSetup(
        params=params,
        phi0=readonly(phi0),
        positions=readonly(positions),
        centres=readonly(centres),
        ids=tuple(range(1, n + 1)),
        steps=int(round(x.cap_s / params.dt_s)),
        scenario=x.scenario,
        seed=seed,
        kinds=tuple(x.kinds) if x.kinds else (vw.DOUBLE_INTEGRATOR,) * n,
    )


@dataclass(frozen=True)
class ScanRecord:
    """The truth of scan ``step`` (:class:`~coopsearch_sim.core.vorsearch_world.Scan`) with the
    team's state and the wall clamps of the move into it.

    Attributes
    ----------
    step : int
    error, error0, phi_min : float
        ``E`` after the scan, ``E`` of the prior, the smallest phi (O6-2).
    min_distance : float
        [m]; inf for one agent.
    collisions : int
        Pairs at ``d <= 2 r_o`` (O6-9).
    clamps, clamps_total : int
        Coordinates clamped onto a wall moving into this scan (0 at scan 0), and so far (O6-7).
    done : bool
        ``E = 0`` or the cap: no command follows.
    x, y, vx, vy : tuple of float
        Positions [m] and velocities [m/s] of agents ``1 .. n``, frame ``map`` (a unicycle's
        velocity is its speed along its heading).
    """

    step: int
    error: float
    error0: float
    phi_min: float
    min_distance: float
    collisions: int
    clamps: int
    clamps_total: int
    done: bool
    x: tuple
    y: tuple
    vx: tuple
    vy: tuple


def scan_record(world: vw.VorSearchWorld, scan, clamps: int, clamps_total: int, steps: int):
    """The :class:`ScanRecord` of ``world`` right after its :meth:`~VorSearchWorld.sense`
    returned ``scan``; ``steps`` is the cap (:attr:`VorSearchSetup.steps`)."""
    p, v = world.positions, world.velocities
    return ScanRecord(
        step=int(scan.step),
        error=float(scan.error),
        error0=float(world.e0),
        phi_min=float(scan.phi_min),
        min_distance=float(scan.min_distance),
        collisions=int(scan.collisions),
        clamps=int(clamps),
        clamps_total=int(clamps_total),
        done=bool(scan.error == 0.0 or world.step >= steps),
        x=tuple(float(a) for a in p[:, 0]),
        y=tuple(float(a) for a in p[:, 1]),
        vx=tuple(float(a) for a in v[:, 0]),
        vy=tuple(float(a) for a in v[:, 1]),
    )
