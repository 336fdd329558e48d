"""`coopsearch bench mission` runs both drivers, checks they agree and reports the rates."""

import argparse
import json

import pytest
from testing_utils import next_domain

from coopsearch_tools.bench import mission as bench

pytestmark = pytest.mark.system

#: Plausible step rates on the project's 2-core machine for 2 agents on a 50 x 40 grid at
#: T = 4 [steps/s]: in-process about 300, distributed (DDS lockstep) about 80.  The bands are
#: wide for a loaded machine and catch a rate off by a unit (ns for s, ms for s) or a run that
#: waited on a timeout instead of stepping.
IN_PROCESS_BAND = (5.0, 20000.0)
DISTRIBUTED_BAND = (1.0, 2000.0)


def test_bench_mission_measures_both_drivers(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv('ROS_DOMAIN_ID', str(next_domain()))
    out = tmp_path / 'mission.json'
    args = argparse.Namespace(agents=[2], steps=6, seed=1, repeats=2, json=out)
    assert bench.main(args) == 0
    rows = json.loads(out.read_text())['rows']
    assert len(rows) == 1
    row = rows[0]
    # the distributed run took the in-process run's steps, and the bag holds every step
    assert row['agree'] and row['steps'] == 6 and row['run_repeats'] == 2
    counts = row['bag_message_counts']
    assert counts['/mission/status'] == 6 + 1  # the initial status and one per step
    assert counts['/agent_1/action'] == counts['/agent_2/action'] == 6
    assert row['bag_messages'] == sum(counts.values())
    # the rates are the steps over the measured times, the stepping is part of the launch
    assert row['run_steps_per_s'] == pytest.approx(6 / row['run_s'])
    assert row['launch_steps_per_s'] == pytest.approx(6 / row['launch_stepping_s'])
    assert row['launch_stepping_s'] < row['launch_total_s']
    assert IN_PROCESS_BAND[0] <= row['run_steps_per_s'] <= IN_PROCESS_BAND[1]
    assert DISTRIBUTED_BAND[0] <= row['launch_steps_per_s'] <= DISTRIBUTED_BAND[1]
    assert '| 2 | 6 |' in capsys.readouterr().out
