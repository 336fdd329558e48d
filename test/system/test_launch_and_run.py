"""`coopsearch launch` (separate processes over DDS) against `coopsearch run` (one process).

The launch runs once per module; the tests read its outputs and its bag with
rosbags, a reader independent of our writer and of rclpy.
"""

import csv
import json
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader
from system_helpers import ROOT, our_processes, run_cli, write_mission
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
    # the progress bar's last line (stderr is not a terminal here: whole lines, no redraws)
    assert '\r' not in proc.stderr
    assert re.search(
        rf'^step {metrics_steps(out)}/{STEPS}  found \d/2 \(\+\d false\)  live agents 3  '
        r'\[(FINISHED|TIMED_OUT)\]  \|',
        proc.stderr,
        re.M,
    ), proc.stderr
    metrics = json.loads((out / 'metrics.json').read_text())
    assert set(metrics['exit_codes'].values()) == {0}
    config = yaml.safe_load((out / 'config.yaml').read_text())
    assert (
        config['seed'] == 21 and len(config['targets']['regions']) == 2
    )  # resolved, seed included


def metrics_steps(out) -> int:
    return int(json.loads((out / 'metrics.json').read_text())['steps'])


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


def test_results_rebuild_from_the_bag_without_ros(launched, tmp_path):
    """steps.csv, metrics.json and summary.png come back byte for byte from the bag alone, in a
    process that has only the venv's python and the coopsearch sources: no sourced workspace
    (no AMENT_PREFIX_PATH, no install/ on the path), no coopsearch_msgs, and rclpy never
    imported (the message definitions come from the bag)."""
    out, rebuilt = launched['out'], tmp_path / 'rebuilt'
    src = [
        str(ROOT / 'src' / pkg)
        for pkg in ('coopsearch_agent', 'coopsearch_sim', 'coopsearch_tools')
    ]
    code = (
        'import importlib.util, sys\n'
        f'sys.path[:0] = {src!r}\n'
        'from coopsearch_tools import results\n'
        f'code = results.main([{str(out)!r}, "--out", {str(rebuilt)!r}])\n'
        'assert importlib.util.find_spec("coopsearch_msgs") is None, "coopsearch_msgs found"\n'
        'assert "rclpy" not in sys.modules, "rclpy imported"\n'
        'sys.exit(code)\n'
    )
    env = {'PATH': '/usr/bin:/bin', 'HOME': str(tmp_path)}
    proc = subprocess.run(
        [sys.executable, '-I', '-c', code], env=env, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in ('steps.csv', 'metrics.json', 'summary.png'):
        assert (rebuilt / name).read_bytes() == (out / name).read_bytes(), name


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
        pytest.param(
            {
                'agents': {'start': [[12.0, 0.5, 4]] * 3},  # one pose: only the order parts them
                'comms': {'delay': 1, 'drop': 0.3},  # the relays draw losses too
                'planner': {'T': 3, 'cooperation': 'intent', 'decision_order': 'sequential'},
            },
            id='sequential-intent-one-start-lossy',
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
    with open(tmp_path / 'launch.err', 'w') as err:
        proc = subprocess.Popen(
            [coopsearch_cmd(), 'launch', str(mission), '--out', str(out)],
            env=env,
            stdout=err,
            stderr=err,
        )

    def nodes():
        return [p for p in our_processes(str(out)) if p != proc.pid]

    try:
        wait_for(
            lambda: proc.poll() is not None or len(nodes()) >= 5, 60, what='the nodes to start'
        )
        assert proc.poll() is None, (tmp_path / 'launch.err').read_text()
        proc.kill()
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    wait_for(lambda: our_processes(str(out)) == [], 20, what='every node to exit')


#: the realtime test's step rate [Hz]; 30 steps take 3 s
RT_RATE_HZ = 10.0
RT_STEPS = 30


def test_realtime_mode_steps_at_its_rate_and_finishes(tmp_path):
    """The step rate, from the recorder's receive times of /mission/status, is timing.rate_hz.

    The band is wide for a loaded 2-core machine: the sim's timer cannot step faster than its
    rate on average (endpoint jitter over 30 intervals is a few ms each), but it skips ticks
    when starved, so the mean period may stretch; the median interval is robust to a few such
    stalls.  A sim that ignored rate_hz (5 Hz default, or as fast as lockstep) falls outside.
    """
    from coopsearch_tools.results import read_topic

    mission = write_mission(
        tmp_path / 'rt.yaml',
        steps=RT_STEPS,
        timing={'mode': 'realtime', 'rate_hz': RT_RATE_HZ},
        belief={'threshold': 0.999999},  # nothing is declared: the mission runs every step
    )
    proc = run_cli(['launch', str(mission), '--out', str(tmp_path / 'rt')], next_domain())
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((tmp_path / 'rt' / 'metrics.json').read_text())
    assert metrics['outcome'] == 'TIMED_OUT' and metrics['steps'] == RT_STEPS
    steps = (tmp_path / 'rt' / 'steps.csv').read_text().splitlines()
    assert len(steps) == RT_STEPS + 2  # header, steps 0..N
    status = read_topic(tmp_path / 'rt' / 'bag', '/mission/status')
    assert [int(m.step) for _, m in status] == list(range(RT_STEPS + 1))
    t_s = np.array([t for t, _ in status], dtype=float) * 1e-9
    period_s = 1.0 / RT_RATE_HZ
    mean_s = (t_s[-1] - t_s[0]) / RT_STEPS
    median_s = float(np.median(np.diff(t_s)))
    assert 0.8 * period_s <= mean_s <= 1.5 * period_s, (mean_s, np.diff(t_s))
    assert 0.7 * period_s <= median_s <= 1.4 * period_s, (median_s, np.diff(t_s))
    with Reader(tmp_path / 'rt' / 'bag') as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert all(counts[f'/agent_{i}/action'] >= 1 for i in range(1, N_AGENTS + 1))


def _log(out, name) -> str:
    return (out / 'logs' / f'{name}.log').read_text()


#: the slow agent's decisions last this long, three steps at RT_RATE_HZ
SLOW_DECISION_S = 0.3


def test_a_slow_agent_in_realtime_acts_on_its_newest_step_and_its_plans_are_flown(tmp_path):
    """Agent 2 takes SLOW_DECISION_S per decision, about three steps: it decides the newest
    complete step, skipping the others, and the simulator flies its late plans (the node
    test of sim_node shows the turns they give).  Every turn agent 2 made (from steps.csv's
    headings) is one its own plans had for that step, or straight (before its first plan, when
    a plan ran out)."""
    from coopsearch_tools.results import read_topic

    mission = write_mission(
        tmp_path / 'slow.yaml',
        steps=RT_STEPS,
        timing={'mode': 'realtime', 'rate_hz': RT_RATE_HZ},
        belief={'threshold': 0.999999},
        planner={'T': 4},
    )
    out = tmp_path / 'slow'
    proc = run_cli(
        ['launch', str(mission), '--out', str(out), '--param',
         f'agent_2.min_decision_s={SLOW_DECISION_S}'],
        next_domain(),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    actions = [m for _, m in read_topic(out / 'bag', '/agent_2/action')]
    decided = [int(a.step) for a in actions]
    assert len(decided) < RT_STEPS / 2 and decided == sorted(set(decided)), decided
    skipped = int(re.search(r'(\d+) steps skipped \(realtime\)', _log(out, 'agent_2')).group(1))
    assert skipped >= len(decided) and skipped + len(decided) <= RT_STEPS + 1, decided
    flown = re.search(r'steps flown on a late plan: ([^\n]*)', _log(out, 'sim')).group(1)
    assert int(re.search(r'agent 2 (\d+)', flown).group(1)) >= len(decided) // 2, flown
    assert 'agent 1' not in flown and 'agent 3' not in flown  # they keep up
    with open(out / 'steps.csv', newline='') as fh:
        h = [int(r['agent_2_heading']) for r in csv.DictReader(fh)]
    made = [((h[s + 1] - h[s] + 4) % 8) - 4 for s in range(len(h) - 1)]  # 8 headings, 45 deg
    for s, turn in enumerate(made):
        could = {int(a.plan[s - a.step]) for a in actions if 0 <= s - a.step < len(a.plan)}
        assert turn in could | {0}, (s, turn, could)


@pytest.mark.parametrize('failure', ['liveliness', 'silence'])
def test_a_slow_lockstep_agent_fails_only_under_the_silence_rule(tmp_path, failure):
    """Agent 2 takes 4 s per decision against a 3 s agent_timeout_s, as on a loaded machine
    (3 s: room for the simulator to hear every agent's liveliness on a loaded machine).
    timing.failure liveliness (the default): its process lives, so it is waited for and the
    launch gives the steps.csv of `coopsearch run`; silence: it is declared failed, and the
    results differ (what the rule is there to show)."""
    mission = write_mission(
        tmp_path / 'm.yaml', steps=3, timing={'agent_timeout_s': 3.0, 'failure': failure}
    )
    a = run_cli(
        ['launch', str(mission), '--out', str(tmp_path / 'l'), '--param',
         'agent_2.min_decision_s=4.0'],
        next_domain(),
    )  # fmt: skip
    b = run_cli(['run', str(mission), '--out', str(tmp_path / 'r')], next_domain())
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    same = (tmp_path / 'l' / 'steps.csv').read_bytes() == (
        tmp_path / 'r' / 'steps.csv'
    ).read_bytes()
    sim_log = _log(tmp_path / 'l', 'sim')
    if failure == 'liveliness':
        assert same and 'declared failed' not in sim_log
    else:
        assert not same and 'agent 2 silent for 3.0 s at step 0: declared failed' in sim_log
