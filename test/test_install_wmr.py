"""`ros2 run coopsearch_agent wmr_node` works from the install space: the executable is where
`ros2 run` looks, its launch and parameter files are installed, and the installed process
drives a base that publishes best-effort volatile odometry (as a real base does)."""

import math
import os
import pathlib
import signal
import subprocess

import numpy as np
import pytest
from testing_utils import wait_for

ROOT = pathlib.Path(__file__).resolve().parents[1]
INSTALL = ROOT / 'install'
EXE = INSTALL / 'coopsearch_agent' / 'lib' / 'coopsearch_agent' / 'wmr_node'
SHARE = INSTALL / 'coopsearch_agent' / 'share' / 'coopsearch_agent'

pytestmark = pytest.mark.skipif(not INSTALL.is_dir(), reason='workspace not built (make setup)')


def test_wmr_node_is_where_ros2_run_looks():
    assert EXE.is_file() and os.access(EXE, os.X_OK)
    assert "'console_scripts', 'wmr_node'" in EXE.read_text()  # setup.py's entry point


@pytest.mark.parametrize('rel', ['launch/wmr.launch.py', 'config/wmr_params.yaml'])
def test_launch_and_parameter_files_are_installed(rel):
    path = SHARE / rel
    assert path.exists()
    if rel.endswith('.py'):
        compile(path.read_text(), str(path), 'exec')  # at least valid Python on this machine


def _run(args, timeout=60):
    return subprocess.run(
        [str(EXE), *args], capture_output=True, text=True, timeout=timeout, env=dict(os.environ)
    )


@pytest.mark.system
@pytest.mark.parametrize(
    'arg,name', [('mode:=fast', 'mode'), ('xi0:=-1.0', 'xi0')], ids=['mode', 'xi0']
)
def test_a_bad_parameter_exits_non_zero_naming_it(ros_domain, arg, name):
    proc = _run(['--ros-args', '-p', arg])
    assert proc.returncode != 0
    assert f'parameter {name}' in proc.stderr


@pytest.mark.system
def test_the_installed_node_drives_a_best_effort_base(ros_domain):
    """Start the executable in /agent_3, publish best-effort volatile odometry and a command,
    receive the substep commands the core computes, stop it with Ctrl-C (exit 0)."""
    rclpy = pytest.importorskip('rclpy')
    from geometry_msgs.msg import AccelStamped, TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from coopsearch_agent import coverage_conversions as cconv
    from coopsearch_agent.core import frames
    from coopsearch_agent.core.control.dfl import DflController

    proc = subprocess.Popen(
        [str(EXE), '--ros-args', '-r', '__ns:=/agent_3', '-p', 'substeps:=5'],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    executor = SingleThreadedExecutor(context=context)
    node = rclpy.create_node('fake_base', namespace='/agent_3', context=context)
    executor.add_node(node)
    try:
        odom_qos = QoSProfile(
            depth=10,
            reliability=ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.VOLATILE,
        )
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        odom = node.create_publisher(Odometry, 'odom', odom_qos)
        accel = node.create_publisher(AccelStamped, 'accel_cmd', reliable)
        cmds = []
        node.create_subscription(TwistStamped, 'cmd_vel', cmds.append, reliable)

        def spin():
            executor.spin_once(timeout_sec=0.05)
            assert proc.poll() is None, proc.communicate()[1]

        wait_for(
            lambda: odom.get_subscription_count() >= 1 and accel.get_subscription_count() >= 1,
            30,
            spin,
            'the wmr_node process to match',
        )
        wait_for(lambda: node.count_publishers('cmd_vel') >= 1, 30, spin, 'its cmd_vel')
        t_ns, yaw, u = 5_000_000_000, 0.4, (0.3, -0.2)
        accel.publish(cconv.accel_msg(t_ns, u))  # waits in the node for its odometry
        sent = 0

        def resend_odom():  # best effort: repeat until the commands arrive (same stamp)
            nonlocal sent
            if sent == 0 or not cmds:
                odom.publish(cconv.odom_msg(t_ns, 1.0, 2.0, yaw, 0.0, 0.0))
                sent += 1
            spin()

        wait_for(lambda: len(cmds) >= 5, 30, resend_odom, 'five cmd_vel substeps')
        want = DflController(substeps=5).step(u, frames.yaw_round_trip(yaw), 0.1)
        got = np.array([[m.twist.linear.x, m.twist.angular.z] for m in cmds[:5]])
        np.testing.assert_array_equal(got, want)
        assert [cconv.time_to_ns(m.header.stamp) for m in cmds[:5]] == [
            t_ns + j * 20_000_000 for j in range(5)
        ]
        assert math.isclose(got[0, 0], 0.05)  # the default xi0 of the installed node
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
    assert proc.returncode == 0, err  # Ctrl-C is a clean exit (Jazzy main)
