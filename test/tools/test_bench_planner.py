"""``coopsearch bench planner`` at small horizons: its fields, and the vectorised planner
taking the recursive reference's decision (the benchmark's own check, which can fail)."""

import argparse
import dataclasses
import json

import pytest

from coopsearch_agent.core.search import cooperation as coop
from coopsearch_agent.core.search import planner as plan
from coopsearch_tools.bench import planner as B

SMALL = [
    '--min-horizon', '2', '--max-horizon', '3', '--ref-max-horizon', '3', '--coop-horizon', '2',
    '--agents', '2', '--full-max-levels', '4', '--min-time', '0.001', '--min-repeats', '2',
]  # fmt: skip


def _args(tmp_path, extra=()):
    parser = argparse.ArgumentParser()
    B.add_arguments(parser)
    return parser.parse_args([*SMALL, *extra, '--json', str(tmp_path / 'planner.json')])


def test_bench_planner_measures_and_checks_both_planners(tmp_path, capsys):
    args = _args(tmp_path)
    assert B.main(args) == 0
    res = json.loads(args.json.read_text())
    assert [r['T'] for r in res['horizon']] == [2, 3]
    for r in res['horizon']:
        assert r['n_paths'] == 3 ** r['T']
        assert r['agrees_with_recursive'] is True
        assert r['vectorised_repeats'] >= 2 and r['recursive_repeats'] >= 3
        assert r['speedup'] == pytest.approx(r['recursive_ms'] / r['vectorised_ms'])
    rows = {(r['mode'], r['n_agents'], r['T']): r for r in res['coop']}
    assert set(rows) == {(mode, 2, 2) for mode in coop.MODES}
    # a discount of its own for the modes that have one; 'full' ran (n T = 4 <= 4)
    for mode in coop.MODES:
        has_discount = mode in ('geometric', 'probabilistic', 'intent')
        assert (rows[(mode, 2, 2)]['discount_ms'] is not None) == has_discount, mode
        assert (
            rows[(mode, 2, 2)]['decision_ms'] is not None and 'skipped' not in rows[(mode, 2, 2)]
        )
    assert set(res['goals']) == {'T5_ms<=2', 'T8_ms<=50', 'speedup_T5>=100', 'geometric_ms<1'}
    assert res['goals']['T5_ms<=2'] is None  # T = 5 was not measured
    assert '| 3 | 27 |' in capsys.readouterr().out


def test_full_beyond_its_level_budget_is_skipped(tmp_path):
    args = _args(tmp_path, ['--full-max-levels', '3'])
    assert B.main(args) == 0
    full = [r for r in json.loads(args.json.read_text())['coop'] if r['mode'] == 'full']
    assert full[0]['skipped'] == 'n_agents * T = 4 > 3' and full[0]['decision_ms'] is None
    assert [(r['T'], r['decision_ms'] is not None) for r in full[1:]] == [(1, True)]


def test_a_disagreeing_reference_fails_the_benchmark(tmp_path, monkeypatch, capsys):
    real = plan.plan_recursive

    def another_path(*args, **kwargs):
        p = real(*args, **kwargs)
        return dataclasses.replace(p, path_index=(p.path_index + 1) % p.n_paths)

    monkeypatch.setattr(plan, 'plan_recursive', another_path)
    args = _args(tmp_path)
    assert B.main(args) == 1
    assert all(
        r['agrees_with_recursive'] is False for r in json.loads(args.json.read_text())['horizon']
    )
    assert 'disagree' in capsys.readouterr().err


def test_bad_horizons_are_refused():
    parser = argparse.ArgumentParser()
    B.add_arguments(parser)
    with pytest.raises(SystemExit):
        parser.parse_args(['--max-horizon', str(plan.MAX_HORIZON + 1)])
    with pytest.raises(SystemExit):
        parser.parse_args(['--seed', '-1'])
    args = parser.parse_args(['--min-horizon', '4', '--max-horizon', '3'])
    assert B.main(args) == 2
