"""Helpers shared by the tests (importable because test/ is on sys.path).

Importing this module needs no ROS: :class:`Ros` imports rclpy when it is created.
"""

import itertools
import os
import time

import pytest


def wait_for(predicate, timeout_s: float, step=None, what: str = 'condition'):
    """Call ``step()`` until ``predicate()`` holds or the deadline passes (then fail)."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f'timed out after {timeout_s} s waiting for {what}')
        if step is not None:
            step()
        else:
            time.sleep(0.02)


# Domains 1..101 are valid everywhere; a pytest process starts at an offset taken from its pid so
# that two runs on one machine are unlikely to collide, and every test takes the next one.
_DOMAINS = itertools.count((os.getpid() * 7) % 101)


def next_domain() -> int:
    """The DDS domain for the next test (the one allocator: fixtures and system tests use it)."""
    return 1 + next(_DOMAINS) % 101


class Ros:
    """In-process rclpy for one test: a context of its own in ``domain``, its own executor.

    Nodes created with :meth:`node` or handed to :meth:`add` are spun by :meth:`spin` and
    destroyed by :meth:`close` (or at the end of a ``with`` block), so a test leaves nothing
    behind in the default context.
    """

    def __init__(self, domain: int):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self._rclpy = rclpy
        self.domain = domain
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes = []

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def node(self, name: str, namespace: str = ''):
        return self.add(self._rclpy.create_node(name, namespace=namespace, context=self.context))

    def spin(self):
        self.executor.spin_once(timeout_sec=0.02)

    def close(self):
        for n in self.nodes:
            self.executor.remove_node(n)
            n.destroy_node()
        self.nodes.clear()
        self.executor.shutdown()
        self._rclpy.try_shutdown(context=self.context)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
