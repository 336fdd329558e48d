"""One service agent of thesis chapter 4: the density from the search team's maps, its local
Voronoi cell and the double-integrator command (4-10).

A service agent holds the latest probability-map snapshot of the search team (one map per
real target; the virtual target only drives the search, O4-2), turns it into the density
(4-8) once per new snapshot (every decision period, L1719), and at every control step builds
its cell from itself and the service agents it hears (spec 1.3 step 4), then commands

    u = k1' (C - p) - k2 p'            (k1' = k1 M = 1, ERRATA 12; or the mass form)

Positions and velocities are in the ``map`` frame [m]; accelerations in [m/s^2].  The agent
node and the in-process runner both call :meth:`ServiceCore.command`, so a distributed run and
an in-process run compute the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coopsearch_agent.core.belief.priors import build_priors
from coopsearch_agent.core.coverage import control, density, voronoi
from coopsearch_agent.core.mission.schema import Mission
from coopsearch_agent.core.types import readonly


@dataclass(frozen=True)
class ServiceParams:
    """What a service agent needs of the mission (see ``coverage`` in the mission schema)."""

    shape: tuple  # (rows, cols) of the search grid
    resolution_m: float  # cell side [m]
    sigma_m: float  # kernel width of (4-15b) [m]
    k1: float  # position gain (k1' when normalised)
    k2: float  # damping gain [1/s]
    normalised: bool  # the thesis's k1' = k1 M = 1


def service_params(mission: Mission) -> ServiceParams:
    c = mission.coverage
    return ServiceParams(
        shape=(mission.grid.height, mission.grid.width),
        resolution_m=float(mission.grid.resolution_m),
        sigma_m=float(c.sigma_m),
        k1=float(c.k1),
        k2=float(c.k2),
        normalised=bool(c.normalised),
    )


def prior_maps(mission: Mission) -> np.ndarray:
    """The real targets' prior maps ``(n_targets, rows, cols)``: the density's source until
    the first snapshot (the virtual target drives the search only, O4-2)."""
    return build_priors(mission)[: mission.targets.count]


def real_target_layers(layers, names) -> np.ndarray:
    """The real targets' maps of a snapshot (a BeliefMap's layers and names, in float32 as
    published): every layer named ``target_<k>``, in order."""
    arr = np.asarray(layers)
    keep = [i for i, name in enumerate(names) if str(name).startswith('target_')]
    if len(names) != len(arr) or not keep:
        raise ValueError(f'a snapshot needs target_<k> layers, got names {list(names)}')
    return np.asarray(arr[keep], dtype=np.float32).astype(np.float64)


@dataclass(frozen=True, eq=False)
class ServiceCommand:
    """One control step of one service agent."""

    accel: np.ndarray  # (2,) [m/s^2], frame map
    mass: float  # M_i of the local cell (4-4)
    centroid: np.ndarray  # (2,) C_i [m] (own position when the mass is 0)
    n_cells: int  # cells of the local cell
    cells: np.ndarray  # (n_cells,) their flat indices, ascending (read-only)
    cost: float  # H_i: the cell's share of (4-3)
    neighbours: tuple  # ids of the service agents heard, ascending
    map_step: int  # search step of the maps the density came from (-1: the prior)


def _check_vec(value, name: str) -> np.ndarray:
    v = np.asarray(value, dtype=np.float64)
    if v.shape != (2,) or not np.all(np.isfinite(v)):
        raise ValueError(f'{name} must be a finite (x, y) pair, got {value!r}')
    return v


class ServiceCore:
    """The decision core of service agent ``agent_id``.

    Parameters
    ----------
    params : ServiceParams
    agent_id : int
        This agent's id (ties of the Voronoi cell go to the lowest id).
    prior_maps : (n_maps, rows, cols) array_like
        The real targets' prior maps: the density before any snapshot arrives.
    """

    def __init__(self, params: ServiceParams, agent_id: int, prior_maps):
        self.params = params
        self.agent_id = int(agent_id)
        rows, cols = params.shape
        self.grid = voronoi.GridSpec(rows, cols, params.resolution_m)
        self.centres = density.grid_centres_m((rows, cols), params.resolution_m)
        self.cell_area = params.resolution_m**2
        self.map_step = -2
        self.phi = np.zeros(rows * cols)
        self.set_maps(-1, prior_maps)

    def set_maps(self, step: int, maps) -> bool:
        """Take a snapshot of the search team's maps (``(n_maps, rows, cols)``, real targets
        only) made at search step ``step``; the density is recomputed only for a newer one.

        Returns True when the density changed.
        """
        if step <= self.map_step:
            return False
        arr = np.asarray(maps, dtype=np.float64)
        rows, cols = self.params.shape
        if arr.ndim != 3 or arr.shape[1:] != (rows, cols):
            raise ValueError(f'maps must have shape (n_maps, {rows}, {cols}), got {arr.shape}')
        if not np.all(np.isfinite(arr)) or arr.size and (arr.min() < 0.0 or arr.max() > 1.0):
            raise ValueError('maps must be finite probabilities in [0, 1]')
        self.phi = density.density(arr, self.params.resolution_m, self.params.sigma_m).ravel()
        # built once per snapshot: every control step's cell reuses it
        self.grid_density = voronoi.GridDensity(self.grid, self.phi, self.cell_area)
        self.map_step = int(step)
        return True

    def command(self, position, velocity, heard_ids=(), heard_positions=()) -> ServiceCommand:
        """The command (4-10) from the own state and the positions of the agents heard.

        Parameters
        ----------
        position, velocity : (2,) array_like
            Own ``p_i`` [m] and ``p_i'`` [m/s], frame map.
        heard_ids : sequence of int
            Ids of the service agents heard this step (not this agent).
        heard_positions : (K, 2) array_like
            Their positions [m].
        """
        p = _check_vec(position, 'position')
        v = _check_vec(velocity, 'velocity')
        ids = [int(j) for j in heard_ids]
        others = np.asarray(heard_positions, dtype=np.float64).reshape(-1, 2)
        if len(ids) != len(others):
            raise ValueError(
                f'heard_ids ({len(ids)}) and heard_positions ({len(others)}) '
                'must have the same length'
            )
        if self.agent_id in ids or len(set(ids)) != len(ids):
            raise ValueError(
                f'heard_ids must be distinct ids other than {self.agent_id}, got {ids}'
            )
        all_ids = np.array([self.agent_id, *ids], dtype=np.int64)
        points = np.vstack([p[None, :], others])
        cell = voronoi.grid_local_cell(self.agent_id, all_ids, points, self.grid_density)
        accel = control.coverage_accel(
            p[None, :],
            v[None, :],
            cell.centroid[None, :],
            np.array([cell.mass]),
            self.params.k1,
            self.params.k2,
            self.params.normalised,
        )[0]
        q = self.centres[cell.cells]
        cost = 0.5 * float(np.sum(((q - p) ** 2).sum(axis=1) * self.phi[cell.cells]))
        return ServiceCommand(
            accel=readonly(accel),
            mass=float(cell.mass),
            centroid=readonly(cell.centroid),
            n_cells=int(cell.cells.size),
            cells=readonly(cell.cells),
            cost=cost * self.cell_area,
            neighbours=tuple(sorted(ids)),
            map_step=self.map_step,
        )
