"""``coopsearch bench planner`` at small horizons: its fields, and the compiled kernel taking
the references' decisions (the benchmark's own check, which can fail)."""

import argparse
import dataclasses
import json

import numpy as np
import pytest

from coopsearch_agent.core.search import cooperation as coop
from coopsearch_agent.core.search import planner as plan
from coopsearch_tools.bench import planner as B

SMALL = [
    '--min-horizon', '2', '--max-horizon', '3', '--ref-max-horizon', '3', '--coop-horizon', '2',
    '--agents', '2', '--full-max-levels', '4', '--min-time', '0.001', '--min-repeats', '2',
    '--joint', '2x2', '1x3', '--joint-numpy-max-levels', '3', '--skip-first-call',
]  # fmt: skip


def _args(tmp_path, extra=()):
    parser = argparse.ArgumentParser()
    B.add_arguments(parser)
    return parser.parse_args([*SMALL, *extra, '--json', str(tmp_path / 'planner.json')])


def test_bench_planner_measures_and_checks_the_kernel(tmp_path, capsys):
    args = _args(tmp_path)
    assert B.main(args) == 0
    res = json.loads(args.json.read_text())
    assert [r['T'] for r in res['horizon']] == [2, 3]
    for r in res['horizon']:
        assert r['n_paths'] == 3 ** r['T']
        assert r['agrees_with_recursive'] is True and r['agrees_with_vectorised'] is True
        assert r['kernel_repeats'] >= 2 and r['recursive_repeats'] >= 3
        assert r['speedup'] == pytest.approx(r['recursive_ms'] / r['kernel_ms'])
        assert r['speedup_vs_vectorised'] == pytest.approx(r['vectorised_ms'] / r['kernel_ms'])
        assert r['limit_ms'] == pytest.approx(r['cells_read'] * res['read_ns_per_cell'] * 1e-6)
    # a T = 2 decision from the middle of the grid sweeps a few 2 x 2 footprints per edge
    assert 12 * 2 <= res['horizon'][0]['cells_read'] <= 12 * 8
    joint = {(r['n_agents'], r['T']): r for r in res['joint']}
    assert joint[(2, 2)]['n_paths'] == 81 and joint[(2, 2)]['numpy_ms'] is None  # 4 > 3 levels
    assert joint[(1, 3)]['agrees_with_numpy'] is True and joint[(1, 3)]['kernel_ms'] > 0
    rows = {(r['mode'], r['n_agents'], r['T']): r for r in res['coop']}
    assert set(rows) == {(mode, 2, 2) for mode in coop.MODES}
    # a discount of its own for the modes that have one; 'joint' ran (n T = 4 <= 4)
    for mode in coop.MODES:
        has_discount = mode in ('geometric', 'probabilistic', 'intent')
        assert (rows[(mode, 2, 2)]['discount_ms'] is not None) == has_discount, mode
        assert (
            rows[(mode, 2, 2)]['decision_ms'] is not None and 'skipped' not in rows[(mode, 2, 2)]
        )
    assert set(res['goals']) == {
        'T5_ms<=0.25',
        'T8_ms<=3',
        'speedup_T5>=100',
        'joint_3x4_ms<=1000',
        'central_3xT5<=4x_none',
        'geometric_ms<1',
    }
    assert res['goals']['T5_ms<=0.25'] is None  # T = 5 was not measured
    assert res['first_call'] is None and res['machine']['numba']
    assert '| 3 | 27 |' in capsys.readouterr().out


def test_the_first_call_is_measured_in_fresh_processes():
    """Compiling with an empty numba cache costs seconds; loading the filled cache does not."""
    first = B._first_call()
    assert first['compile_s'] > 1.0
    assert first['cached_s'] < first['compile_s'] / 2
    assert first['import_s'] > 0


def test_full_beyond_its_level_budget_is_skipped(tmp_path):
    args = _args(tmp_path, ['--full-max-levels', '3'])
    assert B.main(args) == 0
    full = [r for r in json.loads(args.json.read_text())['coop'] if r['mode'] == 'joint']
    assert full[0]['skipped'] == 'n_agents * T = 4 > 3' and full[0]['decision_ms'] is None
    assert [(r['T'], r['decision_ms'] is not None) for r in full[1:]] == [(1, True)]


@pytest.mark.parametrize('reference', ['plan_recursive', 'plan_vectorised'])
def test_a_disagreeing_reference_fails_the_benchmark(tmp_path, monkeypatch, capsys, reference):
    real = getattr(plan, reference)

    def another_path(*args, **kwargs):
        p = real(*args, **kwargs)
        return dataclasses.replace(p, path_index=(p.path_index + 1) % p.n_paths)

    monkeypatch.setattr(plan, reference, another_path)
    args = _args(tmp_path)
    assert B.main(args) == 1
    key = 'agrees_with_' + reference.removeprefix('plan_')
    assert all(r[key] is False for r in json.loads(args.json.read_text())['horizon'])
    assert 'disagree' in capsys.readouterr().err


def test_a_value_differing_in_the_last_bit_is_a_disagreement():
    model, maps = B._scenario(np.random.default_rng(0))
    p = plan.plan_kernel(model, (10.0, 10.0, 0), maps, 2, after_look=plan.dempster_after_look(0.5))
    assert B._agree(p, p)
    nudged = dataclasses.replace(p, expected_gain=float(np.nextafter(p.expected_gain, 1.0)))
    assert not B._agree(p, nudged)


def test_bad_horizons_are_refused():
    parser = argparse.ArgumentParser()
    B.add_arguments(parser)
    with pytest.raises(SystemExit):
        parser.parse_args(['--max-horizon', str(plan.MAX_HORIZON + 1)])
    with pytest.raises(SystemExit):
        parser.parse_args(['--seed', '-1'])
    for bad in ('3', '0x4', '3x5'):  # no x; no agents; 15 levels > MAX_JOINT_LEVELS
        with pytest.raises(SystemExit):
            parser.parse_args(['--joint', bad])
    args = parser.parse_args(['--min-horizon', '4', '--max-horizon', '3'])
    assert B.main(args) == 2
