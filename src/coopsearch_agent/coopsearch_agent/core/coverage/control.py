"""Centroidal Voronoi control of double integrators (thesis 4.3.2) and its Lyapunov function.

Service agent ``i`` is a double integrator ``p_i'' = u_i`` (4-9), L1554, driven by (4-10), L1568:

    u_i = k1 M_i (C_i - p_i) - k2 p_i'                               (4-10), mass form
    u_i = k1' (C_i - p_i) - k2 p_i',   k1' := k1 M_i                  normalised form

The thesis's simulations and experiment quote ``k1' = k1 M_V = 1`` and ``k2 = 5`` (L1618,
L1713; ERRATA 12): the mass-normalised gain is what is fixed, so the normalised form is the
default here (``normalised=True``, ``k1`` then plays ``k1'``).  For a fixed centroid the loop
is ``s^2 + 5 s + 1`` (poles -0.209 and -4.79, overdamped).  ``M_i`` and ``C_i`` come from
:func:`coopsearch_agent.core.coverage.voronoi.partition` or ``local_cell``; an empty cell has
``C_i = p_i``, so the law only damps.  No saturation (O4-7).  The zero-order-hold plant lives
in ``coopsearch_sim.core.plant`` (one implementation).

Lyapunov function (E17).  The printed (4-11), L1576, is ``sum_i k1^i H_i + sum_i |p_i'|^2``;
(4-13) and (4-14) then disagree by a factor 2 and its derivative under (4-10) is
``-k1 dH/dp . p' - 2 k2 |p'|^2``, which is positive while the agents move downhill.  The
function that gives (4-15) is

    theta = k1 H + 1/2 sum_i |p_i'|^2                                 (4-11)*

with ONE common ``k1`` (the cells couple neighbours' H) and a density fixed in time; then
``theta' = -k2 sum_i |p_i'|^2 <= 0`` under the MASS form of (4-10).  Under the normalised
form the law is not the gradient of one fixed function and this argument does not apply
(in practice it still converges).
"""

from __future__ import annotations

import numpy as np

# ----------------------------------------------------------------------------- validation


def _check_gain(value, name: str) -> float:
    out = float(value)
    if not (np.isfinite(out) and out > 0.0):
        raise ValueError(f'{name} must be finite and > 0, got {value!r}')
    return out


def _check_xy(arr, name: str, n=None) -> np.ndarray:
    out = np.asarray(arr, dtype=float)
    if out.ndim != 2 or out.shape[1] != 2 or (n is not None and out.shape[0] != n):
        want = '(n, 2)' if n is None else f'({n}, 2)'
        raise ValueError(f'{name} must be an {want} array, got shape {np.shape(arr)}')
    if not np.all(np.isfinite(out)):
        raise ValueError(f'{name} must be finite')
    return out


# ----------------------------------------------------------------------------- public API


def coverage_accel(
    points, velocities, centroids, masses=None, k1=1.0, k2=5.0, normalised=True
) -> np.ndarray:
    """The control law (4-10) for every agent.

    Parameters
    ----------
    points : (N, 2) array_like
        Positions ``p_i`` [m].
    velocities : (N, 2) array_like
        Velocities ``p_i'`` [m/s].
    centroids : (N, 2) array_like
        Voronoi centroids ``C_i`` [m].
    masses : (N,) array_like, optional
        Voronoi masses ``M_i`` (>= 0); required when ``normalised`` is False, ignored otherwise.
    k1 : float
        Position gain, > 0: ``k1'`` [1/s^2] when normalised, else ``k1`` [1/(s^2 M units)].
    k2 : float
        Velocity (damping) gain [1/s], > 0.
    normalised : bool
        True: ``u = k1 (C - p) - k2 v`` (the thesis's ``k1' = k1 M = 1``, ERRATA 12).
        False: ``u = k1 M (C - p) - k2 v`` as printed (the Lyapunov form).

    Returns
    -------
    (N, 2) ndarray
        Accelerations ``u_i`` [m/s^2].
    """
    p = _check_xy(points, 'points')
    n = len(p)
    v = _check_xy(velocities, 'velocities', n)
    c = _check_xy(centroids, 'centroids', n)
    k1 = _check_gain(k1, 'k1')
    k2 = _check_gain(k2, 'k2')
    if normalised:
        gain = np.full(n, k1)
    else:
        if masses is None:
            raise ValueError('masses are required when normalised is False')
        m = np.asarray(masses, dtype=float)
        if m.shape != (n,) or not np.all(np.isfinite(m)) or np.any(m < 0.0):
            raise ValueError(f'masses must be ({n},), finite and >= 0, got shape {m.shape}')
        gain = k1 * m
    return gain[:, None] * (c - p) - k2 * v
