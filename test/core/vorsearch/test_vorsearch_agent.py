"""One chapter 6 agent (VorSearchAgentCore): its map, the per-step order (sense before control),
the id order of ties, the switch to q*, and its parameters from a mission."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from coopsearch_agent.core.coverage.voronoi import GridSpec
from coopsearch_agent.core.mission.schema import VorSearchConfig, parse_mission
from coopsearch_agent.core.vorsearch import sensing as S
from coopsearch_agent.core.vorsearch.agent import (
    VorSearchAgentCore,
    VorSearchParams,
    vorsearch_params,
)
from coopsearch_agent.core.vorsearch.control import Mode
from coopsearch_sim.core import vorsearch_world as W

GRID = GridSpec(40, 40, 0.1)  # 4 x 4 m
PARAMS = VorSearchParams(grid=GRID)


def agent(agent_id=1, phi=None, seed=0, params=PARAMS):
    phi = np.ones((GRID.rows, GRID.cols)) if phi is None else phi
    return VorSearchAgentCore(agent_id, params, phi, np.random.default_rng(seed))


def test_every_agents_map_is_the_worlds_when_every_pose_is_known():
    # each agent scans its copy from the poses it knows; hearing everyone, the copies equal
    # the world's reference bit for bit (spec 5); one agent deaf to a teammate diverges
    phi0 = np.ones((GRID.rows, GRID.cols))
    pos = np.array([[0.6, 0.7], [2.9, 1.1], [1.8, 3.2]])
    world = W.VorSearchWorld(PARAMS, phi0, pos)
    team = [agent(i + 1, phi0) for i in range(3)]
    deaf = agent(1, phi0)
    for _ in range(60):
        world.sense()
        p, v = world.positions, world.velocities
        outs = [
            a.step(p[k], v[k], {j + 1: p[j] for j in range(3) if j != k})
            for k, a in enumerate(team)
        ]
        deaf.step(p[0], v[0], {2: p[1]})  # never hears agent 3
        world.advance(np.stack([o.command for o in outs]))
        for a in team:
            assert_array_equal(a.phi, world.phi)
    assert np.any(deaf.phi != world.phi) and np.all(deaf.phi >= world.phi)


def test_the_scan_comes_before_the_command():
    # O6-10: the cell of step n is built from phi after the scan from the poses of step n
    a = agent(1)
    p = np.array([2.05, 1.95])  # a cell centre: that cell drops to 1 - 0.8 = 0.2
    out = a.step(p, [0.0, 0.0], {})
    assert a.phi[19, 20] == pytest.approx(0.2, abs=1e-15)
    scanned = S.sense(np.ones((40, 40)), GRID, [p], 0.9, 1.0)
    want = PARAMS.mass_scale * scanned.ravel()[out.cell.inner].sum() * 0.01
    assert_allclose(out.mass, want, rtol=1e-12)


def test_ties_go_to_the_lower_id_whatever_the_order_heard():
    # two agents on one point: every shared cell is the lower id's; the higher id's disc is empty
    p = [2.0, 2.0]
    low = agent(3).step(p, [0.0, 0.0], {7: p})
    high = agent(7).step(p, [0.0, 0.0], {3: p})
    assert low.cell.inner.size > 0 and high.cell.inner.size == 0 and high.mass == 0.0
    assert high.collisions == 1 and high.min_distance == 0.0
    # the teammates' order in the mapping does not matter
    mates = {5: [1.0, 1.0], 2: [3.0, 3.2], 9: [0.5, 3.5]}
    a = agent(4).step([2.0, 1.5], [0.1, 0.0], mates)
    b = agent(4).step([2.0, 1.5], [0.1, 0.0], dict(reversed(list(mates.items()))))
    assert_array_equal(a.command, b.command)
    assert a.mass == b.mass


def test_a_clean_disc_sends_the_agent_to_the_most_uncertain_point():
    # phi = 0 but one cell at (3.45, 0.45): at rest, e' = 0 < e: PERTURB to that cell,
    # saturated to 0.5 m/s^2 along the way
    phi = np.zeros((40, 40))
    phi[4, 34] = 1.0
    a = agent(1, phi)
    out = a.step([1.0, 3.0], [0.0, 0.0], {})
    assert out.mode == Mode.PERTURB and a.mode == Mode.PERTURB
    assert_allclose(out.q_star, [3.45, 0.45])
    direction = np.array([3.45 - 1.0, 0.45 - 3.0])
    assert_allclose(out.command, 0.5 * direction / np.hypot(*direction), rtol=1e-12)
    assert out.saturated and out.error_inner == 0.0
    assert out.error_total == pytest.approx((1.0 - 0.1) * 0.01)


def test_the_nominal_law_pulls_to_the_centroid():
    # uniform phi, an agent near the west wall: its disc is cut by the wall, C' lies east
    out = agent(1).step([0.3, 2.0], [0.0, 0.0], {})
    assert out.mode == Mode.NOMINAL and out.centroid[0] > 0.3
    assert out.command[0] > 0.0 and abs(out.command[1]) < 1e-9


def test_params_from_a_mission():
    m = parse_mission({'vorsearch': {'enabled': True, 'r_gamma_prime_m': 0.8, 'k_u': 0.0}})
    prm = vorsearch_params(m)
    assert prm.grid == GridSpec(100, 100, 0.1)
    assert (prm.r_o_m, prm.r_gamma_m, prm.r_gamma_prime_m) == (0.5, 1.0, 0.8)
    assert prm.gains.k_u == 0.0 and prm.gains.k_u_prime == 0.5
    assert prm.rule.u_max == 0.5 and prm.rule.latch is True and prm.mass_scale == 10.0
    assert prm.mu0 == pytest.approx(0.8)
    default = vorsearch_params(VorSearchConfig(enabled=True))
    assert default.r_gamma_prime_m == 1.0  # 0 in the file means r_gamma


@pytest.mark.parametrize(
    'call, match',
    [
        pytest.param(
            lambda: agent().step([1.0, 1.0], [0, 0], {1: [2.0, 2.0]}),
            'must not include the agent itself',
            id='self',
        ),
        pytest.param(
            lambda: agent().step([1.0, np.nan], [0, 0], {}), 'position must be', id='position'
        ),
        pytest.param(
            lambda: agent().step([1.0, 1.0], [0, 0], {'a': [1, 1]}), 'ids must be', id='id'
        ),
        pytest.param(
            lambda: VorSearchAgentCore(1, PARAMS, np.ones(5), np.random.default_rng(0)),
            'phi0 must have shape',
            id='phi0',
        ),
        pytest.param(
            lambda: VorSearchAgentCore(1, PARAMS, np.ones((40, 40)), 0),
            'rng must be a numpy.random.Generator',
            id='rng',
        ),
        pytest.param(
            lambda: VorSearchParams(grid=GRID, r_gamma_prime_m=0.4),
            'r_gamma_prime_m must be in',
            id='r-gamma-prime',
        ),
    ],
)
def test_bad_input_is_refused(call, match):
    with pytest.raises(ValueError, match=match):
        call()
