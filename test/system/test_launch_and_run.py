"""`coopsearch launch` (separate processes over DDS) against `coopsearch run` (one process).

The launch runs once per module; the tests read its outputs and its bag with
rosbags, a reader independent of our writer and of rclpy.
"""

import json
import signal
import subprocess
import time

import pytest
import yaml
from rosbags.rosbag2 import Reader
from system_helpers import our_processes, run_cli, write_mission
from testing_utils import next_domain, wait_for

pytestmark = pytest.mark.system
STEPS = 25
N_AGENTS = 3


@pytest.fixture(scope='module')
def launched(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('launch')
    mission = write_mission(tmp / 'mission.yaml', steps=STEPS)
    out = tmp / 'out'
    t0 = time.monotonic()
    proc = run_cli(['launch', str(mission), '--out', str(out)], next_domain())
    return dict(mission=mission, out=out, proc=proc, wall=time.monotonic() - t0, tmp=tmp)


@pytest.fixture(scope='module')
def ran(launched):
    out = launched['tmp'] / 'run'
    proc = run_cli(['run', str(launched['mission']), '--out', str(out)], next_domain())
    assert proc.returncode == 0, proc.stderr
    return out


def test_launch_succeeds_and_writes_every_output(launched):
    proc, out = launched['proc'], launched['out']
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in ('config.yaml', 'metrics.json', 'steps.csv', 'summary.png', 'bag/metadata.yaml'):
        assert (out / name).is_file(), name
    assert sorted(p.name for p in (out / 'logs').iterdir()) == [
        'agent_1.log',
        'agent_2.log',
        'agent_3.log',
        'recorder.log',
        'sim.log',
    ]
    assert 'step' in proc.stderr and 'found' in proc.stderr  # the progress line
    metrics = json.loads((out / 'metrics.json').read_text())
    assert set(metrics['exit_codes'].values()) == {0}
    config = yaml.safe_load((out / 'config.yaml').read_text())
    assert (
        config['seed'] == 21 and len(config['targets']['regions']) == 2
    )  # resolved, seed included


def test_no_process_is_left_behind(launched):
    assert our_processes(str(launched['out'])) == []


def test_bag_reads_back_with_rosbags(launched):
    bag = launched['out'] / 'bag'
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    rows = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    qos = rows['/mission/targets']['topic_metadata']['offered_qos_profiles']
    assert isinstance(qos, list) and qos[0]['durability'] == 'transient_local'
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
        last = sum(1 for _ in reader.messages())
    steps = int(json.loads((launched['out'] / 'metrics.json').read_text())['steps'])
    assert counts['/mission/status'] == steps + 1
    assert counts['/clock'] == steps + 1
    assert counts['/mission/targets'] == 1
    for i in range(1, N_AGENTS + 1):
        ns = f'/agent_{i}'
        assert counts[f'{ns}/action'] == steps and counts[f'{ns}/comms/outbox'] == steps
        assert counts[f'{ns}/sim/reading'] == steps and counts[f'{ns}/comms/inbox'] == steps
        assert counts[f'{ns}/plan'] == steps and counts[f'{ns}/belief'] >= steps // 5
        assert types[f'{ns}/belief'] == 'coopsearch_msgs/msg/BeliefMap'
        assert counts[f'{ns}/belief_grid'] == counts[f'{ns}/belief']
        assert types[f'{ns}/belief_grid'] == 'nav_msgs/msg/OccupancyGrid'
    assert last == sum(counts.values())


def test_bag_mcap_has_schemas_and_statistics(launched):
    from mcap.reader import make_reader

    mcap_file = next((launched['out'] / 'bag').glob('*.mcap'))
    with open(mcap_file, 'rb') as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert reader.get_header().profile == 'ros2'
    assert summary.statistics.message_count > 0 and summary.chunk_indexes
    schemas = {s.name: s for s in summary.schemas.values()}
    share = schemas['coopsearch_msgs/msg/TeamShare']
    assert share.encoding == 'ros2msg'
    text = share.data.decode()
    assert 'MSG: coopsearch_msgs/SensorReading' in text and '=' * 80 in text
    assert all(
        c.message_encoding == 'cdr' and 'offered_qos_profiles' in c.metadata
        for c in summary.channels.values()
    )


def test_launch_and_run_agree(launched, ran):
    out = launched['out']
    assert (out / 'steps.csv').read_bytes() == (ran / 'steps.csv').read_bytes()
    a = json.loads((out / 'metrics.json').read_text())
    b = json.loads((ran / 'metrics.json').read_text())
    for key in (
        'outcome',
        'steps',
        'found_true',
        'found_false',
        'time_to_find_all',
        'truth_cells',
        'found_over_time',
        'found',
        'seed',
    ):
        assert a[key] == b[key], key


def test_steps_csv_has_no_wall_clock_columns(ran):
    header = (ran / 'steps.csv').read_text().splitlines()[0].split(',')
    assert not [h for h in header if 'time' in h or 'wall' in h]
    assert header[:3] == ['step', 'state', 'found_true'] and f'agent_{N_AGENTS}_heading' in header


@pytest.mark.parametrize(
    'over',
    [
        pytest.param(
            {'comms': {'delay': 2}, 'planner': {'T': 3, 'cooperation': 'geometric'}},
            id='delay-2-geometric',
        ),
        pytest.param({'belief': {'scenario': 3}}, id='scenario-3-whole-footprint-unknown-number'),
        pytest.param(
            {
                'belief': {'scenario': 10},
                'targets': {'virtual': False},
                'sensor': {
                    'model': 'categorical',
                    'confusion': [[0.9, 0.05, 0.05], [0.1, 0.85, 0.05], [0.1, 0.05, 0.85]],
                },
            },
            id='scenario-10-categorical',
        ),
    ],
)
def test_other_settings_launch_matches_run(tmp_path, over):
    mission = write_mission(tmp_path / 'm.yaml', steps=15, **over)
    a = run_cli(['launch', str(mission), '--out', str(tmp_path / 'l')], next_domain())
    b = run_cli(['run', str(mission), '--out', str(tmp_path / 'r')], next_domain())
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    assert (tmp_path / 'l' / 'steps.csv').read_bytes() == (
        tmp_path / 'r' / 'steps.csv'
    ).read_bytes()


def test_invalid_mission_starts_nothing(tmp_path):
    bad = write_mission(tmp_path / 'bad.yaml', sensor={'gamma': 0.2})
    proc = run_cli(
        ['launch', str(bad), '--out', str(tmp_path / 'never')], next_domain(), timeout=60
    )
    assert proc.returncode == 2
    assert 'sensor.gamma: must be in [0.5, 1], got 0.2' in proc.stderr
    assert not (tmp_path / 'never').exists()


def test_ctrl_c_stops_every_process(tmp_path):
    import os

    from system_helpers import coopsearch_cmd

    mission = write_mission(
        tmp_path / 'long.yaml', steps=100000, timing={'mode': 'realtime', 'rate_hz': 2.0}
    )
    out = tmp_path / 'interrupted'
    env = dict(os.environ, ROS_DOMAIN_ID=str(next_domain()))
    proc = subprocess.Popen(
        [coopsearch_cmd(), 'launch', str(mission), '--out', str(out)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait_for(
            lambda: (
                len(our_processes(str(out))) >= 5
                and (out / 'logs' / 'sim.log').exists()
                and 'mission starts' in (out / 'logs' / 'sim.log').read_text()
            ),
            60,
            what='the mission to start',
        )
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, err
    assert 'interrupted' in err
    wait_for(lambda: our_processes(str(out)) == [], 15, what='every child to exit')


def test_killing_the_launcher_takes_its_nodes_down(tmp_path):
    """Even a SIGKILL of the launcher leaves no orphan: the nodes get SIGTERM from the kernel."""
    import os

    from system_helpers import coopsearch_cmd

    mission = write_mission(
        tmp_path / 'long.yaml', steps=100000, timing={'mode': 'realtime', 'rate_hz': 2.0}
    )
    out = tmp_path / 'killed'
    env = dict(os.environ, ROS_DOMAIN_ID=str(next_domain()))
    proc = subprocess.Popen(
        [coopsearch_cmd(), 'launch', str(mission), '--out', str(out)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        wait_for(lambda: len(our_processes(str(out))) >= 5, 60, what='the nodes to start')
        proc.kill()
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    wait_for(lambda: our_processes(str(out)) == [], 20, what='every node to exit')


def test_realtime_mode_steps_at_its_rate_and_finishes(tmp_path):
    mission = write_mission(
        tmp_path / 'rt.yaml', steps=20, timing={'mode': 'realtime', 'rate_hz': 10.0}
    )
    proc = run_cli(['launch', str(mission), '--out', str(tmp_path / 'rt')], next_domain())
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((tmp_path / 'rt' / 'metrics.json').read_text())
    assert metrics['outcome'] in ('FINISHED', 'TIMED_OUT') and metrics['steps'] <= 20
    steps = (tmp_path / 'rt' / 'steps.csv').read_text().splitlines()
    assert len(steps) == metrics['steps'] + 2  # header, steps 0..N
    with Reader(tmp_path / 'rt' / 'bag') as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts['/mission/status'] == metrics['steps'] + 1
    assert all(counts[f'/agent_{i}/action'] >= 1 for i in range(1, N_AGENTS + 1))
