"""In-process rclpy: each test gets its own context (in its own domain) and executor."""

import pathlib

import pytest
import yaml

rclpy = pytest.importorskip('rclpy')
from rclpy.executors import SingleThreadedExecutor  # noqa: E402


class Ros:
    def __init__(self, domain: int):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes = []

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def node(self, name, namespace=''):
        return self.add(rclpy.create_node(name, namespace=namespace, context=self.context))

    def spin(self):
        self.executor.spin_once(timeout_sec=0.02)

    def close(self):
        for n in self.nodes:
            self.executor.remove_node(n)
            n.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def ros(ros_domain):
    r = Ros(ros_domain)
    yield r
    r.close()


@pytest.fixture
def small_mission(tmp_path) -> pathlib.Path:
    path = tmp_path / 'mission.yaml'
    path.write_text(
        yaml.safe_dump(
            {
                'name': 'node-test',
                'seed': 5,
                'steps': 8,
                'grid': {'width': 16, 'height': 16},
                'targets': {'count': 1, 'regions': [[4, 4, 6, 6]]},
                'agents': {'count': 2, 'start': [[3.0, 0.5, 2], [12.0, 0.5, 2]]},
                'record': {'belief_every': 1},
            }
        )
    )
    return path
