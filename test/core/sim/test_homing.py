"""The recall's laws home for chapters 4 and 6 (core/homing.py): values worked out by hand from
the formulas of its docstring, and flights from random states (vectorised: hundreds of agents
at once) that must land within the bound, never above the chapter's |u| (or |v|, |w|) bound,
the same on every run."""

import math

import numpy as np
import pytest

from coopsearch_sim.core import plant
from coopsearch_sim.core.homing import (
    HomeLaw,
    arrived,
    home_accel,
    home_steps,
    home_twist,
)

DT = 0.1
#: Chapter 6's bound (L2361) with its cell and v_tol; chapter 4's Table 4-1 and QBot cases
#: (cruise v_s = 4 and 0.2 m/s, u_max = 2 v_s / s, one search cell, v_s / 10).
CH6 = HomeLaw(u_max=0.5, tol_m=0.1, tol_mps=0.01)
TABLE41 = HomeLaw(u_max=8.0, tol_m=10.0, tol_mps=0.4, v_max=0.5, w_max=3.0)
QBOT = HomeLaw(u_max=0.4, tol_m=0.03, tol_mps=0.02, v_max=0.2, w_max=3.0)


def test_far_from_home_at_rest_the_pull_is_a_third_of_u_max_straight_home():
    u = home_accel(CH6, [[9.0, 1.0]], [[0.0, 0.0]], [[1.0, 7.0]])  # 10 m away: 8, -6 ... home
    np.testing.assert_allclose(u, [[-0.8 * 0.5 / 3, 0.6 * 0.5 / 3]], rtol=1e-12)


def test_at_the_cruise_speed_far_from_home_the_command_is_zero():
    v_c = 0.5 / (6 * (1 / 3))  # u_max / (6 lam) = 0.25 m/s
    assert CH6.cruise_mps == pytest.approx(v_c, rel=1e-12)
    u = home_accel(CH6, [[0.0, 0.0]], [[v_c, 0.0]], [[8.0, 0.0]])
    np.testing.assert_allclose(u, [[0.0, 0.0]], atol=1e-15)


def test_near_home_the_law_is_the_critically_damped_pd():
    lam = 1 / 3
    e, v = np.array([0.3, -0.2]), np.array([0.02, 0.05])  # well inside both saturations
    u = home_accel(CH6, [[1.0, 1.0]], [v], [[1.3, 0.8]])
    np.testing.assert_allclose(u, [lam * lam * e - 2 * lam * v], rtol=1e-12)


def test_fast_and_far_the_two_terms_are_at_their_bounds():
    # 100 m from home, flying away at 10 m/s: a_p home and a_d against the velocity
    u = home_accel(CH6, [[0.0, 0.0]], [[0.0, 10.0]], [[100.0, 0.0]])
    np.testing.assert_allclose(u, [[0.5 / 3, -1.0 / 3]], rtol=1e-12)
    assert np.hypot(*u[0]) <= 0.5


def test_unicycle_by_hand():
    lam = 1 / 3
    law = HomeLaw(u_max=1.0, tol_m=0.1, tol_mps=0.1, v_max=10.0, w_max=10.0)
    # facing home 1 m ahead: straight at k_rho rho, no turn
    v, w = home_twist(law, [0.0], [0.0], [0.0], [1.0], [0.0])
    np.testing.assert_allclose([v[0], w[0]], [lam, 0.0], atol=1e-15)
    # home to the left: cos(alpha) = 0, so no speed, and w = k_alpha pi / 2
    v, w = home_twist(law, [0.0], [0.0], [0.0], [0.0], [1.0])
    np.testing.assert_allclose([v[0], w[0]], [0.0, 3 * lam * math.pi / 2], atol=1e-15)
    # 45 degrees to the right, 2 m: v = 2 lam cos(a), w = lam sin(a) cos(a) + 3 lam a
    a = -math.pi / 4
    v, w = home_twist(law, [0.0], [0.0], [0.0], [math.sqrt(2)], [-math.sqrt(2)])
    want = [2 * lam * math.cos(a), lam * math.sin(a) * math.cos(a) + 3 * lam * a]
    np.testing.assert_allclose([v[0], w[0]], want, rtol=1e-12)
    # one factor for both inputs when |w| is over its bound: the same path, slower
    slow = HomeLaw(u_max=1.0, tol_m=0.1, tol_mps=0.1, v_max=10.0, w_max=0.1)
    vs, ws = home_twist(slow, [0.0], [0.0], [0.0], [math.sqrt(2)], [-math.sqrt(2)])
    assert ws[0] == pytest.approx(-0.1) and vs[0] / ws[0] == pytest.approx(want[0] / want[1])
    # at home: nothing to do
    assert home_twist(law, [1.0], [1.0], [2.0], [1.0], [1.0]) == (0.0, 0.0)


def fly_double_integrators(law, p, v, home, steps):
    """Fly (N,) agents with the law under the exact ZOH until each lands; returns the step
    each landed at (-1: not by ``steps``) and the largest |u| commanded."""
    landed_at = np.full(len(p), -1)
    u_top = 0.0
    for k in range(steps + 1):
        speed = np.hypot(*v.T)
        now = arrived(law, p, speed, home) & (landed_at < 0)
        landed_at[now] = k
        if (landed_at >= 0).all():
            break
        u = home_accel(law, p, v, home)
        u_top = max(u_top, float(np.hypot(*u.T).max()))
        p, v = plant.double_integrator_step(p, v, u, DT)
    return landed_at, u_top


@pytest.mark.parametrize(
    'law,side_m,speed_mps',
    [
        pytest.param(CH6, 10.0, 0.5, id='ch6-10m'),
        pytest.param(TABLE41, 1000.0, 10.0, id='ch4-table41-1km'),
        pytest.param(QBOT, 3.0, 0.3, id='ch4-qbot-3m'),
    ],
)
def test_double_integrators_land_within_the_bound_from_random_states(law, side_m, speed_mps):
    rng = np.random.default_rng(7)
    n = 300
    p = rng.uniform(0.0, side_m, (n, 2))
    home = rng.uniform(0.0, side_m, (n, 2))
    v = rng.normal(0.0, speed_mps, (n, 2))
    bounds = np.array(
        [home_steps(law, np.hypot(*(h - q)), np.hypot(*w), DT) for q, h, w in zip(p, home, v)]
    )
    landed_at, u_top = fly_double_integrators(law, p, v, home, int(bounds.max()))
    assert (landed_at >= 0).all() and (landed_at <= bounds).all()
    assert u_top <= law.u_max * (1 + 1e-12)
    assert u_top > 0.99 * law.u_max  # the bound is used, not just respected
    # deterministic: the same flights again, bit for bit
    again, _ = fly_double_integrators(law, p, v, home, int(bounds.max()))
    assert (again == landed_at).all()


def test_from_rest_straight_home_there_is_no_overshoot():
    """The critical damping of the docstring: from rest 20 m out, the distance never grows
    and the agent never passes its home (along x, it stays on its side)."""
    p, v, home = np.array([[20.0, 5.0]]), np.zeros((1, 2)), np.array([[0.0, 5.0]])
    xs = []
    for _ in range(1500):
        p, v = plant.double_integrator_step(p, v, home_accel(CH6, p, v, home), DT)
        xs.append(p[0, 0])
    xs = np.array(xs)
    assert (np.diff(xs) <= 1e-15).all() and xs.min() >= 0.0 and xs[-1] < 1e-3
    speed = -np.diff(xs) / DT
    assert speed.max() == pytest.approx(CH6.cruise_mps, rel=0.02)  # it cruises at v_c


def test_unicycles_land_within_the_bound_and_respect_their_limits():
    rng = np.random.default_rng(11)
    n, sub = 200, 10
    x, y = rng.uniform(0, 3, n), rng.uniform(0, 3, n)
    th = rng.uniform(-math.pi, math.pi, n)
    hx, hy = rng.uniform(0, 3, n), rng.uniform(0, 3, n)
    bounds = np.array(
        [home_steps(QBOT, math.hypot(a - c, b - d), 0.0, DT, unicycle=True)
         for a, b, c, d in zip(hx, hy, x, y)]
    )  # fmt: skip
    landed_at = np.full(n, -1)
    v = np.zeros(n)
    v_top = w_top = 0.0
    for k in range(int(bounds.max()) + 1):
        now = arrived(QBOT, np.stack([x, y], 1), v, np.stack([hx, hy], 1)) & (landed_at < 0)
        landed_at[now] = k
        if (landed_at >= 0).all():
            break
        for _ in range(sub):
            v, w = home_twist(QBOT, x, y, th, hx, hy)
            v_top, w_top = max(v_top, np.abs(v).max()), max(w_top, np.abs(w).max())
            x, y, th = plant.unicycle_step(x, y, th, v, w, DT / sub)
    assert (landed_at >= 0).all() and (landed_at <= bounds).all()
    assert v_top <= QBOT.v_max * (1 + 1e-12) and w_top <= QBOT.w_max * (1 + 1e-12)
    assert v_top == pytest.approx(QBOT.v_max)  # the cruise uses the speed bound


def larger_root(f, target: float) -> float:
    """The s >= 1 with f(s) = target for a decreasing f on [1, 100], by bisection."""
    lo, hi = 1.0, 100.0
    for _ in range(200):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if f(mid) > target else (lo, mid)
    return hi


def test_the_bound_of_a_settle_from_rest_is_twice_the_critically_damped_time():
    """1 m out at rest (inside the near disc of 1.5 m): the position r (1 + s) e^-s must fall
    to 0.1 m and the speed lam r s e^-s to 0.01 m/s, s = lam t; twice the later time."""
    s_pos = larger_root(lambda s: (1 + s) * math.exp(-s), 0.1)
    s_speed = larger_root(lambda s: s * math.exp(-s), 0.01 / (1 / 3))
    want = math.ceil(2 * max(s_pos, s_speed) * 3.0 / DT)
    assert home_steps(CH6, 1.0, 0.0, DT) == want
    assert home_steps(CH6, 0.0, 0.0, DT) == 1  # home and at rest already
    # farther, or faster: longer
    assert home_steps(CH6, 5.0, 0.0, DT) > want and home_steps(CH6, 1.0, 2.0, DT) > want


@pytest.mark.parametrize(
    'kwargs,match',
    [
        pytest.param(dict(u_max=0.0), 'u_max must be finite and > 0', id='u_max-zero'),
        pytest.param(dict(u_max=math.inf), 'u_max must be finite', id='u_max-inf'),
        pytest.param(dict(tol_m=-1.0), 'tol_m must be finite and > 0', id='tol_m-negative'),
        pytest.param(dict(tol_mps=math.nan), 'tol_mps must be finite', id='tol_mps-nan'),
        pytest.param(dict(v_max=0.0), r'v_max must be > 0 \(inf: no bound\)', id='v_max-zero'),
        pytest.param(dict(w_max=math.nan), 'w_max must be > 0', id='w_max-nan'),
        pytest.param(dict(rate=True), 'rate must be finite and > 0', id='rate-bool'),
    ],
)
def test_a_bad_law_is_refused_naming_the_argument(kwargs, match):
    args = dict(u_max=0.5, tol_m=0.1, tol_mps=0.01) | kwargs
    with pytest.raises(ValueError, match=match):
        HomeLaw(**args)


@pytest.mark.parametrize(
    'call,match',
    [
        pytest.param(lambda: home_accel(CH6, [[0, 0]], [[0, 0], [1, 1]], [[1, 1]]),
                     r'velocities must be a \(1, 2\) array', id='velocities-shape'),
        pytest.param(lambda: home_accel(CH6, [[0, math.nan]], [[0, 0]], [[1, 1]]),
                     'positions must be finite', id='positions-nan'),
        pytest.param(lambda: home_accel('law', [[0, 0]], [[0, 0]], [[1, 1]]),
                     'law must be a HomeLaw', id='law-type'),
        pytest.param(lambda: home_twist(CH6, [0, 1], [0], [0, 0], [1, 1], [1, 1]),
                     r'y must be a finite \(2,\) array', id='twist-y-shape'),
        pytest.param(lambda: arrived(CH6, [[0, 0]], [0.0, 1.0], [[0, 0]]),
                     r'speeds must be a finite \(1,\) array', id='speeds-shape'),
        pytest.param(lambda: home_steps(CH6, -1.0, 0.0, DT), 'distance_m must be finite and >= 0',
                     id='distance-negative'),
        pytest.param(lambda: home_steps(CH6, 1.0, 0.0, 0.0), r'dt_s must be > 0 \[s\]',
                     id='dt-zero'),
    ],
)  # fmt: skip
def test_bad_input_is_refused_naming_the_argument(call, match):
    with pytest.raises(ValueError, match=match):
        call()
