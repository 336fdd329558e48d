"""The chapter 5 maps (core/hex/maps.py): probability map and E47, ageing (5-1), coverage
density (5-2) with its truncation bound, coverage function (5-3) and the DP's coverage term."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from coopsearch_agent.core.hex import maps as M
from coopsearch_agent.core.hex.grid import HexGrid

SQRT3_2 = math.sqrt(3.0) / 2.0


def _centres(grid):
    """Odd-r centres written out independently of HexGrid.centres."""
    out = []
    for c in range(grid.n_cells):
        col, row = c % grid.width, c // grid.width
        out.append((col + 0.5 * (row % 2), row * SQRT3_2))
    return np.array(out)


def _dense_phi(grid, p, sigma):
    """(5-2) by the definition: every pair of cells, no truncation."""
    xy = _centres(grid)
    d2 = ((xy[:, None, :] - xy[None, :, :]) ** 2).sum(axis=2)
    kern = np.exp(-d2 / (2 * sigma**2)) / (sigma * math.sqrt(2 * math.pi))
    return kern @ p


# ----------------------------------------------------------------------------- probability map


def _posterior_of_net(net, gamma):
    """p0 = 0.5, epsilon = 1 - gamma: the odds are (gamma / (1 - gamma))^net."""
    r = (gamma / (1 - gamma)) ** net
    return r / (1 + r)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.integers(0, 1), min_size=1, max_size=30),
    st.sampled_from([0.9, 0.8, 0.7, 0.95]),
)
def test_e47_the_posterior_depends_only_on_the_net_count_and_net_two_is_found(outcomes, gamma):
    grid = HexGrid(3, 2)
    pm = M.HexProbabilityMap(grid, gamma, 1 - gamma)
    net, first_two = 0, None
    for k, o in enumerate(outcomes):
        pm.update([4], [o])
        net += 1 if o else -1
        if first_two is None and gamma == 0.9 and net == 2:
            first_two = k
        p = pm.probabilities()[4]
        if pm.found_mask[4]:
            break
        assert_allclose(p, _posterior_of_net(net, gamma), rtol=1e-12)
    if gamma == 0.9:
        # net +1 is exactly 0.9 and never found; the first net +2 (0.9878) always is
        assert pm.found_mask[4] == (first_two is not None)
        if first_two is not None:
            assert k == first_two
            assert_allclose(pm.probabilities()[4], 81 / 82, rtol=1e-12)
            assert_array_equal(pm.found(), [4])


def test_e47_net_plus_one_through_many_orders_is_never_found():
    rng = np.random.default_rng(0)
    for _ in range(200):
        n = int(rng.integers(0, 10))
        seq = np.array([1] * n + [0] * n, dtype=np.int64)
        rng.shuffle(seq)
        seq = np.append(seq, 1)
        # keep only orders whose running net stays <= +1 (else net +2 was reached: found)
        if np.max(np.cumsum(np.where(seq == 1, 1, -1))) > 1:
            continue
        pm = M.HexProbabilityMap(HexGrid(2, 2), 0.9, 0.1)
        pm.update(np.zeros(seq.size, dtype=int), seq)  # one batch: the rounds path
        assert abs(pm.probabilities()[0] - 0.9) < 1e-15
        assert not pm.found_mask.any() and pm.found().size == 0


def test_the_map_follows_rule_2_1_for_any_rates():
    rng = np.random.default_rng(1)
    grid = HexGrid(4, 3)
    pm = M.HexProbabilityMap(grid, 0.8, 0.3, prior=0.2, threshold=0.999)
    want = np.full(grid.n_cells, 0.2)
    for _ in range(60):
        c, o = int(rng.integers(grid.n_cells)), int(rng.integers(2))
        pm.update([c], [o])
        g, e = (0.8, 0.3) if o else (0.2, 0.7)
        want[c] = g * want[c] / (g * want[c] + e * (1 - want[c]))
    assert_allclose(pm.probabilities(), want, rtol=1e-12)


def test_found_is_sticky_frozen_and_reported_once():
    grid = HexGrid(3, 3)
    pm = M.HexProbabilityMap(grid, 0.9, 0.1)
    pm.update([2, 2, 2, 5], [1, 1, 0, 1])  # cell 2 found after two readings; the third ignored
    assert_allclose(pm.probabilities()[2], 81 / 82, rtol=1e-12)
    assert_array_equal(pm.found(), [2])
    assert pm.found().size == 0  # reported once
    pm.update([2] * 5, [0] * 5)
    assert_allclose(pm.probabilities()[2], 81 / 82, rtol=1e-12)
    assert pm.found_mask[2] and pm.found().size == 0
    pm.update([5], [1])
    assert_array_equal(pm.found(), [5])
    assert not pm.probabilities().flags.writeable and not pm.found_mask.flags.writeable


@pytest.mark.parametrize(
    'cells, outcomes, match',
    [
        pytest.param([9], [1], 'cells', id='cell off grid'),
        pytest.param([-1], [1], 'cells', id='negative cell'),
        pytest.param([0.5], [1], 'cells', id='float cell'),
        pytest.param([0, 1], [1], 'outcomes', id='shape'),
        pytest.param([0], [2], 'outcomes', id='outcome 2'),
        pytest.param([0], [0.5], 'outcomes', id='float outcome'),
    ],
)
def test_update_rejects_bad_readings_and_leaves_the_map(cells, outcomes, match):
    pm = M.HexProbabilityMap(HexGrid(3, 3), 0.9, 0.1)
    pm.update([1], [1])
    before = pm.probabilities().copy()
    with pytest.raises(ValueError, match=match):
        pm.update(cells, outcomes)
    assert_array_equal(pm.probabilities(), before)


@pytest.mark.parametrize(
    'kw, match',
    [
        pytest.param(dict(gamma=1.0, epsilon=0.0), 'perfect', id='perfect sensor'),
        pytest.param(dict(gamma=0.4), 'gamma', id='gamma < 0.5'),
        pytest.param(dict(prior=1.0), 'prior', id='prior 1'),
        pytest.param(dict(threshold=1.0), 'threshold', id='threshold 1'),
        pytest.param(dict(grid=(3, 3)), 'grid', id='grid not a HexGrid'),
    ],
)
def test_the_map_rejects_bad_parameters(kw, match):
    args = dict(grid=HexGrid(3, 3), gamma=0.9, epsilon=0.1)
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        M.HexProbabilityMap(**args)


# ----------------------------------------------------------------------------- ageing (5-1)


@settings(max_examples=100, deadline=None)
@given(
    st.integers(0, 2**32 - 1), st.sampled_from([0.5, 0.3, 0.9]), st.sampled_from([1.0, 1.01, 1.2])
)
def test_ageing_closed_form_and_total_recurrence(seed, mu, eta):
    rng = np.random.default_rng(seed)
    n, steps = 40, 60
    zeta0 = rng.random(n) + 0.5
    z = zeta0.copy()
    visits = np.zeros(n)
    for t in range(1, steps + 1):
        cells = rng.integers(0, n, size=int(rng.integers(0, 5)))  # repeats: several agents
        new = M.age(z, cells, mu, eta)
        total = eta * z.sum() - (eta - mu) * z[np.unique(cells)].sum()
        assert_allclose(new.sum(), total, rtol=1e-12)
        visits[np.unique(cells)] += 1
        z = new
        assert_allclose(z, zeta0 * mu**visits * eta ** (t - visits), rtol=1e-12)


def test_a_cell_is_reduced_once_however_many_agents_stand_on_it():
    z = M.age(np.ones(4), [2, 2, 2], 0.5, 1.01)
    assert_array_equal(z, [1.01, 1.01, 0.5, 1.01])
    z0 = np.ones(4)
    M.age(z0, [1], 0.5, 1.01)
    assert_array_equal(z0, np.ones(4))  # a new array


@pytest.mark.parametrize(
    'args, match',
    [
        pytest.param((np.ones(3), [3], 0.5, 1.01), 'visited_cells', id='cell off grid'),
        pytest.param((np.ones(3), [0], 1.0, 1.01), 'mu', id='mu 1'),
        pytest.param((np.ones(3), [0], 0.5, 0.99), 'eta', id='eta < 1'),
        pytest.param((-np.ones(3), [0], 0.5, 1.01), 'zeta', id='negative zeta'),
        pytest.param((np.ones((3, 1)), [0], 0.5, 1.01), 'zeta', id='2-d zeta'),
    ],
)
def test_age_rejects_bad_input(args, match):
    with pytest.raises(ValueError, match=match):
        M.age(*args)


# ----------------------------------------------------------------------------- density (5-2)


def test_spec_numbers_of_the_density_on_a_30x30_grid():
    # spec 2.2: p = 0.5, sigma = 4, unit spacing: phi from 1.66 (corner) to 5.78, mean 4.54
    grid = HexGrid(30, 30)
    phi = M.CoverageDensity(grid, 4.0, np.full(grid.n_cells, 0.5)).phi
    assert round(phi.min(), 2) == 1.66 and round(phi.max(), 2) == 5.78
    assert round(phi.mean(), 2) == 4.54
    assert phi.argmin() in (0, grid.n_cells - 1)  # the two sharp corners of an odd-r grid
    assert not phi.flags.writeable


@pytest.mark.parametrize('truncate', [1.0, 2.0, 3.0, M.TRUNCATE_SIGMAS])
def test_the_truncated_density_is_within_its_bound_of_the_dense_sum(truncate):
    grid = HexGrid(24, 20)
    rng = np.random.default_rng(3)
    p = rng.random(grid.n_cells)
    cd = M.CoverageDensity(grid, 3.0, p, truncate=truncate)
    err = np.abs(cd.phi - _dense_phi(grid, p, 3.0)).max()
    assert err <= p.max() * cd.error_bound
    if truncate <= 2.0:
        assert err > 1e-3 * cd.error_bound  # the bound is not vacuous here


def test_the_truncation_bound_holds_on_a_big_lattice():
    # the exact tail beyond r of a 121 x 121 patch (every point a lattice point of the infinite
    # lattice, the centre cell as q; what lies beyond the patch is < 1e-36) must stay under the
    # infinite-lattice bound.  Its slack grows like exp(2 a r / sigma^2) (the bound shifts the
    # kernel by 2a = 1.15 cells): 5.2 at the default sigma = 4, 6 sigma.
    grid = HexGrid(121, 121)
    xy = _centres(grid)
    q = xy[grid.index(60, 60)]
    d = np.hypot(*(xy - q).T)
    for sigma, r, slack in (
        (2.0, 2.0, 3),
        (2.0, 8.0, 12),
        (2.0, 12.0, 30),
        (4.0, 8.0, 2),
        (4.0, 24.0, 6),
    ):
        kern = np.exp(-(d**2) / (2 * sigma**2)) / (sigma * math.sqrt(2 * math.pi))
        tail = kern[d > r].sum()
        bound = M.truncation_bound(sigma, r)
        assert tail <= bound < slack * tail


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([(7, 5), (12, 9), (20, 20)]))
def test_incremental_updates_equal_a_full_recompute(seed, size):
    grid = HexGrid(*size)
    rng = np.random.default_rng(seed)
    p = rng.random(grid.n_cells)
    cd = M.CoverageDensity(grid, 2.5, p, truncate=4.0)
    for _ in range(20):
        k = int(rng.integers(0, 6))
        p = p.copy()
        p[rng.integers(0, grid.n_cells, size=k)] = rng.random(k)
        cd.update(p)
    full = M.CoverageDensity(grid, 2.5, p, truncate=4.0).phi
    assert_allclose(cd.phi, full, rtol=1e-12, atol=1e-13)
    assert_allclose(cd.phi, _dense_phi(grid, p, 2.5), atol=p.max() * cd.error_bound)


def test_update_reports_the_changed_cells_and_falls_back_to_a_reset():
    grid = HexGrid(10, 10)
    cd = M.CoverageDensity(grid, 2.0, np.full(100, 0.5))
    p = np.full(100, 0.5)
    assert cd.update(p) == 0
    p[[3, 50]] = 0.9
    assert cd.update(p) == 2
    p = np.full(100, 0.1)  # everything changed: the reset path
    assert cd.update(p) == 100
    assert_allclose(cd.phi, _dense_phi(grid, p, 2.0), atol=0.1 * cd.error_bound)


@pytest.mark.parametrize(
    'kw, match',
    [
        pytest.param(dict(sigma=0.0), 'sigma', id='sigma 0'),
        pytest.param(dict(truncate=-1.0), 'truncate', id='negative truncate'),
        pytest.param(dict(p=np.full(16, 1.5)), 'p', id='p > 1'),
        pytest.param(dict(p=np.ones(15)), 'p', id='p shape'),
    ],
)
def test_density_rejects_bad_input(kw, match):
    args = dict(grid=HexGrid(4, 4), sigma=2.0)
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        M.CoverageDensity(**args)


# ----------------------------------------------------------------------------- coverage (5-3)


def test_coverage_cost_is_the_sum_of_distance_times_density_over_owned_cells():
    grid = HexGrid(8, 6)
    rng = np.random.default_rng(4)
    owner = rng.integers(-1, 3, grid.n_cells)
    agents = [0, 20, 47]
    phi = rng.random(grid.n_cells)
    xy = _centres(grid)
    want = [0.0, 0.0, 0.0]
    for q in range(grid.n_cells):
        i = owner[q]
        if i >= 0:
            want[i] += math.dist(xy[q], xy[agents[i]]) * phi[q]
    h, per = M.coverage_cost(grid, owner, agents, phi)
    assert_allclose(per, want, rtol=1e-12)
    assert h == pytest.approx(sum(want), rel=1e-12)
    assert not per.flags.writeable


@pytest.mark.parametrize(
    'kw, match',
    [
        pytest.param(dict(owner=np.full(12, 2)), 'owner', id='owner too big'),
        pytest.param(dict(owner=np.zeros(12)), 'owner', id='owner float'),
        pytest.param(dict(agent_cells=[12, 0]), 'agent_cells', id='agent off grid'),
        pytest.param(dict(phi=-np.ones(12)), 'phi', id='negative phi'),
    ],
)
def test_coverage_cost_rejects_bad_input(kw, match):
    args = dict(grid=HexGrid(4, 3), owner=np.zeros(12, int), agent_cells=[0, 5], phi=np.ones(12))
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        M.coverage_cost(**args)
