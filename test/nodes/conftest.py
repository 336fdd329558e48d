"""In-process rclpy: each test gets its own context (in its own domain) and executor."""

import pathlib

import pytest
import yaml
from sim_fakes import UNHEARD
from testing_utils import Ros

pytest.importorskip('rclpy')


@pytest.fixture
def ros(ros_domain):
    with Ros(ros_domain) as r:
        yield r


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
                'timing': {'failure': UNHEARD},
            }
        )
    )
    return path
