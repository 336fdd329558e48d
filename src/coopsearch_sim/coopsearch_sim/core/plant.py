"""The plants the simulator integrates for chapters 4 and 6: double integrators and unicycles.

Both are integrated EXACTLY over a step of held inputs, vectorised over agents; positions are
in the ``map`` frame [m], headings from the x axis (east) [rad].

Double integrator (4-9) under a zero-order hold of ``u`` over ``dt`` (the thesis's "discrete
time with a sampling time of 0.1 s", L1606, L1717):

    p+ = p + dt v + 1/2 dt^2 u,    v+ = v + dt u.

Unicycle (L1693-L1697) ``x' = v cos th, y' = v sin th, th' = w`` with ``(v, w)`` held over
``dt``: the robot runs along an arc of turn ``a = w dt``,

    x+ = x + v dt cos(th + a/2) sinc(a/2),   y+ = y + v dt sin(th + a/2) sinc(a/2),
    th+ = wrap(th + a),     sinc(z) = sin(z) / z,

which is ``(v/w)(sin(th + a) - sin th)`` etc. rewritten with half-angle identities so that no
difference of nearly equal sines is formed (that form loses ~eps/|a| relative accuracy).  For
``|a| <`` :data:`SMALL_TURN_RAD` the chord factor ``sinc(a/2)`` is replaced by 1, the
second-order (midpoint, RK2) step, as ros2_controllers ``Odometry::integrateExact`` falls
back to ``integrateRungeKutta2`` for a heading increment below 1e-6 rad.  Headings are
returned wrapped to (-pi, pi].
"""

from __future__ import annotations

import numpy as np

#: Heading increments ``|w dt|`` [rad] below this use the midpoint (RK2) step: its relative
#: error ``1 - sinc(a/2) ~ a^2 / 24`` is then below 4.2e-14 of the step length, and it avoids
#: dividing by a vanishing ``a`` (the ros2_controllers odometry threshold).
SMALL_TURN_RAD = 1e-6


# ----------------------------------------------------------------------------- validation


def _check_dt(dt_s) -> float:
    dt = float(dt_s)
    if not (np.isfinite(dt) and dt > 0.0):
        raise ValueError(f'dt_s must be finite and > 0 [s], got {dt_s!r}')
    return dt


def _check_finite(arr, name: str) -> np.ndarray:
    out = np.asarray(arr, dtype=float)
    if not np.all(np.isfinite(out)):
        raise ValueError(f'{name} must be finite')
    return out


# ----------------------------------------------------------------------------- public API


def wrap_angle(theta) -> np.ndarray:
    """Wrap angles [rad] to (-pi, pi]."""
    return -(np.mod(np.pi - np.asarray(theta, dtype=float), 2.0 * np.pi) - np.pi)


def double_integrator_step(p, v, u, dt_s) -> tuple:
    """Exact zero-order-hold step of ``p'' = u`` (4-9).

    Parameters
    ----------
    p : (N, 2) array_like
        Positions [m].
    v : (N, 2) array_like
        Velocities [m/s].
    u : (N, 2) array_like
        Accelerations held over the step [m/s^2].
    dt_s : float
        Step [s], > 0.

    Returns
    -------
    p_next, v_next : (N, 2) ndarray
    """
    dt = _check_dt(dt_s)
    p = _check_finite(p, 'p')
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f'p must be an (N, 2) array, got shape {p.shape}')
    v = _check_finite(v, 'v')
    u = _check_finite(u, 'u')
    for name, arr in (('v', v), ('u', u)):
        if arr.shape != p.shape:
            raise ValueError(f'{name} must have the shape of p {p.shape}, got {arr.shape}')
    return p + dt * v + (0.5 * dt * dt) * u, v + dt * u


def unicycle_step(x, y, theta, v, w, dt_s) -> tuple:
    """Exact step of the unicycle with ``(v, w)`` held over ``dt_s``.

    Parameters
    ----------
    x, y : array_like
        Axle-centre position [m]; all inputs broadcast together (one entry per agent).
    theta : array_like
        Heading from the x axis [rad] (any value; the result is wrapped).
    v : array_like
        Forward speed [m/s] (negative: reversing).
    w : array_like
        Turn rate [rad/s].
    dt_s : float
        Step [s], > 0.

    Returns
    -------
    x_next, y_next, theta_next : ndarray
        Broadcast shape of the inputs; ``theta_next`` in (-pi, pi].
    """
    dt = _check_dt(dt_s)
    arrays = [
        _check_finite(a, name)
        for a, name in ((x, 'x'), (y, 'y'), (theta, 'theta'), (v, 'v'), (w, 'w'))
    ]
    try:
        x, y, th, v, w = np.broadcast_arrays(*arrays)
    except ValueError:
        raise ValueError(
            f'x, y, theta, v and w must broadcast together, got shapes {[a.shape for a in arrays]}'
        ) from None
    turn = w * dt
    half = 0.5 * turn
    small = np.abs(turn) < SMALL_TURN_RAD
    safe = np.where(small, 1.0, half)
    chord = np.where(small, 1.0, np.sin(safe) / safe)  # sinc(a/2); 1 on the RK2 branch
    dist = v * dt * chord
    mid = th + half
    return x + dist * np.cos(mid), y + dist * np.sin(mid), wrap_angle(th + turn)
