"""The coverage law (4-10) and the Lyapunov function of Theorem 4-1 (corrected, E17)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from coopsearch_agent.core.coverage import control as K
from coopsearch_agent.core.coverage import density as D
from coopsearch_agent.core.coverage import voronoi as V
from coopsearch_sim.core.plant import double_integrator_step


def lyapunov(cost, velocities, k1, printed=False) -> float:
    """Theorem 4-1's function: corrected (4-11)* ``k1 H + 1/2 sum |p'|^2`` (E17), or as printed
    at L1576, ``k1 H + sum |p'|^2`` (which can rise: kept to document the misprint)."""
    kinetic = float(np.sum(np.asarray(velocities) ** 2))
    return k1 * float(cost) + (kinetic if printed else 0.5 * kinetic)


P = np.array([[0.0, 0.0], [10.0, 5.0]])
VEL = np.array([[1.0, -2.0], [0.0, 0.5]])
C = np.array([[3.0, 4.0], [10.0, 5.0]])
M = np.array([2.0, 7.0])


# ----------------------------------------------------------------------------- the law


def test_normalised_law_is_the_thesis_default():
    """k1' = k1 M = 1, k2 = 5 (L1618, ERRATA 12): u = (C - p) - 5 v, whatever the masses."""
    want = np.array([[3.0 - 5.0, 4.0 + 10.0], [0.0, -2.5]])
    assert_array_equal(K.coverage_accel(P, VEL, C), want)
    assert_array_equal(K.coverage_accel(P, VEL, C, masses=[1e6, 0.0]), want)


def test_mass_form_scales_the_pull_by_the_mass():
    got = K.coverage_accel(P, VEL, C, M, k1=0.5, k2=2.0, normalised=False)
    assert_array_equal(got, [[0.5 * 2 * 3 - 2.0, 0.5 * 2 * 4 + 4.0], [0.0, -1.0]])


@pytest.mark.parametrize(
    'normalised', [pytest.param(True, id='normalised'), pytest.param(False, id='mass-form')]
)
def test_an_agent_with_an_empty_cell_is_only_damped(normalised):
    centres = D.grid_centres_m((3, 3), 1.0)
    pts = np.array([[1.5, 1.5], [50.0, 50.0]])  # agent 1 owns nothing
    part = V.partition(pts, centres, np.ones(9), 1.0)
    vel = np.array([[0.0, 0.0], [0.3, -0.4]])
    u = K.coverage_accel(pts, vel, part.centroid, part.mass, normalised=normalised)
    assert_array_equal(u[1], -5.0 * vel[1])


# ----------------------------------------------------------------------------- Lyapunov (E17)


def _run(normalised, k1, dt, steps, seed=0):
    """Semi-implicit Euler (v += dt u; p += dt v) with a fixed density; theta per step."""
    rng = np.random.default_rng(seed)
    centres = D.grid_centres_m((25, 25), 4.0)
    maps = np.zeros((2, 25, 25))
    maps[0, 3:8, 15:20] = 1.0 / 25
    maps[1, 17:22, 4:9] = 1.0 / 25
    phi = D.density(maps, 4.0, 12.0).ravel()
    pts = rng.uniform(0.0, 100.0, size=(5, 2))
    vel = np.zeros_like(pts)
    out = {'corrected': [], 'printed': [], 'cost': []}
    for _ in range(steps):
        part = V.partition(pts, centres, phi, 16.0)
        out['corrected'].append(lyapunov(part.cost, vel, k1))
        out['printed'].append(lyapunov(part.cost, vel, k1, printed=True))
        out['cost'].append(part.cost)
        u = K.coverage_accel(
            pts, vel, part.centroid, part.mass, k1=k1, k2=5.0, normalised=normalised
        )
        vel = vel + dt * u
        pts = pts + dt * vel
    return {k: np.array(v) for k, v in out.items()}, part, pts


def _k1_unit_pull():
    """A common k1 that makes k1 M ~ 1 for the average agent, as the thesis's k1' = 1."""
    centres = D.grid_centres_m((25, 25), 4.0)
    maps = np.zeros((2, 25, 25))
    maps[0, 3:8, 15:20] = 1.0 / 25
    maps[1, 17:22, 4:9] = 1.0 / 25
    total = D.density(maps, 4.0, 12.0).sum() * 16.0
    return 5.0 / total, centres


@pytest.mark.parametrize(
    'dt', [pytest.param(0.01, id='dt0.01'), pytest.param(0.005, id='dt0.005')]
)
def test_corrected_lyapunov_never_rises_under_the_mass_form(dt):
    k1, _ = _k1_unit_pull()
    series, _, _ = _run(normalised=False, k1=k1, dt=dt, steps=int(round(8.0 / dt)))
    theta = series['corrected']
    assert np.all(np.diff(theta) <= 1e-12 * theta[0])
    assert theta[-1] < 0.5 * theta[0]  # and it does go down


def test_printed_lyapunov_rises_documenting_the_misprint():
    """(4-11) as printed, k1 H + sum |v|^2, grows while the agents accelerate downhill."""
    k1, _ = _k1_unit_pull()
    series, _, _ = _run(normalised=False, k1=k1, dt=0.01, steps=400)
    rises = np.diff(series['printed'])
    assert rises.max() > 1e-3 * np.abs(rises).max()
    assert rises.max() > 0.0


def test_lyapunov_helper_values():
    v = np.array([[3.0, 4.0], [0.0, 1.0]])
    assert lyapunov(10.0, v, 2.0) == 20.0 + 0.5 * 26.0
    assert lyapunov(10.0, v, 2.0, printed=True) == 20.0 + 26.0


def test_normalised_law_spreads_to_a_centroidal_configuration():
    """The thesis's law (k1' = 1, k2 = 5) with the exact ZOH plant at dt = 0.1 s: no Lyapunov
    guarantee, but on a fixed density H does not rise (beyond rounding) and the agents settle
    on their centroids (spec 1.2: 219 m -> 5 m by 40 s in the reference run)."""
    rng = np.random.default_rng(1)
    maps = np.zeros((3, 30, 30))
    for k, (r, c) in enumerate([(4, 4), (20, 10), (12, 24)]):
        maps[k, r : r + 6, c : c + 6] = 1.0 / 36
    centres = D.grid_centres_m((30, 30), 10.0)
    phi = D.density(maps, 10.0, 70.0).ravel()
    pts = np.column_stack([rng.uniform(0, 300, 6), np.zeros(6)])  # bases on the south edge
    vel = np.zeros_like(pts)
    gaps, costs = [], []
    for _ in range(2000):  # 200 s
        part = V.partition(pts, centres, phi, 100.0)
        gaps.append(np.abs(part.centroid - pts).max())
        costs.append(part.cost)
        u = K.coverage_accel(pts, vel, part.centroid)
        pts, vel = double_integrator_step(pts, vel, u, 0.1)
    assert np.diff(costs).max() <= 1e-12 * costs[0]
    assert gaps[400] < 0.05 * gaps[0]  # t = 40 s
    assert gaps[-1] < 1e-3  # [m] at t = 200 s
    assert costs[-1] < 0.1 * costs[0]


# ----------------------------------------------------------------------------- validation

GOOD = dict(points=P, velocities=VEL, centroids=C, masses=M, k1=1.0, k2=5.0, normalised=False)


@pytest.mark.parametrize(
    'change,match',
    [
        pytest.param(dict(points=[1.0, 2.0]), r'points must be an \(n, 2\)', id='points-1d'),
        pytest.param(
            dict(points=[[np.nan, 0.0], [0.0, 0.0]]), 'points must be finite', id='points-nan'
        ),
        pytest.param(
            dict(velocities=np.zeros((3, 2))), r'velocities must be an \(2, 2\)', id='vel-count'
        ),
        pytest.param(dict(centroids=[[0.0, np.inf]] * 2), 'centroids must be finite', id='c-inf'),
        pytest.param(dict(masses=None), 'masses are required', id='masses-missing'),
        pytest.param(
            dict(masses=[1.0, -1.0]), r'masses must be \(2,\), finite and >= 0', id='masses-neg'
        ),
        pytest.param(dict(masses=[1.0]), r'masses must be \(2,\)', id='masses-length'),
        pytest.param(dict(k1=0.0), 'k1 must be finite and > 0', id='k1-zero'),
        pytest.param(dict(k2=np.nan), 'k2 must be finite and > 0', id='k2-nan'),
    ],
)
def test_coverage_accel_rejects_bad_input(change, match):
    with pytest.raises(ValueError, match=match):
        K.coverage_accel(**{**GOOD, **change})


def test_velocities_of_zero_give_zero_damping():
    assert_allclose(K.coverage_accel(P, np.zeros((2, 2)), C), C - P, rtol=0, atol=0)
