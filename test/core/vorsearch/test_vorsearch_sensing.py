"""The chapter 6 sensor and density update (6-1)-(6-14): the mu identity, (6-5) == (6-6)
exactly, the reduction H (6-8)/(6-9), the gradient (6-14) against finite differences of H (and
Hbarbar's, which differs: E36), and the corrected Lyapunov function (E37) against the printed
one."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from coopsearch_agent.core.coverage.voronoi import GridSpec
from coopsearch_agent.core.vorsearch import control as C
from coopsearch_agent.core.vorsearch import geometry as G
from coopsearch_agent.core.vorsearch import sensing as S
from coopsearch_sim.core import plant

HYP = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# ----------------------------------------------------------------------------- fields


@HYP
@given(
    st.floats(0.5, 1.0),
    st.floats(0.05, 5.0),
    st.lists(st.floats(0.0, 3.0), min_size=1, max_size=50),
)
def test_mu_is_two_gamma_minus_one(gamma0, r_gamma, ratios):
    # (6-4): mu = P(T) - P(not T) = 2 gamma - 1 = mu0 (r_gamma^2 - r^2), 0 beyond r_gamma
    d2 = (np.asarray(ratios) * r_gamma) ** 2
    gamma = S.gamma_field(d2, gamma0, r_gamma)
    mu = S.mu_field(d2, gamma0, r_gamma)
    assert_allclose(mu, 2.0 * gamma - 1.0, rtol=0, atol=1e-15)
    outside = d2 > r_gamma * r_gamma
    assert np.all(mu[outside] == 0.0) and np.all(gamma[outside] == 0.5)
    assert np.all(mu >= 0.0) and np.all(mu <= 2.0 * gamma0 - 1.0 + 1e-15)


def test_mu0_and_the_thesis_values():
    assert S.mu0(0.9, 1.0) == pytest.approx(0.8, abs=1e-15)  # [1/m^2], L2313
    assert S.mu_field(0.0, 0.9, 1.0) == pytest.approx(0.8, abs=1e-15)  # mu(p, p) = 2 gamma0 - 1
    assert S.gamma_field(0.0, 0.9, 1.0) == pytest.approx(0.9, abs=1e-15)
    assert S.mu_field(1.0, 0.9, 1.0) == 0.0  # at the edge


@HYP
@given(st.floats(0.5, 1.0), st.floats(0.1, 3.0), st.floats(0.0, 1.0), st.floats(0.0, 4.0))
def test_a_symmetric_sensor_is_right_with_probability_gamma(gamma0, r, p_exists, ratio):
    # (6-3) with gamma = 1 - epsilon and r_eps = r_gamma: P(T) = gamma whatever P(E)
    d2 = (ratio * r) ** 2
    g = S.gamma_field(d2, gamma0, r)
    e = S.epsilon_field(d2, 1.0 - gamma0, r)
    assert_allclose(e, 1.0 - g, atol=1e-15)
    assert_allclose(S.correct_reading(p_exists, g, e), g, atol=1e-15)


def test_the_error_field_and_its_cell_sum():
    # O6-2: scenario 1 starts at phi = 1 per cell, phi* = 0.1: E0 = 10000 * 0.9 = 9000
    phi = np.ones((100, 100))
    assert S.total_error(phi, 0.1) == pytest.approx(9000.0, rel=1e-12)
    assert S.error_field([0.05, 0.1, 0.3], 0.1).tolist() == [0.0, 0.0, pytest.approx(0.2)]


# ----------------------------------------------------------------------------- the update


@st.composite
def scans(draw):
    rows, cols = draw(st.integers(1, 30)), draw(st.integers(1, 30))
    h = draw(st.sampled_from([0.1, 0.25]))
    n = draw(st.integers(1, 6))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    pts = rng.uniform(-0.5, [cols * h + 0.5, rows * h + 0.5], size=(n, 2))
    if draw(st.booleans()):
        pts = np.round(pts / (0.5 * h)) * (0.5 * h)  # exact ties between agents
    phi = rng.random((rows, cols)) * 3.0
    return GridSpec(rows, cols, h), pts, phi, draw(st.floats(0.5, 1.0)), 3 * h


def full_grid_d2(grid, pts):
    """(rows * cols, n) squared distances from the cell centres, in the package's arithmetic."""
    c = grid.centres()
    dx = c[:, 0, None] - pts[None, :, 0]
    dy = c[:, 1, None] - pts[None, :, 1]
    return dx * dx + dy * dy


@HYP
@given(scans())
def test_the_best_measurement_form_equals_the_owner_form_exactly(scan):
    # (6-5): phi min_i (1 - mu_i) over ALL agents, on the whole grid (no windows), against
    # (6-6): phi (1 - mu_owner) with the owner of geometry.owners -- bit for bit
    grid, pts, phi, gamma0, rg = scan
    d2 = full_grid_d2(grid, pts)
    mu = S.mu_field(d2, gamma0, rg)
    best = phi.ravel() * np.min(1.0 - mu, axis=1)
    owner = G.owners(pts, grid)
    by_owner = phi.ravel() * (1.0 - mu[np.arange(len(owner)), owner])
    got = S.sense(phi, grid, pts, gamma0, rg)
    assert_array_equal(best, by_owner)
    assert_array_equal(got.ravel(), best)
    # agents' order does not matter; nothing outside every disc changes; phi never rises
    assert_array_equal(S.sense(phi, grid, pts[::-1], gamma0, rg), got)
    seen = (d2 <= rg * rg).any(axis=1)
    assert_array_equal(got.ravel()[~seen], phi.ravel()[~seen])
    assert np.all(got <= phi) and np.all(got >= 0.0)


def test_sense_returns_a_new_read_only_array():
    grid = GridSpec(5, 5, 0.1)
    phi = np.ones((5, 5))
    out = S.sense(phi, grid, [[0.25, 0.25]], 0.9, 0.2)
    assert not out.flags.writeable and np.all(phi == 1.0) and out[2, 2] < 1.0


@HYP
@given(scans())
def test_the_reduction_is_the_one_scan_decrease(scan):
    # (6-8) = (6-9): sum_i H_i = sum_cells (phi_n - phi_{n+1}) A_c, and H = Hbar - Hbarbar
    grid, pts, phi, gamma0, rg = scan
    red = S.reduction(pts, phi, grid, gamma0, rg)
    drop = float(np.sum(phi - S.sense(phi, grid, pts, gamma0, rg))) * grid.h_m**2
    assert_allclose(red.total.sum(), drop, rtol=1e-10, atol=1e-14)
    assert_allclose(red.total, red.bar - red.barbar, rtol=1e-12, atol=1e-14)
    assert np.all(red.total >= -1e-15)


# ----------------------------------------------------------------------------- gradient (6-14)


GAMMA0, R_GAMMA = 0.9, 1.0


def bump_case(n=200, side=4.0):
    """A 200 x 200 grid over side x side m, a smooth non-uniform phi, two agents whose
    Voronoi edge cuts agent 0's disc."""
    grid = GridSpec(n, n, side / n)
    c = grid.centres()
    r2 = (c[:, 0] - 0.6 * side) ** 2 + (c[:, 1] - 0.55 * side) ** 2
    phi = (1.0 + 0.5 * np.exp(-r2 / (2 * 0.8**2))).reshape(n, n)
    pts = np.array([[0.45 * side, 0.5 * side], [0.45 * side + 1.3, 0.5 * side + 0.4]])
    return grid, phi, pts


def wide_fd(fun, pts, delta):
    """Central differences of ``fun(pts)`` in agent 0's x and y with step ``delta`` [m]."""
    out = []
    for axis in (0, 1):
        e = np.zeros_like(pts)
        e[0, axis] = delta
        out.append((fun(pts + e) - fun(pts - e)) / (2 * delta))
    return np.array(out)


def test_the_gradient_of_H_is_2_mu0_M_C_minus_p_against_a_wide_stencil():
    # (6-14)*: dH/dp_0 = +2 mu0 M'_0 (C'_0 - p_0) with the m^2 mass.  The stencil (5 cells)
    # crosses many cells entering and leaving the disc, so it sees the gradient of the
    # piecewise function, not of one piece.
    grid, phi, pts = bump_case()
    m0 = S.mu0(GAMMA0, R_GAMMA)
    cell = G.limited_cell(0, pts, phi, grid, R_GAMMA, 0.0, 1.0)
    formula = 2.0 * m0 * cell.mass * (cell.centroid - pts[0])

    def total_h(p):
        return S.reduction(p, phi, grid, GAMMA0, R_GAMMA).total.sum()

    fd = wide_fd(total_h, pts, 0.1)
    assert np.linalg.norm(fd - formula) <= 0.03 * np.linalg.norm(formula)


def test_hbarbar_alone_does_not_have_the_printed_gradient():
    # E36: the text takes Hbar_i as independent of p_i, so dH_i/dp_i = -dHbarbar_i/dp_i; but
    # V'_i moves with p_i and Hbar_i's integrand does not vanish on the disc's edge.  The
    # finite difference of Hbarbar_0 is nowhere near -(6-14).
    grid, phi, pts = bump_case()
    m0 = S.mu0(GAMMA0, R_GAMMA)
    cell = G.limited_cell(0, pts, phi, grid, R_GAMMA, 0.0, 1.0)
    printed = -2.0 * m0 * cell.mass * (cell.centroid - pts[0])

    def hbarbar(p):
        return S.reduction(p, phi, grid, GAMMA0, R_GAMMA).barbar[0]

    fd = wide_fd(hbarbar, pts, 0.1)
    assert np.linalg.norm(fd - printed) > 1.0 * np.linalg.norm(printed)


# ----------------------------------------------------------------------------- Lyapunov (E37)


def test_the_corrected_lyapunov_function_never_rises_and_the_printed_one_does():
    # (6-18) with one k1, the m^2 mass, phi frozen (no scans), no saturation, dt = 0.002 s
    # under the exact zero-order hold: theta = -(k1/mu0) H + sum |v|^2 falls at every step
    # (E37), while the printed (6-19) (1/mu0) sum k1 Hbar_i + sum |v|^2 rises.
    grid, phi, _ = bump_case()
    c = grid.centres()
    r2 = (c[:, 0] - 2.4) ** 2 + (c[:, 1] - 2.2) ** 2
    phi = (1.0 + 2.0 * np.exp(-r2 / (2 * 0.8**2))).reshape(grid.rows, grid.cols)
    pts = np.array([[1.4, 1.8], [2.6, 2.3]])
    vel = np.zeros((2, 2))
    m0, k1, k2, dt = S.mu0(GAMMA0, R_GAMMA), 0.5, 2.5, 0.002
    theta, printed = [], []
    for _ in range(1500):
        red = S.reduction(pts, phi, grid, GAMMA0, R_GAMMA)
        theta.append(-(k1 / m0) * red.total.sum() + float((vel * vel).sum()))
        printed.append((k1 / m0) * red.bar.sum() + float((vel * vel).sum()))
        cells = G.limited_cells(pts, phi, grid, R_GAMMA, 0.0, 1.0)
        u = C.centroid_law(
            pts,
            vel,
            [x.mass for x in cells],
            np.stack([x.centroid for x in cells]),
            k1,
            k2,
        )
        assert np.all(np.hypot(*u.T) < 0.5)  # unsaturated throughout
        pts, vel = plant.double_integrator_step(pts, vel, u, dt)
    theta, printed = np.array(theta), np.array(printed)
    assert np.max(np.diff(theta)) <= 1e-9 * abs(theta[0])
    assert theta[-1] < theta[0] - 1e-3  # it does fall: the agents moved
    assert np.max(np.diff(printed)) > 1e-4


# ----------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    'call, match',
    [
        pytest.param(lambda: S.mu0(0.4, 1.0), r'gamma0 must be in \[0.5, 1\]', id='gamma0-low'),
        pytest.param(lambda: S.mu0(1.1, 1.0), r'gamma0 must be in \[0.5, 1\]', id='gamma0-high'),
        pytest.param(lambda: S.mu0(0.9, 0.0), 'r_gamma_m must be finite and > 0', id='r-gamma'),
        pytest.param(lambda: S.mu_field(-1.0, 0.9, 1.0), 'd2_m2 must be', id='d2-negative'),
        pytest.param(
            lambda: S.epsilon_field(0.0, 0.6, 1.0), r'epsilon0 must be in \[0, 0.5\]', id='eps0'
        ),
        pytest.param(
            lambda: S.correct_reading(1.5, 0.9, 0.1), r'p_exists must be in \[0, 1\]', id='pe'
        ),
        pytest.param(
            lambda: S.sense(np.ones((2, 2)), GridSpec(3, 3, 0.1), [[0, 0]], 0.9, 0.2),
            'phi must have shape',
            id='phi-shape',
        ),
        pytest.param(
            lambda: S.sense(np.ones((3, 3)), GridSpec(3, 3, 0.1), [[0, np.inf]], 0.9, 0.2),
            'points must be finite',
            id='points',
        ),
        pytest.param(lambda: S.error_field(1.0, -0.1), 'phi_star must be', id='phi-star'),
    ],
)
def test_bad_input_is_refused(call, match):
    with pytest.raises(ValueError, match=match):
        call()
