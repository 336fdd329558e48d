"""The chapter 2-3 agent's MarkerArray (coopsearch_agent.markers) and its publication by the
agent node.

Expected values come from the grid convention (cell ``(i, j)`` = flat index ``i W + j`` covers
``[j, j + 1) x [i, i + 1)`` cells, its centre at ``+ 0.5``; metres = cells * resolution, the
OccupancyGrid's origin at 0), from the heading convention of AgentState (yaw = ``2 pi h / n``)
and from footprint blocks worked out by hand, not from the functions under test."""

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from testing_utils import wait_for
from visualization_msgs.msg import Marker, MarkerArray

from coopsearch_agent import conversions as conv
from coopsearch_agent import markers as mk
from coopsearch_agent import qos
from coopsearch_agent.core.frames import yaw_from_quaternion
from coopsearch_agent.core.types import Decision, Found, Reading, Share
from coopsearch_msgs.msg import AgentAction, AgentState, SensorReading, TeamInbox, TeamShare

RES = 2.5  # [m/cell]: not 1, so a position left in cells shows
DT = 0.5
W = 16  # grid width [cells]
NH = 8
NAMESPACES = ['pose', 'label', 'plan', 'footprint', 'found', 'regions']


def build(
    agent_id=2,
    step=6,
    pose=(3.0, 0.5, 2),
    plan=((3.0, 2.5), (4.5, 4.0)),
    footprint=(2, 3, 18, 19),
    found=(),
    regions=((4, 4, 6, 6),),
):
    return mk.agent_markers(
        agent_id, step, pose, NH, plan, footprint, found, regions, W, RES, DT
    ).markers


def by_ns(markers):
    return {m.ns: m for m in markers}


def xy(points):
    return [(p.x, p.y) for p in points]


def test_one_marker_per_namespace_with_the_agent_id_in_frame_map_stamped_at_the_step():
    markers = build(agent_id=2, step=6, found=(53,))
    assert [(m.ns, m.id) for m in markers] == [(ns, 2) for ns in NAMESPACES]
    for m in markers:
        assert m.header.frame_id == 'map'
        assert m.header.stamp == Time(sec=3, nanosec=0)  # step 6 * 0.5 s
        assert m.lifetime.sec == 0 and m.lifetime.nanosec == 0  # until replaced
        assert m.action == Marker.ADD, m.ns
    types = {m.ns: m.type for m in markers}
    assert types == {
        'pose': Marker.ARROW,
        'label': Marker.TEXT_VIEW_FACING,
        'plan': Marker.LINE_STRIP,
        'footprint': Marker.LINE_STRIP,
        'found': Marker.SPHERE_LIST,
        'regions': Marker.LINE_LIST,
    }


@pytest.mark.parametrize('heading', [0, 1, 2, 5, 7])
def test_the_arrow_is_the_pose_in_metres_and_the_heading_of_agent_state(heading):
    arrow = by_ns(build(pose=(3.25, 7.5, heading)))['pose']
    assert (arrow.pose.position.x, arrow.pose.position.y) == (3.25 * RES, 7.5 * RES)
    q = arrow.pose.orientation
    yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w)
    assert math.isclose(
        math.remainder(yaw - heading * 2 * math.pi / NH, 2 * math.pi), 0.0, abs_tol=1e-12
    )
    # the same pose as the AgentState the agent publishes at that step
    state = conv.state_msg(2, 6, 3.25, 7.5, heading, NH, 3.0, 2, RES, DT)
    assert (state.pose.x, state.pose.y) == (arrow.pose.position.x, arrow.pose.position.y)


def test_the_plan_is_the_path_the_agent_publishes():
    plan = ((3.0, 2.5), (4.5, 4.0), (6.0, 4.0))
    line = by_ns(build(pose=(3.0, 0.5, 2), plan=plan))['plan']
    assert xy(line.points) == [(3.0 * RES, 0.5 * RES), (7.5, 6.25), (11.25, 10.0), (15.0, 10.0)]
    d = Decision(6, 0, (0, 0, 0), plan, 0.0, (), Share(2, 6, 3.0, 0.5, 2))
    path = conv.plan_path(d, 3.0, 0.5, RES, DT)
    assert xy(line.points) == [(p.pose.position.x, p.pose.position.y) for p in path.poses]


@pytest.mark.parametrize(
    'cells,corners',
    [
        # a 2 x 2 block, columns 2-3 and rows 0-1: x in [2, 4], y in [0, 2] cells
        pytest.param((2, 3, 18, 19), [(2, 0), (4, 0), (4, 2), (2, 2), (2, 0)], id='2x2'),
        # one cell (i, j) = (3, 5): q = 3 * 16 + 5
        pytest.param((53,), [(5, 3), (6, 3), (6, 4), (5, 4), (5, 3)], id='1x1'),
        # a 3 x 3 block clipped at the west edge: columns 0-1 of rows 4-6
        pytest.param(
            (64, 65, 80, 81, 96, 97), [(0, 4), (2, 4), (2, 7), (0, 7), (0, 4)], id='clipped'
        ),
    ],
)
def test_the_footprint_outlines_the_cells_the_sensor_reads(cells, corners):
    foot = by_ns(build(footprint=cells))['footprint']
    assert xy(foot.points) == [(c * RES, r * RES) for c, r in corners]


def test_the_footprint_of_the_motion_model_at_a_pose():
    """The cells the node passes in: the motion model's block at (3.3, 0.5) of a 2-cell
    footprint is columns 2-3 (floor(3.3 - 1 + 0.5) = 2), rows 0-1."""
    from coopsearch_agent.core.search.motion import MotionModel

    motion = MotionModel(width=W, height=W, speed=2.0, n_headings=NH, turn_steps=1, footprint=2)
    foot = by_ns(build(footprint=motion.footprint_cells(3.3, 0.5)))['footprint']
    assert xy(foot.points)[:4] == [(5.0, 0.0), (10.0, 0.0), (10.0, 5.0), (5.0, 5.0)]


def test_found_targets_sit_in_their_occupancy_grid_cells():
    cells = [0, 53, 255]  # (0, 0), (3, 5), (15, 15)
    found = by_ns(build(found=cells))['found']
    assert xy(found.points) == [
        (0.5 * RES, 0.5 * RES),
        (5.5 * RES, 3.5 * RES),
        (15.5 * RES, 15.5 * RES),
    ]
    grid = conv.occupancy_grid(0, np.ones((W, W)), RES, DT)
    info = grid.info
    for q, p in zip(cells, found.points):
        col = int((p.x - info.origin.position.x) / info.resolution)
        row = int((p.y - info.origin.position.y) / info.resolution)
        assert row * info.width + col == q


def test_regions_are_outlined_and_empty_markers_are_deleted_not_sent_empty():
    regions = by_ns(build(regions=((4, 4, 6, 6), (0, 10, 2, 3))))['regions']
    pts = xy(regions.points)
    assert len(pts) == 16  # four segments of two points per region
    assert pts[:8] == [
        (10.0, 10.0),
        (25.0, 10.0),
        (25.0, 10.0),
        (25.0, 25.0),
        (25.0, 25.0),
        (10.0, 25.0),
        (10.0, 25.0),
        (10.0, 10.0),
    ]
    assert {p for p in pts[8:]} == {(0.0, 25.0), (5.0, 25.0), (5.0, 32.5), (0.0, 32.5)}
    none = by_ns(build(found=(), regions=(), footprint=()))
    for ns in ('found', 'regions', 'footprint'):
        assert none[ns].action == Marker.DELETE and (none[ns].ns, none[ns].id) == (ns, 2)
    assert by_ns(build(found=[7]))['found'].action == Marker.ADD


def test_ids_are_stable_across_steps_and_agents_apart():
    early = build(agent_id=1, step=0, pose=(1.0, 1.0, 0), found=())
    late = build(agent_id=1, step=40, pose=(9.0, 3.0, 4), found=(3, 9))
    assert [(m.ns, m.id) for m in early] == [(m.ns, m.id) for m in late]
    team = [build(agent_id=i) for i in (1, 2, 3)]
    keys = {(m.ns, m.id) for arr in team for m in arr}
    assert len(keys) == 3 * len(NAMESPACES)
    colours = {(a[0].color.r, a[0].color.g, a[0].color.b) for a in team}
    assert len(colours) == 3


# ----------------------------------------------------------------------------- the node


class Driver:
    """Feeds agent 1 its step inputs (as the simulator would) and collects its markers."""

    def __init__(self, ros, mission):
        self.res, self.dt = mission.grid.resolution_m, mission.timing.dt_s
        self.nh = mission.agents.n_headings
        n = ros.node('driver', namespace='/agent_1')
        self.state = n.create_publisher(AgentState, 'sim/state', qos.STEP)
        self.reading = n.create_publisher(SensorReading, 'sim/reading', qos.STEP)
        self.inbox = n.create_publisher(TeamInbox, 'comms/inbox', qos.STEP)
        self.markers, self.states = [], []
        n.create_subscription(MarkerArray, 'markers', self.markers.append, qos.LATCHED)
        n.create_subscription(AgentState, 'state', self.states.append, qos.STEP)
        n.create_subscription(AgentAction, 'action', lambda m: None, qos.STEP)
        n.create_subscription(TeamShare, 'comms/outbox', lambda m: None, qos.STEP)

    def step(self, k, x, y, h, cells, shares=()):
        self.state.publish(conv.state_msg(1, k, x, y, h, self.nh, 2.0, 2, self.res, self.dt))
        reading = Reading(1, k, k + 1, x, y, h, np.asarray(cells), np.zeros(len(cells), int))
        self.reading.publish(conv.reading_msg(reading, self.res, self.dt, self.nh))
        msgs = [conv.share_msg(s, self.res, self.dt, self.nh, 2.0, 2) for s in shares]
        self.inbox.publish(conv.inbox_msg(1, k, msgs, self.dt))


@pytest.mark.node
def test_the_node_publishes_its_state_as_markers_at_every_step(ros, small_mission):
    from rclpy.parameter import Parameter

    from coopsearch_agent.agent_node import AgentNode

    agent = ros.add(
        AgentNode(
            context=ros.context,
            namespace='/agent_1',
            parameter_overrides=[
                Parameter('agent_id', value=1),
                Parameter('mission_file', value=str(small_mission)),
            ],
        )
    )
    drv = Driver(ros, agent.mission)
    wait_for(
        lambda: any(s.mode == AgentState.MODE_READY for s in drv.states), 10, ros.spin, 'READY'
    )
    # a teammate's share at step 1 says it found target 1 in cell (5, 6): q = 5 * 16 + 6
    found = Found(target_id=1, cell=86, probability=0.95, step=0, agent_id=2)
    teammate = Share(2, 0, 12.0, 0.5, 2, found=(found,))
    poses = [(3.0, 0.5, 2), (3.0, 2.5, 2), (4.0, 4.0, 1)]
    footprints = [[2, 3, 18, 19], [34, 35, 50, 51], [51, 52, 67, 68]]
    for k, (pose, cells) in enumerate(zip(poses, footprints)):
        drv.step(k, *pose, cells, [teammate] if k == 1 else [])
        # one array per step: wait for this step's before sending the next (latched, depth 1)
        wait_for(lambda: len(drv.markers) == k + 1, 10, ros.spin, f'the markers of step {k}')
    res = agent.mission.grid.resolution_m
    keys = [[(m.ns, m.id) for m in arr.markers] for arr in drv.markers]
    assert keys == [[(ns, 1) for ns in NAMESPACES]] * 3
    for k, (arr, (x, y, h)) in enumerate(zip(drv.markers, poses)):
        m = by_ns(arr.markers)
        assert all(mm.header.frame_id == 'map' for mm in arr.markers)
        assert conv.stamp(k, agent.mission.timing.dt_s) == m['pose'].header.stamp
        assert (m['pose'].pose.position.x, m['pose'].pose.position.y) == (x * res, y * res)
        q = m['pose'].pose.orientation
        assert math.isclose(yaw_from_quaternion(q.x, q.y, q.z, q.w), h * 2 * math.pi / 8)
        assert xy(m['plan'].points)[0] == (x * res, y * res) and len(m['plan'].points) >= 2
        # the region of the mission file, [4, 4, 6, 6]
        assert set(xy(m['regions'].points)) == {
            (4 * res, 4 * res),
            (10 * res, 4 * res),
            (10 * res, 10 * res),
            (4 * res, 10 * res),
        }
    first, second = by_ns(drv.markers[0].markers), by_ns(drv.markers[1].markers)
    assert xy(first['footprint'].points)[:4] == [
        (2 * res, 0.0),
        (4 * res, 0.0),
        (4 * res, 2 * res),
        (2 * res, 2 * res),
    ]
    assert first['found'].action == Marker.DELETE  # nothing found yet
    assert second['found'].action == Marker.ADD
    assert xy(second['found'].points) == [(6.5 * res, 5.5 * res)]
    assert agent.drop_count == 0
