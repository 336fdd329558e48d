"""The in-process coverage runner reads a robot's odometry exactly as the nodes read the
simulator's Odometry message (the quaternion round trip included), so both drivers see the
same bits."""

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from coopsearch_agent import coverage_conversions as cconv
from coopsearch_agent import wmr_conversions as wconv
from coopsearch_agent.core import frames
from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_sim.core.coverage_world import CoverageWorld
from coopsearch_tools.coverage_runner import odometry_view

pytestmark = pytest.mark.node


def test_runner_view_equals_the_nodes_view_of_the_message():
    world = CoverageWorld(
        parse_mission(
            {
                'grid': {'width': 10, 'height': 10, 'resolution_m': 10.0},
                'targets': {'count': 1, 'region_size': 3},
                'agents': {'count': 1},
                'record': {'belief_every': 1},
                'coverage': {'service_count': 2, 'kinds': ['unicycle', 'double_integrator']},
            }
        )
    )
    thetas = np.random.default_rng(1).uniform(-np.pi, np.pi, 200)
    # the property matters only where the round trip changes bits
    assert any(frames.yaw_round_trip(float(t)) != float(t) for t in thetas)
    for k, theta in enumerate(thetas):
        world.theta[0], world.speed[0] = theta, 0.3 + k * 1e-3
        world.vel[1] = (0.1 * k, -0.2)
        for j in world.ids:
            msg = cconv.odom_msg(0, *world.odometry(j))
            p, v, yaw = odometry_view(world, j)
            service = cconv.odom_view(msg)
            assert_array_equal(p, service.position)
            assert_array_equal(v, service.velocity)
            assert yaw == service.yaw
            if j == world.ids[0]:
                assert yaw == wconv.odom_from_msg(msg).yaw  # what wmr_node steps with
