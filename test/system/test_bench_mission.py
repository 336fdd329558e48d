"""`coopsearch bench mission` runs both drivers, checks they agree and reports the rates."""

import argparse
import json

import pytest
from testing_utils import next_domain

from coopsearch_tools.bench import mission as bench

pytestmark = pytest.mark.system


def test_bench_mission_measures_both_drivers(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv('ROS_DOMAIN_ID', str(next_domain()))
    out = tmp_path / 'mission.json'
    args = argparse.Namespace(agents=[2], steps=6, seed=1, json=out)
    assert bench.main(args) == 0
    rows = json.loads(out.read_text())['rows']
    assert len(rows) == 1 and rows[0]['agree'] and rows[0]['steps'] == 6
    assert rows[0]['run_steps_per_s'] > 0 and rows[0]['launch_steps_per_s'] > 0
    assert '| 2 | 6 |' in capsys.readouterr().out
