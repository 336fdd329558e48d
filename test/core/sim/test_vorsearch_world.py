"""The chapter 6 world and in-process runner: densities (O6-3), starts (O6-5), the exact
zero-order hold and the walls (O6-7), the scan metrics, the invariants of spec 3.3 over seeded
runs, and the latch regression (E41)."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from coopsearch_agent.core.coverage.voronoi import GridSpec
from coopsearch_agent.core.mission.schema import VorSearchConfig
from coopsearch_agent.core.vorsearch import sensing as S
from coopsearch_agent.core.vorsearch.agent import VorSearchParams, vorsearch_params
from coopsearch_agent.core.vorsearch.control import Mode
from coopsearch_sim.core import vorsearch_world as W

THESIS = vorsearch_params(VorSearchConfig(enabled=True))  # 10 x 10 m, 0.1 m cells (L2311)


# ----------------------------------------------------------------------------- set-up


def test_scenario_1_is_one_per_cell():
    phi = W.uniform_density(THESIS.grid, 10000.0)
    assert phi.shape == (100, 100) and np.all(phi == 1.0)
    assert S.total_error(phi, 0.1) == pytest.approx(9000.0)  # E0 of O6-2


def test_scenario_2_is_the_gaussians_scaled_to_the_total():
    grid = GridSpec(50, 60, 0.1)
    centres = np.array([[1.05, 2.05], [4.55, 3.55]])
    phi = W.gaussian_density(grid, centres, 1.5, 10000.0)
    assert phi.sum() == pytest.approx(10000.0, rel=1e-12)

    # the ratio of two cells is the kernels' sum's (the normalisation cancels)
    def kern(x, y):
        return sum(math.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * 1.5**2)) for cx, cy in centres)

    assert phi[20, 10] / phi[5, 40] == pytest.approx(kern(1.05, 2.05) / kern(4.05, 0.55))
    drawn = W.draw_centres(grid, 3, np.random.default_rng(5))
    assert drawn.shape == (3, 2) and np.all(drawn >= 0) and np.all(drawn <= [6.0, 5.0])
    assert_array_equal(drawn, W.draw_centres(grid, 3, np.random.default_rng(5)))


def test_random_starts_are_safe_inside_and_seeded():
    for seed in range(5):
        p = W.start_positions('random', 5, THESIS.grid, 0.5, np.random.default_rng(seed))
        assert np.all(W.pair_distances(p) > 1.0)
        assert np.all((p >= 0.0) & (p <= 10.0))
        again = W.start_positions('random', 5, THESIS.grid, 0.5, np.random.default_rng(seed))
        assert_array_equal(p, again)
    with pytest.raises(ValueError, match='cannot place 30 agents'):
        W.start_positions('random', 30, GridSpec(20, 20, 0.1), 0.5, np.random.default_rng(0))


def test_corner_starts():
    grid = THESIS.grid
    corner = W.start_positions('corner', 5, grid, 0.5)
    want = [[0.5, 0.5], [1.6, 0.5], [2.7, 0.5], [0.5, 1.6], [1.6, 1.6]]
    assert_allclose(corner, want, atol=1e-12)
    spaced = W.start_positions('corner_spaced', 5, grid, 0.5, spaced_spacing_m=2.2)
    want = [[0.5, 0.5], [2.7, 0.5], [0.5, 2.7], [4.9, 0.5], [0.5, 4.9]]
    assert_allclose(spaced, want, atol=1e-12)
    assert np.all(W.pair_distances(spaced) >= 2.0)  # outside the potential (O6-5 "better")
    with pytest.raises(ValueError, match='do not fit'):
        W.start_positions('corner', 100, grid, 0.5)  # 10 columns: 0.5 + 9 * 1.1 > 10


# ----------------------------------------------------------------------------- the world


def test_advance_is_the_exact_zero_order_hold():
    world = W.VorSearchWorld(THESIS, np.ones((100, 100)), [[5.0, 5.0]], [[0.2, -0.1]])
    assert world.advance([[0.5, 0.3]]) == 0
    # p + dt v + dt^2/2 u, v + dt u
    assert_allclose(world.positions, [[5.0 + 0.02 + 0.0025, 5.0 - 0.01 + 0.0015]], rtol=1e-15)
    assert_allclose(world.velocities, [[0.25, -0.07]], rtol=1e-15)


def test_the_walls_clamp_and_zero_the_outward_velocity():
    # O6-7: agent 1 would leave Q through the west wall, agent 2 through the north wall; agent
    # 3 sits on the south wall moving north (inward): not clamped, its velocity kept
    world = W.VorSearchWorld(
        THESIS,
        np.ones((100, 100)),
        [[0.05, 3.0], [4.0, 9.99], [5.0, 0.0]],
        [[-1.0, 0.2], [0.0, 0.5], [0.0, 0.3]],
    )
    assert world.advance(np.zeros((3, 2))) == 2
    assert_allclose(world.positions, [[0.0, 3.02], [4.0, 10.0], [5.0, 0.03]], rtol=1e-15)
    assert world.velocities.tolist() == [[0.0, 0.2], [0.0, 0.0], [0.0, 0.3]]


def test_a_scan_updates_the_reference_and_logs_distances_and_collisions():
    phi0 = np.ones((100, 100))
    pos = np.array([[2.0, 2.0], [2.9, 2.0], [7.0, 7.0]])
    world = W.VorSearchWorld(THESIS, phi0, pos)
    scan = world.sense()
    assert_array_equal(world.phi, S.sense(phi0, THESIS.grid, pos, 0.9, 1.0))
    assert scan.step == 0 and scan.t_s == 0.0
    assert scan.min_distance == pytest.approx(0.9) and scan.collisions == 1
    assert scan.error == pytest.approx(S.total_error(world.phi, 0.1))
    assert world.e0 == pytest.approx(9000.0) and scan.error < world.e0


def test_the_world_refuses_bad_input():
    with pytest.raises(ValueError, match='positions must lie in'):
        W.VorSearchWorld(THESIS, np.ones((100, 100)), [[10.5, 1.0]])
    world = W.VorSearchWorld(THESIS, np.ones((100, 100)), [[1.0, 1.0]])
    with pytest.raises(ValueError, match='commands must be finite'):
        world.advance([[np.nan, 0.0]])


# ----------------------------------------------------------------------------- runs


@pytest.mark.parametrize(
    'scenario, n, seed',
    [
        pytest.param('uniform', 3, 0, id='s1-n3'),
        pytest.param('uniform', 5, 1, id='s1-n5'),
        pytest.param('gaussians', 3, 2, id='s2-n3'),
        pytest.param('gaussians', 5, 3, id='s2-n5'),
    ],
)
def test_the_invariants_of_a_run(scenario, n, seed):
    # spec 3.3: E non-increasing (exact), phi >= 0, |u| <= 0.5 m/s^2; the record is
    # consistent (scan times, start poses, one command per scan but the last)
    run = W.simulate(THESIS, scenario, n, seed, cap_s=25.0)
    assert np.all(np.diff(run.error) <= 0.0)
    assert run.error[0] <= run.e0 and run.error[-1] < run.e0
    assert np.all(run.phi_min >= 0.0)
    assert np.all(run.u_norm <= 0.5 + 1e-12) and np.all(np.isfinite(run.v_norm))
    assert len(run.t_s) == 251 and run.u_norm.shape == (250, n)
    assert_allclose(run.t_s, np.arange(251) * 0.1, atol=1e-12)
    assert_array_equal(run.positions[0], run.start_positions)
    assert set(np.unique(run.modes)) <= {int(m) for m in Mode}
    assert run.starts == ('random' if scenario == 'uniform' else 'corner')
    assert (len(run.centres) == 3) == (scenario == 'gaussians')
    # the same seed is the same run
    again = W.simulate(THESIS, scenario, n, seed, cap_s=2.0)
    assert_array_equal(again.error, run.error[: len(again.error)])


#: E41 in a reduced setting: 2 agents in 6 x 6 m, capped at 150 s (each run about 1 s).
SMALL = vorsearch_params(VorSearchConfig(enabled=True, width_m=6.0, height_m=6.0))
NAIVE = vorsearch_params(VorSearchConfig(enabled=True, width_m=6.0, height_m=6.0, latch=False))


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_the_latch_finishes_where_the_printed_switch_chatters(seed):
    # E41: as printed, Cbar stops holding once the agent moves and the law flips back: E never
    # reaches 1 % of E0 within the cap; with the latch of spec 3.3 E reaches 0 and the run stops
    latched = W.simulate(SMALL, 'uniform', 2, seed, cap_s=150.0, total=3600.0)
    assert latched.reached_zero and latched.t_s[-1] < 150.0
    assert len(latched.u_norm) == len(latched.error) - 1  # no command after E = 0
    naive = W.simulate(NAIVE, 'uniform', 2, seed, cap_s=150.0, total=3600.0)
    assert_array_equal(naive.start_positions, latched.start_positions)
    assert np.isnan(naive.time_to(0.01)) and naive.t_s[-1] == pytest.approx(150.0)


def test_time_to_reads_the_error_curve():
    run = W.simulate(SMALL, 'uniform', 2, 0, cap_s=150.0, total=3600.0)
    t = run.time_to(0.5)
    k = int(round(t / 0.1))
    assert run.error[k] <= 0.5 * run.e0 < run.error[k - 1]
    assert run.time_to(0.0) == run.t_s[-1]


def test_simulate_config_takes_the_mission_section():
    cfg = VorSearchConfig(enabled=True, width_m=4.0, height_m=4.0, starts='corner', cap_s=1.0)
    run = W.simulate_config(cfg, n_agents=3, seed=4)
    assert run.starts == 'corner' and len(run.t_s) == 11
    assert_allclose(run.start_positions, [[0.5, 0.5], [1.6, 0.5], [0.5, 1.6]], atol=1e-12)


def test_simulate_refuses_unknown_scenarios():
    with pytest.raises(ValueError, match="scenario must be one of"):
        W.simulate(VorSearchParams(grid=GridSpec(10, 10, 0.1)), 'mixed')
