"""Uncertainty maps (3-7, 3-8, 3-9, 5-1, 6-4..6-6) and the Figure 2-2 generator."""
import numpy as np
import pytest
from numpy.testing import assert_allclose

from coopsearch_agent.core import uncertainty as U


def test_dempster_halves_per_look():
    z = np.ones((2, 2))
    visits = np.array([[0, 1], [2, 4]])
    assert_allclose(U.dempster_update(z, visits, 0.5), [[1.0, 0.5], [0.25, 0.0625]])


def test_ageing_and_reduction_5_1():
    z = np.full((2, 2), 0.4)
    vis = np.array([[True, False], [False, True]])
    assert_allclose(U.age_and_reduce(z, vis, 0.5, 1.1), [[0.2, 0.44], [0.44, 0.2]])
    assert_allclose(U.age_and_reduce(z, np.zeros((2, 2), bool), 0.5, 1.0), z)


@pytest.mark.parametrize('call, match', [
    pytest.param(lambda: U.dempster_update(np.ones((2, 2)), np.ones((2, 2), int), 1.0), 'mu', id='mu-1'),
    pytest.param(lambda: U.dempster_update(np.ones((2, 2)), np.ones((2, 2)), 0.5), 'visits', id='visits-float'),
    pytest.param(lambda: U.dempster_update(-np.ones((2, 2)), np.ones((2, 2), int), 0.5), 'zeta', id='zeta-neg'),
    pytest.param(lambda: U.age_and_reduce(np.ones((2, 2)), np.ones((2, 2), bool), 0.5, 0.9), 'eta', id='eta'),
    pytest.param(lambda: U.age_and_reduce(np.ones((2, 2)), np.ones((2, 3), bool), 0.5, 1.0), 'visited',
                 id='visited-shape'),
    pytest.param(lambda: U.entropy([1.5]), r'\[0, 1\]', id='entropy-range'),
    pytest.param(lambda: U.reduction_rate(np.zeros((1, 2)), (0, 0), 0.4, 2.0), 'gamma0', id='gamma0'),
    pytest.param(lambda: U.reduction_rate(np.zeros((1, 3)), (0, 0), 0.9, 2.0), 'points_xy', id='points'),
    pytest.param(lambda: U.density_update(np.ones(1), np.zeros((1, 2)), np.zeros((0, 2)), 0.9, 2.0),
                 'agents_xy', id='no-agents'),
    pytest.param(lambda: U.density_update(np.full(1, 2.0), np.zeros((1, 2)), np.zeros((1, 2)), 0.9, 2.0),
                 'phi', id='phi-range'),
    pytest.param(lambda: U.grid_points((2, 2), 0.0), 'spacing', id='spacing'),
])
def test_uncertainty_rejects(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_entropy_3_9():
    h = U.entropy([0.0, 0.5, 1.0, 0.11])
    want = -(0.11 * np.log2(0.11) + 0.89 * np.log2(0.89))
    assert_allclose(h, [0.0, 1.0, 0.0, want], atol=1e-15)


def test_reduction_rate_is_2_gamma_minus_1():
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])
    mu = U.reduction_rate(pts, (0.0, 0.0), 0.9, 2.0)
    gamma = (0.9 - 0.5) / 4.0 * (4.0 - pts[:, 0] ** 2) + 0.5
    assert_allclose(mu, np.where(pts[:, 0] <= 2.0, 2 * gamma - 1, 0.0), atol=1e-15)
    assert mu[0] == pytest.approx(0.8)


def test_density_update_uses_the_nearest_agent_6_6():
    pts = U.grid_points((6, 8), 0.5)
    assert pts.shape == (12 * 16, 2)
    agents = np.array([[2.0, 2.0], [6.0, 3.0]])
    phi = np.full(len(pts), 0.7)
    got = U.density_update(phi, pts, agents, 0.95, 2.5)
    nearest = np.argmin(((pts[:, None, :] - agents[None]) ** 2).sum(axis=2), axis=1)
    want = np.array([phi[i] * (1 - U.reduction_rate(pts[i:i + 1], agents[nearest[i]], 0.95, 2.5)[0])
                     for i in range(len(pts))])
    assert_allclose(got, want, atol=1e-15)
    assert np.any(got < 0.7) and np.any(got == 0.7)


def test_grid_points_unit_spacing_are_cell_centres():
    pts = U.grid_points((2, 3))
    assert_allclose(pts, [[0.5, 0.5], [1.5, 0.5], [2.5, 0.5], [0.5, 1.5], [1.5, 1.5], [2.5, 1.5]])


def test_figure_2_2_writes_a_png(tmp_path):
    pytest.importorskip('matplotlib')
    from coopsearch_tools.figures import figure_2_2
    out = figure_2_2(tmp_path / 'fig.png')
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and out.stat().st_size > 10_000
