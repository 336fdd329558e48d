"""node_main.wait_for_acks: a node that finished leaves once its subscribers have acknowledged
its last messages, not after a fixed sleep; a subscriber that cannot answer (its process is
stopped) ends the wait at the timeout, and the topic is named."""

import os
import signal
import subprocess
import sys

import pytest
from std_msgs.msg import String
from testing_utils import wait_for

from coopsearch_agent import qos
from coopsearch_agent.node_main import wait_for_acks

pytestmark = pytest.mark.node

READER = (
    'import sys, time, rclpy\n'
    'from std_msgs.msg import String\n'
    'from coopsearch_agent import qos\n'
    'rclpy.init()\n'
    'n = rclpy.create_node("reader")\n'
    'n.create_subscription(String, "/acks", lambda m: None, qos.STEP)\n'
    'print("up", flush=True)\n'
    'time.sleep(60)\n'
)


@pytest.fixture
def reader(ros):
    env = dict(
        os.environ, ROS_DOMAIN_ID=str(ros.domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST'
    )
    proc = subprocess.Popen([sys.executable, '-c', READER], env=env, stdout=subprocess.DEVNULL)
    yield proc
    proc.send_signal(signal.SIGCONT)
    proc.kill()
    proc.wait()


def test_the_wait_ends_when_every_subscriber_acknowledged(ros, reader):
    node = ros.node('writer')
    pub = node.create_publisher(String, '/acks', qos.STEP)
    wait_for(lambda: pub.get_subscription_count() >= 1, 20, ros.spin, 'the reader')
    pub.publish(String(data='last'))
    assert wait_for_acks(node, 10.0) == []


def test_a_subscriber_that_cannot_answer_ends_the_wait_at_the_timeout(ros, reader):
    node = ros.node('writer')
    pub = node.create_publisher(String, '/acks', qos.STEP)
    wait_for(lambda: pub.get_subscription_count() >= 1, 20, ros.spin, 'the reader')
    reader.send_signal(signal.SIGSTOP)
    for k in range(3):
        pub.publish(String(data=f'last {k}'))
    assert wait_for_acks(node, 0.5) == ['/acks']
    reader.send_signal(signal.SIGCONT)
    assert wait_for_acks(node, 10.0) == []  # it answers once it runs again
