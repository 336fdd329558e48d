"""Chapter 6 on wheeled robots through real processes (issue 10): `coopsearch launch` of
missions/ch6_wmr.yaml (the vorsearch simulator, three vorsearch agent nodes and a wmr_node
beside each: accel_cmd -> wmr_node -> cmd_vel substeps -> the simulator's unicycles, over DDS,
recorded) against `coopsearch run` of the same file (one process, the same DflController).

One launch for the module (39.4 s of mission, 394 steps: about 30 s of wall time with the run)."""

import csv
import io
import json

import pytest
import yaml
from rosbags.rosbag2 import Reader
from system_helpers import ROOT, our_processes, run_cli
from testing_utils import next_domain

from coopsearch_tools.results import read_topics

pytestmark = pytest.mark.system

MISSION = ROOT / 'missions' / 'ch6_wmr.yaml'
#: metrics.json keys that say how the mission was driven, not what happened
DRIVER_KEYS = {'mode', 'wall_time_s', 'bag_message_counts', 'domain_id', 'exit_codes'}


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('vorsearch_wmr')
    launched, ran = tmp / 'launch', tmp / 'run'
    a = run_cli(['launch', str(MISSION), '--out', str(launched)], next_domain(), timeout=150)
    b = run_cli(['run', str(MISSION), '--out', str(ran)], next_domain(), timeout=120)
    return dict(launch=a, run=b, launched=launched, ran=ran)


def _ok(runs):
    assert runs['launch'].returncode == 0, runs['launch'].stderr[-3000:]
    assert runs['run'].returncode == 0, runs['run'].stderr[-3000:]


def test_launch_through_wmr_nodes_equals_run_byte_for_byte(runs):
    _ok(runs)
    launched, ran = runs['launched'], runs['ran']
    for name in ('steps.csv', 'agents.csv', 'config.yaml'):
        assert (launched / name).read_bytes() == (ran / name).read_bytes(), name
    ml, mr = (json.loads((d / 'metrics.json').read_text()) for d in (launched, ran))
    assert {k: v for k, v in ml.items() if k not in DRIVER_KEYS} == {
        k: v for k, v in mr.items() if k not in DRIVER_KEYS
    }
    config = yaml.safe_load((launched / 'config.yaml').read_text())['vorsearch']
    assert config['kinds'] == ['unicycle'] * 3
    # every process, the three wmr_nodes included, ended cleanly; none is left behind
    codes = ml['exit_codes']
    assert {'wmr_1', 'wmr_2', 'wmr_3'} <= set(codes) and set(codes.values()) == {0}
    assert not our_processes(str(launched))
    # what this mission is known to do: E = 0 before the 60 s cap, walls hit, no collision
    rows = list(csv.DictReader(io.StringIO((launched / 'steps.csv').read_text())))
    assert ml['reached_zero'] and float(rows[-1]['error']) == 0.0 and len(rows) < 601
    assert ml['clamps'] > 0 and ml['collision_scans'] == 0 and ml['mode_steps']['PERTURB'] > 0


def test_the_bag_holds_each_robots_substeps(runs):
    _ok(runs)
    scans = len((runs['launched'] / 'steps.csv').read_text().splitlines()) - 1
    bag = runs['launched'] / 'bag'
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
    assert counts['/metrics/vorsearch'] == scans
    cmd_vel = [f'/agent_{i}/cmd_vel' for i in (1, 2, 3)]
    for i, name in enumerate(cmd_vel, 1):
        for rel in ('odom', 'vorsearch/tick', 'accel_cmd', 'vorsearch/status'):
            assert counts[f'/agent_{i}/{rel}'] == scans - 1, (i, rel)
        assert types[name] == 'geometry_msgs/msg/TwistStamped'
    # wmr.substeps = 10 (v, w) commands per control step, stamped t_k + j dt / 10, within the
    # limits.  The simulator got every one (launch = run above); the RECORDER may miss some of
    # these bursts on a loaded machine (a reliable KEEP_LAST 100 writer overwrites what a
    # lagging reader has not taken), so the bag's count is bounded, not exact.
    want = {k * 100_000_000 + j * 10_000_000 for k in range(scans - 1) for j in range(10)}
    for name, msgs in read_topics(bag, cmd_vel).items():
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in msgs]
        assert len(set(stamps)) == len(stamps) and set(stamps) <= want, name
        assert len(stamps) >= len(want) // 2, name
        assert all(abs(m.twist.linear.x) <= 0.5 and abs(m.twist.angular.z) <= 3.0
                   for _, m in msgs)  # fmt: skip
