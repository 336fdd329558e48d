"""``coopsearch bench belief`` on tiny grids (timing budget patched down)."""

import argparse
import json

import pytest

from coopsearch_agent.core.belief import base
from coopsearch_tools.bench import belief as B


def test_bench_runs_checks_and_writes_json(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(B, 'MEASURE_S', 0.001)
    monkeypatch.setattr(B, 'MAX_REPS', 20)
    parser = argparse.ArgumentParser()
    B.add_arguments(parser)
    out = tmp_path / 'belief.json'
    args = parser.parse_args(['--sizes', '12', '16', '--footprints', '2', '--json', str(out)])
    assert B.main(args) == 0
    res = json.loads(out.read_text())
    assert set(res['max_abs_diff_vs_reference']) == {str(s) for s in range(1, 11)}
    assert max(res['max_abs_diff_vs_reference'].values()) < 1e-12
    # one row per scenario, size, footprint and form: known-number scenarios have two forms,
    # single-cell scenarios a 1 x 1 footprint, and every one the dense reference
    expected = {
        (s, side, 1 if s in base.SINGLE_CELL else 2, form)
        for s in range(1, 11)
        for side in (12, 16)
        for form in (('relative', 'full') if s in base.KNOWN_NUMBER else ('relative',))
        + ('reference',)
    }
    got = [(r['scenario'], r['side'], r['footprint'], r['form']) for r in res['rows']]
    assert sorted(got) == sorted(expected)
    assert (2, 'full') not in {(r['scenario'], r['form']) for r in res['rows']}
    # the patched budget: at least MIN_REPS calls, never more than MAX_REPS
    assert all(B.MIN_REPS <= r['reps'] <= 20 for r in res['rows'])
    assert all(r['cells'] == r['side'] ** 2 for r in res['rows'])
    assert 'median time of one update' in capsys.readouterr().out


def test_bench_rejects_bad_arguments():
    parser = argparse.ArgumentParser()
    B.add_arguments(parser)
    for argv in (['--sizes', '0'], ['--scenarios', '11'], ['--seed', '-1']):
        with pytest.raises(SystemExit):
            parser.parse_args(argv)
    # called without the parser (as a library), run() names the bad scenario
    args = parser.parse_args(['--sizes', '8'])
    args.scenarios = [11]
    assert B.main(args) == 2
