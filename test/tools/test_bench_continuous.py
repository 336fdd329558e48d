"""``coopsearch bench continuous`` on small grids: the per-cell reference against an independent
numpy oracle of the definitions, production against the reference (and the comparison shown
to fail on a different step), the JSON's rows, figures and goals, the registration."""

import argparse
import dataclasses
import json
import math

import numpy as np
import pytest

from coopsearch_tools.bench import continuous as B
from coopsearch_tools.verbs import bench as bench_verb

SMALL = ['--grids', '30', '100', '--teams', '3', '5', '--measure-s', '0', '--min-repeats', '3']


def _oracle(state):
    """(6-5) in its min-over-agents form and the limited cells' masses and centroids, from
    whole-grid distance matrices (numpy; no windows, no owners' tie rule needed off ties)."""
    prm = state['params']
    g = prm.grid
    x = (np.arange(g.cols) + 0.5) * g.h_m
    y = (np.arange(g.rows) + 0.5) * g.h_m
    qx, qy = np.meshgrid(x, y)
    p = state['positions']
    d2 = (qx[None] - p[:, 0, None, None]) ** 2 + (qy[None] - p[:, 1, None, None]) ** 2
    rg2 = prm.r_gamma_m**2
    mu = np.where(d2 <= rg2, 2 * (prm.gamma0 - 0.5) / rg2 * (rg2 - d2), 0.0)
    phi = state['phi'] * np.min(1.0 - mu, axis=0)
    owner = np.argmin(d2, axis=0)
    area = g.h_m**2
    mass, cent = [], []
    for i in range(len(p)):
        inner = (owner == i) & (d2[i] <= rg2)
        w = phi[inner] * area
        mass.append(prm.mass_scale * w.sum())
        cent.append([np.dot(w, qx[inner]) / w.sum(), np.dot(w, qy[inner]) / w.sum()])
    return phi, np.array(mass), np.array(cent)


@pytest.mark.parametrize('kind', B.STATES)
@pytest.mark.parametrize('side, n', [(30, 3), (60, 5), (40, 4)])
def test_the_reference_is_the_definition(kind, side, n):
    state = B.make_state(kind, side, n, seed=side)
    ref = B.reference_step(state)
    phi, mass, cent = _oracle(state)
    np.testing.assert_allclose(ref['phi'], phi, rtol=1e-13, atol=0)
    np.testing.assert_allclose(ref['mass'], mass, rtol=1e-12)
    np.testing.assert_allclose(ref['centroid'], cent, rtol=1e-12)
    for u in ref['command']:
        assert math.hypot(*u) <= state['params'].rule.u_max * (1 + 1e-15)
    if kind == 'perturb':  # every disc clean and every agent at rest: all switch to (6-35)
        assert ref['mode'] == [1] * n and all(q is not None for q in ref['q_star'])
        # q* is a cell of a dirty patch by a wall (the only cells with phi > phi*)
        q = np.array(ref['q_star'])
        near = [min(math.dist(qq, c) for c in B.PATCHES_M) for qq in q]
        assert max(near) < 0.5
    else:
        assert ref['mode'] == [0] * n and ref['error_total'] == [None] * n


@pytest.mark.parametrize('kind', B.STATES)
def test_production_agrees_with_the_reference(kind):
    state = B.make_state(kind, 50, 5, seed=1)
    prod = B.production_step(state, outer=True)
    cmp_ = B.compare(prod, B.reference_step(state))
    assert cmp_['agree'], cmp_
    assert cmp_['needs_outer'] == (5 if kind == 'perturb' else 0)
    # and each agent's own step (its own scan) gives the same commands bit for bit
    own = B.agents_step(B.agent_cores(state), state)
    for a, c in zip(own, prod['commands']):
        np.testing.assert_array_equal(a.command, c.u)


@pytest.mark.parametrize('kind', B.STATES)
def test_the_comparison_fails_on_another_step(kind):
    """A step with another mass scale (nominal: the commands change) or another threshold
    (perturb: e_i and the target change) is caught."""
    state = B.make_state(kind, 40, 3, seed=2)
    prm = state['params']
    change = {'mass_scale': 3.0} if kind == 'nominal' else {'phi_star': 0.02}
    other = dict(state, params=dataclasses.replace(prm, **change))
    cmp_ = B.compare(B.production_step(other, outer=True), B.reference_step(state))
    assert not cmp_['agree']
    # and a scan from another place
    moved = dict(state, positions=state['positions'] + [0.05, 0.0])
    assert not B.compare(B.production_step(moved, outer=True), B.reference_step(state))['agree']


def _run(tmp_path, extra=()):
    parser = argparse.ArgumentParser()
    B.add_arguments(parser)
    args = parser.parse_args([*SMALL, *extra, '--json', str(tmp_path / 'continuous.json')])
    return args, B.main(args)


def test_bench_continuous_json_has_its_rows(tmp_path, capsys):
    args, status = _run(tmp_path)
    assert status == 0
    res = json.loads(args.json.read_text())
    assert res['benchmark'] == 'continuous'
    rows = res['rows']
    assert [(r['cells_a_side'], r['n_agents'], r['state']) for r in rows] == [
        (s, n, k) for s in (30, 100) for n in (3, 5) for k in B.STATES
    ]
    for r in rows:
        assert r['n_cells'] == r['cells_a_side'] ** 2
        assert r['cell_m'] == pytest.approx(10.0 / r['cells_a_side'])
        for key in ('team_step', 'agents_step', 'world_sense'):
            f = r[key]
            assert f['repeats'] >= 3 and 0 < f['median_ms'] <= f['p90_ms'], key
        assert set(r['breakdown_ms']) == {'sense', 'cells', 'outer', 'potential_switch'}
        assert r['comparison']['agree'] is True and r['same_as_agent_cores'] is True
        assert r['reference_ms'] > 0 and r['reference_cells'] > 0
        mode = 'PERTURB' if r['state'] == 'perturb' else 'NOMINAL'
        assert r['modes'] == [mode] * r['n_agents']
        goal = r['goal_ms']
        if (r['cells_a_side'], r['n_agents']) == (100, 5):
            assert goal == 1.0
            assert r['meets_goal'] == (r['team_step']['median_ms'] <= 1.0)
            assert r['over_goal'] == pytest.approx(r['team_step']['median_ms'])
        else:
            assert goal is None and r['meets_goal'] is None
    goals = res['goals']
    hits = [r['meets_goal'] for r in rows if r['goal_ms'] is not None]
    assert goals['team_step_100x100_5_agents_ms<=1'] == all(hits)
    assert goals['team_step_1000x1000_5_agents_ms<=20'] is None  # not measured
    table = capsys.readouterr().out
    assert table.count('\n| 100x100 | 5 |') == 2 and 'NO |' not in table


def test_bench_continuous_is_registered():
    assert bench_verb.BENCHES['continuous'] == 'coopsearch_tools.bench.continuous'
    parser = argparse.ArgumentParser()
    bench_verb.add_arguments(parser)
    args = parser.parse_args(['continuous', '--grids', '20', '--no-reference'])
    assert args.bench_main is B.main and args.grids == [20] and args.no_reference


def test_bench_continuous_refuses_a_team_the_lattice_cannot_hold(tmp_path, capsys):
    _, status = _run(tmp_path, ['--teams', '6', '--states', 'perturb'])
    assert status == 2
    assert 'at most 5 agents' in capsys.readouterr().err
