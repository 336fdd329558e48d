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


def _repulsion(k: int, pts: np.ndarray, r_o: float, rg: float) -> Repulsion:
    others = np.delete(np.arange(len(pts)), k)
    if not len(others):
        return Repulsion(readonly(np.zeros(2)), 0, float('inf'), readonly([], dtype=np.int64))
    diff = pts[k] - pts[others]
    d = np.sqrt(diff[:, 0] * diff[:, 0] + diff[:, 1] * diff[:, 1])
    unit = np.empty_like(diff)
    far = d >= COINCIDENT_M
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
