"""Cooperation discounts for the DP planner (thesis sections 3.4 and 3.5).

Each function returns ``rho`` of shape ``(T, H, W)`` in [0, 1]: ``rho[tau - 1]`` multiplies
the value of the cells the planning agent sweeps at its ``tau``-th look-ahead step
(modified gain 3-10, 3-11).  All of them have the form (3-16, 3-22)

    rho_tau(q) = max(0, 1 - K * sum_{j != i} sum_{t=1}^{tau + d_j} P(E_q^{j,t}))

where ``P(E_q^{j,t})`` is the probability that teammate ``j`` is at cell ``q`` at its step
``t`` counted from the moment its state was measured, and ``d_j >= 0`` is how many steps old
that state is (communication delay, 3-23 to 3-27; ``d_j = 0`` gives 3-16 / 3-22).  With
``future=False`` only the past ``t <= d_j`` is counted for every ``tau`` (3-24, 3-26: delay
compensation without cooperation on the future).

* ``geometric``: ``P`` from the moving-arc estimate (3-13 to 3-15).  The rings ``Lambda_t``
  are disjoint, so the inner sum is the single term of the ring holding ``q`` (ERRATA 7).
* ``probabilistic``: ``P`` propagated with a one-step kernel ``eta(j, k, phi | phi_0)``
  learned offline by Monte Carlo (3-18 to 3-21), see :mod:`.kernel`.
* ``intent`` (not in the thesis): teammates share their planned positions; the cells their
  plans sweep at steps ``<= tau`` (exactly :meth:`MotionModel.swept_cells`) are discounted.
* ``full``: the thesis's fully cooperative method as a central controller that plans the
  team member by member, each on the maps after the earlier members' planned looks
  (:func:`coopsearch_agent.core.search.planner.plan_central`), at any horizon.
* ``joint`` (ours): the exact joint tree of the whole team,
  :func:`coopsearch_agent.core.search.planner.plan_joint` (``3**(n T)`` leaves).

:func:`plan_cooperative` picks the discount for a mode and calls the planner.

Teammate states are ``(N, 3)`` arrays of ``(x, y, heading_index)`` in grid cells.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Optional

import numpy as np

from coopsearch_agent.core.search import planner as _planner
from coopsearch_agent.core.search.kernel import TransitionKernel
from coopsearch_agent.core.search.motion import MotionModel

MODES = ('none', 'geometric', 'probabilistic', 'full', 'intent', 'joint')
#: The modes that plan from every teammate's current state (no delay, every teammate heard).
TEAM_MODES = ('full', 'joint')


#: Arc radius below which (3-15) is evaluated at this radius instead [cells]: the arc length
#: ``r * Theta`` vanishes at the teammate's own position and the estimate would diverge.
MIN_ARC_RADIUS = 0.5


def _teammates(model: MotionModel, teammates) -> np.ndarray:
    arr = np.asarray(teammates, dtype=float)
    if arr.size == 0:
        return np.zeros((0, 3))
    if arr.ndim == 1:
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(
            f'teammates must be an (N, 3) array of (x, y, heading_index), '
            f'got shape {np.shape(teammates)}'
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError('teammates must be finite')
    h = arr[:, 2]
    if np.any(h != np.round(h)) or np.any(h < 0) or np.any(h >= model.n_headings):
        raise ValueError(
            f'teammates heading_index must be integers in [0, {model.n_headings}), '
            f'got {h.tolist()}'
        )
    return arr


def _delays(delays, n: int) -> np.ndarray:
    d = (
        np.broadcast_to(np.asarray(0 if delays is None else delays), (n,))
        if np.ndim(delays) == 0
        else np.asarray(delays)
    )
    if d.shape != (n,):
        raise ValueError(
            f'delays must be a scalar or have one entry per teammate ({n}), got shape {d.shape}'
        )
    if d.size and (np.any(d != np.round(d)) or np.any(d < 0)):
        raise ValueError(f'delays must be integers >= 0 [steps], got {d.tolist()}')
    return d.astype(np.int64)


def _gain_k(gain_k) -> float:
    k = float(gain_k)
    if not np.isfinite(k) or k < 0.0:
        raise ValueError(f'gain_k (K) must be a finite number >= 0, got {gain_k!r}')
    return k


def _horizon(horizon) -> int:
    return _planner._check_horizon(horizon)


def _discount_from_cumulative(cum: np.ndarray, gain_k: float) -> np.ndarray:
    return np.clip(1.0 - gain_k * cum, 0.0, 1.0)


def _steps_needed(horizon: int, delays: np.ndarray, future: bool) -> int:
    if delays.size == 0:
        return 0
    return int(delays.max()) + (horizon if future else 0)


def _discount_inputs(model, teammates, horizon, delays, gain_k, future):
    """Validated ``(horizon, teammates, delays, K, steps of presence needed)`` of a discount."""
    horizon = _horizon(horizon)
    mates = _teammates(model, teammates)
    d = _delays(delays, len(mates))
    return horizon, mates, d, _gain_k(gain_k), _steps_needed(horizon, d, future)


def _geometric_rings(model, mate, n_steps, alpha, beta, phi):
    """Rings and (3-15) for one teammate on the box of cells its rings can reach.

    Returns ``(rows, cols, ring, prob)``: the box's row and column slices, the 1-based ring
    index of each box cell (0 = in no ring up to ``n_steps``) and ``P(E_q^{j,ring})``.
    Cells are taken by their centres.
    """
    reach = n_steps * model.speed + 1.0
    c0 = max(0, int(np.floor(mate[0] - reach)))
    c1 = min(model.width, int(np.floor(mate[0] + reach)) + 1)
    r0 = max(0, int(np.floor(mate[1] - reach)))
    r1 = min(model.height, int(np.floor(mate[1] + reach)) + 1)
    dx = (np.arange(c0, c1) + 0.5 - mate[0])[None, :]
    dy = (np.arange(r0, r1) + 0.5 - mate[1])[:, None]
    r = np.hypot(dx, dy)
    bearing = np.arctan2(dy, dx) - float(model.heading_angle(mate[2]))
    off = np.abs((bearing + np.pi) % (2.0 * np.pi) - np.pi)  # |angle to heading|
    theta = 2.0 * phi * (1.0 + alpha * r)  # arc angle (3-13)
    ring = np.maximum(1, np.ceil(r / model.speed)).astype(np.int64)  # r_{t-1} < r <= r_t
    ring = np.where((off <= theta / 2.0) & (ring <= n_steps), ring, 0)
    b = beta[np.clip(ring - 1, 0, max(n_steps - 1, 0))]
    prob = np.where(ring > 0, np.minimum(1.0, b / (np.maximum(r, MIN_ARC_RADIUS) * theta)), 0.0)
    return slice(r0, r1), slice(c0, c1), ring, prob


def _geometric_args(model, alpha, beta, phi, n_steps):
    alpha = float(alpha)
    if not np.isfinite(alpha) or alpha < 0.0:
        raise ValueError(f'alpha must be a finite number >= 0, got {alpha!r}')
    phi = model.phi if phi is None else float(phi)
    if not 0.0 < phi <= np.pi:
        raise ValueError(f'phi must be in (0, pi] [rad], got {phi!r}')
    b = np.asarray(beta, dtype=float)
    if b.ndim == 0:
        b = np.full(max(n_steps, 1), float(b))
    if b.ndim != 1 or b.size < n_steps:
        raise ValueError(
            f'beta must be a scalar or have at least {n_steps} entries (one per '
            f'look-ahead step), got shape {np.shape(beta)}'
        )
    if not np.all(np.isfinite(b)) or np.any(b < 0.0):
        raise ValueError(f'beta must be finite and >= 0, got {np.asarray(beta).tolist()}')
    return alpha, b, phi


def geometric_presence(
    model: MotionModel,
    teammates,
    n_steps: int,
    *,
    alpha: float = 0.0,
    beta=0.5,
    phi: Optional[float] = None,
) -> np.ndarray:
    """Geometric estimate (3-15) of each teammate's presence at each future step.

    Parameters
    ----------
    teammates : (N, 3) array_like
        ``(x, y, heading_index)`` [cells].
    n_steps : int
        Number of future steps ``t = 1 .. n_steps``.
    alpha : float
        Widening of the arc with distance, ``Theta = 2 phi (1 + alpha r)`` (3-13), [1/cell].
    beta : float or (n_steps,) array_like
        Scaling ``beta_t`` (<= one cell; the thesis uses 0.5).
    phi : float, optional
        Turning angle [rad]; the model's by default.

    Returns
    -------
    (N, n_steps, H, W) ndarray
        ``P(E_q^{j,t})``: non-zero on the ring ``Lambda_t`` (cell centres at distance in
        ``((t-1) v, t v]`` within ``+-Theta/2`` of the heading), 0 elsewhere; clipped to 1.
    """
    mates = _teammates(model, teammates)
    n_steps = int(n_steps)
    if n_steps < 0:
        raise ValueError(f'n_steps must be >= 0, got {n_steps!r}')
    alpha, b, phi = _geometric_args(model, alpha, beta, phi, n_steps)
    out = np.zeros((len(mates), n_steps, model.height, model.width))
    t = np.arange(1, n_steps + 1)[:, None, None]
    for j, mate in enumerate(mates):
        rows, cols, ring, prob = _geometric_rings(model, mate, n_steps, alpha, b, phi)
        out[j, :, rows, cols] = np.where(ring[None] == t, prob[None], 0.0)
    return out


def geometric_discount(
    model: MotionModel,
    teammates,
    horizon: int,
    *,
    alpha: float = 0.0,
    beta=0.5,
    gain_k: float = 0.25,
    phi: Optional[float] = None,
    delays=0,
    future: bool = True,
) -> np.ndarray:
    """Geometric cooperation discount (3-16), with delay compensation (3-24, 3-25).

    Parameters
    ----------
    teammates : (N, 3) array_like
        Teammates' ``(x, y, heading_index)`` as last received (``delays`` steps old).
    horizon : int
        Planning horizon ``T``.
    alpha, beta, phi
        As :func:`geometric_presence` (``beta`` needs ``T + max(delays)`` entries if an array).
    gain_k : float
        ``K`` >= 0 (the thesis uses 0.25).
    delays : int or (N,) array_like of int
        Age ``d_j`` of each teammate's state [steps]; 0 = current (3-16).
    future : bool
        True: count steps ``t <= tau + d_j`` (3-25); False: only the past ``t <= d_j``, the
        same for every ``tau`` (3-24).

    Returns
    -------
    (T, H, W) ndarray in [0, 1]
    """
    horizon, mates, d, k, n_steps = _discount_inputs(
        model, teammates, horizon, delays, gain_k, future
    )
    alpha, b, phi = _geometric_args(model, alpha, beta, phi, n_steps)
    cum = np.zeros((horizon, model.height, model.width))
    tau = np.arange(1, horizon + 1)[:, None, None] if future else np.zeros((horizon, 1, 1), int)
    for j, mate in enumerate(mates):  # a handful of teammates
        if d[j] + (horizon if future else 0) == 0:
            continue
        rows, cols, ring, prob = _geometric_rings(model, mate, n_steps, alpha, b, phi)
        hit = (ring[None] > 0) & (ring[None] <= d[j] + tau)
        cum[:, rows, cols] += np.where(hit, prob[None], 0.0)
    return _discount_from_cumulative(cum, k)


def _propagate(model, kernel, mate, n_steps):
    """Presence ``(n_steps, H, W)`` of one teammate by repeated (3-20) and (3-21).

    Propagation runs on the box the teammate can reach (``n_steps * R`` cells each way),
    clipped to the grid: probability that steps off the grid is dropped, because ``Q`` in
    (3-18) is the set of grid cells.
    """
    n_h, rad = kernel.n_headings, kernel.radius
    out = np.zeros((n_steps, model.height, model.width))
    if n_steps == 0:
        return out
    r, c = int(np.floor(mate[1])), int(np.floor(mate[0]))
    reach = n_steps * rad
    r0, r1 = max(0, r - reach), min(model.height, r + reach + 1)
    c0, c1 = max(0, c - reach), min(model.width, c + reach + 1)
    wh, ww = r1 - r0, c1 - c0
    prob = np.zeros((n_h, wh, ww))
    prob[int(mate[2]), r - r0, c - c0] = 1.0
    mass = kernel.eta.sum(axis=(0, 1))
    offsets = [
        (a - rad, b - rad)
        for a in range(2 * rad + 1)
        for b in range(2 * rad + 1)
        if mass[a, b] > 0.0
    ]
    # (n_h0, n_off * n_h1): one matrix product moves every heading for every offset.
    kmat = np.stack([kernel.eta[:, :, a + rad, b + rad] for a, b in offsets], axis=1)
    kmat = kmat.reshape(n_h, -1)
    for t in range(n_steps):
        moved = (kmat.T @ prob.reshape(n_h, -1)).reshape(len(offsets), n_h, wh, ww)
        new = np.zeros_like(prob)
        for o, (dr, dc) in enumerate(offsets):
            src_r = slice(max(0, -dr), min(wh, wh - dr))
            src_c = slice(max(0, -dc), min(ww, ww - dc))
            dst_r = slice(max(0, dr), min(wh, wh + dr))
            dst_c = slice(max(0, dc), min(ww, ww + dc))
            new[:, dst_r, dst_c] += moved[o][:, src_r, src_c]
        prob = new
        out[t, r0:r1, c0:c1] = prob.sum(axis=0)
    return out


def probabilistic_presence(
    model: MotionModel, kernel: TransitionKernel, teammates, n_steps: int
) -> np.ndarray:
    """Probabilistic estimate (3-20, 3-21) of each teammate's presence.

    Returns
    -------
    (N, n_steps, H, W) ndarray
        ``P(E_q^{j,t})`` for ``t = 1 .. n_steps``, starting from certainty at the teammate's
        cell and heading.
    """
    _planner._check_model(model)
    if not isinstance(kernel, TransitionKernel):
        raise ValueError(f'kernel must be a TransitionKernel, got {type(kernel).__name__}')
    kernel.check(model)
    mates = _teammates(model, teammates)
    if not np.all(model.inside(mates[:, 0], mates[:, 1])):
        raise ValueError('teammates positions must lie in the grid')
    n_steps = int(n_steps)
    if n_steps < 0:
        raise ValueError(f'n_steps must be >= 0, got {n_steps!r}')
    out = np.zeros((len(mates), n_steps, model.height, model.width))
    for j, mate in enumerate(mates):  # a handful of teammates
        out[j] = _propagate(model, kernel, mate, n_steps)
    return out


def probabilistic_discount(
    model: MotionModel,
    kernel: TransitionKernel,
    teammates,
    horizon: int,
    *,
    gain_k: float = 0.25,
    delays=0,
    future: bool = True,
) -> np.ndarray:
    """Probabilistic cooperation discount (3-22), with delay compensation (3-26, 3-27).

    Arguments as :func:`geometric_discount`, with the learned ``kernel``.

    Returns
    -------
    (T, H, W) ndarray in [0, 1]
    """
    horizon, mates, d, k, n_steps = _discount_inputs(
        model, teammates, horizon, delays, gain_k, future
    )
    pres = probabilistic_presence(model, kernel, mates, n_steps)  # (N, S, H, W)
    cum = np.zeros((horizon, model.height, model.width))
    if n_steps:
        csum = np.cumsum(pres, axis=1)
        for j in range(len(mates)):
            rows = d[j] - 1 + (np.arange(1, horizon + 1) if future else np.zeros(horizon, int))
            valid = rows >= 0
            cum[valid] += csum[j, rows[valid]]
    return _discount_from_cumulative(cum, k)


def intent_discount(
    model: MotionModel, starts, plans: Sequence, horizon: int, *, gain_k: float = 1.0, ages=0
) -> np.ndarray:
    """Discount the cells teammates' shared plans sweep (our addition to the thesis).

    Parameters
    ----------
    starts : (N, 2) or (N, 3) array_like
        Each teammate's position ``(x, y)`` [cells] when it made its plan.
    plans : sequence of N ``(T_j, 2)`` array_like
        Planned positions at the end of the teammate's steps ``1 .. T_j`` (its
        ``Plan.positions``); may be empty.
    horizon : int
        Our horizon ``T``.
    gain_k : float
        Discount per planned look, ``rho = max(0, 1 - K * looks)``; 1 zeroes a shared cell.
    ages : int or (N,) array_like of int
        Steps since each plan was made: plan step ``t`` happens at our look-ahead step
        ``t - age``; steps with ``t <= age`` are past and discount every ``tau``.

    Returns
    -------
    (T, H, W) ndarray in [0, 1]
        ``rho[tau-1]`` < 1 exactly on the cells some plan sweeps at a step ``<= tau``.
    """
    horizon = _horizon(horizon)
    _planner._check_model(model)
    k = _gain_k(gain_k)
    st = np.asarray(starts, dtype=float)
    if st.size == 0:
        st = np.zeros((0, 2))
    if st.ndim != 2 or st.shape[1] not in (2, 3) or not np.all(np.isfinite(st)):
        raise ValueError(f'starts must be a finite (N, 2) or (N, 3) array, got shape {st.shape}')
    if len(plans) != len(st):
        raise ValueError(f'plans must have one entry per start ({len(st)}), got {len(plans)}')
    d = _delays(ages, len(st))
    x0, y0, x1, y1, when = [], [], [], [], []
    for j, plan in enumerate(plans):
        pts = np.asarray(plan, dtype=float).reshape(-1, 2) if np.size(plan) else np.zeros((0, 2))
        if not np.all(np.isfinite(pts)):
            raise ValueError(f'plans[{j}] must be finite')
        path = np.vstack([st[j, :2], pts])
        x0.append(path[:-1, 0])
        y0.append(path[:-1, 1])
        x1.append(path[1:, 0])
        y1.append(path[1:, 1])
        when.append(np.arange(1, len(pts) + 1) - d[j])  # our look-ahead step
    cum = np.zeros((horizon, model.n_cells))
    if sum(len(w) for w in when):
        cells = _planner.segment_cells(model, *(np.concatenate(a) for a in (x0, y0, x1, y1)))
        when = np.concatenate(when)
        keep = when <= horizon
        cells, when = cells[keep], np.maximum(when[keep], 1)
        # One look per (segment, cell): drop repeats inside a segment's row.
        cells = np.sort(cells, axis=1)
        first = np.ones(cells.shape, dtype=bool)
        first[:, 1:] = cells[:, 1:] != cells[:, :-1]
        ok = first & (cells >= 0)
        seg = np.broadcast_to(when[:, None], cells.shape)
        looks = np.zeros((horizon + 1, model.n_cells))
        np.add.at(looks, (seg[ok], cells[ok]), 1.0)
        cum = np.cumsum(looks, axis=0)[1:]
    return _discount_from_cumulative(cum, k).reshape(horizon, model.height, model.width)


@dataclass(frozen=True)
class CoopParams:
    """Cooperation settings of :func:`plan_cooperative`.

    Attributes
    ----------
    mode : str
        One of :data:`MODES`.
    alpha, beta, gain_k
        Geometric and probabilistic parameters (3-13, 3-15, 3-16); thesis: 0, 0.5, 0.25.
    intent_gain_k : float
        ``K`` of :func:`intent_discount`.
    future : bool
        With delays, also discount the teammates' future (3-25, 3-27) and not only the
        steps they have flown since their last message (3-24, 3-26).
    """

    mode: str = 'none'
    alpha: float = 0.0
    beta: float = 0.5
    gain_k: float = 0.25
    intent_gain_k: float = 1.0
    future: bool = True

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f'mode must be one of {MODES}, got {self.mode!r}')


def plan_cooperative(
    model: MotionModel,
    state,
    maps,
    horizon: int,
    *,
    after_look,
    params: CoopParams = CoopParams(),
    teammates=None,
    plans=None,
    kernel: Optional[TransitionKernel] = None,
    delays=0,
    self_index: int = 0,
    discount: float = 1.0,
    delta=1.0,
) -> _planner.Plan:
    """One decision of agent ``state`` in cooperation mode ``params.mode``.

    Parameters
    ----------
    teammates : (N, 3) array_like
        Teammates' ``(x, y, heading_index)`` as last received, ``delays`` steps old.  For
        ``'full'`` and ``'joint'`` they must be current and in team order; ``state`` is
        inserted at ``self_index``.
    plans : sequence of N (T_j, 2) arrays
        Shared plans, for ``'intent'`` (made when the teammate was at ``teammates[j]``).
    kernel : TransitionKernel
        For ``'probabilistic'``.
    delays : int or (N,) array_like of int
        Age of each teammate's information [steps].
    Other parameters as :func:`coopsearch_agent.core.planner.plan_vectorised`; the decision is
    taken by the compiled kernel (:func:`~coopsearch_agent.core.search.planner.plan_kernel`).
    """
    mode = params.mode
    mates = _teammates(model, [] if teammates is None else teammates)
    if mode == 'none' or len(mates) == 0:
        rho = None
    elif mode == 'geometric':
        rho = geometric_discount(
            model,
            mates,
            horizon,
            alpha=params.alpha,
            beta=params.beta,
            gain_k=params.gain_k,
            delays=delays,
            future=params.future,
        )
    elif mode == 'probabilistic':
        if kernel is None:
            raise ValueError("kernel is required for mode 'probabilistic'")
        rho = probabilistic_discount(
            model,
            kernel,
            mates,
            horizon,
            gain_k=params.gain_k,
            delays=delays,
            future=params.future,
        )
    elif mode == 'intent':
        if plans is None:
            raise ValueError("plans is required for mode 'intent'")
        rho = intent_discount(
            model, mates, plans, horizon, gain_k=params.intent_gain_k, ages=delays
        )
    else:  # 'full' and 'joint'
        if np.any(_delays(delays, len(mates)) != 0):
            raise ValueError(f"delays must be 0 for mode {mode!r} (it plans from current states)")
        if not 0 <= int(self_index) <= len(mates):
            raise ValueError(f'self_index must be in [0, {len(mates)}], got {self_index!r}')
        own = np.asarray(state, dtype=float).reshape(1, 3)
        agents = np.insert(mates, int(self_index), own, axis=0)
        team_plan = _planner.plan_central if mode == 'full' else _planner.plan_joint
        return team_plan(
            model,
            agents,
            int(self_index),
            maps,
            horizon,
            after_look=after_look,
            discount=discount,
            delta=delta,
        )
    return _planner.plan_kernel(
        model, state, maps, horizon, after_look=after_look, rho=rho, discount=discount, delta=delta
    )
