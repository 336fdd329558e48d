"""A service agent's core: snapshots to density, local cell and command (4-8, 4-10)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from coopsearch_agent.core.coverage import density
from coopsearch_agent.core.coverage.service import ServiceCore, ServiceParams, real_target_layers

SHAPE = (12, 15)
H = 10.0
PARAMS = ServiceParams(shape=SHAPE, resolution_m=H, sigma_m=25.0, k1=1.0, k2=5.0, normalised=True)


def _maps(seed, n=2):
    rng = np.random.default_rng(seed)
    m = rng.random((n,) + SHAPE) ** 4
    return m / m.sum(axis=(1, 2), keepdims=True)


def brute_cell(agent_id, ids, points, phi):
    """Nearest of the agents (ties to the lowest id) for every cell, by plain loops."""
    centres = density.grid_centres_m(SHAPE, H)
    order = np.argsort(ids)
    mine = []
    for c, q in enumerate(centres):
        best = None
        for k in order:
            d = (q[0] - points[k][0]) ** 2 + (q[1] - points[k][1]) ** 2
            if best is None or d < best[0]:
                best = (d, ids[k])
        if best[1] == agent_id:
            mine.append(c)
    mine = np.array(mine, dtype=int)
    w = phi[mine] * H * H
    mass = w.sum()
    own = points[list(ids).index(agent_id)]
    centroid = (centres[mine] * w[:, None]).sum(axis=0) / mass if mass > 0 else np.array(own)
    return mine, mass, centroid


def test_command_is_the_law_on_the_local_cell_of_the_agents_heard():
    core = ServiceCore(PARAMS, 3, _maps(0))
    p, v = np.array([40.0, 55.0]), np.array([0.3, -0.2])
    heard_ids, heard = [1, 7], np.array([[100.0, 20.0], [35.0, 110.0]])
    cmd = core.command(p, v, heard_ids, heard)
    phi = density.density(_maps(0), H, 25.0).ravel()
    cells, mass, centroid = brute_cell(3, [3, 1, 7], np.vstack([p, heard]), phi)
    assert cmd.n_cells == cells.size and cmd.neighbours == (1, 7) and cmd.map_step == -1
    assert_allclose(cmd.mass, mass, rtol=1e-12)
    assert_allclose(cmd.centroid, centroid, rtol=1e-12)
    assert_allclose(cmd.accel, (centroid - p) - 5.0 * v, rtol=1e-12, atol=1e-12)
    centres = density.grid_centres_m(SHAPE, H)[cells]
    cost = 0.5 * (((centres - p) ** 2).sum(axis=1) * phi[cells]).sum() * H * H
    assert_allclose(cmd.cost, cost, rtol=1e-12)


def test_mass_form_multiplies_by_the_mass():
    params = ServiceParams(**{**PARAMS.__dict__, 'normalised': False, 'k1': 2.0})
    core = ServiceCore(params, 1, _maps(1))
    p, v = np.array([70.0, 60.0]), np.zeros(2)
    cmd = core.command(p, v)
    assert_allclose(cmd.accel, 2.0 * cmd.mass * (cmd.centroid - p), rtol=1e-12)


def test_a_snapshot_is_used_once_and_only_if_newer():
    core = ServiceCore(PARAMS, 1, _maps(2))
    prior_phi = core.phi.copy()
    assert core.set_maps(4, _maps(3))
    new_phi = core.phi.copy()
    assert not np.array_equal(new_phi, prior_phi)
    assert not core.set_maps(4, _maps(5))  # same step: cached
    assert not core.set_maps(2, _maps(5))  # older: ignored
    assert_array_equal(core.phi, new_phi)
    assert core.command([1.0, 1.0], [0.0, 0.0]).map_step == 4


def test_alone_the_agent_covers_the_whole_terrain():
    core = ServiceCore(PARAMS, 5, _maps(4))
    cmd = core.command([0.0, 0.0], [0.0, 0.0])
    assert cmd.n_cells == SHAPE[0] * SHAPE[1] and cmd.neighbours == ()


def test_real_target_layers_drop_the_virtual_target_and_round_to_float32():
    layers = np.random.default_rng(0).random((3,) + SHAPE)
    got = real_target_layers(layers, ['target_1', 'target_2', 'virtual'])
    assert got.shape == (2,) + SHAPE
    assert_array_equal(got, layers[:2].astype(np.float32).astype(np.float64))
    with pytest.raises(ValueError, match='target_<k>'):
        real_target_layers(layers[:1], ['virtual'])


@pytest.mark.parametrize(
    'call, match',
    [
        pytest.param(lambda c: c.command([np.nan, 0.0], [0.0, 0.0]), 'position', id='nan-pos'),
        pytest.param(lambda c: c.command([0.0, 0.0], [0.0]), 'velocity', id='short-vel'),
        pytest.param(
            lambda c: c.command([0.0, 0.0], [0.0, 0.0], [2], np.zeros((2, 2))),
            'same length',
            id='lengths',
        ),
        pytest.param(
            lambda c: c.command([0.0, 0.0], [0.0, 0.0], [1], [[3.0, 3.0]]),
            'other than 1',
            id='self-heard',
        ),
        pytest.param(
            lambda c: c.command([0.0, 0.0], [0.0, 0.0], [2, 2], np.ones((2, 2))),
            'distinct',
            id='duplicate',
        ),
        pytest.param(lambda c: c.set_maps(1, np.ones((2, 3, 3))), 'shape', id='map-shape'),
        pytest.param(
            lambda c: c.set_maps(1, np.full((1,) + SHAPE, 2.0)), r'\[0, 1\]', id='map-range'
        ),
    ],
)
def test_bad_input_is_refused_and_changes_nothing(call, match):
    core = ServiceCore(PARAMS, 1, _maps(6))
    before = (core.phi.copy(), core.map_step)
    with pytest.raises(ValueError, match=match):
        call(core)
    assert_array_equal(core.phi, before[0])
    assert core.map_step == before[1]
