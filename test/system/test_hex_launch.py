"""A chapter 5 mission through real processes: `coopsearch launch` (the hex simulator and one
hex agent node per robot over DDS, recorded) against `coopsearch run` (one process, no DDS).

The launch runs once for the module; the bag is read back with both readers the project uses
(rosbags' raw Reader for the counts, AnyReader through coopsearch_tools.results for the
messages, definitions taken from the bag)."""

import json
import math

import pytest
import yaml
from rosbags.rosbag2 import Reader
from system_helpers import our_processes, run_cli
from testing_utils import next_domain
from viewer_checks import view_problems

from coopsearch_agent.mission_io import load_mission
from coopsearch_tools.results import read_topics

pytestmark = pytest.mark.system

STEPS, N_AGENTS, WIDTH = 40, 3, 12
MISSION = {
    'name': 'ch5-system-test',
    'seed': 1,
    'steps': STEPS,
    'grid': {'width': WIDTH, 'height': 10, 'resolution_m': 1.0},
    'targets': {'count': 3, 'region_size': 5},
    'agents': {'count': N_AGENTS},
    'sensor': {'model': 'bernoulli', 'gamma': 0.9, 'epsilon': 0.1, 'footprint': 1},
    'belief': {'scenario': 1, 'threshold': 0.9},
    'planner': {'kind': 'dp', 'T': 4},
    'hex': {'enabled': True, 'structure': 'scattered', 'fuel': 30.0},
}
#: metrics.json keys that say how the mission was driven, not what happened
DRIVER_KEYS = {'mode', 'wall_time_s', 'bag_message_counts', 'domain_id', 'exit_codes'}


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('hex')
    mission = tmp / 'ch5_small.yaml'
    mission.write_text(yaml.safe_dump(MISSION))
    launched, ran = tmp / 'launch', tmp / 'run'
    a = run_cli(['launch', str(mission), '--out', str(launched)], next_domain(), timeout=180)
    b = run_cli(['run', str(mission), '--out', str(ran)], next_domain(), timeout=120)
    return dict(launch=a, run=b, launched=launched, ran=ran)


def test_launch_equals_run_byte_for_byte(runs):
    assert runs['launch'].returncode == 0, runs['launch'].stderr[-3000:]
    assert runs['run'].returncode == 0, runs['run'].stderr[-3000:]
    launched, ran = runs['launched'], runs['ran']
    for name in ('steps.csv', 'agents.csv', 'config.yaml'):
        assert (launched / name).read_bytes() == (ran / name).read_bytes(), name
    rows = (launched / 'steps.csv').read_text().splitlines()
    assert len(rows) == 1 + STEPS + 1  # header, steps 0..40
    assert len((launched / 'agents.csv').read_text().splitlines()) == 1 + N_AGENTS * STEPS
    ml, mr = (json.loads((d / 'metrics.json').read_text()) for d in (launched, ran))
    assert {k: v for k, v in ml.items() if k not in DRIVER_KEYS} == {
        k: v for k, v in mr.items() if k not in DRIVER_KEYS
    }
    assert ml['violations'] == 0 and ml['fuel_outs'] == 0 and ml['refuels'] > 0
    assert set(ml['exit_codes'].values()) == {0}
    assert not our_processes(str(launched))


def test_the_missions_generated_views_match_its_bag(runs):
    assert runs['launch'].returncode == 0, runs['launch'].stderr[-3000:]
    mission = load_mission(runs['launched'] / 'config.yaml')
    assert view_problems(mission, runs['launched'] / 'bag') == []


def test_the_bag_holds_every_step_and_the_regions(runs):
    assert runs['launch'].returncode == 0, runs['launch'].stderr[-3000:]
    bag = runs['launched'] / 'bag'
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
    assert counts['/metrics/hex'] == STEPS + 1 and counts['/mission/status'] == STEPS + 1
    assert types['/metrics/hex'] == 'coopsearch_msgs/msg/HexMetrics'
    regions = [f'/agent_{i}/hex/regions' for i in range(1, N_AGENTS + 1)]
    for i in range(1, N_AGENTS + 1):
        ns = f'/agent_{i}/hex'
        for name in ('observation', 'share', 'inbox', 'action', 'status'):
            assert counts[f'{ns}/{name}'] == STEPS, (ns, name)
        assert types[f'{ns}/regions'] == 'visualization_msgs/msg/MarkerArray'
        assert 1 <= counts[f'{ns}/regions'] <= STEPS  # latched: the newest always arrives
    msgs = read_topics(bag, ['/metrics/hex', *regions])
    assert [int(m.step) for _, m in msgs['/metrics/hex']] == list(range(STEPS + 1))
    # each agent's last region is that of its last step, drawn at its last cell and heading
    rows = (runs['launched'] / 'steps.csv').read_text().splitlines()
    head = rows[0].split(',')
    last = dict(zip(head, rows[-2].split(',')))  # step STEPS - 1, where the last decision was
    for i, name in enumerate(regions, 1):
        region, pose = msgs[name][-1][1].markers
        assert (region.ns, region.id, pose.ns, pose.id) == ('hex_region', i, 'hex_pose', i)
        assert region.header.stamp.sec == STEPS - 1 and region.header.frame_id == 'map'
        assert len(region.points) > 0 and len(region.points) % 18 == 0
        cell, heading = int(last[f'agent_{i}_cell']), int(last[f'agent_{i}_heading'])
        row, col = divmod(cell, WIDTH)
        x, y = col + 0.5 * (row % 2) + 0.5, row * math.sqrt(3) / 2 + 0.5
        assert (pose.pose.position.x, pose.pose.position.y) == (pytest.approx(x), pytest.approx(y))
        yaw = 2 * math.atan2(pose.pose.orientation.z, pose.pose.orientation.w)
        assert math.remainder(yaw - heading * math.pi / 3, 2 * math.pi) == pytest.approx(
            0, abs=1e-9
        )
