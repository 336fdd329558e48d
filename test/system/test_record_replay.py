"""The standalone recorder and `coopsearch replay`, as real processes."""

import os
import signal
import subprocess

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rosbags.rosbag2 import Reader
from system_helpers import coopsearch_cmd, run_cli, write_mission
from testing_utils import next_domain, wait_for

from coopsearch_agent import qos
from coopsearch_msgs.msg import AgentAction, MissionStatus

pytestmark = pytest.mark.system


def executable(pkg, exe):
    from ament_index_python.packages import get_package_prefix

    return os.path.join(get_package_prefix(pkg), 'lib', pkg, exe)


class Peer:
    """An rclpy participant in its own context for the duration of a test."""

    def __init__(self, domain):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node('peer', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin(self):
        self.executor.spin_once(timeout_sec=0.02)

    def close(self):
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def peer_domain():
    domain = next_domain()
    peer = Peer(domain)
    yield peer, domain
    peer.close()


def test_standalone_recorder_records_discovered_and_latched_topics(tmp_path, peer_domain):
    from std_msgs.msg import String

    peer, domain = peer_domain
    pub = peer.node.create_publisher(
        String, '/chatter', 100
    )  # deep enough that nothing is overwritten
    latched = peer.node.create_publisher(MissionStatus, '/mission/status', qos.LATCHED)
    latched.publish(MissionStatus(step=7))
    bag = tmp_path / 'bag'
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    rec = subprocess.Popen(
        [
            executable('coopsearch_tools', 'recorder_node'),
            '--ros-args',
            '-p',
            f'output:={bag}',
            '-p',
            "topics:=['/chatter', '/mission/status']",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        wait_for(
            lambda: pub.get_subscription_count() >= 1, 30, peer.spin, 'the recorder to subscribe'
        )
        for k in range(20):
            pub.publish(String(data=f'hello {k}'))
            peer.spin()
        from rclpy.duration import Duration

        assert pub.wait_for_all_acked(Duration(seconds=10))  # the recorder has them all
        rec.send_signal(signal.SIGINT)
        out, _ = rec.communicate(timeout=30)
    finally:
        if rec.poll() is None:
            rec.kill()
            rec.communicate()
    assert rec.returncode == 0, out
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        conns = {c.topic: c for c in reader.connections}
    assert counts == {'/chatter': 20, '/mission/status': 1}
    assert (
        conns['/mission/status'].ext.offered_qos_profiles[0].durability.name == 'TRANSIENT_LOCAL'
    )


def test_replay_republishes_a_launched_mission(tmp_path, peer_domain):
    mission = write_mission(tmp_path / 'm.yaml', steps=10)
    proc = run_cli(['launch', str(mission), '--out', str(tmp_path / 'out')], next_domain())
    assert proc.returncode == 0, proc.stderr
    peer, domain = peer_domain
    got, actions = [], []
    peer.node.create_subscription(MissionStatus, '/mission/status', got.append, qos.STEP)
    # a subscriber on every replayed topic, so that --wait-subscribers ends as soon as they match
    peer.node.create_subscription(AgentAction, '/agent_1/action', actions.append, qos.STEP)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    play = subprocess.Popen(
        [
            coopsearch_cmd(),
            'replay',
            str(tmp_path / 'out' / 'bag'),
            '--rate',
            '20',
            '--wait-subscribers',
            '10',
            '--topics',
            '/mission/status',
            '/agent_1/action',
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        wait_for(lambda: play.poll() is not None, 60, peer.spin, 'the replay to finish')
        out, _ = play.communicate()
    finally:
        if play.poll() is None:
            play.kill()
            play.communicate()
    assert play.returncode == 0, out
    wait_for(lambda: len(got) >= 11 and len(actions) >= 10, 10, peer.spin, 'every message')
    assert [m.step for m in got] == list(range(11))
    assert [m.step for m in actions] == list(range(10))
    assert 'published 21 messages' in out


#: bag-time gaps between the replay test's messages [s]: uneven, 2.4 s in all
GAPS_S = (0.1, 0.4, 0.2, 0.5, 0.3, 0.2, 0.4, 0.3)


def _paced_bag(path):
    """A bag of String messages on /paced, message k carrying 'k', at the gaps GAPS_S."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from coopsearch_tools.bag import BagWriter, rosbags_qos

    t_ns = [1_700_000_000_000_000_000]
    for gap in GAPS_S:
        t_ns.append(t_ns[-1] + round(gap * 1e9))
    writer = BagWriter(path)
    writer.add_topic('/paced', 'std_msgs/msg/String', rosbags_qos(True, False, 100))
    for k, t in enumerate(t_ns):
        writer.write('/paced', t, serialize_message(String(data=str(k))))
    writer.close()
    return np.array(t_ns, dtype=float) * 1e-9


#: rates far enough from 1 that a replay ignoring --rate (or inverting it) is off the band
@pytest.mark.parametrize('rate', [2.5, 0.5])
def test_replay_rate_scales_the_intervals(tmp_path, peer_domain, rate):
    """Replayed at --rate R, the messages arrive on the bag's schedule divided by R.

    Measured from the arrival times here: the slope of arrival against the scaled bag offsets
    is 1, by the Theil-Sen estimator (the median of the pairwise slopes), which a stall of the
    replay or of this process on a loaded machine (a late message, then a burst) cannot move
    much, where the first-to-last span or single intervals could be off by a stall's length.
    """
    import time

    from scipy.stats import theilslopes
    from std_msgs.msg import String

    bag_t = _paced_bag(tmp_path / 'bag')
    peer, domain = peer_domain
    got = []  # (arrival [s, monotonic], index)
    peer.node.create_subscription(
        String, '/paced', lambda m: got.append((time.monotonic(), int(m.data))), 100
    )
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    play = subprocess.Popen(
        [
            coopsearch_cmd(),
            'replay',
            str(tmp_path / 'bag'),
            '--rate',
            str(rate),
            '--wait-subscribers',
            '20',
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        wait_for(lambda: len(got) == len(bag_t), 30, peer.spin, 'every replayed message')
        out, _ = play.communicate(timeout=30)
    finally:
        if play.poll() is None:
            play.kill()
            play.communicate()
    assert play.returncode == 0, out
    assert [k for _, k in got] == list(range(len(bag_t)))
    arrived = np.array([t for t, _ in got])
    expected = (bag_t - bag_t[0]) / rate  # offsets from the first message [s]
    slope = theilslopes(arrived - arrived[0], expected).slope
    assert 0.8 <= slope <= 1.25, (slope, arrived - arrived[0], expected)


def test_replay_of_topics_the_bag_lacks_plays_nothing(tmp_path):
    _paced_bag(tmp_path / 'bag')
    proc = run_cli(
        ['replay', str(tmp_path / 'bag'), '--topics', '/elsewhere'], next_domain(), timeout=60
    )
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'nothing to play' in proc.stderr and "['/paced']" in proc.stderr


def test_replay_rejects_a_folder_that_is_not_a_bag(tmp_path):
    proc = run_cli(['replay', str(tmp_path)], next_domain(), timeout=60)
    assert proc.returncode == 2 and 'not a rosbag2 folder' in proc.stderr


def test_replay_rejects_a_bad_rate(tmp_path):
    proc = run_cli(['replay', str(tmp_path), '--rate', '0'], next_domain(), timeout=60)
    assert proc.returncode == 2 and '--rate: must be > 0' in proc.stderr
