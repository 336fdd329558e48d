"""Sensor emulation: readings drawn from the ground truth (thesis 2.1).

The simulator draws every reading an agent receives from a ground-truth label map with the
sensor model the agents assume (:mod:`coopsearch_agent.core.sensors`) and a caller-supplied
``numpy.random.Generator``; nothing here touches a global random state.
"""

from __future__ import annotations

import numpy as np

from coopsearch_agent.core import grid as _grid
from coopsearch_agent.core import sensors as _sensors


def _check_truth(truth, sensor) -> np.ndarray:
    t = np.asarray(truth)
    if t.ndim != 2 or t.dtype.kind not in 'iub':
        raise ValueError(
            f'truth must be an (H, W) integer label map, got shape {t.shape} dtype {t.dtype}'
        )
    m = sensor.n_types if _sensors.is_categorical(sensor) else None
    if t.size and (t.min() < 0 or (m is not None and t.max() > m)):
        raise ValueError(
            f'truth labels must be in [0, {m if m is not None else "inf"}] (0 = no target)'
        )
    return t


def _check_rng(rng) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f'rng must be a numpy.random.Generator, got {type(rng).__name__}')
    return rng


def emulate_cell_outcomes(sensor, truth, cells, rng, sensor_xy=None) -> np.ndarray:
    """Draw one outcome per footprint cell (multi-sensor readings, and classifiers).

    Parameters
    ----------
    sensor : sensor model
    truth : (H, W) int array_like
        Ground truth labels: 0 = no target, k >= 1 = a target of type k (for a detector,
        any positive label counts as a target).
    cells : (N,) array_like of int
        Footprint flat indices (distinct).
    rng : numpy.random.Generator
    sensor_xy : (2,) array_like, optional
        Required by range-dependent sensors.

    Returns
    -------
    (N,) int64 ndarray
        0/1 for a detector; the reported class ``0..m`` for a classifier.
    """
    rng = _check_rng(rng)
    if not (_sensors.is_bernoulli(sensor) or _sensors.is_categorical(sensor)):
        raise ValueError(
            f'sensor must be one of the sensor models of this module, got {type(sensor).__name__}'
        )
    truth = _check_truth(truth, sensor)
    cells = _grid.check_cells(cells, truth.shape)
    centres = _grid.cell_centres(cells, truth.shape)
    labels = truth.reshape(-1)[cells]
    if _sensors.is_bernoulli(sensor):
        gamma, epsilon = sensor.rates(centres, sensor_xy)
        p_hit = np.where(labels > 0, gamma, epsilon)
        return (rng.random(cells.size) < p_hit).astype(np.int64)
    conf = sensor.confusions(centres, sensor_xy)
    rows = conf[np.arange(cells.size), labels, :]  # (N, m+1)
    cum = np.cumsum(rows, axis=1)
    u = rng.random(cells.size)[:, None] * cum[:, -1:]  # scale guards the last cum < 1 by rounding
    return np.minimum((cum <= u).sum(axis=1), rows.shape[1] - 1).astype(np.int64)


def emulate_footprint_outcome(sensor, truth, cells, rng, sensor_xy=None) -> int:
    """Draw the single outcome of a single-sensor footprint (scenarios 3 and 8).

    The detection is the OR of independent virtual per-cell detectors (ERRATA 1).

    Parameters
    ----------
    sensor : BernoulliSensor or RangeBernoulliSensor
    truth, cells, rng, sensor_xy
        As in :func:`emulate_cell_outcomes`.

    Returns
    -------
    int
        1 if any virtual sensor fired, else 0.
    """
    if not _sensors.is_bernoulli(sensor):
        raise ValueError('sensor must be a Bernoulli detector for a single-sensor footprint')
    per_cell = emulate_cell_outcomes(sensor, truth, cells, rng, sensor_xy)
    return int(per_cell.any())
