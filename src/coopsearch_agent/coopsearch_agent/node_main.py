"""The Jazzy ``main()`` of every coopsearch node (ros2/demos ``talker.py``), in one place.

Only ``KeyboardInterrupt`` and ``ExternalShutdownException`` end a node quietly; any other error
propagates, so the process exits non-zero.  A node with a ``done`` future (the mission's end) is
spun until it completes, and its result (False: failed) becomes the exit status.
"""

from __future__ import annotations

import os
import signal
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

#: Set by ``coopsearch launch`` in its children's environment: the launcher's pid.
PARENT_ENV = 'COOPSEARCH_LAUNCHER_PID'
#: How long [s] a node that finished waits, at most, for its subscribers to acknowledge what
#: it published last (a subscriber that died cannot: the wait ends then).
ACK_TIMEOUT_S = 5.0


def wait_for_acks(node, timeout_s: float = ACK_TIMEOUT_S) -> list:
    """Wait until every reliable publisher of ``node`` has its messages acknowledged by every
    matched subscriber, ``timeout_s`` [s] at most in all; the topics still waiting then."""
    import time

    from rclpy.duration import Duration

    deadline = time.monotonic() + timeout_s
    late = []
    for pub in list(node.publishers):
        left = max(0.0, deadline - time.monotonic())
        if not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
            late.append(pub.topic_name)
    return late


def die_with_launcher() -> None:
    """When started by ``coopsearch launch`` (``PARENT_ENV`` set), ask the kernel for SIGTERM
    if the launcher dies, even by SIGKILL (Linux ``PR_SET_PDEATHSIG``), so that no node outlives
    it; the node then stops as on a Ctrl-C.  Set here, in the child, rather than in a
    ``preexec_fn``: a fork of a process with threads (the launcher's DDS participant) may only
    exec, and ``preexec_fn`` runs Python in between.  If the launcher died before this line
    (the child's parent is no longer it), the node stops at once."""
    parent = os.environ.get(PARENT_ENV)
    if not parent or not sys.platform.startswith('linux'):
        return
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if str(os.getppid()) != parent:
        os.kill(os.getpid(), signal.SIGTERM)


def offer_liveliness(node, lease_s: float):
    """The ``alive`` writer of an agent's node (in its namespace), with the mission's
    ``timing.liveliness_lease_s``: never published, its DDS liveliness tells a lockstep
    simulator that the process lives (``timing.failure: liveliness``;
    ``coopsearch_sim.liveliness_watch``)."""
    from std_msgs.msg import Empty

    from coopsearch_agent import qos, topics

    return qos.publisher(node, Empty, topics.ALIVE, qos.with_liveliness(qos.CLOCK, lease_s))


def run(node_class, args=None) -> int:
    die_with_launcher()
    rclpy.init(args=args)
    node = executor = None
    ok = True
    try:
        node = node_class()
        done = getattr(node, 'done', None)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        if done is None:
            executor.spin()
        else:
            executor.spin_until_future_complete(done)
            ok = done.result() is not False if done.done() else True
            if done.done():  # the mission is over: its last messages reach their readers
                late = wait_for_acks(node)
                if late:
                    node.get_logger().warning(
                        f'left before every subscriber acknowledged {late} '
                        f'({ACK_TIMEOUT_S} s): a subscriber may have died'
                    )
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0 if ok else 1


def declare_int(
    node, name: str, default: int, lo: int, hi: int, description: str, read_only: bool = True
) -> int:
    """Declare an integer parameter in ``[lo, hi]`` with its description; returns its value."""
    from rcl_interfaces.msg import IntegerRange, ParameterDescriptor

    descriptor = ParameterDescriptor(
        description=description,
        integer_range=[IntegerRange(from_value=lo, to_value=hi, step=1)],
        read_only=read_only,
    )
    return node.declare_parameter(name, default, descriptor).value


def declare_value(node, name: str, default, description: str, read_only: bool = True):
    """Declare a string or boolean parameter with its description; returns its value."""
    from rcl_interfaces.msg import ParameterDescriptor

    descriptor = ParameterDescriptor(description=description, read_only=read_only)
    return node.declare_parameter(name, default, descriptor).value


def declare_sim_parameters(node, what: str, example: str) -> tuple[str, int, int]:
    """The parameters every lockstep simulator node shares; returns ``(mission_file,
    extra_subscribers, status_subscribers)``.  ``what`` names the mission kind and ``example``
    a mission file for the error when ``mission_file`` is missing."""
    mission_file = declare_value(node, 'mission_file', '', f'{what} mission YAML')
    extra = declare_int(
        node,
        'extra_subscribers',
        0,
        0,
        16,
        'subscribers besides the agents (e.g. a recorder) to wait for before the start',
    )
    status_extra = declare_int(
        node,
        'status_subscribers',
        0,
        0,
        16,
        "subscribers of /mission/status only (the launcher's progress display) to wait for",
    )
    declare_value(
        node, 'exit_on_done', True, 'shut the node down when the mission ends', read_only=False
    )
    if not mission_file:
        raise ValueError(f'parameter mission_file is required (-p mission_file:={example})')
    return mission_file, extra, status_extra
