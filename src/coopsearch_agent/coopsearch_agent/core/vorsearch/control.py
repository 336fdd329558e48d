"""The control laws of chapter 6 and the switch between them, (6-18)-(6-36) (spec 3.1-3.3).

Every agent is a double integrator ``p_i'' = u_i`` (6-17) [m/s^2].  The laws (thesis 6.3):

    (6-18) u_i     = -k1 M'_i (p_i - C'_i) - k2 p_i'                  limited-range centroid
    (6-29) u'_i    = -k3 (p_i - q*_i) - k4 p_i'                       to the most uncertain point
    (6-34) ubar_i  = -k_c M'_i (p_i - C'_i) - k_p p_i' + k_u G_i      with collision avoidance
    (6-35) ubar'_i = -k_c' (p_i - q*_i) - k_p' p_i' + k_u' G'_i

with ``G_i = sum_j dU_ij/dp_i`` (:mod:`.collision`; ``G'_i`` with ``r_gamma'`` in place of
``r_gamma`` in the variant of L2266).  Rest points (``ubar = 0`` at rest):
``p_i = C'_i + k_u / (k_c M'_i) G_i`` and ``p_i = q*_i + (k_u' / k_c') G'_i``.  The saturation
``|u| <= u_max`` (0.5 m/s^2, L2361) scales the vector (the direction is kept).

Lyapunov function of (6-18) (E37, E38): with one common ``k1``, a density frozen in time and the
m^2 mass (``mass_scale = 1``), ``theta = -(k1 / mu0) H + sum_i |p_i'|^2`` has
``theta' = -2 k2 sum_i |p_i'|^2 <= 0`` (:mod:`.sensing` for H).  The printed (6-19),
``(1 / mu0) sum k1 Hbar_i + sum |p_i'|^2``, rises along trajectories.

**The switch (6-36) with the latch** (spec 3.3 step 5; E41).  Conditions of L2277-L2278:
``Cbar``: ``|ubar_i| < u_tol``, ``e'_i <= e_tol``, ``e_i > e_tol``;  ``Cbar'``: ``|ubar'_i| <
u_tol`` and ``|p_i'| < v_tol`` (the agent stopped on its way to q*: a conflict, L2280).

* ``NOMINAL -> PERTURB`` when Cbar holds; q* is then fixed to (6-28), the maximum of phi over
  ``V''_i`` (:attr:`~.geometry.LimitedCell.q_star`).
* ``PERTURB / CONFLICT -> NOMINAL`` when ``e'_i > e_tol`` (the disc has reached uncleared
  cells) or ``e_i <= e_tol`` (the cell is clean).
* In ``PERTURB`` or ``CONFLICT``, when Cbar' holds, q* is redrawn and the mode is ``CONFLICT``:
  ``'random'`` (equal priority, O6-6): a cell of ``V''_i`` with ``e > 0``, uniformly, from the
  generator passed in; ``'priority'`` (L2283): an agent outranked by an interacting teammate
  (a lower id within the potential's reach) steps one place down the phi-ordered list of
  ``V''_i`` (:attr:`~.geometry.LimitedCell.ranked`), one that is not keeps its q*.

As printed, Cbar stops holding as soon as the agent moves, so without the latch
(``latch=False``, kept for the E41 regression) the law is re-chosen every step from Cbar alone,
with q* recomputed each time, and it chatters: E never reaches 1 % of E0 (spec 3.5).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from coopsearch_agent.core.types import readonly

CONFLICT_RULES = ('random', 'priority')


class Mode(IntEnum):
    """The law an agent applies (6-36)."""

    NOMINAL = 0  # (6-34): to the centroid of its limited-range cell
    PERTURB = 1  # (6-35): to q* = argmax phi over V''_i (6-28)
    CONFLICT = 2  # (6-35): to a q* redrawn after a stall (conflict resolution, L2280)


# ----------------------------------------------------------------------------- validation


def _vec(a, name: str) -> np.ndarray:
    out = np.asarray(a, dtype=float)
    if out.ndim < 1 or out.shape[-1] != 2 or not np.all(np.isfinite(out)):
        raise ValueError(f'{name} must be finite with a last axis of 2 [x, y], got {out.shape}')
    return out


def _gain(value, name: str, allow_zero: bool = False) -> float:
    v = float(value)
    ok = np.isfinite(v) and (v >= 0.0 if allow_zero else v > 0.0)
    if not ok:
        bound = '>= 0' if allow_zero else '> 0'
        raise ValueError(f'{name} must be finite and {bound}, got {value!r}')
    return v


def _mass(m, shape) -> np.ndarray:
    out = np.asarray(m, dtype=float)
    if out.shape != shape[:-1] or not np.all(np.isfinite(out)) or np.any(out < 0.0):
        raise ValueError(f'mass must be finite, >= 0 and of shape {shape[:-1]}, got {out.shape}')
    return out


# ----------------------------------------------------------------------------- laws


def centroid_law(p, v, mass, centroid, k1, k2) -> np.ndarray:
    """(6-18): ``u = -k1 M' (p - C') - k2 v`` [m/s^2].

    ``p`` [m], ``v`` [m/s], ``centroid`` [m]: (..., 2); ``mass`` ``M'`` (...,) [phi m^2];
    ``k1`` > 0 [1/(s^2 phi m^2)], ``k2`` > 0 [1/s].
    """
    p, v, c = _vec(p, 'p'), _vec(v, 'v'), _vec(centroid, 'centroid')
    m = _mass(mass, p.shape)
    return -_gain(k1, 'k1') * m[..., None] * (p - c) - _gain(k2, 'k2') * v


def point_law(p, v, target, k3, k4) -> np.ndarray:
    """(6-29): ``u' = -k3 (p - q*) - k4 v`` [m/s^2]; ``k3`` [1/s^2], ``k4`` [1/s], > 0."""
    p, v, q = _vec(p, 'p'), _vec(v, 'v'), _vec(target, 'target')
    return -_gain(k3, 'k3') * (p - q) - _gain(k4, 'k4') * v


def nominal_law(p, v, mass, centroid, gradient, k_c, k_p, k_u) -> np.ndarray:
    """(6-34): ``ubar = -k_c M' (p - C') - k_p v + k_u G`` [m/s^2]; ``k_u >= 0`` (0: the
    point-mass ablation), ``G`` [1/m] (..., 2)."""
    p, v, c = _vec(p, 'p'), _vec(v, 'v'), _vec(centroid, 'centroid')
    g, m = _vec(gradient, 'gradient'), _mass(mass, p.shape)
    k_c, k_p, k_u = _gain(k_c, 'k_c'), _gain(k_p, 'k_p'), _gain(k_u, 'k_u', True)
    return _nominal(p, v, m, c, g, k_c, k_p, k_u)


def _nominal(p, v, m, c, g, k_c, k_p, k_u):
    return -k_c * np.asarray(m)[..., None] * (p - c) - k_p * v + k_u * g


def perturbed_law(p, v, target, gradient, k_c, k_p, k_u) -> np.ndarray:
    """(6-35): ``ubar' = -k_c' (p - q*) - k_p' v + k_u' G'`` [m/s^2] (pass the primed gains)."""
    p, v, q, g = _vec(p, 'p'), _vec(v, 'v'), _vec(target, 'target'), _vec(gradient, 'gradient')
    k_c, k_p, k_u = _gain(k_c, 'k_c'), _gain(k_p, 'k_p'), _gain(k_u, 'k_u', True)
    return _perturbed(p, v, q, g, k_c, k_p, k_u)


def _perturbed(p, v, q, g, k_c, k_p, k_u):
    return -k_c * (p - q) - k_p * v + k_u * g


def saturate(u, u_max) -> tuple[np.ndarray, np.ndarray]:
    """Scale each command ``u`` (..., 2) to ``|u| <= u_max`` [m/s^2], keeping its direction.

    Returns ``(u_sat, saturated)``: the scaled commands and a bool array (...,) of those that
    were scaled.
    """
    u = _vec(u, 'u')
    return _saturate(u, _gain(u_max, 'u_max'))


def _saturate(u: np.ndarray, u_max: float):
    norm = np.sqrt(u[..., 0] * u[..., 0] + u[..., 1] * u[..., 1])
    over = norm > u_max
    scale = np.where(over, u_max / np.where(over, norm, 1.0), 1.0)
    return u * scale[..., None], over


# ----------------------------------------------------------------------------- the governor

#: Feasibility slack of the governor's half-planes and disc, relative to ``u_max``.
GOVERN_TOL = 1e-12


@dataclass(frozen=True)
class Governed:
    """The governor's result.

    Attributes
    ----------
    u : (2,) ndarray
        The command [m/s^2], ``|u| <= u_max`` (read-only).
    changed : bool
        The law's command broke a half-plane and was replaced.
    feasible : bool
        Some command within ``|u| <= u_max`` meets every half-plane (else ``u`` minimises the
        largest excess).
    """

    u: np.ndarray
    changed: bool
    feasible: bool


def govern(u, normals, bounds, u_max) -> Governed:
    """The command nearest to ``u`` that keeps ``normals @ u <= bounds`` and ``|u| <= u_max``
    (the braking governor, :func:`.collision.braking_limits`; beyond the thesis).

    A least-distance problem in the plane, solved exactly by enumeration: when ``u`` (inside
    the disc) breaks a half-plane, the nearest feasible point lies on the boundary of the
    feasible set, so it is the projection of ``u`` on one line, the meeting point of two lines,
    or where a line meets the rim; the nearest feasible candidate is the answer.  When none is
    feasible, the command of the disc with the smallest largest excess (exact, see
    :func:`_least_excess`).

    Parameters
    ----------
    u : (2,) array_like
        The law's saturated command [m/s^2], ``|u| <= u_max``.
    normals : (m, 2) array_like
        Unit normals of the half-planes.
    bounds : (m,) array_like
        Their bounds [m/s^2].
    u_max : float
        > 0 [m/s^2].

    Returns
    -------
    Governed
    """
    u = _vec(u, 'u').reshape(2)
    nrm = np.asarray(normals, dtype=float).reshape(-1, 2)
    bnd = np.asarray(bounds, dtype=float).reshape(-1)
    if len(nrm) != len(bnd) or not (np.all(np.isfinite(nrm)) and np.all(np.isfinite(bnd))):
        raise ValueError(
            f'normals (m, 2) and bounds (m,) must be finite and agree, got {nrm.shape} and '
            f'{bnd.shape}'
        )
    return _govern(u, nrm, bnd, _gain(u_max, 'u_max'))


def _govern(u: np.ndarray, nrm: np.ndarray, bnd: np.ndarray, u_max: float) -> Governed:
    tol = GOVERN_TOL * u_max
    if not len(nrm) or np.all(nrm @ u <= bnd + tol):
        return Governed(readonly(u), False, True)
    cands = [np.zeros(2)]
    for j in range(len(nrm)):
        n, b = nrm[j], bnd[j]
        proj = u - (n @ u - b) * n
        if proj @ proj <= u_max * u_max:
            cands.append(proj)
        if abs(b) <= u_max:  # the line meets the rim at b n +- sqrt(u_max^2 - b^2) t
            t = np.array([-n[1], n[0]])
            h = np.sqrt(max(0.0, u_max * u_max - b * b))
            cands += [b * n + h * t, b * n - h * t]
        for i in range(j):
            det = nrm[i, 0] * n[1] - nrm[i, 1] * n[0]
            if abs(det) > 1e-12:
                x = np.array(
                    [(bnd[i] * n[1] - b * nrm[i, 1]) / det, (nrm[i, 0] * b - n[0] * bnd[i]) / det]
                )
                if x @ x <= u_max * u_max * (1.0 + 1e-12):
                    cands.append(x)
    pts = np.stack(cands)
    excess = np.max(pts @ nrm.T - bnd[None, :], axis=1)
    dist = np.sum((pts - u) ** 2, axis=1)
    ok = excess <= tol
    if np.any(ok):
        best = np.flatnonzero(ok)[np.argmin(dist[ok])]
        return Governed(readonly(_into_disc(pts[best], u_max)), True, True)
    best = _least_excess(nrm, bnd, u_max)
    return Governed(readonly(_into_disc(best, u_max)), True, False)


def _rim_points(n: np.ndarray, b: float, u_max: float) -> list:
    """Where the line ``n . x = b`` (``n`` not necessarily unit) meets the rim."""
    nn = float(n @ n)
    if nn <= 1e-24:
        return []
    foot = (b / nn) * n
    h2 = u_max * u_max - float(foot @ foot)
    if h2 < 0.0:
        return []
    t = np.array([-n[1], n[0]]) / np.sqrt(nn)
    h = np.sqrt(h2)
    return [foot + h * t, foot - h * t]


def _least_excess(nrm: np.ndarray, bnd: np.ndarray, u_max: float) -> np.ndarray:
    """The command of the disc with the smallest largest excess ``max_j (n_j . u - b_j)``,
    exactly: the minimum of a convex piecewise-affine function on the disc is where one piece
    meets the rim (``-u_max n_j``), where two equal pieces meet it, or where three are equal."""
    m = len(nrm)
    cands = [-u_max * nrm[j] for j in range(m)]
    for j in range(m):
        for i in range(j):
            cands += _rim_points(nrm[i] - nrm[j], bnd[i] - bnd[j], u_max)
            for k in range(i):
                a = np.stack([nrm[i] - nrm[j], nrm[k] - nrm[j]])
                if abs(np.linalg.det(a)) > 1e-12:
                    x = np.linalg.solve(a, np.array([bnd[i] - bnd[j], bnd[k] - bnd[j]]))
                    if x @ x <= u_max * u_max:
                        cands.append(x)
    pts = np.stack(cands)
    excess = np.max(pts @ nrm.T - bnd[None, :], axis=1)
    return pts[int(np.argmin(excess))]


def _into_disc(x: np.ndarray, u_max: float) -> np.ndarray:
    """``x`` scaled onto the disc when rounding left it just outside."""
    r = float(np.sqrt(x @ x))
    return x * (u_max / r) if r > u_max else x


# ----------------------------------------------------------------------------- the switch


@dataclass(frozen=True)
class Gains:
    """The gains of (6-34) and (6-35) (L2313: 0.5, 2.5, 0.5 for both)."""

    k_c: float = 0.5  # [1/(s^2 phi m^2)] on M' (p - C')
    k_p: float = 2.5  # [1/s]
    k_u: float = 0.5  # [m^2/s^2] on G [1/m]; 0: point-mass ablation
    k_c_prime: float = 0.5  # [1/s^2] on (p - q*)
    k_p_prime: float = 2.5  # [1/s]
    k_u_prime: float = 0.5  # [m^2/s^2]

    def __post_init__(self):
        for name in ('k_c', 'k_p', 'k_c_prime', 'k_p_prime'):
            object.__setattr__(self, name, _gain(getattr(self, name), name))
        for name in ('k_u', 'k_u_prime'):
            object.__setattr__(self, name, _gain(getattr(self, name), name, True))


@dataclass(frozen=True)
class SwitchRule:
    """Tolerances of Cbar / Cbar' (O6-4), the latch, the conflict rule (O6-6), saturation."""

    u_tol: float = 0.01  # [m/s^2]
    v_tol: float = 0.01  # [m/s]
    e_tol: float = 0.0  # [phi m^2]
    latch: bool = True
    conflict: str = 'random'  # 'random' (equal priority) or 'priority' (lower id first)
    u_max: float = 0.5  # [m/s^2]

    def __post_init__(self):
        for name in ('u_tol', 'v_tol', 'u_max'):
            object.__setattr__(self, name, _gain(getattr(self, name), name))
        object.__setattr__(self, 'e_tol', _gain(self.e_tol, 'e_tol', True))
        if self.conflict not in CONFLICT_RULES:
            raise ValueError(
                f'conflict must be one of {list(CONFLICT_RULES)}, got {self.conflict!r}'
            )
        if not isinstance(self.latch, (bool, np.bool_)):
            raise ValueError(f'latch must be a bool, got {self.latch!r}')


@dataclass(frozen=True)
class LatchState:
    """What the switch remembers between steps: the mode, the latched q* [m] and the place on
    the phi-ordered list (priority rule)."""

    mode: Mode = Mode.NOMINAL
    q_star: tuple[float, float] | None = None
    rank: int = 0


@dataclass(frozen=True)
class Command:
    """One step's command of one agent.

    Attributes
    ----------
    u : (2,) ndarray
        The applied command [m/s^2], ``|u| <= u_max`` (read-only).
    u_raw : (2,) ndarray
        The law's value before saturation (read-only).
    saturated : bool
    state : LatchState
        The switch's state after this step (pass it back next step).
    stalled : bool
        Cbar' held this step: the conflict rule ran (q* redrawn, stepped down or kept).
    """

    u: np.ndarray
    u_raw: np.ndarray
    saturated: bool
    state: LatchState
    stalled: bool

    @property
    def mode(self) -> Mode:
        return self.state.mode

    @property
    def q_star(self) -> np.ndarray | None:
        q = self.state.q_star
        return None if q is None else readonly(q)


def command(state, cell, velocity, gradient, gradient_prime, gains, rule, rng, outranked=False):
    """(6-36) with the latch of spec 3.3: the law, its target and the saturated command.

    Parameters
    ----------
    state : LatchState
        The previous step's (``LatchState()`` at the start).
    cell : LimitedCell
        The agent's cell this step (:func:`.geometry.limited_cell`, with the mass scale).
    velocity : (2,) array_like
        ``p_i'`` [m/s].
    gradient, gradient_prime : (2,) array_like
        ``G_i`` for (6-34) and ``G'_i`` for (6-35) [1/m] (equal unless ``r_gamma'`` is set).
    gains : Gains
    rule : SwitchRule
    rng : numpy.random.Generator
        Draws of the random conflict rule (O6-6); not used otherwise.
    outranked : bool
        Priority rule only: an interacting teammate has a lower id.

    Returns
    -------
    Command
    """
    if not isinstance(state, LatchState):
        raise ValueError(f'state must be a LatchState, got {type(state).__name__}')
    if not isinstance(gains, Gains) or not isinstance(rule, SwitchRule):
        raise ValueError('gains must be a Gains and rule a SwitchRule')
    v = _vec(velocity, 'velocity').reshape(2)
    g = _vec(gradient, 'gradient').reshape(2)
    g2 = _vec(gradient_prime, 'gradient_prime').reshape(2)
    return _command(state, cell, v, g, g2, gains, rule, rng, outranked)


def _command(state, cell, v, g, g2, gains, rule, rng, outranked) -> Command:
    """The maths of :func:`command` on checked input (``v``, ``g``, ``g2``: finite (2,)
    float arrays; the agent core's own, already checked)."""
    p = cell.position
    ubar = _nominal(p, v, cell.mass, cell.centroid, g, gains.k_c, gains.k_p, gains.k_u)
    tol = rule.e_tol
    mode, q, rank = state.mode, state.q_star, state.rank

    def enters() -> bool:  # Cbar, short-circuit: e_i (all of V_i) is computed last
        return _norm(ubar) < rule.u_tol and cell.error_inner <= tol and cell.error_total > tol

    if rule.latch:
        if mode == Mode.NOMINAL:
            if enters():
                mode, q, rank = Mode.PERTURB, _as_tuple(cell.q_star), 0
        elif cell.error_inner > tol or cell.error_total <= tol:
            mode, q, rank = Mode.NOMINAL, None, 0
    elif enters():  # as printed: Cbar alone, every step, nothing remembered
        mode, q, rank = Mode.PERTURB, _as_tuple(cell.q_star), 0
    else:
        mode, q, rank = Mode.NOMINAL, None, 0
    if q is None:  # nothing to go to (no cell of V''_i with e > 0): the nominal law
        mode, rank = Mode.NOMINAL, 0
    stalled = False
    if mode == Mode.NOMINAL:
        u = ubar
    else:
        k_c, k_p, k_u = gains.k_c_prime, gains.k_p_prime, gains.k_u_prime
        u = _perturbed(p, v, np.asarray(q), g2, k_c, k_p, k_u)
        if _norm(u) < rule.u_tol and _norm(v) < rule.v_tol:  # Cbar': stalled
            q, rank = _resolve(cell, q, rank, rule.conflict, rng, outranked)
            mode, stalled = Mode.CONFLICT, True
            u = _perturbed(p, v, np.asarray(q), g2, k_c, k_p, k_u)
    u_sat, over = _saturate(np.asarray(u, dtype=float), rule.u_max)
    return Command(
        u=readonly(u_sat),
        u_raw=readonly(u),
        saturated=bool(over),
        state=LatchState(mode, q, rank),
        stalled=stalled,
    )


def _resolve(cell, q, rank: int, conflict: str, rng, outranked: bool):
    """A new q* after a stall: ``(q, rank)``."""
    if conflict == 'random':
        cells = cell.outer
        if not len(cells):
            return q, rank
        return _as_tuple(cell.centre(int(cells[rng.integers(len(cells))]))), rank
    if not outranked:
        return q, rank  # the highest priority keeps its target (L2283)
    ranked = cell.ranked
    if not len(ranked):
        return q, rank
    rank = min(rank + 1, len(ranked) - 1)
    return _as_tuple(cell.centre(int(ranked[rank]))), rank


def _norm(a) -> float:
    a = np.asarray(a, dtype=float)
    return float(np.sqrt(a[0] * a[0] + a[1] * a[1]))


def _as_tuple(q) -> tuple[float, float] | None:
    return None if q is None else (float(q[0]), float(q[1]))
