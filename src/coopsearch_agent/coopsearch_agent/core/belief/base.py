"""What the ten probability-map models of thesis chapter 2 share: the interface, the
validation of a reading, and the scenario kinds.

The models themselves are in :mod:`.unknown` (scenarios 1-5) and :mod:`.known` (6-10);
:func:`.factory.make_model` picks one for a scenario.  Every model validates a reading
completely and computes the posterior before touching its state: on ``ValueError`` the state
is unchanged.  An observation that has probability 0 under the current belief (e.g. a
detection by a sensor with ``epsilon = 0`` where every prior is 0) raises ``ValueError`` too.
"""

from __future__ import annotations

import copy as _copy

import numpy as np

from coopsearch_agent.core import grid as _grid
from coopsearch_agent.core import sensors as _sensors

#: A map's scale offset absorbs its total when the total leaves [RESCALE_LOW, RESCALE_HIGH]
#: (O(1) above; an exact O(grid) resum below, which the drop rule normally pre-empts).
RESCALE_LOW = 1e-100


RESCALE_HIGH = 1e100


#: The incremental total of a map is recomputed exactly when it falls below this fraction
#: of its largest value since the last exact sum (cancellation guard).
RESYNC_DROP = 1e-4


#: Tolerance on probability sums that must not exceed 1 (prior masses, per-cell sums).
MASS_TOL = 1e-9


#: The full form renormalises each map exactly (an O(grid) sum) every this many updates,
#: so rounding cannot accumulate over long missions.
FULL_RENORMALISE_EVERY = 1000


SINGLE_CELL = frozenset({1, 4, 6, 9})


WHOLE_FOOTPRINT = frozenset({3, 8})


KNOWN_NUMBER = frozenset({6, 7, 8, 9, 10})


CATEGORICAL = frozenset({4, 5, 9, 10})


FORMS = ('relative', 'full')


_IMPOSSIBLE = (
    'outcomes: the reading has zero probability under the current belief and sensor model'
)


def _log(x) -> np.ndarray:
    """Natural log with log(0) = -inf and no warning."""
    x = np.asarray(x, dtype=np.float64)
    return np.log(x, out=np.full(x.shape, -np.inf), where=x > 0.0)


def _check_probabilities(priors, name='priors') -> np.ndarray:
    p = np.array(priors, dtype=np.float64)
    if p.size == 0 or not np.all(np.isfinite(p)) or p.min() < 0.0 or p.max() > 1.0:
        raise ValueError(f'{name} must be finite probabilities in [0, 1]')
    return p


def _exclusive_sum(v) -> np.ndarray:
    """``s_i = sum_{j != i} v_j`` for ``v <= 0`` (may hold -inf) without inf - inf."""
    prefix = np.concatenate([[0.0], np.cumsum(v)[:-1]])
    suffix = np.concatenate([np.cumsum(v[::-1])[::-1][1:], [0.0]])
    return prefix + suffix


class BeliefModel:
    """Common interface of the ten scenario models.

    Attributes
    ----------
    scenario : int
        Thesis scenario number, 1..10.
    shape : (H, W)
    sensor : sensor model of :mod:`coopsearch_agent.core.sensors`
    n_updates : int
        Number of readings fused so far.
    """

    scenario: int
    single_sensor = False

    def __init__(self, scenario: int, shape, sensor):
        self.scenario = int(scenario)
        self.shape = _grid.check_shape(shape)
        self.sensor = sensor
        self.n_updates = 0

    @property
    def n_cells(self) -> int:
        """Number of cells ``H * W``."""
        return self.shape[0] * self.shape[1]

    @property
    def n_maps(self) -> int:
        """Number of probability maps (types, or targets for known-number models)."""
        raise NotImplementedError

    def copy(self) -> BeliefModel:
        """An independent deep copy (the sensor, immutable, is shared)."""
        memo = {id(self.sensor): self.sensor}
        return _copy.deepcopy(self, memo)

    def probabilities(self) -> np.ndarray:
        """Posterior probability of each map's target in each cell, ``(n_maps, H, W)`` float64."""
        raise NotImplementedError

    # -- readings --------------------------------------------------------------------

    def check_reading(self, cells, outcomes, sensor_xy=None):
        """Validate and coerce one reading without applying it.

        Returns
        -------
        cells : (N,) int64 ndarray
        outcomes : (N,) int64 ndarray, or int for a single-sensor model
        sensor_xy : (2,) float64 ndarray or None
        """
        cells = _grid.check_cells(cells, self.shape)
        n = cells.size
        if n != 1 and self.scenario in SINGLE_CELL:
            raise ValueError(
                f'cells: scenario {self.scenario} has a single-cell footprint, got {n} cells'
            )
        n_classes = self.sensor.n_types + 1
        out = np.asarray(outcomes)
        if self.single_sensor:
            if out.size != 1 or out.ndim > 1:
                raise ValueError(
                    f'outcomes must be one int (0 or 1) for a single-sensor footprint, '
                    f'got shape {out.shape}'
                )
            if n == 0:
                raise ValueError('cells must not be empty for a single-sensor reading')
        elif out.shape != (n,):
            raise ValueError(f'outcomes must have shape ({n},) like cells, got {out.shape}')
        if out.size:
            if out.dtype.kind not in 'iub':
                raise ValueError(
                    f'outcomes must be integers in [0, {n_classes - 1}], got dtype {out.dtype}'
                )
            vals = out.ravel().tolist() if out.size <= _grid.SMALL_FOOTPRINT else None
            lo, hi = (min(vals), max(vals)) if vals is not None else (out.min(), out.max())
            if lo < 0 or hi >= n_classes:
                raise ValueError(
                    f'outcomes must be integers in [0, {n_classes - 1}], got [{lo}, {hi}]'
                )
        if self.single_sensor:
            out = int(out.ravel()[0])
        else:
            out = out.astype(np.int64, copy=False)
        if sensor_xy is not None:
            sensor_xy = _grid.check_xy(sensor_xy)
        elif self.sensor.range_dependent:
            raise ValueError('sensor_xy is required by a range-dependent sensor')
        return cells, out, sensor_xy

    def update(self, cells, outcomes, sensor_xy=None) -> None:
        """Fuse one reading.

        Parameters
        ----------
        cells : (N,) array_like of int
            Distinct flat indices of the footprint (N = 1 for scenarios 1, 4, 6, 9).
        outcomes : (N,) array_like of int, or int
            Per-cell outcomes (0/1, or the reported class 0..m); one int 0/1 for the
            single-sensor scenarios 3 and 8.
        sensor_xy : (2,) array_like, optional
            Sensor position in grid units; required by range-dependent sensors.

        Raises
        ------
        ValueError
            On invalid input or an impossible reading; the state is then unchanged.
        """
        cells, outcomes, sensor_xy = self.check_reading(cells, outcomes, sensor_xy)
        if cells.size == 0:
            return
        self._update(cells, outcomes, sensor_xy)
        self.n_updates += 1

    def _update(self, cells, outcomes, sensor_xy):
        raise NotImplementedError


def _check_sensor(scenario, sensor):
    if scenario in CATEGORICAL:
        if not _sensors.is_categorical(sensor):
            raise ValueError(
                f'sensor: scenario {scenario} needs a categorical sensor '
                f'(CategoricalSensor or RangeCategoricalSensor), got {type(sensor).__name__}'
            )
    elif not _sensors.is_bernoulli(sensor):
        raise ValueError(
            f'sensor: scenario {scenario} needs a Bernoulli sensor '
            f'(BernoulliSensor or RangeBernoulliSensor), got {type(sensor).__name__}'
        )
