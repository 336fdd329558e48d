"""The collision-avoidance potential of chapter 6, (6-32)-(6-33) (thesis 6.3.2, spec 3.2).

For two agents at distance ``d = |p_i - p_j|`` [m], with a safety radius ``r_o`` and the
sensing radius ``r_gamma > r_o > 0``:

    (6-32) U_ij = min(0, (d - 2 r_gamma) / (d - 2 r_o))
           dU/dd = 2 (r_gamma - r_o) / (d - 2 r_o)^2    on (2 r_o, 2 r_gamma), 0 beyond
           dU_ij/dp_i = dU/dd (p_i - p_j) / d           (points away from j)

``U`` rises from -inf at ``d -> 2 r_o+`` to 0 at ``2 r_gamma`` (E40: the text says decreasing)
and is 0 beyond; ``-k Sigma U`` is the barrier.  (6-33) ``u_i = k5 sum_j dU_ij/dp_i - k6 p_i'``
pushes agents apart.  With (6-34)/(6-35) the gradient ``G_i = sum_{j != i} dU_ij/dp_i`` enters
the combined laws (:mod:`.control`).

**Collisions in discrete time (O6-9, E40).**  As printed the ratio is positive for
``d < 2 r_o``, so ``min(0, .)`` is 0 and the barrier vanishes after a step that jumps inside
it.  Here ``d <= 2 r_o`` counts as a collision and the pair is evaluated at the finite clip
``d_clip = 2 r_o + CLIP_FRACTION (r_gamma - r_o)`` (value, slope and gradient), so it is
pushed apart hard instead of not at all.  Between ``2 r_o`` and ``d_clip`` the formula itself
applies (a larger push than the clip's).

**Coincident agents** (``d <`` :data:`COINCIDENT_M`): the direction ``(p_i - p_j) / d`` is
undefined; the pair is pushed along the x axis, the lower index towards -x, so that both
agents of the pair agree and separate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coopsearch_agent.core.types import readonly
from coopsearch_agent.core.vorsearch.geometry import check_points

#: O6-9: a collided pair is evaluated this fraction of ``r_gamma - r_o`` above ``2 r_o``
#: (slope there: 2 / (1e-4 (r_gamma - r_o)), 4e4 at the thesis's radii: the push saturates).
CLIP_FRACTION = 0.01

#: Below this distance [m] two agents have no direction between them (far below any physical
#: separation; the thesis's agents are 1 m apart at contact).
COINCIDENT_M = 1e-12


# ----------------------------------------------------------------------------- validation


def check_radii(r_o_m, r_gamma_m) -> tuple[float, float]:
    """``(r_o, r_gamma)`` as floats, with ``r_gamma > r_o > 0`` (else ValueError)."""
    r_o, rg = float(r_o_m), float(r_gamma_m)
    if not (np.isfinite(r_o) and r_o > 0.0):
        raise ValueError(f'r_o_m must be finite and > 0 [m], got {r_o_m!r}')
    if not (np.isfinite(rg) and rg > r_o):
        raise ValueError(f'r_gamma_m must be finite and > r_o_m = {r_o:g} [m], got {r_gamma_m!r}')
    return r_o, rg


def _check_distance(d_m) -> np.ndarray:
    d = np.asarray(d_m, dtype=float)
    if np.any(np.isnan(d)) or np.any(d < 0.0):
        raise ValueError('d_m must be distances >= 0 [m]')
    return d


# ----------------------------------------------------------------------------- the pair


def clip_distance(r_o_m, r_gamma_m) -> float:
    """``d_clip = 2 r_o + CLIP_FRACTION (r_gamma - r_o)`` [m] (O6-9)."""
    r_o, rg = check_radii(r_o_m, r_gamma_m)
    return 2.0 * r_o + CLIP_FRACTION * (rg - r_o)


def _clipped(d: np.ndarray, r_o: float, rg: float) -> np.ndarray:
    return np.where(d <= 2.0 * r_o, 2.0 * r_o + CLIP_FRACTION * (rg - r_o), d)


def pair_potential(d_m, r_o_m, r_gamma_m) -> np.ndarray:
    """(6-32): ``U(d)``, dimensionless, <= 0; at ``d <= 2 r_o`` the value at ``d_clip``."""
    r_o, rg = check_radii(r_o_m, r_gamma_m)
    d = _clipped(_check_distance(d_m), r_o, rg)
    return np.minimum(0.0, (d - 2.0 * rg) / (d - 2.0 * r_o))


def pair_slope(d_m, r_o_m, r_gamma_m) -> np.ndarray:
    """``dU/dd`` [1/m]: ``2 (r_gamma - r_o) / (d - 2 r_o)^2`` below ``2 r_gamma``, 0 from it
    on; at ``d <= 2 r_o`` the slope at ``d_clip``."""
    r_o, rg = check_radii(r_o_m, r_gamma_m)
    return _slope(_check_distance(d_m), r_o, rg)


def _slope(d: np.ndarray, r_o: float, rg: float) -> np.ndarray:
    d = _clipped(d, r_o, rg)
    gap = d - 2.0 * r_o
    return np.where(d < 2.0 * rg, 2.0 * (rg - r_o) / (gap * gap), 0.0)


# ----------------------------------------------------------------------------- agents


@dataclass(frozen=True)
class Repulsion:
    """What one agent feels from the others.

    Attributes
    ----------
    gradient : (2,) ndarray
        ``G_i = sum_{j != i} dU_ij/dp_i`` [1/m] (read-only).
    collisions : int
        Teammates at ``d <= 2 r_o`` (O6-9).
    min_distance : float
        Distance to the nearest other agent [m]; inf when alone.
    interacting : (m,) ndarray of int64
        Indices of the agents within ``2 r_gamma`` (the potential's reach), ascending.
    """

    gradient: np.ndarray
    collisions: int
    min_distance: float
    interacting: np.ndarray


def repulsion(agent, points, r_o_m, r_gamma_m) -> Repulsion:
    """The potential's pull on agent ``agent`` from every other row of ``points``.

    Parameters
    ----------
    agent : int
        Index into ``points``.
    points : (n, 2) array_like
        Positions [m].
    r_o_m, r_gamma_m : float
        Safety and interaction radii [m], ``r_gamma > r_o > 0`` (for the variant of (6-35),
        L2266, pass ``r_gamma'`` as ``r_gamma_m``).
    """
    pts = check_points(points)
    r_o, rg = check_radii(r_o_m, r_gamma_m)
    n = len(pts)
    if isinstance(agent, (bool, np.bool_)) or not isinstance(agent, (int, np.integer)):
        raise ValueError(f'agent must be an index in [0, {n}), got {agent!r}')
    if not 0 <= agent < n:
        raise ValueError(f'agent must be an index in [0, {n}), got {agent!r}')
    return _repulsion(int(agent), pts, r_o, rg)


def _others(n: int, k: int) -> np.ndarray:
    others = np.arange(n)
    return others[others != k]


def _repulsion(k: int, pts: np.ndarray, r_o: float, rg: float) -> Repulsion:
    others = _others(len(pts), k)
    if not len(others):
        return Repulsion(readonly(np.zeros(2)), 0, float('inf'), readonly([], dtype=np.int64))
    diff = pts[k] - pts[others]
    d = np.sqrt(diff[:, 0] * diff[:, 0] + diff[:, 1] * diff[:, 1])
    far = d >= COINCIDENT_M
    if far.all():  # the usual case, without the masked assignments
        unit = diff / d[:, None]
    else:
        unit = np.empty_like(diff)
        unit[far] = diff[far] / d[far, None]
        unit[~far] = np.stack([np.where(others[~far] > k, -1.0, 1.0), np.zeros((~far).sum())], 1)
    grad = (_slope(d, r_o, rg)[:, None] * unit).sum(axis=0)
    return Repulsion(
        gradient=readonly(grad),
        collisions=int(np.count_nonzero(d <= 2.0 * r_o)),
        min_distance=float(d.min()),
        interacting=readonly(others[d < 2.0 * rg], dtype=np.int64),
    )


def repulsion_gradients(points, r_o_m, r_gamma_m) -> np.ndarray:
    """(n, 2) ``G_i`` of every agent [1/m] (:func:`repulsion` for each row)."""
    pts = check_points(points)
    r_o, rg = check_radii(r_o_m, r_gamma_m)
    return np.stack([_repulsion(k, pts, r_o, rg).gradient for k in range(len(pts))])


def team_potential(points, r_o_m, r_gamma_m) -> float:
    """``sum_i sum_{j != i} U_ij`` (each pair twice, the sum of Theorem 6-4, E39)."""
    pts = check_points(points)
    r_o, rg = check_radii(r_o_m, r_gamma_m)
    i, j = np.triu_indices(len(pts), 1)
    diff = pts[i] - pts[j]
    d = np.sqrt(diff[:, 0] * diff[:, 0] + diff[:, 1] * diff[:, 1])
    return 2.0 * float(np.sum(pair_potential(d, r_o, rg)))


# ----------------------------------------------------------------------------- braking limits


def braking_limits(agent, points, velocities, r_o_m, margin_m, brake_mps2, dt_s, slack_mps=0.0):
    """The braking governor's half-planes for agent ``agent`` (beyond the thesis: with
    ``|u| <= u_max`` the potential (6-32) alone does not guarantee avoidance, spec 3.2, L2397).

    For a pair ``(i, j)`` at distance ``d`` with ``n`` the unit vector from ``p_i`` to ``p_j``,
    the closing speed ``c = (v_i - v_j) . n``, the gap ``s = d - (2 r_o + margin)`` and both
    agents able to brake at ``a`` (``brake_mps2``), the pair can always stop within the gap
    while ``c <= B(s) = 2 sqrt(a s)`` (the relative deceleration is ``2 a``).  That is the
    invariant.  Over one zero-order-hold step the position moves by the mean of the two
    velocities, so while both closing speeds stay below ``B(s)`` the gap falls by at most
    ``dt B(s)``; the command keeps ``c' <= B(s_lo)``, ``s_lo = max(0, s - dt B(s))``, and each
    agent takes half of the change: ``n . u_i <= (B(s_lo) - c) / (2 dt)`` (agent ``j`` mirrors
    it).  The turning of ``n`` only lowers ``c`` (its term is ``-|v_perp|^2 / d``), so the
    argument holds in the plane.  Feasible within ``|u| <= u_max`` for one pair whenever the
    invariant held a step earlier and ``a <= u_max / 2`` (``B(s) - B(s_lo) <= 4 a dt``); at rest
    it holds.  ``slack_mps`` is added to ``c``: the error of an estimated teammate velocity
    (the agents hear positions only; :class:`.agent.VorSearchAgentCore` differences them).
    ``margin`` absorbs the last step's ``a dt^2``.

    Parameters
    ----------
    agent : int
        Index into ``points``.
    points, velocities : (n, 2) array_like
        Positions [m] and velocities [m/s] of the agent and its known teammates.
    r_o_m : float
        Safety radius [m], > 0.
    margin_m : float
        Extra gap kept beyond ``2 r_o`` [m], >= 0.
    brake_mps2 : float
        ``a`` [m/s^2], > 0.
    dt_s : float
        Step [s], > 0.
    slack_mps : float
        Added to every closing speed [m/s], >= 0.

    Returns
    -------
    normals : (n - 1, 2) ndarray
        ``n_ij`` for every other agent (coincident agents: along x, the lower index towards
        -x, as the potential pushes them).
    bounds : (n - 1,) ndarray
        ``beta_ij`` [m/s^2]: the command must keep ``normals @ u <= bounds``.
    """
    pts = check_points(points)
    n = len(pts)
    if isinstance(agent, (bool, np.bool_)) or not isinstance(agent, (int, np.integer)):
        raise ValueError(f'agent must be an index in [0, {n}), got {agent!r}')
    if not 0 <= agent < n:
        raise ValueError(f'agent must be an index in [0, {n}), got {agent!r}')
    v = np.asarray(velocities, dtype=float)
    if v.shape != pts.shape or not np.all(np.isfinite(v)):
        raise ValueError(
            f'velocities must be finite and of the shape of points {pts.shape}, got '
            f'{np.shape(velocities)}'
        )
    r_o = float(r_o_m)
    if not (np.isfinite(r_o) and r_o > 0.0):
        raise ValueError(f'r_o_m must be finite and > 0 [m], got {r_o_m!r}')
    for value, name in ((margin_m, 'margin_m'), (slack_mps, 'slack_mps')):
        if not (np.isfinite(float(value)) and float(value) >= 0.0):
            raise ValueError(f'{name} must be finite and >= 0, got {value!r}')
    for value, name in ((brake_mps2, 'brake_mps2'), (dt_s, 'dt_s')):
        if not (np.isfinite(float(value)) and float(value) > 0.0):
            raise ValueError(f'{name} must be finite and > 0, got {value!r}')
    args = (r_o, float(margin_m), float(brake_mps2), float(dt_s), float(slack_mps))
    return _braking_limits(int(agent), pts, v, *args)


def _braking_limits(k, pts, vel, r_o, margin, a, dt, slack):
    others = _others(len(pts), k)
    if not len(others):
        return np.zeros((0, 2)), np.zeros(0)
    diff = pts[others] - pts[k]  # towards j
    d = np.sqrt(diff[:, 0] * diff[:, 0] + diff[:, 1] * diff[:, 1])
    normals = np.empty_like(diff)
    far = d >= COINCIDENT_M
    normals[far] = diff[far] / d[far, None]
    # coincident: i is pushed to -x when j has a higher index, so j lies towards +x
    normals[~far] = np.stack([np.where(others[~far] > k, 1.0, -1.0), np.zeros((~far).sum())], 1)
    s = np.maximum(0.0, d - (2.0 * r_o + margin))
    s_lo = np.maximum(0.0, s - dt * 2.0 * np.sqrt(a * s))
    rel = vel[k] - vel[others]
    closing = rel[:, 0] * normals[:, 0] + rel[:, 1] * normals[:, 1] + slack
    return normals, (2.0 * np.sqrt(a * s_lo) - closing) / (2.0 * dt)


def stop_bound(gap_m, closing_mps, brake_mps2, dt_s):
    """The largest closing speed after one zero-order-hold step that keeps the stopping
    invariant ``c <= sqrt(2 A s)`` along a fixed direction (the braking governor's walls,
    :func:`wall_limits`).

    Over a step of constant command the gap falls by the mean of the closing speeds before
    (``c``) and after (``c'``): ``s' = s - dt (c + c') / 2``.  The invariant after the step,
    ``c' <= sqrt(2 A s')``, is for ``c' >= 0`` the quadratic ``c'^2 + A dt c' - A (2 s - c dt)
    <= 0``, so it holds for every ``c'`` up to its root

        c'_max = (-A dt + sqrt(A^2 dt^2 + 4 A (2 s - c dt))) / 2

    (and for every ``c' <= 0``: the gap then falls by at most ``dt c / 2``, which from a state
    on the invariant leaves at least ``-A dt^2 / 8``, the rounding of a stop within a step).
    Braking at ``A`` from a state that met the invariant, ``c' = c - A dt``, meets it exactly:
    ``(c - A dt)^2 = c^2 - 2 A c dt + A^2 dt^2 <= 2 A s'``.  A state that broke the invariant
    gets the bound of the discriminant clipped at 0 (brake as hard as possible).

    Parameters
    ----------
    gap_m : array_like
        ``s`` [m], >= 0.
    closing_mps : array_like
        ``c`` [m/s] (positive: closing), broadcast with ``gap_m``.
    brake_mps2 : float
        ``A`` [m/s^2], > 0.
    dt_s : float
        [s], > 0.

    Returns
    -------
    ndarray
        ``c'_max`` [m/s].
    """
    s = np.asarray(gap_m, dtype=float)
    c = np.asarray(closing_mps, dtype=float)
    if not (np.all(np.isfinite(s)) and np.all(s >= 0.0)):
        raise ValueError(f'gap_m must be finite and >= 0 [m], got {gap_m!r}')
    if not np.all(np.isfinite(c)):
        raise ValueError(f'closing_mps must be finite [m/s], got {closing_mps!r}')
    for value, name in ((brake_mps2, 'brake_mps2'), (dt_s, 'dt_s')):
        if not (np.isfinite(float(value)) and float(value) > 0.0):
            raise ValueError(f'{name} must be finite and > 0, got {value!r}')
    return _stop_bound(s, c, float(brake_mps2), float(dt_s))


def _stop_bound(s, c, a, dt):
    ad = a * dt
    return 0.5 * (np.sqrt(np.maximum(0.0, ad * ad + 4.0 * a * (2.0 * s - c * dt))) - ad)


def wall_limits(position, velocity, width_m, height_m, brake_mps2, dt_s):
    """The braking governor's half-planes for the four walls of ``Q = [0, W] x [0, H]``.

    A wall stops an agent the way a teammate would not: the clamp of O6-7 zeroes the velocity
    into it, and that jump can add to a pair's closing speed more than any command can take
    away.  So the governor keeps each agent able to stop before every wall: with ``n`` the
    outward normal, ``c = v . n`` and ``s`` the distance to the wall, the invariant is ``c <=
    sqrt(2 a s)`` (the agent brakes alone), the whole change its own.  A wall's normal does not
    turn, so the invariant is kept exactly over each step (:func:`stop_bound`, where a pair's
    :func:`braking_limits` keeps a conservative bound): ``n . u <= (stop_bound(s, c, a, dt) -
    c) / dt``.  Braking at ``a`` meets it, so a wall asks at most ``a`` of the command and a
    corner (two walls at right angles) at most ``sqrt(2) a``: always feasible when ``a <= u_max
    / sqrt(2)``.  (The bound ``s_lo = max(0, s - dt sqrt(2 a s))`` used before asked up to
    ``2 a`` of each wall, which a corner cannot give at ``a = u_max / 2``.)

    Returns
    -------
    normals : (4, 2) ndarray
        Outward normals of the walls x = 0, x = W, y = 0, y = H.
    bounds : (4,) ndarray
        [m/s^2]: the command must keep ``normals @ u <= bounds``.
    """
    p = np.asarray(position, dtype=float)
    v = np.asarray(velocity, dtype=float)
    for a, name in ((p, 'position'), (v, 'velocity')):
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            raise ValueError(f'{name} must be a finite (2,) [x, y], got {a.shape}')
    for value, name in ((width_m, 'width_m'), (height_m, 'height_m'), (brake_mps2, 'brake_mps2'),
                        (dt_s, 'dt_s')):  # fmt: skip
        if not (np.isfinite(float(value)) and float(value) > 0.0):
            raise ValueError(f'{name} must be finite and > 0, got {value!r}')
    args = (float(width_m), float(height_m), float(brake_mps2), float(dt_s))
    return _wall_limits(p, v, *args)


_WALLS = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])


def _wall_limits(p, v, width, height, a, dt):
    s = np.maximum(0.0, np.array([p[0], width - p[0], p[1], height - p[1]]))
    closing = _WALLS @ v
    return _WALLS.copy(), (_stop_bound(s, closing, a, dt) - closing) / dt
