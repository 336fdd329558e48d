"""The flight home of a recall for the continuous plants of chapters 4 and 6 (beyond the thesis,
which has no recall): the laws by which the simulator drives a double integrator or a wheeled
robot (unicycle) to its home, when each has arrived, and how long the flight may last.

On a recall (``/mission/recall``, :mod:`coopsearch_sim.core.control`) the simulator stops
listening to the agents and drives every robot itself, with the mission's plants and step; what
"home" is and who uses which law is chapter 4's :mod:`coopsearch_sim.core.coverage_world` and
chapter 6's :mod:`coopsearch_sim.core.vorsearch_recall`.

**Double integrator** ``p'' = u``, ``|u| <= u_max`` (:func:`home_accel`), a saturated PD law
with each term saturated on its own:

    u = a_p sat(k_p e / a_p) - a_d sat(k_d v / a_d),    e = home - p,
    sat(x) = x / max(1, |x|)   (a vector's length capped at 1, its direction kept),
    a_p = u_max / 3,   a_d = 2 u_max / 3,   k_p = lam^2,   k_d = 2 lam.

* ``|u| <= a_p + a_d = u_max`` in every state: the bound holds by construction, not by a clip.
* It converges from everywhere (the continuous-time law): ``V = Phi(e) + |v|^2 / 2``, with
  ``Phi`` the convex radial potential whose gradient is ``a_p sat(k_p e / a_p)``, has
  ``dV/dt = -v . a_d sat(k_d v / a_d) <= 0``, zero only at rest, and at rest ``u = 0`` only at
  home (LaSalle).  The simulator holds ``u`` over each step (its exact zero-order hold);
  ``lam dt = 1/30`` at the thesis's ``dt = 0.1 s`` keeps the sampled loop close to the
  continuous one (``test_homing.py`` checks the arrivals from random states).
* Cruise: far from home (``|e| > a_p / k_p``) the position term sits at its bound ``a_p`` and
  the damping balances it at ``v_c = a_p / k_d = u_max / (6 lam)``, half the speed at which
  the damping term itself saturates, so the agent flies at ``v_c``.
* Near home (``|e| <= a_p / k_p``) neither term saturates at the cruise and the loop is
  critically damped; an agent flying straight home enters this disc at ``v_c = lam r / 2``
  (``r = a_p / k_p`` its radius), below the ``lam r`` that a critically damped loop needs to
  overshoot, so it does not.

**Unicycle** ``x' = v cos th, y' = v sin th, th' = w`` with ``|v| <= v_max``, ``|w| <= w_max``
(:func:`home_twist`), in the polar coordinates of the goal, ``rho = |e|`` and ``alpha =
wrap(atan2(e) - th)`` in ``[-pi, pi)``:

    v = k_rho rho cos(alpha),    w = k_rho sin(alpha) cos(alpha) + k_alpha alpha,
    then (v, w) scaled by one factor s = min(1, v_max / |v|, w_max / |w|),
    k_rho = lam,   k_alpha = 3 lam.

Unscaled, the closed loop is ``alpha' = -k_alpha alpha`` and ``rho' = -k_rho rho cos^2(alpha)``
(from ``rho' = -v cos alpha``, ``alpha' = v sin(alpha) / rho - w``): ``alpha`` decays
exponentially, ``rho`` never grows and goes to 0.  One common factor for both inputs is a
change of time, so the scaled robot follows the same path, slower.  It may drive backwards
(``v < 0`` while ``|alpha| > pi / 2``).  The simulator evaluates the law at every DFL substep
of the step (the robot's own command rate) and integrates the arcs exactly.

**The rate** ``lam`` = :data:`HOME_RATE_PER_S` (1/3 per second, a 3 s time constant): 30
control steps of 0.1 s, far inside what a held command can follow, and a settling time of
about ten time constants (30 s).

**Arrival** (:func:`arrived`): within ``tol_m`` of home and slower than ``tol_mps``.  The
agent then lands: at rest where it is for the rest of the recall (a landed double integrator's
velocity and a landed unicycle's speed are set to 0; both are already below ``tol_mps``).

**Bound** (:func:`home_steps`): a recall ends when every agent has landed or after this many
steps, whichever comes first: :data:`BOUND_FACTOR` times the time of a stop from the speed at
the recall (at ``a_d``, which may carry it ``v^2 / (2 a_d)`` farther out), a cruise over the
distance left to the near-home disc and a settle from there to the tolerances (solved from the
critically damped response released at rest), so that only a robot held back by something
outside the law (a teammate in chapter 6) reaches it; a unicycle's is a half turn, a cruise at
``v_max`` and the exponential approach of ``rho``.

Nothing here reads a clock or draws a random number.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: The recall laws' rate ``lam`` [1/s] (module docstring).
HOME_RATE_PER_S = 1.0 / 3.0
#: ``k_alpha / k_rho`` of the unicycle law: the heading error settles three times faster than
#: the distance, so the robot faces its home (or points its back at it) before it gets there.
HEADING_RATE_RATIO = 3.0
#: Share of ``u_max`` given to the position term (the rest damps): below 1/2, so the damping
#: can balance the position term before it saturates (the cruise of the module docstring).
POSITION_SHARE = 1.0 / 3.0
#: The bound is this many times the flight's time (module docstring).
BOUND_FACTOR = 2.0
#: Below this distance [m] the unicycle has no bearing to its home (and is home by any
#: tolerance); far below any robot's size.
NO_BEARING_M = 1e-12


@dataclass(frozen=True)
class HomeLaw:
    """The flight home's limits and tolerances (module docstring).

    Attributes
    ----------
    u_max : float
        ``|u|`` bound of the double integrators [m/s^2], > 0.
    tol_m : float
        Arrival distance [m], > 0.
    tol_mps : float
        Arrival speed [m/s], > 0.
    v_max, w_max : float
        The unicycles' ``|v|`` [m/s] and ``|w|`` [rad/s] bounds, > 0 (inf: a team without
        unicycles).
    rate : float
        ``lam`` [1/s], > 0.
    """

    u_max: float
    tol_m: float
    tol_mps: float
    v_max: float = math.inf
    w_max: float = math.inf
    rate: float = HOME_RATE_PER_S

    def __post_init__(self):
        for name in ('u_max', 'tol_m', 'tol_mps', 'rate'):
            value = getattr(self, name)
            if isinstance(value, bool) or not (math.isfinite(float(value)) and value > 0.0):
                raise ValueError(f'{name} must be finite and > 0, got {value!r}')
        for name in ('v_max', 'w_max'):
            value = getattr(self, name)
            if isinstance(value, bool) or math.isnan(float(value)) or not value > 0.0:
                raise ValueError(f'{name} must be > 0 (inf: no bound), got {value!r}')

    @property
    def a_p(self) -> float:
        """The position term's bound [m/s^2]."""
        return POSITION_SHARE * self.u_max

    @property
    def a_d(self) -> float:
        """The damping term's bound [m/s^2]."""
        return (1.0 - POSITION_SHARE) * self.u_max

    @property
    def k_p(self) -> float:
        return self.rate * self.rate

    @property
    def k_d(self) -> float:
        return 2.0 * self.rate

    @property
    def cruise_mps(self) -> float:
        """``v_c = a_p / k_d`` [m/s], the double integrators' speed far from home."""
        return self.a_p / self.k_d

    @property
    def near_m(self) -> float:
        """``a_p / k_p`` [m]: the radius of the critically damped disc around home."""
        return self.a_p / self.k_p


def _check_law(law) -> HomeLaw:
    if not isinstance(law, HomeLaw):
        raise ValueError(f'law must be a HomeLaw, got {type(law).__name__}')
    return law


def _check_xy(a, name: str, n: int | None = None) -> np.ndarray:
    out = np.asarray(a, dtype=float)
    if out.ndim == 1 and out.shape == (2,):
        out = out[None, :]
    if out.ndim != 2 or out.shape[1] != 2 or (n is not None and len(out) != n):
        want = f'({n}, 2)' if n is not None else '(N, 2)'
        raise ValueError(f'{name} must be a {want} array [m], got shape {np.shape(a)}')
    if not np.all(np.isfinite(out)):
        raise ValueError(f'{name} must be finite')
    return out


def _check_vector(a, name: str, n: int) -> np.ndarray:
    out = np.atleast_1d(np.asarray(a, dtype=float))
    if out.shape != (n,) or not np.all(np.isfinite(out)):
        raise ValueError(f'{name} must be a finite ({n},) array, got shape {np.shape(a)}')
    return out


def _sat(x: np.ndarray, limit: float) -> np.ndarray:
    """Rows of ``x`` (N, 2) with their length capped at ``limit``, directions kept."""
    norm = np.sqrt(x[:, 0] * x[:, 0] + x[:, 1] * x[:, 1])
    scale = np.where(norm > limit, limit / np.where(norm > limit, norm, 1.0), 1.0)
    return x * scale[:, None]


# ----------------------------------------------------------------------------- double integrator


def home_accel(law: HomeLaw, positions, velocities, homes) -> np.ndarray:
    """Every double integrator's command home (the saturated PD law of the module docstring).

    Parameters
    ----------
    law : HomeLaw
    positions, velocities, homes : (N, 2) array_like
        [m], [m/s], [m]; frame ``map``.

    Returns
    -------
    (N, 2) ndarray
        ``u`` [m/s^2], ``|u| <= law.u_max``.
    """
    law = _check_law(law)
    p = _check_xy(positions, 'positions')
    v = _check_xy(velocities, 'velocities', len(p))
    home = _check_xy(homes, 'homes', len(p))
    return _home_accel(law, p, v, home)


def _home_accel(law: HomeLaw, p, v, home) -> np.ndarray:
    pull = law.a_p * _sat(law.k_p * (home - p) / law.a_p, 1.0)
    brake = law.a_d * _sat(law.k_d * v / law.a_d, 1.0)
    return pull - brake


# ----------------------------------------------------------------------------- unicycle


def home_twist(law: HomeLaw, x, y, theta, home_x, home_y) -> tuple:
    """Every unicycle's ``(v, w)`` home (the polar law of the module docstring).

    Parameters
    ----------
    law : HomeLaw
    x, y, theta : (N,) array_like
        Poses [m], [m], [rad] (frame ``map``, heading from +x).
    home_x, home_y : (N,) array_like
        [m].

    Returns
    -------
    (v, w) : tuple of (N,) ndarray
        [m/s], [rad/s], ``|v| <= v_max`` and ``|w| <= w_max``; 0 at home.
    """
    law = _check_law(law)
    n = np.atleast_1d(np.asarray(x)).shape[0] if np.ndim(x) <= 1 else -1
    named = {'x': x, 'y': y, 'theta': theta, 'home_x': home_x, 'home_y': home_y}
    return _home_twist(law, *(_check_vector(a, name, n) for name, a in named.items()))


def _home_twist(law: HomeLaw, x, y, theta, hx, hy) -> tuple:
    ex, ey = hx - x, hy - y
    rho = np.hypot(ex, ey)
    bearing = np.arctan2(ey, ex)
    alpha = np.mod(bearing - theta + math.pi, 2.0 * math.pi) - math.pi  # [-pi, pi)
    k_rho = law.rate
    v = k_rho * rho * np.cos(alpha)
    w = k_rho * np.sin(alpha) * np.cos(alpha) + HEADING_RATE_RATIO * k_rho * alpha
    home = rho < NO_BEARING_M
    v, w = np.where(home, 0.0, v), np.where(home, 0.0, w)
    av, aw = np.abs(v), np.abs(w)
    s = np.minimum(1.0, np.minimum(law.v_max / np.where(av > 0, av, 1.0),
                                   law.w_max / np.where(aw > 0, aw, 1.0)))  # fmt: skip
    return v * s, w * s


# ----------------------------------------------------------------------------- arrival, bound


def arrived(law: HomeLaw, positions, speeds, homes) -> np.ndarray:
    """``(N,) bool``: within ``law.tol_m`` of home and slower than ``law.tol_mps``.

    ``speeds`` (N,) [m/s] (a double integrator's ``|v|``, a unicycle's ``|v|``)."""
    law = _check_law(law)
    p = _check_xy(positions, 'positions')
    home = _check_xy(homes, 'homes', len(p))
    speed = np.abs(_check_vector(speeds, 'speeds', len(p)))
    return _arrived(law, p, speed, home)


def _arrived(law: HomeLaw, p, speed, home) -> np.ndarray:
    d = home - p
    return (np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]) <= law.tol_m) & (speed <= law.tol_mps)


def _settle_rates(law: HomeLaw, start_m: float) -> float:
    """``lam t`` after which a critically damped loop released at rest ``start_m`` from home
    is within ``tol_m`` and slower than ``tol_mps``: the larger roots of ``(1 + s) e^-s =
    tol_m / start_m`` and ``s e^-s = tol_mps / (lam start_m)`` (position ``r (1 + s) e^-s``,
    speed ``lam r s e^-s`` at ``s = lam t``), by fixed-point iteration (both maps are
    contractions where the larger roots lie, ``s >= 1``)."""
    if start_m <= law.tol_m and law.rate * start_m / math.e <= law.tol_mps:
        return 0.0  # within the tolerances all the way (the speed peaks at s = 1)
    rho = min(1.0, law.tol_m / start_m)
    sigma = min(1.0 / math.e, law.tol_mps / (law.rate * start_m))
    s_pos = s_speed = 1.0
    for _ in range(200):  # each map's slope is at most 1/2 after the first steps
        s_pos = math.log1p(s_pos) - math.log(rho)
        s_speed = max(1.0, math.log(s_speed) - math.log(sigma))
    return max(s_pos, s_speed)


def home_steps(law: HomeLaw, distance_m, speed_mps, dt_s, unicycle: bool = False) -> int:
    """The most steps of ``dt_s`` a flight home from ``distance_m`` at ``speed_mps`` may take:
    :data:`BOUND_FACTOR` times the time to stop from that speed, cruise the distance, turn
    (a unicycle) and settle to the tolerances (module docstring).  Returns an int >= 1."""
    law = _check_law(law)
    d, speed, dt = float(distance_m), abs(float(speed_mps)), float(dt_s)
    for value, name in ((d, 'distance_m'), (speed, 'speed_mps'), (dt, 'dt_s')):
        if not math.isfinite(value) or value < 0.0:
            raise ValueError(f'{name} must be finite and >= 0, got {value!r}')
    if not dt > 0.0:
        raise ValueError(f'dt_s must be > 0 [s], got {dt_s!r}')
    if unicycle:
        # speed is an input: no stop; a half turn at k_alpha (or at w_max) first
        turn = math.pi / min(HEADING_RATE_RATIO * law.rate, law.w_max)
        near = min(d, law.v_max / law.rate)  # v = k_rho rho is below v_max from here on
        tol = min(law.tol_m, law.tol_mps / law.rate)  # where v = k_rho rho is slow enough
        t = turn + max(0.0, d - near) / law.v_max + math.log(max(1.0, near / tol)) / law.rate
    else:
        # stopping from the speed may take it this much farther from home first
        reach = d + speed * speed / (2.0 * law.a_d)
        near = min(reach, law.near_m)
        t = speed / law.a_d + (reach - near) / law.cruise_mps
        t += _settle_rates(law, near) / law.rate
    return max(1, int(math.ceil(BOUND_FACTOR * t / dt)))
