"""Uncertainty maps: Dempster reduction (3-7, 3-8), ageing (5-1), entropy (3-9), and the
continuous uncertainty density of chapter 6 (6-4..6-6).

Grid maps are ``(H, W)`` arrays in the stack's convention (cell ``(i, j)`` has centre
``(j + 0.5, i + 0.5)``); the chapter-6 density is evaluated on an ``(P, 2)`` array of
points in the same units.
"""
from __future__ import annotations

import numpy as np

from . import sensors as _sensors


def _check_map(zeta, name='zeta') -> np.ndarray:
    z = np.array(zeta, dtype=np.float64)
    if z.ndim != 2 or not np.all(np.isfinite(z)) or (z.size and z.min() < 0.0):
        raise ValueError(f'{name} must be a finite, non-negative (H, W) map')
    return z


def _check_unit_open(value, name) -> float:
    v = float(value)
    if not 0.0 < v < 1.0:
        raise ValueError(f'{name} must be in (0, 1), got {value!r}')
    return v


def dempster_update(zeta, visits, mu: float) -> np.ndarray:
    """Uncertainty after looks with reduction rate ``mu``: ``zeta * mu ** visits`` (3-7, 3-8).

    Parameters
    ----------
    zeta : (H, W) array_like
        Uncertainty in [0, 1] (any non-negative value is accepted).
    visits : (H, W) array_like of int
        Number of agents that looked at each cell during the step (0 = not visited).
    mu : float
        Uncertainty reduction rate in (0, 1).

    Returns
    -------
    (H, W) float64 ndarray
    """
    z = _check_map(zeta)
    v = np.asarray(visits)
    if v.shape != z.shape or v.dtype.kind not in 'iu' or (v.size and v.min() < 0):
        raise ValueError(f'visits must be a non-negative integer map of shape {z.shape}')
    mu = _check_unit_open(mu, 'mu')
    return z * mu ** v


def age_and_reduce(zeta, visited, mu: float, eta: float) -> np.ndarray:
    """One step of (5-1): ``mu * zeta`` on visited cells, ``eta * zeta`` elsewhere.

    As printed, a cell seen by several agents in one step is reduced once (``mu``, not
    ``mu ** m`` as in (3-8)).

    Parameters
    ----------
    zeta : (H, W) array_like
        Non-negative uncertainty.
    visited : (H, W) array_like of bool
        Cells holding an agent at this step.
    mu : float
        Reduction rate in (0, 1).
    eta : float
        Ageing factor >= 1 (1 = static environment).

    Returns
    -------
    (H, W) float64 ndarray
    """
    z = _check_map(zeta)
    vis = np.asarray(visited)
    if vis.shape != z.shape or vis.dtype.kind != 'b':
        raise ValueError(f'visited must be a boolean map of shape {z.shape}')
    mu = _check_unit_open(mu, 'mu')
    eta = float(eta)
    if not (np.isfinite(eta) and eta >= 1.0):
        raise ValueError(f'eta must be a finite factor >= 1, got {eta!r}')
    return np.where(vis, mu * z, eta * z)


def entropy(probabilities) -> np.ndarray:
    """Binary Shannon entropy in bits of each cell's target probability (3-9).

    ``H(p) = -p log2 p - (1 - p) log2 (1 - p)``, with ``0 log 0 = 0``.

    Parameters
    ----------
    probabilities : array_like
        Any shape, values in [0, 1].

    Returns
    -------
    float64 ndarray of the same shape, in [0, 1].
    """
    p = np.array(probabilities, dtype=np.float64)
    if not np.all(np.isfinite(p)) or (p.size and (p.min() < 0.0 or p.max() > 1.0)):
        raise ValueError('probabilities must be finite and in [0, 1]')
    q = 1.0 - p
    with np.errstate(divide='ignore', invalid='ignore'):
        h = -np.where(p > 0.0, p * np.log2(p), 0.0) - np.where(q > 0.0, q * np.log2(q), 0.0)
    return h


def reduction_rate(points_xy, agent_xy, gamma0: float, sensing_range: float) -> np.ndarray:
    """Certainty gain of one measurement, (6-4): ``mu0 (r_gamma^2 - d^2)`` inside the range.

    ``mu = P(T) - P(not T) = 2 gamma(d) - 1`` for the sensor (6-1) with
    ``gamma = 1 - epsilon``; ``mu0 = 2 (gamma0 - 0.5) / r_gamma^2``.

    Parameters
    ----------
    points_xy : (P, 2) array_like
        Points in grid units.
    agent_xy : (2,) array_like
        Sensor position in grid units.
    gamma0 : float
        Peak true-positive rate in [0.5, 1].
    sensing_range : float
        ``r_gamma`` > 0, grid units.

    Returns
    -------
    (P,) float64 ndarray in [0, 2 gamma0 - 1].
    """
    sensor = _sensors.RangeBernoulliSensor(gamma0, 1.0 - float(gamma0), sensing_range)
    pts = np.asarray(points_xy, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2 or not np.all(np.isfinite(pts)):
        raise ValueError(f'points_xy must be a finite (P, 2) array, got shape {pts.shape}')
    xy = _sensors.check_xy(agent_xy, 'agent_xy')
    d2 = ((pts - xy) ** 2).sum(axis=1)
    mu0 = 2.0 * (sensor.gamma0 - 0.5) / sensor.sensing_range ** 2
    return np.where(d2 <= sensor.sensing_range ** 2, mu0 * (sensor.sensing_range ** 2 - d2), 0.0)


def density_update(phi, points_xy, agents_xy, gamma0: float, sensing_range: float) -> np.ndarray:
    """One step of the uncertainty density, (6-5): ``phi * min_i (1 - mu(q, p_i))``.

    Because ``mu`` decreases with distance, the minimum is attained by the nearest agent,
    i.e. the agent whose Voronoi cell holds the point: this is also (6-6).

    Parameters
    ----------
    phi : (P,) array_like
        Uncertainty density in [0, 1] at the points.
    points_xy : (P, 2) array_like
        Evaluation points in grid units (e.g. :func:`grid_points`).
    agents_xy : (n, 2) array_like
        Agent positions, n >= 1.
    gamma0, sensing_range : float
        As in :func:`reduction_rate`.

    Returns
    -------
    (P,) float64 ndarray
    """
    f = np.array(phi, dtype=np.float64)
    pts = np.asarray(points_xy, dtype=np.float64)
    agents = np.asarray(agents_xy, dtype=np.float64)
    if f.ndim != 1 or pts.shape != (f.size, 2):
        raise ValueError(f'phi must be (P,) and points_xy (P, 2); got {f.shape} and {pts.shape}')
    if not np.all(np.isfinite(f)) or (f.size and (f.min() < 0.0 or f.max() > 1.0)):
        raise ValueError('phi must be finite and in [0, 1]')
    if agents.ndim != 2 or agents.shape[1] != 2 or agents.shape[0] < 1 or not np.all(np.isfinite(agents)):
        raise ValueError(f'agents_xy must be a finite (n, 2) array with n >= 1, got shape {agents.shape}')
    keep = np.ones(f.size)
    for a in agents:   # loop over agents (few), vectorised over points
        keep = np.minimum(keep, 1.0 - reduction_rate(pts, a, gamma0, sensing_range))
    return f * keep


def grid_points(shape, spacing: float = 1.0) -> np.ndarray:
    """Points of a regular lattice over an ``(H, W)`` grid, ``(P, 2)`` ``(x, y)`` in grid units.

    ``spacing = 1`` gives the cell centres in flat order ``q = i * W + j``; smaller values
    refine the lattice (points at ``(k + 0.5) * spacing``).
    """
    h, w = _sensors.check_shape(shape)
    s = float(spacing)
    if not (np.isfinite(s) and s > 0.0):
        raise ValueError(f'spacing must be positive, got {spacing!r}')
    xs = (np.arange(int(np.floor(w / s))) + 0.5) * s
    ys = (np.arange(int(np.floor(h / s))) + 0.5) * s
    gx, gy = np.meshgrid(xs, ys)
    return np.stack([gx.ravel(), gy.ravel()], axis=1)
