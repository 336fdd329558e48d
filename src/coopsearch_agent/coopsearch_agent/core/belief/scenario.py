"""A mission's sensing scenario: its sensor, its priors, and an agent's belief over them.

Binds the ten scenario models of :func:`~coopsearch_agent.core.belief.factory.make_model` to a
mission: which sensor the
simulator emulates and the agents assume, the prior maps built from the targets'
uncertainty regions, and :class:`Belief`, the agent's maps together with the
bookkeeping of found targets (one declaration per map when the number of targets
is known, one per cell when it is not).
"""

from __future__ import annotations

import numpy as np

from coopsearch_agent.core import grid, sensors
from coopsearch_agent.core.belief import found as _found
from coopsearch_agent.core.belief.base import (
    CATEGORICAL,
    KNOWN_NUMBER,
    SINGLE_CELL,
    WHOLE_FOOTPRINT,
)
from coopsearch_agent.core.belief.factory import make_model
from coopsearch_agent.core.belief.priors import build_priors
from coopsearch_agent.core.mission.schema import Mission
from coopsearch_agent.core.types import Found, Reading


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
        return [f'target_{i + 1}' for i in range(t.count)]  # one map per type = per target
    n_types = len(mission.sensor.confusion) - 1 if sc in CATEGORICAL else 1
    return [f'type_{k}' for k in range(1, n_types + 1)]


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
        self.model = make_model(b.scenario, self.shape, priors, make_sensor(mission), b.form)
        self.names = layer_names(mission)
        self.n_real = mission.targets.count
        self.range_dependent = mission.sensor.range_m > 0
        # known number: which maps are still searched; unknown number: which cells are declared
        self.searching = np.ones(self.model.n_maps, dtype=bool)
        # known number: the last map is the virtual target's (never declared, always searched)
        self.has_virtual = self.known and self.model.n_maps > self.n_real
        self.declared = np.zeros(self.shape[0] * self.shape[1], dtype=bool)
        self.version = 0

    @property
    def n_maps(self) -> int:
        return self.model.n_maps

    def _args(self, r: Reading):
        outcomes = (
            int(r.outcomes[0]) if self.whole_footprint and len(r.outcomes) == 1 else r.outcomes
        )
        xy = (r.x, r.y) if self.range_dependent else None
        return r.cells, outcomes, xy

    def check(self, r: Reading) -> str | None:
        """Why a reading cannot be applied, or None."""
        if r.whole != self.whole_footprint:
            return (
                'a whole-footprint reading' if r.whole else 'a per-cell reading'
            ) + f' does not fit scenario {self.scenario}'
        try:
            cells, outcomes, xy = self._args(r)
            if self.single_cell:
                self.model.check_reading(cells[:1], outcomes[:1], xy)
                grid.check_cells(cells, self.shape)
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
        if self.known:
            real = self.searching.copy()
            real[self.n_real :] = False  # the virtual target is never declared
            hits = _found.found_maps(p, real, thr)
            for k, q, _ in hits:
                self.searching[k] = False
                self.declared[q] = True  # a real target's cell: the virtual one is not there
            return [
                Found(target_id=k + 1, cell=q, probability=pr, step=step, agent_id=agent_id)
                for k, q, pr in hits
            ]
        hits = _found.found_cells(p, self.declared, thr)
        for q, _ in hits:
            self.declared[q] = True
        return [
            Found(target_id=0, cell=q, probability=pr, step=step, agent_id=agent_id)
            for q, pr in hits
        ]

    def mark_found(self, f: Found) -> None:
        """A teammate declared a target: take it off our search list too."""
        if self.known and 1 <= f.target_id <= self.n_real:
            self.searching[f.target_id - 1] = False
            if 0 <= f.cell < self.declared.size:
                self.declared[f.cell] = True
        elif not self.known and 0 <= f.cell < self.declared.size:
            self.declared[f.cell] = True

    def value_layers(self) -> np.ndarray:
        """What the planner collects, ``(M, H, W)``: the maps still searched (known number),
        or every type's map with the declared cells removed (unknown number).

        The virtual target's map (known number) is conditioned on the virtual target not
        being at a declared real target's cell (:func:`condition_virtual`): the looks that
        confirmed a real target are evidence for the virtual one too, and without this its
        mass gathers on the found cells and keeps the team circling them.
        """
        p = self.probabilities()
        if self.known:
            layers = p[self.searching]
            if self.has_virtual and self.declared.any():
                absent = float(self.model.absent_probability()[self.n_real])
                layers[-1] = condition_virtual(
                    p[self.n_real], self.declared.reshape(self.shape), absent
                )
            return layers
        return np.where(self.declared.reshape(self.shape), 0.0, p)


def condition_virtual(virtual: np.ndarray, declared: np.ndarray, absent: float) -> np.ndarray:
    """The virtual target's map given that it is at none of the ``declared`` cells.

    Every reading's likelihood is the same for all virtual-target cells it did not read, so
    conditioning the current map on "not in D" is exact: ``p(q) / (p(not D) + p(absent))``
    off D, 0 on D, with ``absent`` the probability that the virtual target does not exist.
    The normaliser is summed from the cells off D, not taken as ``1 - p(D)``: after a
    conclusive look p(D) rounds to 1 and the difference would lose every digit.  Returns zeros
    only when nothing off D is left.
    """
    rest = np.where(declared, 0.0, virtual)
    keep = float(rest.sum()) + float(absent)
    if not keep > 0.0:
        return np.zeros_like(virtual)
    return rest / keep
