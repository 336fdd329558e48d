"""The collision potential (6-32)-(6-33): its shape (E40), its gradient against finite
differences, the finite clip at d <= 2 r_o (O6-9), and avoidance alone from safe starts."""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from coopsearch_agent.core.vorsearch import collision as K
from coopsearch_sim.core import plant

HYP = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
R_O, R_G = 0.5, 1.0  # the thesis's radii (L2311)


def test_the_potential_by_hand():
    # U = (d - 2 r_gamma) / (d - 2 r_o) on (1, 2): at d = 1.5, (1.5 - 2) / (1.5 - 1) = -1
    assert K.pair_potential(1.5, R_O, R_G) == -1.0
    assert K.pair_potential([2.0, 2.5, 10.0], R_O, R_G).tolist() == [0.0, 0.0, 0.0]
    # slope 2 (r_gamma - r_o) / (d - 2 r_o)^2 = 1 / 0.25 = 4 at 1.5; 0 from 2 r_gamma on
    assert K.pair_slope(1.5, R_O, R_G) == 4.0
    assert K.pair_slope([2.0, 3.0], R_O, R_G).tolist() == [0.0, 0.0]


def test_u_rises_from_minus_infinity_to_zero_across_the_band():
    # E40: increasing (not decreasing) in d on (2 r_o, 2 r_gamma)
    d = np.linspace(1.0 + 1e-9, 2.0, 2001)
    u = K.pair_potential(d, R_O, R_G)
    assert np.all(np.diff(u) > 0.0) and u[0] < -1e8 and u[-1] == 0.0
    assert np.all(K.pair_slope(d[:-1], R_O, R_G) > 0.0)


def test_inside_the_safety_disc_the_pair_is_pushed_at_the_clip():
    # O6-9: d <= 2 r_o is evaluated at d_clip = 2 r_o + 0.01 (r_gamma - r_o) = 1.005 m
    clip = 1.005
    assert K.clip_distance(R_O, R_G) == pytest.approx(clip, abs=1e-15)
    for d in (0.0, 0.3, 1.0):
        assert K.pair_potential(d, R_O, R_G) == pytest.approx((clip - 2.0) / (clip - 1.0))
        assert K.pair_slope(d, R_O, R_G) == pytest.approx(1.0 / (clip - 1.0) ** 2)
    # as printed, min(0, .) would be 0 there and the barrier would vanish
    assert min(0.0, (0.3 - 2.0) / (0.3 - 1.0)) == 0.0


@st.composite
def teams(draw):
    n = draw(st.integers(2, 6))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    return rng.uniform(0.0, draw(st.sampled_from([2.5, 4.0, 6.0])), size=(n, 2))


def pairs(pts):
    i, j = np.triu_indices(len(pts), 1)
    return np.hypot(*(pts[i] - pts[j]).T)


@HYP
@given(teams())
def test_the_gradient_is_the_derivative_of_half_the_team_potential(pts):
    # G_k = sum_j dU_kj/dp_k = d/dp_k sum_{pairs} U = d/dp_k (team_potential / 2)
    d = pairs(pts)
    assume(np.all(d > 2 * R_O + 0.02) and np.all(np.abs(d - 2 * R_G) > 1e-4))
    grad = K.repulsion_gradients(pts, R_O, R_G)
    eps = 1e-7
    for k in range(len(pts)):
        for axis in (0, 1):
            e = np.zeros_like(pts)
            e[k, axis] = eps
            fd = (K.team_potential(pts + e, R_O, R_G) - K.team_potential(pts - e, R_O, R_G)) / (
                4 * eps
            )
            assert_allclose(grad[k, axis], fd, rtol=1e-5, atol=1e-6)


def test_repulsion_reports_collisions_distance_and_who_interacts():
    pts = np.array([[0.0, 0.0], [0.9, 0.0], [0.0, 1.5], [5.0, 5.0]])
    rep = K.repulsion(0, pts, R_O, R_G)
    assert rep.collisions == 1 and rep.min_distance == pytest.approx(0.9)
    assert rep.interacting.tolist() == [1, 2]
    # pushed away from 1 (along -x) at the clip and from 2 (along -y) with slope 4
    assert rep.gradient[0] == pytest.approx(-1.0 / 0.005**2)
    assert rep.gradient[1] == pytest.approx(-4.0)
    alone = K.repulsion(0, pts[:1], R_O, R_G)
    assert alone.gradient.tolist() == [0.0, 0.0] and alone.min_distance == float('inf')


def test_coincident_agents_are_pushed_apart_along_x():
    pts = np.array([[1.0, 1.0], [1.0, 1.0]])
    g = K.repulsion_gradients(pts, R_O, R_G)
    assert g[0, 0] < 0.0 < g[1, 0] and g[0, 1] == 0.0 == g[1, 1]
    assert_allclose(g[0], -g[1])


def test_avoidance_alone_keeps_pairs_apart_and_ends_outside_the_band():
    # (6-33) u = k5 G - k6 v from four agents 1.03-1.06 m apart (> 2 r_o = 1 m), free space,
    # unsaturated: the minimum distance stays above 2 r_o and every pair ends >= 2 r_gamma
    # (the only rest points in free space, spec 3.2)
    rng = np.random.default_rng(3)
    side = 1.045
    pts = np.array([[0, 0], [side, 0], [side, side], [0, side]]) + 5.0
    pts += rng.uniform(-0.007, 0.007, size=(4, 2))
    sides = np.hypot(*(pts - np.roll(pts, 1, axis=0)).T)
    assert np.all((sides > 1.03) & (sides < 1.06))
    vel = np.zeros_like(pts)
    k5, k6, dt = 0.5, 2.5, 0.002
    closest = np.inf
    for _ in range(5000):
        u = k5 * K.repulsion_gradients(pts, R_O, R_G) - k6 * vel
        pts, vel = plant.double_integrator_step(pts, vel, u, dt)
        closest = min(closest, pairs(pts).min())
    assert closest > 2 * R_O
    assert pairs(pts).min() >= 2 * R_G
    assert np.abs(vel).max() < 1e-6


@pytest.mark.parametrize(
    'call, match',
    [
        pytest.param(lambda: K.pair_potential(1.5, 0.0, 1.0), 'r_o_m must be', id='r-o'),
        pytest.param(lambda: K.pair_slope(1.5, 0.5, 0.5), 'r_gamma_m must be', id='r-gamma'),
        pytest.param(lambda: K.pair_potential(-1.0, 0.5, 1.0), 'd_m must be', id='d'),
        pytest.param(lambda: K.repulsion(2, [[0, 0], [1, 1]], 0.5, 1.0), 'agent', id='agent'),
        pytest.param(lambda: K.repulsion(0, [[0, np.nan]], 0.5, 1.0), 'finite', id='nan'),
    ],
)
def test_bad_input_is_refused(call, match):
    with pytest.raises(ValueError, match=match):
        call()
