"""The limited-range sensor and the uncertainty density of chapter 6, (6-1)-(6-9) (spec 3.1).

Fields of a sensor at ``p`` over points ``q`` at squared distance ``r^2 = |q - p|^2`` [m^2]:

    (6-1) gamma(q)   = (gamma0 - 0.5) / r_gamma^2 (r_gamma^2 - r^2) + 0.5    r <= r_gamma
    (6-2) epsilon(q) = (epsilon0 - 0.5) / r_eps^2 (r_eps^2 - r^2) + 0.5      r <= r_eps
          (both 0.5 beyond their range)
    (6-3) P(T) = gamma P(E) + (1 - epsilon)(1 - P(E))     (= gamma for gamma = 1 - epsilon)
    (6-4) mu(q, p) = P(T) - P(T bar) = 2 gamma - 1 = mu0 (r_gamma^2 - r^2)  r <= r_gamma, else 0
          mu0 = 2 (gamma0 - 0.5) / r_gamma^2  [1/m^2];  mu(p, p) = 2 gamma0 - 1 (0.8 at 0.9)

with ``gamma = 1 - epsilon`` and ``r_eps = r_gamma`` (L2036), so that ``P(T) = gamma`` whatever
``P(E)``.  Functions take SQUARED distances, the arithmetic of :mod:`.geometry`.

Density update, one scan of every agent at step n (L2040; positions of step n, O6-10):

    (6-5) phi_{n+1}(q) = phi_n(q) min_i (1 - mu(q, p_i))        only the best measurement counts
    (6-6) phi_{n+1}(q) = phi_n(q) (1 - mu(q, p_i)),  q in V_i   (the same: mu falls with distance)
    (6-7)* phi_n - phi_{n+1} = phi_n mu(q, p_i) >= 0             (the reduction; sign fixed, E35)

:func:`sense` computes (6-5) in each agent's disc window against the agents whose windows
overlap it: a cell's value is ``phi (1 - max_j mu_j)`` over every agent that can see it, and a
cell in two windows gets the same value from both.  ``1 - mu`` is monotone in the computed
``r^2``, so the min over agents is the owner's factor bit for bit and (6-5) == (6-6) exactly.
Since ``0 <= mu <= 2 gamma0 - 1 <= 1``, phi never increases and stays >= 0.

Reduction (6-8)/(6-9), the total decrease of one scan, to be MAXIMISED:

    (6-9)  H   = sum_i H_i,  H_i = int_{V'_i} phi mu0 (r_gamma^2 - |q - p_i|^2) dq
    (6-10) H_i = Hbar_i - Hbarbar_i
    (6-11) Hbar_i    = int_{V'_i} phi mu0 r_gamma^2 dq
    (6-12) Hbarbar_i = int_{V'_i} phi mu0 |q - p_i|^2 dq

(6-13/14)* ``dH/dp_i = +2 mu0 M'_i (C'_i - p_i)`` (with the m^2 mass, ``mass_scale = 1``) holds
for H because its integrand vanishes on the disc's edge; it does NOT hold for ``-Hbarbar_i``
alone, since ``V'_i`` moves with ``p_i`` and so does ``Hbar_i`` (E36).  Error (6-23)
``e = max(0, phi - phi*)``; the world's metric is the CELL sum ``E = sum_cells e`` (O6-2,
scenario 1: ``E0 = 9000``), while the agents' ``e'_i, e_i`` are integrals (``A_c`` included,
:mod:`.geometry`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coopsearch_agent.core.types import readonly
from coopsearch_agent.core.vorsearch import geometry as _geo

# ----------------------------------------------------------------------------- validation


def _check_gamma0(value) -> float:
    v = float(value)
    if not (np.isfinite(v) and 0.5 <= v <= 1.0):
        raise ValueError(f'gamma0 must be in [0.5, 1], got {value!r}')
    return v


def _check_epsilon0(value) -> float:
    v = float(value)
    if not (np.isfinite(v) and 0.0 <= v <= 0.5):
        raise ValueError(f'epsilon0 must be in [0, 0.5], got {value!r}')
    return v


def _check_probability(value, name: str) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(v)) or np.any(v < 0.0) or np.any(v > 1.0):
        raise ValueError(f'{name} must be in [0, 1]')
    return v


def _check_d2(d2_m2) -> np.ndarray:
    d2 = np.asarray(d2_m2, dtype=float)
    if np.any(np.isnan(d2)) or np.any(d2 < 0.0):
        raise ValueError('d2_m2 must be squared distances >= 0 [m^2]')
    return d2


# ----------------------------------------------------------------------------- fields


def gamma_field(d2_m2, gamma0, r_gamma_m) -> np.ndarray:
    """(6-1): the true-positive rate at squared distance ``d2_m2`` [m^2] from the sensor.

    ``gamma0`` in [0.5, 1] is the rate at the sensor, ``r_gamma_m`` > 0 its range [m].
    Returns an array of ``d2_m2``'s shape, in [0.5, gamma0].
    """
    g0, rg = _check_gamma0(gamma0), _geo.check_positive(r_gamma_m, 'r_gamma_m')
    d2, rg2 = _check_d2(d2_m2), rg * rg
    return np.where(d2 <= rg2, (g0 - 0.5) / rg2 * (rg2 - d2) + 0.5, 0.5)


def epsilon_field(d2_m2, epsilon0, r_epsilon_m) -> np.ndarray:
    """(6-2): the false-positive rate at squared distance ``d2_m2`` [m^2]; ``epsilon0`` in
    [0, 0.5] at the sensor, ``r_epsilon_m`` > 0 [m].  Values in [epsilon0, 0.5]."""
    e0, re = _check_epsilon0(epsilon0), _geo.check_positive(r_epsilon_m, 'r_epsilon_m')
    d2, re2 = _check_d2(d2_m2), re * re
    return np.where(d2 <= re2, (e0 - 0.5) / re2 * (re2 - d2) + 0.5, 0.5)


def correct_reading(p_exists, gamma, epsilon) -> np.ndarray:
    """(6-3): ``P(T) = gamma P(E) + (1 - epsilon)(1 - P(E))``, the probability that a reading is
    correct, for ``P(E)`` = ``p_exists``; all in [0, 1], broadcast together."""
    pe = _check_probability(p_exists, 'p_exists')
    g = _check_probability(gamma, 'gamma')
    e = _check_probability(epsilon, 'epsilon')
    return g * pe + (1.0 - e) * (1.0 - pe)


def mu0(gamma0, r_gamma_m) -> float:
    """``mu0 = 2 (gamma0 - 0.5) / r_gamma^2`` [1/m^2] of (6-4)."""
    rg = _geo.check_positive(r_gamma_m, 'r_gamma_m')
    return 2.0 * (_check_gamma0(gamma0) - 0.5) / (rg * rg)


def mu_field(d2_m2, gamma0, r_gamma_m) -> np.ndarray:
    """(6-4): ``mu = mu0 (r_gamma^2 - d2)`` for ``d2 <= r_gamma^2``, else 0 (dimensionless, in
    [0, 2 gamma0 - 1])."""
    m0 = mu0(gamma0, r_gamma_m)
    rg = float(r_gamma_m)
    return _mu(_check_d2(d2_m2), m0, rg * rg)


def _mu(d2: np.ndarray, m0: float, rg2: float) -> np.ndarray:
    return np.where(d2 <= rg2, m0 * (rg2 - d2), 0.0)


def error_field(phi, phi_star) -> np.ndarray:
    """(6-23): ``e = max(0, phi - phi*)``, the same shape as ``phi``."""
    phi_star = _geo.check_nonnegative(phi_star, 'phi_star')
    return np.maximum(np.asarray(phi, dtype=float) - phi_star, 0.0)


def total_error(phi, phi_star) -> float:
    """``E = sum_cells max(0, phi - phi*)`` (O6-2: a cell sum, no cell area)."""
    return float(np.sum(error_field(phi, phi_star)))


# ----------------------------------------------------------------------------- the update


def sense(phi, grid, points, gamma0, r_gamma_m) -> np.ndarray:
    """One scan of every agent, (6-5) (== (6-6)).

    Parameters
    ----------
    phi : (rows, cols) or (rows * cols,) array_like
        Density before the scan, finite, >= 0.
    grid : GridSpec
    points : (n, 2) array_like
        Positions of the agents that scan [m] (any order: the update does not depend on it).
    gamma0 : float
        Sensor rate at the agent, in [0.5, 1].
    r_gamma_m : float
        Sensing radius [m], > 0.

    Returns
    -------
    (rows, cols) ndarray
        A new, read-only density (the input is not changed).
    """
    grid = _geo.check_grid(grid)
    phi = _geo.check_phi(phi, grid)
    pts = _geo.check_points(points)
    return _sense(phi, grid, pts, mu0(gamma0, r_gamma_m), float(r_gamma_m))


def _sense(phi: np.ndarray, grid, pts: np.ndarray, m0: float, rg: float) -> np.ndarray:
    out = np.array(phi, dtype=float)
    wins = [_geo.window(grid, p, rg) for p in pts]
    rg2 = rg * rg
    for i, win in enumerate(wins):
        if win.empty:
            continue
        best = _mu(_geo.window_d2(grid, pts[i], win), m0, rg2)
        for j, other in enumerate(wins):
            if j != i and other.overlaps(win):
                np.maximum(best, _mu(_geo.window_d2(grid, pts[j], win), m0, rg2), out=best)
        sl = win.slice()
        # from the input, not `out`: a cell in two windows gets one and the same value
        out[sl] = phi[sl] * (1.0 - best)
    out.setflags(write=False)
    return out


# ----------------------------------------------------------------------------- reduction


@dataclass(frozen=True)
class Reduction:
    """One scan's reduction per agent, (6-9)-(6-12), with the m^2 cell integral.

    Attributes
    ----------
    total : (n,) ndarray
        ``H_i`` [phi m^2] (6-9); ``sum(total)`` equals, to rounding, the whole decrease
        ``sum (phi_n - phi_{n+1}) A_c`` of :func:`sense` (6-8).
    bar, barbar : (n,) ndarray
        ``Hbar_i`` (6-11) and ``Hbarbar_i`` (6-12); ``total = bar - barbar``.
    """

    total: np.ndarray
    bar: np.ndarray
    barbar: np.ndarray


def reduction(points, phi, grid, gamma0, r_gamma_m) -> Reduction:
    """``H_i``, ``Hbar_i`` and ``Hbarbar_i`` of every agent over its limited cell ``V'_i``.

    Parameters
    ----------
    points : (n, 2) array_like
        Agent positions [m] in id order.
    phi : (rows, cols) or (rows * cols,) array_like
        Density, finite, >= 0.
    grid : GridSpec
    gamma0, r_gamma_m : float
        As :func:`sense`.
    """
    m0 = mu0(gamma0, r_gamma_m)
    rg = float(r_gamma_m)
    cells = _geo.limited_cells(points, phi, grid, rg, 0.0)
    phi_flat = _geo.check_phi(phi, grid).reshape(-1)
    area = grid.h_m * grid.h_m
    bar, barbar = np.zeros(len(cells)), np.zeros(len(cells))
    for i, cell in enumerate(cells):
        w = phi_flat[cell.inner] * area
        bar[i] = m0 * rg * rg * float(w.sum())
        barbar[i] = m0 * float(np.dot(w, _geo.squared_distances(grid, cell.inner, cell.position)))
    return Reduction(readonly(bar - barbar), readonly(bar), readonly(barbar))
