"""The simulator's plants: exact ZOH double integrator (4-9) and exact unicycle arcs."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal
from scipy.integrate import solve_ivp

from coopsearch_sim.core.plant import (
    SMALL_TURN_RAD,
    double_integrator_step,
    unicycle_step,
    wrap_angle,
)

HYP = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# ----------------------------------------------------------------------------- double integrator


def test_zoh_double_integrator_equals_the_analytic_solution_with_constant_u():
    rng = np.random.default_rng(0)
    p0, v0, u = rng.normal(size=(3, 4, 2))
    p, v = p0.copy(), v0.copy()
    for _ in range(50):
        p, v = double_integrator_step(p, v, u, 0.1)
    t = 5.0
    assert_allclose(p, p0 + v0 * t + 0.5 * u * t * t, rtol=1e-12, atol=1e-12)
    assert_allclose(v, v0 + u * t, rtol=1e-12, atol=1e-12)


def test_zoh_double_integrator_is_exact_for_a_piecewise_constant_u():
    """Against the ODE: u switches every 0.1 s, the ZOH must match at every sample."""
    u_seq = np.array([[1.0, -0.5], [0.0, 2.0], [-3.0, 0.1], [0.5, 0.5]])
    p, v = np.array([[1.0, 2.0]]), np.array([[0.3, -0.2]])
    state = np.array([1.0, 2.0, 0.3, -0.2])
    for u in u_seq:
        sol = solve_ivp(
            lambda t, s: [s[2], s[3], u[0], u[1]],
            (0.0, 0.1),
            state,
            method='DOP853',
            rtol=1e-13,
            atol=1e-14,
        )
        state = sol.y[:, -1]
        p, v = double_integrator_step(p, v, u[None], 0.1)
        assert_allclose(np.concatenate([p[0], v[0]]), state, rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- unicycle


def unicycle_rk(x, y, th, v, w, dt):
    sol = solve_ivp(
        lambda t, s: [v * np.cos(s[2]), v * np.sin(s[2]), w],
        (0.0, dt),
        [x, y, th],
        method='DOP853',
        rtol=1e-13,
        atol=1e-14,
    )
    return sol.y[:, -1]


@HYP
@given(st.integers(0, 2**32 - 1))
def test_unicycle_arc_equals_a_fine_rk_integration(seed):
    rng = np.random.default_rng(seed)
    n = 6
    x, y = rng.uniform(-10, 10, (2, n))
    th = rng.uniform(-4, 4, n)
    v = rng.uniform(-2, 2, n)
    w = rng.uniform(-5, 5, n) * (rng.random(n) < 0.8)  # some exactly straight
    dt = float(rng.choice([0.01, 0.1, 1.0]))
    got = np.stack(unicycle_step(x, y, th, v, w, dt), axis=1)
    for k in range(n):
        want = unicycle_rk(x[k], y[k], th[k], v[k], w[k], dt)
        assert_allclose(got[k, :2], want[:2], rtol=0, atol=1e-11)
        assert np.cos(got[k, 2] - want[2]) == pytest.approx(1.0, abs=1e-15)


def test_unicycle_full_circle_returns_to_the_start():
    x, y, th = unicycle_step(1.0, 2.0, 0.3, 2 * np.pi, 2 * np.pi, 1.0)  # radius 1, one lap
    assert_allclose([x, y], [1.0, 2.0], rtol=0, atol=1e-14)
    assert th == pytest.approx(0.3, abs=1e-14)


@pytest.mark.parametrize(
    'scale,branch_err',
    [
        pytest.param(1.0 - 1e-9, SMALL_TURN_RAD**2 / 24.0, id='just-below-rk2'),
        pytest.param(1.0 + 1e-9, 0.0, id='just-above-arc'),
    ],
)
def test_small_turn_fallback_is_continuous_at_the_threshold(scale, branch_err):
    """Below SMALL_TURN_RAD the midpoint (RK2) step, whose chord factor 1 differs from the
    arc's 1 - a^2/24 by a^2/24 (4.2e-14); above it the arc, exact to rounding."""
    v, dt, th = 3.0, 0.1, 0.7
    a = SMALL_TURN_RAD * scale
    x, y, th1 = unicycle_step(0.0, 0.0, th, v, a / dt, dt)
    chord = 1.0 - a * a / 24.0
    want = v * dt * chord * np.array([np.cos(th + a / 2), np.sin(th + a / 2)])
    err = np.hypot(x - want[0], y - want[1]) / (v * dt)
    assert err <= 1.01 * branch_err + 1e-15
    assert th1 == pytest.approx(th + a, abs=1e-15)


def test_small_turn_branches_meet():
    v, dt, th = 1.0, 1.0, -2.0
    below = np.array(unicycle_step(0.0, 0.0, th, v, SMALL_TURN_RAD * (1 - 1e-12), dt))
    above = np.array(unicycle_step(0.0, 0.0, th, v, SMALL_TURN_RAD * (1 + 1e-12), dt))
    assert_allclose(below, above, rtol=0, atol=1e-13)
    straight = unicycle_step(0.0, 0.0, th, v, 0.0, dt)
    assert_allclose(straight[:2], [np.cos(th), np.sin(th)], rtol=0, atol=1e-16)


def test_unicycle_broadcasts_over_agents():
    out = unicycle_step(np.zeros(3), 0.0, [0.0, np.pi / 2, np.pi], 1.0, 0.0, 2.0)
    assert_allclose(np.stack(out[:2], axis=1), [[2, 0], [0, 2], [-2, 0]], rtol=0, atol=1e-15)
    assert out[2].shape == (3,)


@pytest.mark.parametrize(
    'theta,want',
    [
        pytest.param(np.pi, np.pi, id='pi-stays'),
        pytest.param(-np.pi, np.pi, id='minus-pi-to-pi'),
        pytest.param(3 * np.pi, np.pi, id='three-pi'),
        pytest.param(2 * np.pi, 0.0, id='two-pi'),
        pytest.param(-0.5, -0.5, id='inside'),
        pytest.param(7.0, 7.0 - 2 * np.pi, id='above'),
    ],
)
def test_wrap_angle_to_minus_pi_exclusive_pi_inclusive(theta, want):
    assert wrap_angle(theta) == pytest.approx(want, abs=1e-15)


@HYP
@given(st.floats(-1e3, 1e3))
def test_wrapped_headings_are_in_range_and_equivalent(theta):
    got = float(wrap_angle(theta))
    assert -np.pi < got <= np.pi
    assert np.cos(got - theta) == pytest.approx(1.0, abs=1e-12)


# ----------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    'change,match',
    [
        pytest.param(dict(dt_s=0.0), r'dt_s must be finite and > 0 \[s\]', id='dt-zero'),
        pytest.param(dict(dt_s=np.nan), 'dt_s must be finite and > 0', id='dt-nan'),
        pytest.param(dict(p=np.zeros(2)), r'p must be an \(N, 2\)', id='p-1d'),
        pytest.param(dict(p=[[np.nan, 0.0]]), 'p must be finite', id='p-nan'),
        pytest.param(dict(v=np.zeros((2, 2))), 'v must have the shape of p', id='v-shape'),
        pytest.param(dict(u=[[np.inf, 0.0]]), 'u must be finite', id='u-inf'),
        pytest.param(dict(u=np.zeros((1, 3))), 'u must have the shape of p', id='u-shape'),
    ],
)
def test_double_integrator_rejects_bad_input(change, match):
    args = dict(p=[[0.0, 0.0]], v=[[1.0, 0.0]], u=[[0.0, 1.0]], dt_s=0.1)
    with pytest.raises(ValueError, match=match):
        double_integrator_step(**{**args, **change})


@pytest.mark.parametrize(
    'change,match',
    [
        pytest.param(dict(dt_s=-0.1), 'dt_s must be finite and > 0', id='dt-neg'),
        pytest.param(dict(theta=np.nan), 'theta must be finite', id='theta-nan'),
        pytest.param(dict(v=np.inf), 'v must be finite', id='v-inf'),
        pytest.param(dict(w=[np.nan]), 'w must be finite', id='w-nan'),
        pytest.param(dict(x=np.zeros(2), y=np.zeros(3)), 'must broadcast together', id='shapes'),
    ],
)
def test_unicycle_rejects_bad_input(change, match):
    args = dict(x=0.0, y=0.0, theta=0.0, v=1.0, w=0.5, dt_s=0.1)
    with pytest.raises(ValueError, match=match):
        unicycle_step(**{**args, **change})


def test_inputs_are_not_modified():
    p, v, u = np.ones((2, 2)), np.ones((2, 2)), np.ones((2, 2))
    double_integrator_step(p, v, u, 0.1)
    for arr in (p, v, u):
        assert_array_equal(arr, 1.0)
