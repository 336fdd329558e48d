"""A mission's sensing scenario: its sensor, its priors, and an agent's belief over them.

Binds the ten scenario models of :mod:`models` to a mission: which sensor the
simulator emulates and the agents assume, the prior maps built from the targets'
uncertainty regions, and :class:`Belief`, the agent's maps together with the
bookkeeping of found targets (one declaration per map when the number of targets
is known, one per cell when it is not).
"""
from __future__ import annotations

import numpy as np

from coopsearch_agent.core import models, sensors
from coopsearch_agent.core.mission import CATEGORICAL, KNOWN_NUMBER, SINGLE_CELL, WHOLE_FOOTPRINT, Mission
from coopsearch_agent.core.types import Found, Reading

#: Cap of a cell's prior when the number of targets is unknown: cells are independent,
#: and a prior of 1 could never be revised.
MAX_CELL_PRIOR = 0.99


def target_types(mission: Mission) -> tuple:
    """Type (1..m) of each real target; single-type scenarios use type 1 throughout."""
    t = mission.targets
    if mission.belief.scenario in CATEGORICAL:
        return t.types or tuple(range(1, t.count + 1))
    return (1,) * t.count


def make_sensor(mission: Mission):
    """The sensor model of the mission, in grid units (ranges divided by the resolution)."""
    s = mission.sensor
    rng_cells = s.range_m / mission.grid.resolution_m
    if s.model == 'bernoulli':
        return sensors.BernoulliSensor(s.gamma, s.epsilon)
    if s.model == 'range':
        return sensors.RangeBernoulliSensor(s.gamma, s.epsilon, rng_cells)
    confusion = np.asarray(s.confusion, dtype=float)
    if rng_cells > 0:
        return sensors.RangeCategoricalSensor(confusion, rng_cells)
    return sensors.CategoricalSensor(confusion)


def detection_rates(mission: Mission) -> tuple[float, float]:
    """(true-positive, false-positive) rates of a detection at the sensor, for the planner's
    value-after-a-look (a categorical sensor: the target classes' mean hit rate and the
    empty class's false alarm rate)."""
    s = mission.sensor
    if s.model != 'categorical':
        return s.gamma, s.epsilon
    c = np.asarray(s.confusion, dtype=float)
    return float(np.mean(np.diag(c)[1:])), float(1.0 - c[0, 0])


def layer_names(mission: Mission) -> list:
    sc, t = mission.belief.scenario, mission.targets
    if sc in KNOWN_NUMBER and sc not in CATEGORICAL:
        return [f'target_{i + 1}' for i in range(t.count)] + (['virtual'] if t.virtual else [])
    if sc in KNOWN_NUMBER:
        return [f'target_{i + 1}' for i in range(t.count)]       # one map per type = per target
    n_types = len(mission.sensor.confusion) - 1 if sc in CATEGORICAL else 1
    return [f'type_{k}' for k in range(1, n_types + 1)]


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
        # mission regions are (col0, row0, n_cols, n_rows); models.uniform_prior takes rows first
        maps = [models.uniform_prior(shape, (r0, c0, nr, nc), t.prior_mass) for c0, r0, nc, nr in t.regions]
        if t.virtual and sc not in CATEGORICAL:
            maps.append(models.virtual_target_prior(shape, t.virtual_mass))
        return np.array(maps).reshape((len(maps),) + shape)
    n_types = len(mission.sensor.confusion) - 1 if sc in CATEGORICAL else 1
    prior = np.zeros((n_types,) + shape)
    if t.virtual:
        prior += t.virtual_mass / (shape[0] * shape[1]) / n_types
    for (c0, r0, nc, nr), k in zip(t.regions, target_types(mission)):
        prior[k - 1, r0:r0 + nr, c0:c0 + nc] += t.prior_mass / (nc * nr)
    # per cell the classes share one probability budget: keep their sum below the cap
    total = prior.sum(axis=0)
    scale = np.where(total > MAX_CELL_PRIOR, MAX_CELL_PRIOR / np.maximum(total, 1e-300), 1.0)
    return prior * scale


def uncertainty_prior(mission: Mission) -> np.ndarray:
    """Initial uncertainty map ``(H, W)``: ``belief.zeta_region`` inside the targets' regions,
    ``belief.zeta_outside`` elsewhere (section 3.4.1.2)."""
    b = mission.belief
    zeta = np.full((mission.grid.height, mission.grid.width), b.zeta_outside)
    for c0, r0, nc, nr in mission.targets.regions:
        zeta[r0:r0 + nr, c0:c0 + nc] = b.zeta_region
    return zeta


class Belief:
    """An agent's probability maps and its search list."""

    def __init__(self, mission: Mission):
        self.mission = mission
        b = mission.belief
        self.scenario = b.scenario
        self.known = b.scenario in KNOWN_NUMBER
        self.whole_footprint = b.scenario in WHOLE_FOOTPRINT
        self.single_cell = b.scenario in SINGLE_CELL
        self.shape = (mission.grid.height, mission.grid.width)
        priors = build_priors(mission)
        if b.scenario in (1, 2, 3):
            priors = priors[0]
        self.model = models.make_model(b.scenario, self.shape, priors, make_sensor(mission), b.form)
        self.names = layer_names(mission)
        self.n_real = mission.targets.count
        self.range_dependent = mission.sensor.range_m > 0
        # known number: which maps are still searched; unknown number: which cells are declared
        self.searching = np.ones(self.model.n_maps, dtype=bool)
        self.declared = np.zeros(self.shape[0] * self.shape[1], dtype=bool)
        self.version = 0

    @property
    def n_maps(self) -> int:
        return self.model.n_maps

    def _args(self, r: Reading):
        outcomes = int(r.outcomes[0]) if self.whole_footprint and len(r.outcomes) == 1 else r.outcomes
        xy = (r.x, r.y) if self.range_dependent else None
        return r.cells, outcomes, xy

    def check(self, r: Reading) -> str | None:
        """Why a reading cannot be applied, or None."""
        if r.whole != self.whole_footprint:
            return ('a whole-footprint reading' if r.whole else 'a per-cell reading') + \
                f' does not fit scenario {self.scenario}'
        try:
            cells, outcomes, xy = self._args(r)
            if self.single_cell:
                self.model.check_reading(cells[:1], outcomes[:1], xy)
                sensors.check_cells(cells, self.shape)
                if np.asarray(outcomes).shape != np.asarray(cells).shape:
                    raise ValueError('outcomes must match cells')
            else:
                self.model.check_reading(cells, outcomes, xy)
        except ValueError as exc:
            return f'cells outside the grid or bad outcomes ({exc})'
        return None

    def apply(self, r: Reading) -> None:
        """Fuse one reading (already checked).  A single-cell sensor swept over several cells
        during a step reads them one at a time, in ascending order."""
        cells, outcomes, xy = self._args(r)
        if self.single_cell:
            for q, o in zip(np.asarray(cells), np.asarray(outcomes)):
                self.model.update(np.array([q]), np.array([o]), xy)
        else:
            self.model.update(cells, outcomes, xy)
        self.version += 1

    def probabilities(self) -> np.ndarray:
        return self.model.probabilities()

    def detect(self, step: int, agent_id: int) -> list:
        """Targets newly passing the threshold, as :class:`Found` (target_id 0 = "a target at
        this cell" when the number of targets is unknown)."""
        thr = self.mission.belief.threshold
        p = self.probabilities()
        out = []
        if self.known:
            real = self.searching.copy()
            real[self.n_real:] = False                     # the virtual target is never declared
            for f in models.detect_found(p, real, thr):
                self.searching[f.map_index] = False
                out.append(Found(target_id=f.map_index + 1, cell=f.cell, probability=f.probability,
                                 step=step, agent_id=agent_id))
        else:
            best = p.reshape(p.shape[0], -1).max(axis=0)
            for q in np.flatnonzero((best >= thr) & ~self.declared):
                self.declared[q] = True
                out.append(Found(target_id=0, cell=int(q), probability=float(best[q]), step=step,
                                 agent_id=agent_id))
        return out

    def mark_found(self, f: Found) -> None:
        """A teammate declared a target: take it off our search list too."""
        if self.known and 1 <= f.target_id <= self.n_real:
            self.searching[f.target_id - 1] = False
        elif not self.known and 0 <= f.cell < self.declared.size:
            self.declared[f.cell] = True

    def value_layers(self) -> np.ndarray:
        """What the planner collects, ``(M, H, W)``: the maps still searched (known number),
        or every type's map with the declared cells removed (unknown number)."""
        p = self.probabilities()
        if self.known:
            return p[self.searching]
        return np.where(self.declared.reshape(self.shape), 0.0, p)


def truth_labels(mission: Mission, truth_cells) -> np.ndarray:
    """Ground-truth label map ``(H, W)`` int: 0 = no target, k = a target of type k."""
    labels = np.zeros(mission.grid.height * mission.grid.width, dtype=np.int64)
    for q, k in zip(truth_cells, target_types(mission)):
        labels[int(q)] = k
    return labels.reshape(mission.grid.height, mission.grid.width)
