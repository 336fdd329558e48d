"""``coopsearch bench coverage``: our Lloyd run against a brute-force Lloyd, H against a direct
sum, the world against a quadrature, the JSON, and the peer path (skipped without .venv-peers)."""

import argparse
import json
import subprocess

import numpy as np
import pytest

from coopsearch_tools.bench import coverage as B

SIZE, FEATURES, SEED = 48, 3, 7
SMALL = [
    '--size', str(SIZE), '--features', str(FEATURES), '--robots', '1', '6',
    '--iterations', '4', '--repeats', '2', '--seed', str(SEED),
]  # fmt: skip


def _args(tmp_path, extra=()):
    parser = argparse.ArgumentParser()
    B.add_arguments(parser)
    return parser.parse_args([*SMALL, *extra, '--json', str(tmp_path / 'coverage.json')])


def _d2(points, size):
    """(n, size, size): squared distance of every cell centre (row = y, column = x) to each
    robot, cell by cell."""
    c = np.arange(size) + 0.5
    x, y = np.meshgrid(c, c)
    p = np.asarray(points, dtype=float)
    return (x[None] - p[:, 0, None, None]) ** 2 + (y[None] - p[:, 1, None, None]) ** 2


def _oracle_h(points, phi):
    """H (4-3) at 1 m cells: every cell weighted by its squared distance to the NEAREST robot
    (the Voronoi cells, whatever the tie rule)."""
    return 0.5 * float(np.sum(phi * _d2(points, phi.shape[0]).min(axis=0)))


def _oracle_step(points, phi):
    """One Lloyd step by brute force: each robot to the centroid of the cells nearest to it
    (ties to the lowest index, np.argmin's rule); a robot with no mass stays."""
    size = phi.shape[0]
    own = _d2(points, size).argmin(axis=0)
    c = np.arange(size) + 0.5
    x, y = np.meshgrid(c, c)
    out = np.array(points, dtype=float)
    for i in range(len(out)):
        w = phi * (own == i)
        m = w.sum()
        if m > 0:
            out[i] = [(w * x).sum() / m, (w * y).sum() / m]
    return out


def _world(truncation=2.0):
    return B.world(SIZE, FEATURES, truncation, np.random.default_rng(SEED))


def test_ours_only_is_the_brute_force_lloyd_and_h_never_rises(tmp_path, capsys):
    args = _args(tmp_path)
    assert B.main(args) == 0
    res = json.loads(args.json.read_text())
    assert res['configuration'] == {
        'size_cells': SIZE, 'cell_m': 1.0, 'features': FEATURES,
        'sigma_range_m': [40.0 * SIZE / 1024, 50.0 * SIZE / 1024], 'weight_range': [6.0, 10.0],
        'truncation_sigmas': 2.0, 'robots': [1, 6], 'iterations': 4, 'repeats': 2,
        'seed': SEED, 'peer': None, 'peer_threads': None,
    }  # fmt: skip
    _, phi = _world()
    assert res['world']['features'] == _world()[0]
    assert [c['n_robots'] for c in res['cases']] == [1, 6]
    empty_seen = 0
    for case in res['cases']:
        ours = case['ours']
        assert case['peer'] is None and 'comparison' not in case
        np.testing.assert_array_equal(case['starts'], B.starts_for(SIZE, case['n_robots'], SEED))
        p = np.asarray(case['starts'])
        assert ours['H_initial'] == pytest.approx(_oracle_h(p, phi), rel=1e-12)
        for k in range(4):
            p = _oracle_step(p, phi)
            np.testing.assert_allclose(ours['positions'][k], p, rtol=0, atol=1e-9)
            assert ours['H'][k] == pytest.approx(_oracle_h(p, phi), rel=1e-12)
        np.testing.assert_array_equal(ours['final_positions'], ours['positions'][-1])
        h = np.array([ours['H_initial'], *ours['H']])
        assert np.all(np.diff(h) <= 1e-12 * h[:-1]), h  # Lloyd never increases H
        assert h[-1] < h[0]
        assert ours['apis_agree'] is True and ours['repeats_identical'] is True
        assert ours['iterations_timed'] == 8
        assert 0 < ours['min_ms_per_iteration'] <= ours['ms_per_iteration']
        assert ours['partition_ms_per_iteration'] > 0
        empty_seen += sum(ours['zero_mass_robots'])
    # this world is mostly empty (2-sigma truncation): the stay-put rule was exercised
    assert empty_seen > 0
    out = capsys.readouterr().out
    assert '| 6 |' in out and '| - |' in out


def test_world_is_the_cell_integral_of_the_features():
    """Against a 40 x 40 midpoint quadrature of each cell, and the 2-sigma cut-off."""
    features, phi = _world(truncation=np.inf)
    assert phi.shape == (SIZE, SIZE) and not phi.flags.writeable
    sub = (np.arange(40) + 0.5) / 40
    fine = (np.arange(SIZE)[:, None] + sub[None, :]).ravel()  # 40 samples per cell side
    x, y = np.meshgrid(fine, fine)
    pdf = np.zeros_like(x)
    for (mx, my), s, w in zip(features['means'], features['sigmas'], features['weights']):
        pdf += w * np.exp(-((x - mx) ** 2 + (y - my) ** 2) / (2 * s * s)) / (2 * np.pi * s * s)
    cells = pdf.reshape(SIZE, 40, SIZE, 40).mean(axis=(1, 3))
    np.testing.assert_allclose(phi, cells / cells.max(), rtol=2e-4, atol=1e-7)
    # truncated: exactly zero where every feature's mean is beyond 2 sigma of the cell centre
    features2, cut = _world(truncation=2.0)
    assert features2['means'] == features['means']
    c = np.arange(SIZE) + 0.5
    cx, cy = np.meshgrid(c, c)
    near = np.zeros((SIZE, SIZE), dtype=bool)
    for (mx, my), s in zip(features['means'], features['sigmas']):
        near |= (cx - mx) ** 2 + (cy - my) ** 2 <= (2 * s) ** 2
    assert np.array_equal(cut > 0, near)
    assert cut.max() == 1.0


def test_missing_peer_venv_names_make_bench_peers(tmp_path, capsys):
    args = _args(tmp_path, ['--peer', 'coveragecontrol', '--peer-python', str(tmp_path / 'no')])
    assert B.main(args) == 2
    err = capsys.readouterr().err
    assert 'make bench-peers' in err and str(tmp_path / 'no') in err
    assert not args.json.exists()


@pytest.mark.parametrize(
    'argv',
    [
        pytest.param(['--iterations', '0'], id='iterations'),
        pytest.param(['--robots', '0'], id='robots'),
        pytest.param(['--truncation', '0'], id='truncation-zero'),
        pytest.param(['--truncation', 'nan'], id='truncation-nan'),
        pytest.param(['--peer', 'other'], id='peer'),
        pytest.param(['--seed', '-1'], id='seed'),
        pytest.param(['--sigma-range', '0', '3'], id='sigma-range'),
    ],
)
def test_bad_arguments_are_refused(argv):
    parser = argparse.ArgumentParser()
    B.add_arguments(parser)
    with pytest.raises(SystemExit):
        parser.parse_args(argv)


@pytest.mark.parametrize(
    'kwargs, match',
    [
        pytest.param({'size': 4}, 'size', id='size'),
        pytest.param({'n_features': 0}, 'features', id='features'),
        pytest.param({'truncation': 0.0}, 'truncation', id='truncation'),
        pytest.param({'sigma_range_m': (5.0, 4.0)}, 'sigma_range_m', id='sigma-order'),
        pytest.param({'sigma_range_m': (0.0, 4.0)}, 'sigma_range_m', id='sigma-zero'),
    ],
)
def test_bad_world_is_refused(kwargs, match):
    args = {'size': SIZE, 'n_features': FEATURES, 'truncation': 2.0, **kwargs}
    with pytest.raises(ValueError, match=match):
        B.world(rng=np.random.default_rng(0), **args)


def _need_peer():
    if not B.PEER_PYTHON.is_file():
        pytest.skip(f'{B.PEER_PYTHON} is absent: `make bench-peers` builds it')


def test_peer_runs_the_same_lloyd_on_the_same_world(tmp_path):
    """Wide features, no truncation, so no cell lighter than CoverageControl's 1e-10 (which it
    treats as empty): the two Lloyd runs must agree step by step."""
    _need_peer()
    extra = ['--peer', 'coveragecontrol', '--truncation', 'inf', '--sigma-range', '10', '14']
    args = _args(tmp_path, [*extra, '--robots', '6'])  # one peer process (torch loads in ~8 s)
    assert B.main(args) == 0
    res = json.loads(args.json.read_text())
    for case in res['cases']:
        peer, cmp_ = case['peer'], case['comparison']
        assert peer['algorithm'] == 'CentralizedCVT' and peer['seed'] == SEED
        assert peer['iterations'] == 4 and len(peer['objective']) == 4
        assert peer['knowledge_max_abs_diff'] == 0.0  # full knowledge of the density
        assert peer['native_density']['max_abs_diff'] < 1e-3  # the world it would make
        assert max(cmp_['max_position_diff_m']) < 1e-9
        np.testing.assert_allclose(cmp_['H_peer'], case['ours']['H'], rtol=1e-9)
        assert cmp_['same_H'] is True
        # its objective is 2 H (no 1/2) on its own partition
        assert cmp_['peer_objective_over_2H'] == pytest.approx(1.0, rel=1e-6)
        assert cmp_['ratio_ms'] == pytest.approx(
            case['ours']['ms_per_iteration'] / peer['ms_per_iteration']
        )
        times = np.ravel(peer['iteration_s'])
        assert peer['ms_per_iteration'] == pytest.approx(1e3 * np.median(times))
        assert peer['min_ms_per_iteration'] == pytest.approx(1e3 * times.min())
        np.testing.assert_allclose(
            times, np.add(peer['compute_s'], peer['step_s']).ravel(), rtol=1e-12
        )
        assert peer['iterations_timed'] == 8 and peer['repeats_identical'] is True


def test_peer_script_refuses_a_bad_spec():
    _need_peer()
    spec = {'world_cells': 16, 'resolution_m': 2.0, 'starts': [[1, 1]], 'iterations': 1}
    proc = subprocess.run(
        [str(B.PEER_PYTHON), str(B.PEER_SCRIPT)],
        input=json.dumps(spec),
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 2 and proc.stdout == ''
    assert 'resolution_m must be 1.0' in proc.stderr
