"""The service agent node against a fake simulator and a fake search agent (real rclpy)."""

import enum

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import AccelStamped, Point
from nav_msgs.msg import Odometry
from numpy.testing import assert_array_equal
from rclpy.parameter import Parameter
from testing_utils import wait_for
from visualization_msgs.msg import MarkerArray

from coopsearch_agent import conversions as conv
from coopsearch_agent import coverage_conversions as cconv
from coopsearch_agent import qos
from coopsearch_agent.core.belief.scenario import layer_names
from coopsearch_agent.core.coverage.service import (
    ServiceCore,
    prior_maps,
    real_target_layers,
    service_params,
)
from coopsearch_agent.core.grid import cells_outline
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.mission_io import load_mission
from coopsearch_agent.service_node import ServiceNode
from coopsearch_msgs.msg import AgentState, BeliefMap, CoverageTick

pytestmark = pytest.mark.node

DT_NS = 100_000_000
ID = 3  # the first service agent after two search agents


@pytest.fixture
def coverage_mission(tmp_path):
    path = tmp_path / 'coverage.yaml'
    path.write_text(
        yaml.safe_dump(
            {
                'seed': 2,
                'steps': 20,
                'grid': {'width': 12, 'height': 10, 'resolution_m': 10.0},
                'targets': {'count': 2, 'region_size': 4},
                'agents': {'count': 2, 'speed': 2.0, 'phi_deg': 15.0, 'n_headings': 24},
                'record': {'belief_every': 1},
                'coverage': {
                    'service_count': 3,
                    'sigma_m': 20.0,
                    'search_start_s': 0.2,
                    'decision_period_s': 0.1,
                    'duration_s': 1.0,
                },
            }
        )
    )
    return path


class FakeSim:
    """Publishes a service agent's odom and ticks and a search agent's belief; records what
    the service agent answers."""

    def __init__(self, ros):
        self.ros = ros
        n = ros.node('fake_sim')
        ns = f'/agent_{ID}'
        self.odom = n.create_publisher(Odometry, f'{ns}/odom', qos.STEP)
        self.tick = n.create_publisher(CoverageTick, f'{ns}/coverage/tick', qos.STEP)
        self.belief = n.create_publisher(BeliefMap, '/agent_1/belief', qos.LATCHED)
        self.accels, self.states = [], []
        n.create_subscription(AccelStamped, f'{ns}/accel_cmd', self.accels.append, qos.STEP)
        n.create_subscription(AgentState, f'{ns}/state', self.states.append, qos.STEP)

    def send(self, k, pos, vel, heard_ids=(), heard=(), map_step=-1, source=0):
        self.odom.publish(cconv.odom_msg(k * DT_NS, pos[0], pos[1], 0.0, vel[0], vel[1]))
        self.tick.publish(cconv.tick_msg(k * DT_NS, k, map_step, source, heard_ids, heard))


def make_service(ros, mission_file):
    overrides = [
        Parameter('agent_id', value=ID),
        Parameter('mission_file', value=str(mission_file)),
    ]
    return ros.add(
        ServiceNode(context=ros.context, namespace=f'/agent_{ID}', parameter_overrides=overrides)
    )


def _ready(ros, sim, node):
    wait_for(lambda: node.mode == AgentState.MODE_READY, 10, ros.spin, 'READY')
    wait_for(lambda: sim.states, 10, ros.spin, 'the READY heartbeat')


def _accel(msg):
    return np.array([msg.accel.linear.x, msg.accel.linear.y])


def test_commands_are_the_cores_with_the_named_snapshot(ros, coverage_mission):
    sim = FakeSim(ros)
    node = make_service(ros, coverage_mission)
    _ready(ros, sim, node)
    m = resolve(load_mission(coverage_mission))
    core = ServiceCore(service_params(m), ID, prior_maps(m))
    pos, vel = np.array([35.0, 42.0]), np.array([0.5, -0.25])
    heard_ids, heard = (4,), np.array([[80.0, 60.0]])
    # tick 0 on the prior
    sim.send(0, pos, vel, heard_ids, heard)
    wait_for(lambda: len(sim.accels) == 1, 10, ros.spin, 'accel of tick 0')
    want = core.command(pos, vel, heard_ids, heard)
    assert_array_equal(_accel(sim.accels[0]), want.accel)
    assert cconv.time_to_ns(sim.accels[0].header.stamp) == 0
    # tick 1 names search agent 1's snapshot of step 0: the tick waits until it is in
    names = layer_names(m)
    layers = np.random.default_rng(0).random((len(names), 10, 12)).astype(np.float32) * 0.01
    sim.send(1, pos, vel, heard_ids, heard, map_step=0, source=1)
    for _ in range(20):
        ros.spin()
    assert len(sim.accels) == 1  # no command before the snapshot
    sim.belief.publish(conv.belief_msg(1, 0, 7, layers, names, 10.0, 1.0))
    wait_for(lambda: len(sim.accels) == 2, 10, ros.spin, 'accel of tick 1')
    core.set_maps(0, real_target_layers(layers, names))
    assert_array_equal(_accel(sim.accels[1]), core.command(pos, vel, heard_ids, heard).accel)
    assert node.core.map_step == 0 and not node.dropped


@pytest.mark.parametrize(
    'corrupt, why',
    [
        pytest.param(
            lambda odom, tick: setattr(odom.pose.pose.position, 'x', float('nan')),
            'odom: odom pose is not finite',
            id='nan-odom',
        ),
        pytest.param(
            lambda odom, tick: (tick.heard_ids.append(ID), tick.heard_positions.append(Point())),
            'inconsistent tick',
            id='hears-itself',
        ),
        pytest.param(
            lambda odom, tick: tick.heard_ids.append(7),
            'heard ids but 0 positions',
            id='ids-without-positions',
        ),
    ],
)
def test_bad_input_is_dropped_by_name_and_no_command_goes_out(ros, coverage_mission, corrupt, why):
    sim = FakeSim(ros)
    node = make_service(ros, coverage_mission)
    _ready(ros, sim, node)
    odom = cconv.odom_msg(0, 30.0, 30.0, 0.0, 0.0, 0.0)
    tick = cconv.tick_msg(0, 0, -1, 0, (), ())
    corrupt(odom, tick)
    sim.odom.publish(odom)
    sim.tick.publish(tick)
    wait_for(lambda: node.dropped, 10, ros.spin, 'the drop')
    assert [d for d in node.last_drop.values() if why in d], node.last_drop
    assert all(isinstance(w, enum.Enum) for _, w in node.dropped)  # a fixed set of keys
    for _ in range(20):
        ros.spin()
    assert sim.accels == [] and node.next_tick == 0
    # the good input of the same tick is still taken
    sim.send(0, (30.0, 30.0), (0.0, 0.0))
    wait_for(lambda: len(sim.accels) == 1, 10, ros.spin, 'accel after the bad input')


def test_a_wrong_agent_id_is_refused_at_start(ros, coverage_mission):
    overrides = [
        Parameter('agent_id', value=1),
        Parameter('mission_file', value=str(coverage_mission)),
    ]
    with pytest.raises(ValueError, match=r'agent_id must be a service agent id in \[3, 5\]'):
        ServiceNode(context=ros.context, parameter_overrides=overrides)


def test_markers_show_the_robot_its_cell_and_centroid_every_markers_every_steps(
    ros, coverage_mission
):
    sim = FakeSim(ros)
    arrays = []
    sim.ros.node('viewer').create_subscription(
        MarkerArray, f'/agent_{ID}/coverage/markers', arrays.append, qos.LATCHED
    )
    overrides = [
        Parameter('agent_id', value=ID),
        Parameter('mission_file', value=str(coverage_mission)),
        Parameter('markers_every', value=2),
    ]
    node = ros.add(
        ServiceNode(context=ros.context, namespace=f'/agent_{ID}', parameter_overrides=overrides)
    )
    _ready(ros, sim, node)
    m = resolve(load_mission(coverage_mission))
    core = ServiceCore(service_params(m), ID, prior_maps(m))
    heard_ids, heard = (4, 5), np.array([[80.0, 60.0], [20.0, 85.0]])
    poses = [np.array([35.0, 42.0]), np.array([36.0, 41.5]), np.array([38.5, 40.0])]
    for k, pos in enumerate(poses):
        sim.send(k, pos, (0.5, -0.25), heard_ids, heard)
        wait_for(lambda k=k: len(sim.accels) == k + 1, 10, ros.spin, f'accel of tick {k}')
    wait_for(lambda: len(arrays) == 2, 10, ros.spin, 'the markers of ticks 0 and 2')
    for _ in range(20):
        ros.spin()
    assert len(arrays) == 2  # none at tick 1
    for array, k in zip(arrays, (0, 2)):
        cmd = core.command(poses[k], (0.5, -0.25), heard_ids, heard)
        by_ns = {mk.ns: mk for mk in array.markers}
        assert list(by_ns) == list(cconv.NAMESPACES)
        for mk in array.markers:
            assert mk.id == ID and mk.header.frame_id == 'map'
            assert cconv.time_to_ns(mk.header.stamp) == k * DT_NS
            assert mk.lifetime.sec == 0 and mk.lifetime.nanosec == 0
        pose = by_ns['coverage_pose'].pose.position
        assert (pose.x, pose.y) == tuple(poses[k])
        centroid = by_ns['coverage_centroid'].pose.position
        assert (centroid.x, centroid.y) == tuple(cmd.centroid)
        goal = [(p.x, p.y) for p in by_ns['coverage_goal'].points]
        assert goal == [tuple(poses[k]), tuple(cmd.centroid)]
        cell = by_ns['coverage_cell']
        got = np.array([[p.x, p.y] for p in cell.points]).reshape(-1, 2, 2)
        assert_array_equal(got, cells_outline(cmd.cells, (10, 12)) * 10.0)
        assert len(got) >= 4
        # the outline encloses the cell: every cell centre of it lies within its bounds
        centres = np.stack([cmd.cells % 12 + 0.5, cmd.cells // 12 + 0.5], axis=1) * 10.0
        lo, hi = got.reshape(-1, 2).min(axis=0), got.reshape(-1, 2).max(axis=0)
        assert np.all((centres > lo) & (centres < hi))
    # the robot moved: the arrays differ, marker by marker in the same (ns, id)
    assert arrays[0].markers[0].pose.position.x != arrays[1].markers[0].pose.position.x


def test_markers_every_zero_sends_none(ros, coverage_mission):
    sim = FakeSim(ros)
    arrays = []
    sim.ros.node('viewer').create_subscription(
        MarkerArray, f'/agent_{ID}/coverage/markers', arrays.append, qos.LATCHED
    )
    overrides = [
        Parameter('agent_id', value=ID),
        Parameter('mission_file', value=str(coverage_mission)),
        Parameter('markers_every', value=0),
    ]
    node = ros.add(
        ServiceNode(context=ros.context, namespace=f'/agent_{ID}', parameter_overrides=overrides)
    )
    _ready(ros, sim, node)
    sim.send(0, (35.0, 42.0), (0.0, 0.0))
    wait_for(lambda: len(sim.accels) == 1, 10, ros.spin, 'accel of tick 0')
    for _ in range(20):
        ros.spin()
    assert arrays == []
