"""Dynamic feedback linearisation of the unicycle into a double integrator (thesis 4.3.4).

For the unicycle ``x' = v cos th, y' = v sin th, th' = w`` (L1693-L1697) take the extended
state ``xi`` (= v, the forward speed).  The compensator (4-16)*, corrected (ERRATA 10, E18):

    xi' = u_x cos th + u_y sin th,     v = xi,     w = (u_y cos th - u_x sin th) / xi

makes ``x'' = u_x, y'' = u_y`` exactly while ``xi != 0`` (the printed (4-16), L1707, swaps the
terms of the numerator of ``w`` and drifts metres within 20 s; ERRATA 11: the linearised
model is ``x'' = u_x``, not ``x' = u_x``).  The velocity the outer law (4-17) needs is
``(x', y') = xi (cos th, sin th)``.

Singularity: ``w`` divides by ``xi``, which vanishes at rest and whenever the robot reverses.
The divisor is floored with its sign kept, ``xi_safe = sign(xi) max(|xi|, xi_min)`` with
``sign(0) := +1``, so a reversing robot (xi < 0) keeps turning the right way; ``xi`` itself is
not floored (only the divisor), and it starts at a non-zero ``xi0`` (O4-10).

Discrete time (:class:`DflController`).  A command ``u`` is held over a period ``dt``; the
period is split into ``substeps`` substeps of ``h = dt / substeps``.  In substep ``j`` the
controller outputs ``(v_j, w_j) = (xi_j, w(u, th_j, xi_j))``, then advances
``xi_{j+1} = xi_j + h xi'(u, th_j)`` (explicit Euler) and predicts ``th_{j+1} = th_j + h w_j``.
The plant must hold ``(v_j, w_j)`` over substep ``j`` and integrate the unicycle exactly
along its arc (``coopsearch_sim.core.plant.unicycle_step``), which makes the prediction of
``th`` exact; the remaining error is that of the Euler step of ``xi``, first order in ``h``
(open loop over 20 s at 1 / 10 / 100 substeps per 0.1 s: 0.098 / 0.0098 / 0.00098 m with the
test input of ``test_dfl.py``, 0.36 / 0.036 / 0.0036 m with the spec's; in closed loop under
(4-17) it does not accumulate).  A node that instead re-reads the measured
yaw every substep uses ``substeps=1`` and calls :meth:`DflController.step` once per substep.

Saturation: ``w`` is clipped to ``[-w_max, w_max]``; ``xi`` itself is clipped to
``[-v_max, v_max]`` after each update, so that the state stays the speed actually commanded
(``v == xi`` always, no wind-up of a speed the robot cannot reach).  While a limit is active
the linearisation is not exact.

Commands older than ``cmd_timeout_s`` brake: the step returns zeros and ``xi`` is reset to
``xi0`` (the robot is then at rest and restarts from the non-zero seed).  Non-finite input
raises ``ValueError`` before any state changes (the node drops it with a warning).
"""

from __future__ import annotations

import numpy as np

#: Largest accepted number of substeps per command period (100 gives 1e-3 of the 1-substep
#: open-loop error; more only costs time).
MAX_SUBSTEPS = 1000


# ----------------------------------------------------------------------------- validation


def _check_real(value, name: str, allowed: str, ok) -> float:
    """``float(value)`` if ``ok`` accepts it, else a ValueError naming ``allowed``."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        out = float('nan')
    if not ok(out):  # NaN fails every comparison in ``ok``
        raise ValueError(f'{name} must be in {allowed}, got {value!r}')
    return out


def _positive(x: float) -> bool:
    return x > 0.0


def _positive_finite(x: float) -> bool:
    return 0.0 < x < np.inf


def _check_u(u) -> np.ndarray:
    arr = np.asarray(u, dtype=float)
    if arr.shape[-1:] != (2,):
        raise ValueError(f'u must be (u_x, u_y) [m/s^2] in its last axis, got shape {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise ValueError(f'u must be finite, got {np.asarray(u).tolist()!r}')
    return arr


def _check_theta(theta) -> np.ndarray:
    arr = np.asarray(theta, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f'theta must be finite [rad], got {np.asarray(theta).tolist()!r}')
    return arr


# ----------------------------------------------------------------------------- maths


def _safe_xi(xi, xi_min: float):
    """Sign-preserving floor ``sign(xi) max(|xi|, xi_min)``, ``sign(0) := +1``."""
    return np.where(xi >= 0.0, 1.0, -1.0) * np.maximum(np.abs(xi), xi_min)


def _rates(ux, uy, theta, xi, xi_min: float) -> tuple:
    c, s = np.cos(theta), np.sin(theta)
    return ux * c + uy * s, (uy * c - ux * s) / _safe_xi(xi, xi_min)


def dfl_rates(u, theta, xi, xi_min) -> tuple:
    """The compensator (4-16)*: ``(xi', w)`` for commands ``u`` at heading ``theta``.

    Parameters
    ----------
    u : (..., 2) array_like
        Commanded accelerations ``(u_x, u_y)`` [m/s^2], frame ``map``.
    theta : (...) array_like
        Headings [rad] from the x axis.
    xi : (...) array_like
        Compensator states (forward speeds) [m/s].
    xi_min : float
        Floor of ``|xi|`` in the divisor [m/s], > 0.

    Returns
    -------
    xi_dot : ndarray
        ``u_x cos th + u_y sin th`` [m/s^2].
    w : ndarray
        ``(u_y cos th - u_x sin th) / xi_safe`` [rad/s].
    """
    u = _check_u(u)
    theta = _check_theta(theta)
    xi = np.asarray(xi, dtype=float)
    if not np.all(np.isfinite(xi)):
        raise ValueError('xi must be finite [m/s]')
    xi_min = _check_real(xi_min, 'xi_min', '(0, inf)', _positive_finite)
    return _rates(u[..., 0], u[..., 1], theta, xi, xi_min)


# ----------------------------------------------------------------------------- controller


class DflController:
    """The (4-16)* compensator of one wheeled robot, holding ``xi``.

    Parameters
    ----------
    xi0 : float
        Initial and reset value of ``xi`` [m/s], in (0, v_max] (O4-10: 0.05).
    xi_min : float
        Floor of ``|xi|`` in the divisor of ``w`` [m/s], > 0 (O4-10: 0.02).
    v_max : float
        Limit of ``|v| = |xi|`` [m/s], in (0, inf] (placeholder 0.5; not in the thesis).
    w_max : float
        Limit of ``|w|`` [rad/s], in (0, inf] (placeholder 3.0; not in the thesis).
    cmd_timeout_s : float
        Commands older than this brake [s], in (0, inf].
    substeps : int
        Euler substeps of ``xi`` per command period, in [1, MAX_SUBSTEPS] (O4-10: 10).
    """

    def __init__(
        self, xi0=0.05, xi_min=0.02, v_max=0.5, w_max=3.0, cmd_timeout_s=0.3, substeps=10
    ):
        self._v_max = _check_real(v_max, 'v_max', '(0, inf]', _positive)
        self._xi0 = _check_real(
            xi0, 'xi0', f'(0, v_max = {self._v_max:g}]', lambda x: 0.0 < x <= self._v_max
        )
        self._xi_min = _check_real(xi_min, 'xi_min', '(0, inf)', _positive_finite)
        self._w_max = _check_real(w_max, 'w_max', '(0, inf]', _positive)
        self._timeout = _check_real(cmd_timeout_s, 'cmd_timeout_s', '(0, inf]', _positive)
        if (
            isinstance(substeps, (bool, np.bool_))
            or not isinstance(substeps, (int, np.integer))
            or not 1 <= substeps <= MAX_SUBSTEPS
        ):
            raise ValueError(
                f'substeps must be an integer in [1, {MAX_SUBSTEPS}], got {substeps!r}'
            )
        self._substeps = int(substeps)
        self._xi = self._xi0

    @property
    def xi(self) -> float:
        """Current compensator state (forward speed) [m/s]."""
        return self._xi

    @property
    def substeps(self) -> int:
        """Substeps per command period."""
        return self._substeps

    def reset(self) -> None:
        """Set ``xi`` back to ``xi0`` (at rest, e.g. after a timeout)."""
        self._xi = self._xi0

    def resync(self, v_measured) -> None:
        """Set ``xi`` to a measured forward speed [m/s], clipped to ``[-v_max, v_max]``.

        ``xi`` may become 0 here: the divisor floor handles it.
        """
        v = float(v_measured)
        if not np.isfinite(v):
            raise ValueError(f'v_measured must be finite [m/s], got {v_measured!r}')
        self._xi = float(np.clip(v, -self._v_max, self._v_max))

    def step(self, u, theta, dt_s, cmd_age_s=0.0) -> np.ndarray:
        """Advance ``xi`` over one command period and return the substep commands.

        Parameters
        ----------
        u : (2,) array_like
            Commanded acceleration ``(u_x, u_y)`` [m/s^2], frame ``map``, held over ``dt_s``.
        theta : float
            Heading at the start of the period [rad].
        dt_s : float
            Command period [s], > 0 (0.1 s in the thesis).
        cmd_age_s : float
            Time since ``u`` was received [s], >= 0.  Above ``cmd_timeout_s`` the robot brakes.

        Returns
        -------
        (substeps, 2) ndarray
            Row ``j`` is ``(v_j [m/s], w_j [rad/s])``, to be held over ``[t + j h, t + (j+1) h)``
            with ``h = dt_s / substeps``; all zeros on a timeout.

        Raises
        ------
        ValueError
            On non-finite or malformed input; ``xi`` is then unchanged.
        """
        u = _check_u(u)
        if u.shape != (2,):
            raise ValueError(f'u must be a pair (u_x, u_y) [m/s^2], got shape {u.shape}')
        th = _check_theta(theta)
        if th.shape != ():
            raise ValueError(f'theta must be a scalar [rad], got shape {th.shape}')
        dt = _check_real(dt_s, 'dt_s', '(0, inf)', _positive_finite)
        age = _check_real(cmd_age_s, 'cmd_age_s', '[0, inf)', lambda x: 0.0 <= x < np.inf)
        out = np.zeros((self._substeps, 2))
        if age > self._timeout:
            self.reset()
            return out
        h = dt / self._substeps
        ux, uy = float(u[0]), float(u[1])
        th = float(th)
        xi = self._xi
        for j in range(self._substeps):
            xi_dot, w = dfl_rates(np.array([ux, uy]), th, xi, self._xi_min)
            w = min(max(float(w), -self._w_max), self._w_max)
            out[j] = xi, w
            xi = min(max(xi + h * float(xi_dot), -self._v_max), self._v_max)
            th += h * w
        self._xi = xi
        return out
