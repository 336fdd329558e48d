"""Chapter 6 messages <-> the vorsearch cores' values (coopsearch_agent.vorsearch_conversions,
coopsearch_sim.vorsearch_conversions, the bag readers of coopsearch_tools.vorsearch_outputs).

The point of these messages is `coopsearch launch` = `coopsearch run`: every number an agent or
the simulator acts on must cross its message bit for bit, and the in-process runner must read
odometry exactly as the node does.  So: every writer/reader pair round-trips exactly (hypothesis
over float64, signed zeros included), the runner's odometry view equals the node's reading of
the simulator's Odometry byte for byte, the launch-side readers rebuild the runner's records,
and every reader refuses a malformed field with a ConversionError naming it.  The markers are
checked against a brute-force V'_i and the circle's geometry, not against the code under test.
"""

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from hypothesis import given, settings
from hypothesis import strategies as st
from visualization_msgs.msg import Marker

from coopsearch_agent import coverage_conversions as cconv
from coopsearch_agent import vorsearch_conversions as vconv
from coopsearch_agent import wmr_conversions as wconv
from coopsearch_agent.conversions import ConversionError
from coopsearch_agent.core.coverage.voronoi import GridSpec
from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_agent.core.vorsearch.agent import VorSearchAgentCore, vorsearch_params
from coopsearch_agent.core.vorsearch.control import Mode
from coopsearch_msgs.msg import MissionStatus
from coopsearch_sim import vorsearch_conversions as sconv
from coopsearch_sim.core import vorsearch_world as vw
from coopsearch_sim.vorsearch_mission import ScanRecord, vorsearch_setup
from coopsearch_tools import vorsearch_outputs as vout
from coopsearch_tools import vorsearch_runner as vrun

DT_NS = 100_000_000
GRID = GridSpec(6, 8, 0.25)  # 6 rows, 8 cols of 0.25 m
F64 = st.floats(allow_nan=False, allow_infinity=False, width=64)
XY = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


def _bits(*values) -> bytes:
    return np.array(values, dtype=np.float64).tobytes()


# ----------------------------------------------------------------------------- prior


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.0, 1e300, allow_nan=False, width=64), min_size=48, max_size=48))
def test_the_prior_crosses_its_message_bit_for_bit(values):
    phi = np.array(values).reshape(6, 8)
    msg = vconv.prior_msg(phi, GRID, 0.1, 'gaussians', [[0.5, 1.25], [1.0, 0.0]])
    assert (msg.rows, msg.cols, msg.cell_m, msg.phi_star, msg.scenario) == (
        6, 8, 0.25, 0.1, 'gaussians'
    )  # fmt: skip
    assert msg.header.frame_id == 'map' and msg.header.stamp == Time(sec=0, nanosec=0)
    assert [(p.x, p.y) for p in msg.centres] == [(0.5, 1.25), (1.0, 0.0)]
    back = vconv.prior_from_msg(msg, GRID)
    assert back.shape == (6, 8) and back.tobytes() == phi.tobytes()
    assert list(msg.phi)[9] == phi[1, 1]  # row-major: index r * cols + c


@pytest.mark.parametrize(
    'change, why',
    [
        (lambda m: setattr(m, 'rows', 7), r'grid 7 x 8 of 0.25 m cells, expected 6 x 8'),
        (lambda m: setattr(m, 'cell_m', 0.5), r'expected 6 x 8 of 0.25 m'),
        (lambda m: setattr(m, 'phi', m.phi[:-1]), r'phi has 47 values for 48 cells'),
        (lambda m: m.phi.__setitem__(3, float('nan')), r'finite and >= 0'),
        (lambda m: m.phi.__setitem__(3, -1e-300), r'finite and >= 0'),
    ],
    ids=['rows', 'cell', 'length', 'nan', 'negative'],
)
def test_a_malformed_prior_is_refused_by_name(change, why):
    msg = vconv.prior_msg(np.ones((6, 8)), GRID, 0.1, 'uniform')
    change(msg)
    with pytest.raises(ConversionError, match=why):
        vconv.prior_from_msg(msg, GRID)


def test_the_agents_conflict_stream_is_the_worlds():
    assert vconv.CONFLICT_STREAM == vw.STREAM_CONFLICT
    want = np.random.default_rng([7, vw.STREAM_CONFLICT, 3]).random(5)
    assert np.array_equal(vconv.conflict_rng(7, 3).random(5), want)


# ----------------------------------------------------------------------------- odometry, tick


def _odom_world(kinds):
    prm = vorsearch_params(parse_mission({'vorsearch': {'enabled': True}}).vorsearch)
    pos = [[1.0 + 3.0 * k, 2.0] for k in range(len(kinds))]
    return vw.VorSearchWorld(prm, vw.uniform_density(prm.grid, 1.0), pos, kinds=kinds)


@settings(max_examples=200, deadline=None)
@given(F64, F64, F64, F64)
def test_the_runner_reads_odometry_as_the_node_does_byte_for_byte(x, y, vx, vy):
    world = _odom_world(['double_integrator'])
    world.positions[0], world.velocities[0] = (x, y), (vx, vy)
    msg = cconv.odom_msg(3 * DT_NS, *world.odometry(0))
    # the simulator's double-integrator odometry (yaw 0) is the message the world describes
    assert msg == sconv.odom_msg(3 * DT_NS, (x, y), (vx, vy))
    view = cconv.odom_view(msg)
    p, v, yaw = vrun.odometry_view(world, 0)
    assert view.stamp_ns == 3 * DT_NS and view.yaw == yaw == 0.0
    assert view.position.tobytes() == p.tobytes() == _bits(x, y)
    assert view.velocity.tobytes() == v.tobytes()
    # a double integrator's twist is its map-frame velocity (yaw 0): only a -0.0 may turn +0.0
    assert np.array_equal(v, [vx, vy])


@settings(max_examples=200, deadline=None)
@given(XY, XY, st.floats(-10.0, 10.0), st.floats(-0.5, 0.5))
def test_a_wheeled_robots_odometry_reads_as_its_agent_and_wmr_node_read_it(x, y, theta, speed):
    """The unicycle's heading crosses a quaternion, which changes its bits: the runner must see
    the yaw the agent node (cconv.odom_view) and the wmr_node (wconv.odom_from_msg) see."""
    world = _odom_world(['double_integrator', 'unicycle'])
    world.positions[1], world.theta[1], world.speed[1] = (x, y), theta, speed
    msg = cconv.odom_msg(5 * DT_NS, *world.odometry(1))
    view, wmr = cconv.odom_view(msg), wconv.odom_from_msg(msg)
    p, v, yaw = vrun.odometry_view(world, 1)
    assert view.position.tobytes() == p.tobytes() == _bits(x, y)
    assert view.velocity.tobytes() == v.tobytes()
    assert yaw == view.yaw == wmr.yaw and wmr.v == speed
    # the body-frame twist is the forward speed: the map-frame velocity runs along the heading
    assert v == pytest.approx([speed * math.cos(theta), speed * math.sin(theta)], abs=1e-15)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(XY, XY), min_size=0, max_size=4), st.integers(0, 10**6))
def test_a_tick_carries_the_teammates_positions_exactly(points, step):
    ids = [2 + k for k in range(len(points))]
    msg = sconv.tick_msg(step * DT_NS, step, ids, np.array(points).reshape(-1, 2))
    assert (msg.tick, msg.map_step, msg.map_source) == (step, -1, 0)
    view = vconv.tick_view(msg, 1, 6, DT_NS)
    mates = vconv.teammates(view)
    assert list(mates) == ids
    for j, (px, py) in zip(ids, points):
        assert mates[j].tobytes() == _bits(px, py)


@pytest.mark.parametrize(
    'ids, positions, stamp, why',
    [
        ([2, 3], [(0, 0), (1, 1)], 2 * DT_NS + 1, 'is not tick 2'),
        ([1, 3], [(0, 0), (1, 1)], 2 * DT_NS, r'other than 1, got \[1, 3\]'),
        ([2, 7], [(0, 0), (1, 1)], 2 * DT_NS, r'in \[1, 6\]'),
        ([3, 2], [(0, 0), (1, 1)], 2 * DT_NS, 'distinct and ascending'),
        ([2, 2], [(0, 0), (1, 1)], 2 * DT_NS, 'distinct and ascending'),
        ([2, 3], [(0, 0)], 2 * DT_NS, '2 heard ids but 1 positions'),
        ([2], [(math.inf, 0)], 2 * DT_NS, 'not finite'),
    ],
    ids=['stamp', 'itself', 'range', 'order', 'twice', 'lengths', 'inf'],
)
def test_a_malformed_tick_is_refused_by_name(ids, positions, stamp, why):
    msg = cconv.tick_msg(stamp, 2, -1, 0, [], [])
    msg.heard_ids = ids
    msg.heard_positions = [Point(x=float(x), y=float(y)) for x, y in positions]
    with pytest.raises(ConversionError, match=why):
        vconv.tick_view(msg, 1, 6, DT_NS)


@settings(max_examples=60, deadline=None)
@given(F64, F64, st.integers(0, 10**6))
def test_the_simulator_reads_an_agents_command_exactly(ux, uy, step):
    stamp, u = sconv.accel_value(cconv.accel_msg(step * DT_NS, (ux, uy)))
    assert stamp == step * DT_NS and _bits(*u) == _bits(ux, uy)


@pytest.mark.parametrize(
    'change, why',
    [
        (lambda m: setattr(m.accel.linear, 'y', float('nan')), 'not finite'),
        (lambda m: setattr(m.header, 'frame_id', 'odom'), 'wrong frame'),
    ],
    ids=['nan', 'frame'],
)
def test_a_malformed_command_is_refused(change, why):
    msg = cconv.accel_msg(0, (0.1, 0.2))
    change(msg)
    with pytest.raises(ConversionError, match=why):
        sconv.accel_value(msg)


# ----------------------------------------------------------------------------- status, markers


def _team_steps(mission_raw, steps):
    """Every agent's VorSearchStep of a small team run by hand (world + cores), with the
    positions the steps saw."""
    m = parse_mission(mission_raw)
    s = vorsearch_setup(m)
    world = s.world()
    cores = [VorSearchAgentCore(i, s.params, s.phi0, vconv.conflict_rng(m.seed, i)) for i in s.ids]
    out = []
    for _ in range(steps):
        world.sense()
        p, v = world.positions.copy(), world.velocities.copy()
        row = [
            c.step(p[k], v[k], {j + 1: p[j] for j in range(len(p)) if j != k})
            for k, c in enumerate(cores)
        ]
        out.append((p, row))
        world.advance(np.stack([o.command for o in row]))
    return s, out


SMALL = {
    'seed': 1,
    'agents': {'count': 3},
    'vorsearch': {'enabled': True, 'width_m': 2.0, 'height_m': 2.0, 'total': 400.0},
}


@pytest.fixture(scope='module')
def team():
    return _team_steps(SMALL, 60)


def test_the_status_says_what_the_core_computed_and_the_bag_reader_rebuilds_the_record(team):
    _, steps = team
    seen = set()
    for k, (_, row) in enumerate(steps):
        for i, out in enumerate(row, 1):
            msg = vconv.status_msg(k * DT_NS, i, out, [j for j in (1, 2, 3) if j != i])
            assert (msg.agent_id, msg.step, msg.mode) == (i, k, int(out.mode))
            assert msg.header.stamp == cconv.ns_to_time(k * DT_NS)
            assert msg.header.frame_id == 'map'
            assert _bits(msg.accel.x, msg.accel.y) == out.command.tobytes()
            assert msg.accel_norm == pytest.approx(math.hypot(*out.command), rel=1e-15)
            assert msg.accel_norm <= 0.5 + 1e-12
            assert msg.accel_raw_norm == pytest.approx(math.hypot(*out.command_raw), rel=1e-15)
            assert msg.saturated == (msg.accel_raw_norm > 0.5)
            assert msg.has_q_star == (out.mode != Mode.NOMINAL)
            assert (msg.mass, msg.error_inner, msg.error_total) == (
                out.mass, out.error_inner, out.error_total
            )  # fmt: skip
            assert msg.n_cells == len(out.cell.inner)
            assert list(msg.known_ids) == [j for j in (1, 2, 3) if j != i]
            (rec,) = vout.agent_records_from_status([msg])
            assert rec == vrun.agent_record(i, out)
            seen.add(Mode(msg.mode))
    assert Mode.PERTURB in seen  # the case where q* travels is covered


def _v_inner_oracle(grid, points, k, r_gamma):
    """Cell centres owned by agent k (nearest, lowest index on ties) within r_gamma: brute
    force over every cell."""
    xs = (np.arange(grid.cols) + 0.5) * grid.h_m
    ys = (np.arange(grid.rows) + 0.5) * grid.h_m
    cx, cy = np.meshgrid(xs, ys)
    d2 = np.stack([(cx - px) ** 2 + (cy - py) ** 2 for px, py in points])
    owner = np.argmin(d2, axis=0)  # first minimum: the lowest index
    mine = (owner == k) & (d2[k] <= r_gamma * r_gamma * (1 + 1e-12))
    return {(round(float(x), 9), round(float(y), 9)) for x, y in zip(cx[mine], cy[mine])}


def test_the_markers_draw_the_limited_cell_the_disc_and_the_target(team):
    s, steps = team
    p_ = s.params
    kinds = set()
    for k, (points, row) in enumerate(steps[::6]):
        for i, out in enumerate(row, 1):
            arr = vconv.cell_markers(p_.grid, i, k * DT_NS, points[i - 1], out, 1.0, 0.5)
            cell, disc, safety, centroid, target = arr.markers
            assert [(mk.ns, mk.id) for mk in arr.markers] == [
                (ns, i) for ns in ('vorsearch_cell', 'vorsearch_disc', 'vorsearch_safety',
                                   'vorsearch_centroid', 'vorsearch_target')
            ]  # fmt: skip
            assert all(mk.header.frame_id == 'map' for mk in arr.markers)
            assert cell.type == Marker.CUBE_LIST and cell.scale.x == p_.grid.h_m
            got = {(round(q.x, 9), round(q.y, 9)) for q in cell.points}
            assert got == _v_inner_oracle(p_.grid, points, i - 1, 1.0)
            for mk, radius in ((disc, 1.0), (safety, 0.5)):
                assert mk.type == Marker.LINE_STRIP
                d = [math.hypot(q.x - points[i - 1][0], q.y - points[i - 1][1]) for q in mk.points]
                assert d == pytest.approx([radius] * len(d), rel=1e-12)
                assert (mk.points[0].x, mk.points[0].y) == pytest.approx(
                    (mk.points[-1].x, mk.points[-1].y)
                )
            assert (centroid.pose.position.x, centroid.pose.position.y) == tuple(out.centroid)
            if out.q_star is None:
                assert target.action == Marker.DELETE
            else:
                assert target.action == Marker.ADD
                assert (target.pose.position.x, target.pose.position.y) == tuple(out.q_star)
            kinds.add(target.action)
    assert kinds == {Marker.ADD, Marker.DELETE}


# ----------------------------------------------------------------------------- metrics, status


def _record(**kw):
    base = dict(step=4, error=12.5, error0=50.0, phi_min=0.0, min_distance=1.25, collisions=1,
                clamps=2, clamps_total=5, done=False, x=(0.0, 1.5), y=(2.0, -0.0),
                vx=(0.1, 1e-300), vy=(-3.0, 5e-324))  # fmt: skip
    return ScanRecord(**{**base, **kw})


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(F64, F64, F64, F64), min_size=1, max_size=5), F64, F64)
def test_the_metrics_round_trip_to_the_runners_record(poses, e, dmin):
    x, y, vx, vy = (tuple(c) for c in zip(*poses))
    rec = _record(error=abs(e), min_distance=abs(dmin), x=x, y=y, vx=vx, vy=vy)
    msg = sconv.metrics_msg(4 * DT_NS, rec)
    assert list(msg.agent_ids) == list(range(1, len(poses) + 1))
    assert msg.header.stamp == cconv.ns_to_time(4 * DT_NS) and msg.header.frame_id == 'map'
    (back,) = vout.records_from_metrics([msg])
    assert back == rec
    assert _bits(*back.x, *back.vy) == _bits(*x, *vy)
    assert msg.error_fraction == rec.error / 50.0


def test_the_metrics_of_one_agent_carry_an_infinite_distance_and_lengths_are_checked():
    msg = sconv.metrics_msg(0, _record(min_distance=math.inf, x=(1.0,), y=(1.0,), vx=(0.0,),
                                       vy=(0.0,)))  # fmt: skip
    assert vout.records_from_metrics([msg])[0].min_distance == math.inf
    msg.vy = [0.0, 1.0]
    with pytest.raises(ValueError, match='vy has 2 entries for 1 agent_ids'):
        vout.records_from_metrics([msg])


@pytest.mark.parametrize(
    'done, error, state',
    [
        (False, 3.0, MissionStatus.STATE_RUNNING),
        (True, 0.0, MissionStatus.STATE_FINISHED),
        (True, 3.0, MissionStatus.STATE_TIMED_OUT),
    ],
)
def test_the_mission_status_is_running_then_finished_at_zero_or_timed_out(done, error, state):
    msg = sconv.status_msg(4 * DT_NS, _record(done=done, error=error))
    assert (msg.step, msg.state, msg.live_agents, list(msg.agent_ids)) == (4, state, 2, [1, 2])
    assert (list(msg.x), list(msg.y), list(msg.heading_index)) == ([0.0, 1.5], [2.0, -0.0], [0, 0])
    assert msg.n_targets == msg.found_true == msg.found_false == 0
