"""Prior maps: a uniform prior over a region, the virtual target, a mission's priors and its
initial uncertainty map (section 3.4.1.2)."""

from __future__ import annotations

import numpy as np

from coopsearch_agent.core import grid as _grid
from coopsearch_agent.core.belief.base import CATEGORICAL, KNOWN_NUMBER
from coopsearch_agent.core.mission.schema import Mission
from coopsearch_agent.core.region import Region

#: Cap of a cell's prior when the number of targets is unknown: cells are independent,
#: and a prior of 1 could never be revised.
MAX_CELL_PRIOR = 0.99


def uniform_prior(shape, region: Region | None = None, mass: float = 1.0) -> np.ndarray:
    """Prior of total ``mass`` spread uniformly over a region of the grid.

    Parameters
    ----------
    shape : (H, W)
    region : Region, optional
        ``(col0, row0, n_cols, n_rows)``; default the whole grid (the virtual target).
    mass : float
        Total probability in [0, 1].

    Returns
    -------
    (H, W) float64 ndarray
    """
    h, w = _grid.check_shape(shape)
    if not 0.0 <= float(mass) <= 1.0:
        raise ValueError(f'mass must be in [0, 1], got {mass!r}')
    reg = Region(0, 0, w, h) if region is None else Region(*(int(v) for v in region))
    if not reg.fits(w, h):
        raise ValueError(
            f'region {tuple(reg)!r} (col0, row0, n_cols, n_rows) must lie inside '
            f'the {w}x{h} grid with a positive size'
        )
    prior = np.zeros((h, w))
    prior[reg.slices] = float(mass) / reg.area
    return prior


def virtual_target_prior(shape, mass: float = 1.0) -> np.ndarray:
    """The thesis's virtual target: ``mass`` spread over the whole terrain, ``(H, W)``."""
    return uniform_prior(shape, None, mass)


def target_types(mission: Mission) -> tuple:
    """Type (1..m) of each real target; single-type scenarios use type 1 throughout."""
    t = mission.targets
    if mission.belief.scenario in CATEGORICAL:
        return t.types or tuple(range(1, t.count + 1))
    return (1,) * t.count


def build_priors(mission: Mission) -> np.ndarray:
    """Prior maps ``(n_maps, H, W)`` for the scenario's model.

    Known number: one map per target, uniform over its region with mass ``prior_mass``,
    then the virtual target over the whole terrain.  Unknown number: one map per type,
    each cell's probability ``prior_mass / region area`` inside the regions of targets of
    that type, plus ``virtual_mass / cells`` everywhere when ``virtual`` (the unknown-number
    counterpart of the virtual target: a reason to explore).
    """
    shape = (mission.grid.height, mission.grid.width)
    t, sc = mission.targets, mission.belief.scenario
    if sc in KNOWN_NUMBER:
        maps = [uniform_prior(shape, Region(*reg), t.prior_mass) for reg in t.regions]
        if t.virtual and sc not in CATEGORICAL:
            maps.append(virtual_target_prior(shape, t.virtual_mass))
        return np.array(maps).reshape((len(maps),) + shape)
    n_types = len(mission.sensor.confusion) - 1 if sc in CATEGORICAL else 1
    prior = np.zeros((n_types,) + shape)
    if t.virtual:
        prior += t.virtual_mass / (shape[0] * shape[1]) / n_types
    for reg, k in zip(t.regions, target_types(mission)):
        reg = Region(*reg)
        prior[(k - 1,) + reg.slices] += t.prior_mass / reg.area
    # per cell the classes share one probability budget: keep their sum below the cap
    total = prior.sum(axis=0)
    scale = np.where(total > MAX_CELL_PRIOR, MAX_CELL_PRIOR / np.maximum(total, 1e-300), 1.0)
    return prior * scale


def uncertainty_prior(mission: Mission) -> np.ndarray:
    """Initial uncertainty map ``(H, W)``: ``belief.zeta_region`` inside the targets' regions,
    ``belief.zeta_outside`` elsewhere (section 3.4.1.2)."""
    b = mission.belief
    zeta = np.full((mission.grid.height, mission.grid.width), b.zeta_outside)
    for reg in mission.targets.regions:
        zeta[Region(*reg).slices] = b.zeta_region
    return zeta
