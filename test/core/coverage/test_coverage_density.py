"""Chapter 4 density: kernel (4-15b) as printed (E20), map density (4-8) (E19), exact density."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from coopsearch_agent.core.coverage import density as D

HYP = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SQRT_2PI = np.sqrt(2.0 * np.pi)


def direct_density(maps, h, sigma):
    """Oracle: the cell-centre rule as a plain double sum over (target cell, evaluation cell)."""
    _, rows, cols = maps.shape
    total = maps.sum(axis=0)
    out = np.zeros((rows, cols))
    for r in range(rows):
        for c in range(cols):
            acc = 0.0
            for r2 in range(rows):
                for c2 in range(cols):
                    d2 = ((r - r2) * h) ** 2 + ((c - c2) * h) ** 2
                    acc += total[r2, c2] * np.exp(-d2 / (2 * sigma**2)) / (sigma * SQRT_2PI)
            out[r, c] = acc
    return out


# ----------------------------------------------------------------------------- kernel


@pytest.mark.parametrize(
    'dist,factor',
    [
        pytest.param(0.0, 1.0, id='peak'),
        pytest.param(70.0, np.exp(-0.5), id='one-sigma'),
        pytest.param(140.0, np.exp(-2.0), id='two-sigma'),
    ],
)
def test_kernel_is_the_printed_gaussian(dist, factor):
    assert D.gauss_kernel_1d_norm(dist, 70.0) == pytest.approx(
        factor / (70.0 * SQRT_2PI), rel=1e-15
    )


def test_kernel_has_the_1d_normalisation_in_2d():
    """E20: one bump integrates over the plane to sigma sqrt(2 pi) (175.5 m at 70 m), not 1."""
    sigma, h = 70.0, 2.0
    x = (np.arange(-600, 600) + 0.5) * h
    d = np.hypot(x[:, None], x[None, :])
    mass = D.gauss_kernel_1d_norm(d, sigma).sum() * h * h
    assert mass == pytest.approx(sigma * SQRT_2PI, rel=1e-12)
    assert mass == pytest.approx(175.46, abs=0.01)


# ----------------------------------------------------------------------------- grid convention


def test_grid_centres_are_row_major_x_east_y_north():
    centres = D.grid_centres_m((2, 3), 10.0)
    assert_array_equal(centres, [[5, 5], [15, 5], [25, 5], [5, 15], [15, 15], [25, 15]])


def test_density_lines_up_with_the_grid_centres():
    maps = np.zeros((1, 4, 5))
    maps[0, 3, 1] = 1.0  # row 3, column 1
    phi = D.density(maps, 2.0, 1.0).ravel()
    centres = D.grid_centres_m((4, 5), 2.0)
    assert int(np.argmax(phi)) == 3 * 5 + 1
    assert_array_equal(centres[np.argmax(phi)], [3.0, 7.0])


# ----------------------------------------------------------------------------- density (4-8)


@HYP
@given(
    st.integers(0, 2**32 - 1),
    st.integers(1, 7),
    st.integers(1, 7),
    st.integers(1, 3),
    st.sampled_from([1.0, 10.0, 0.03]),
    st.sampled_from([0.5, 1.0, 3.0]),
)
def test_convolution_equals_the_direct_double_sum(seed, rows, cols, n_maps, h, sigma_cells):
    rng = np.random.default_rng(seed)
    maps = rng.random((n_maps, rows, cols))
    maps[rng.random(maps.shape) < 0.3] = 0.0
    sigma = sigma_cells * h
    got = D.density(maps, h, sigma)
    want = direct_density(maps, h, sigma)
    assert got.shape == (rows, cols)
    assert_allclose(got, want, rtol=0, atol=1e-12 * want.max())


def test_total_mass_is_n_maps_times_sigma_sqrt_2pi_far_from_the_edges():
    """Three normalised maps (uniform 5 x 5 regions) well inside a 60 x 60 grid of 10 m cells;
    sigma = 20 m leaves >= 10 sigma to every edge, so sum phi A_c = 3 sigma sqrt(2 pi) (E20)."""
    h, sigma = 10.0, 20.0
    maps = np.zeros((3, 60, 60))
    for k, (r, c) in enumerate([(20, 20), (30, 32), (24, 35)]):
        maps[k, r : r + 5, c : c + 5] = 1.0 / 25.0
    phi = D.density(maps, h, sigma)
    assert phi.sum() * h * h == pytest.approx(3 * sigma * SQRT_2PI, rel=1e-10)


def test_delta_maps_give_the_exact_density_at_cell_centre_targets():
    h, sigma, shape = 10.0, 70.0, (30, 40)
    cells = [(3, 5), (17, 30), (29, 0)]
    maps = np.zeros((3, *shape))
    for k, (r, c) in enumerate(cells):
        maps[k, r, c] = 1.0
    centres = D.grid_centres_m(shape, h)
    targets = np.array([centres[r * shape[1] + c] for r, c in cells])
    phi = D.density(maps, h, sigma).ravel()
    exact = D.exact_density(centres, targets, sigma)
    assert_allclose(phi, exact, rtol=1e-12, atol=1e-12 * exact.max())


def test_density_is_non_negative_where_it_underflows():
    """Far from the only bump the true density is ~exp(-1800): FFT rounding must not leave
    negatives behind (the Voronoi cores reject them)."""
    maps = np.zeros((1, 1, 120))
    maps[0, 0, 0] = 1.0
    phi = D.density(maps, 1.0, 2.0)
    assert np.all(phi >= 0.0)
    assert phi[0, 0] == pytest.approx(1.0 / (2.0 * SQRT_2PI), rel=1e-14)


@pytest.mark.parametrize(
    'maps',
    [
        pytest.param(np.zeros((0, 3, 4)), id='no-maps'),
        pytest.param(np.zeros((2, 3, 4)), id='zero-maps'),
    ],
)
def test_no_probability_gives_zero_density(maps):
    assert_array_equal(D.density(maps, 1.0, 1.0), np.zeros((3, 4)))


def test_a_single_2d_map_is_one_map():
    rng = np.random.default_rng(3)
    m = rng.random((5, 6))
    assert_array_equal(D.density(m, 1.0, 2.0), D.density(m[None], 1.0, 2.0))


# ----------------------------------------------------------------------------- exact density


def test_exact_density_sums_the_kernel_over_the_targets():
    q = np.array([[0.0, 0.0], [3.0, 4.0]])
    t = np.array([[0.0, 0.0], [6.0, 8.0]])
    got = D.exact_density(q, t, 5.0)
    k = D.gauss_kernel_1d_norm
    assert_allclose(got, [k(0.0, 5.0) + k(10.0, 5.0), 2 * k(5.0, 5.0)], rtol=1e-15)
    assert_array_equal(D.exact_density(q, np.zeros((0, 2)), 5.0), [0.0, 0.0])


# ----------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    'kwargs,match',
    [
        pytest.param(dict(maps=np.zeros(5)), r'maps must be \(rows, cols\)', id='maps-1d'),
        pytest.param(
            dict(maps=np.zeros((1, 0, 3))), r'maps must be \(rows, cols\)', id='maps-empty'
        ),
        pytest.param(dict(maps=-np.ones((2, 2))), 'maps must be finite and >= 0', id='maps-neg'),
        pytest.param(dict(maps=np.full((2, 2), np.nan)), 'maps must be finite', id='maps-nan'),
        pytest.param(dict(h_m=0.0), r'h_m must be finite and > 0 \[m\]', id='h-zero'),
        pytest.param(dict(h_m=np.inf), r'h_m must be finite and > 0 \[m\]', id='h-inf'),
        pytest.param(dict(sigma_m=-1.0), r'sigma_m must be finite and > 0', id='sigma-neg'),
        pytest.param(dict(sigma_m=np.nan), r'sigma_m must be finite and > 0', id='sigma-nan'),
    ],
)
def test_density_rejects_bad_input(kwargs, match):
    args = dict(maps=np.ones((2, 2)), h_m=1.0, sigma_m=1.0)
    with pytest.raises(ValueError, match=match):
        D.density(**{**args, **kwargs})


@pytest.mark.parametrize(
    'call,match',
    [
        pytest.param(lambda: D.gauss_kernel_1d_norm(1.0, 0.0), 'sigma_m must be', id='kern-sigma'),
        pytest.param(
            lambda: D.gauss_kernel_1d_norm(np.nan, 1.0), 'dist_m must not be NaN', id='kern-nan'
        ),
        pytest.param(lambda: D.grid_centres_m((0, 3), 1.0), 'shape must be a pair', id='shape-0'),
        pytest.param(lambda: D.grid_centres_m(5, 1.0), 'shape must be a pair', id='shape-int'),
        pytest.param(lambda: D.grid_centres_m((2, 3), -1.0), 'h_m must be', id='centres-h'),
        pytest.param(
            lambda: D.exact_density([1.0, 2.0], [[0.0, 0.0]], 1.0),
            r'points must be an \(n, 2\)',
            id='exact-points',
        ),
        pytest.param(
            lambda: D.exact_density([[0.0, 0.0]], [[np.inf, 0.0]], 1.0),
            'targets must be finite',
            id='exact-targets',
        ),
        pytest.param(
            lambda: D.exact_density([[0.0, 0.0]], [[0.0, 0.0]], 0.0),
            'sigma_m must be',
            id='exact-sigma',
        ),
    ],
)
def test_helpers_reject_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()
