"""Smoke test of ``coopsearch bench belief`` on tiny grids (timing budget patched down)."""

import argparse
import json

import pytest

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
    forms = {(r['scenario'], r['form']) for r in res['rows']}
    assert (7, 'full') in forms and (7, 'reference') in forms and (2, 'full') not in forms
    assert all(r['median_us'] > 0 for r in res['rows'])
    assert 'median time of one update' in capsys.readouterr().out


def test_bench_rejects_bad_arguments():
    parser = argparse.ArgumentParser()
    B.add_arguments(parser)
    with pytest.raises(SystemExit):
        parser.parse_args(['--sizes', '0'])
    args = parser.parse_args(['--sizes', '8', '--scenarios', '11'])
    assert B.main(args) == 2
