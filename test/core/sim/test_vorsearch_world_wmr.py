"""Wheeled robots in the chapter 6 world (issue 10): unicycle plants beside double integrators,
their odometry, and the wall rule for a unicycle (coopsearch_sim.core.vorsearch_world).

The arcs are checked against the closed form of the unicycle, ``x + (v/w)(sin(th + w h) -
sin th)`` etc. per substep (not the half-angle form the plant uses), the walls against positions
worked out by hand, and the double integrators of a mixed team against a world of double
integrators alone (bit for bit: a unicycle beside them must not change them)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from coopsearch_agent.core.mission.schema import VorSearchConfig
from coopsearch_agent.core.vorsearch.agent import vorsearch_params
from coopsearch_sim.core import vorsearch_world as W

PRM = vorsearch_params(VorSearchConfig(enabled=True, width_m=4.0, height_m=3.0))  # 40 x 30 cells
PHI = np.ones((30, 40))
DI, UNI = W.DOUBLE_INTEGRATOR, W.UNICYCLE


def arc(x, y, th, v, w, h):
    """One substep of the unicycle in closed form (straight line for w = 0)."""
    if w == 0.0:
        return x + v * h * math.cos(th), y + v * h * math.sin(th), th
    return (
        x + v / w * (math.sin(th + w * h) - math.sin(th)),
        y - v / w * (math.cos(th + w * h) - math.cos(th)),
        th + w * h,
    )


def wrap(a):
    return math.atan2(math.sin(a), math.cos(a))


def test_unicycles_start_at_rest_facing_the_centre_and_report_their_heading():
    world = W.VorSearchWorld(PRM, PHI, [[0.5, 0.5], [3.0, 1.5], [2.0, 1.0]], kinds=[UNI, UNI, DI])
    # the centre is (2, 1.5): south-west corner faces north-east, the east agent faces west
    assert world.theta[0] == pytest.approx(math.atan2(1.0, 1.5))
    assert world.theta[1] == pytest.approx(math.pi)
    assert world.theta[2] == 0.0 and world.kinds == (UNI, UNI, DI)
    assert np.all(world.speed == 0.0) and np.all(world.velocities == 0.0)
    assert world.odometry(0) == (0.5, 0.5, world.theta[0], 0.0, 0.0)
    given_th = W.VorSearchWorld(PRM, PHI, [[0.5, 0.5]], kinds=[UNI], headings=[4.0])
    assert given_th.theta[0] == pytest.approx(4.0 - 2.0 * math.pi)  # wrapped to (-pi, pi]


@settings(max_examples=100, deadline=None)
@given(
    st.floats(-math.pi, math.pi),
    st.lists(
        # turn rates 0 (a line) or where the closed form is well conditioned (|w| >= 0.1)
        st.tuples(
            st.floats(-0.5, 0.5),
            st.one_of(st.just(0.0), st.floats(0.1, 3.0), st.floats(-3.0, -0.1)),
        ),
        min_size=1,
        max_size=12,
    ),
)
def test_a_unicycle_runs_its_substeps_exact_arcs(theta, substeps):
    start = [[2.0, 1.5], [1.0, 1.0]]
    world = W.VorSearchWorld(PRM, PHI, start, kinds=[UNI, DI], headings=[theta, 0.0])
    cmds = np.array(substeps)
    assert world.advance(np.zeros((2, 2)), {0: cmds}) == 0  # 0.5 m/s for 0.1 s stays inside
    x, y, th = 2.0, 1.5, theta
    h = 0.1 / len(cmds)
    for v, w in cmds:
        x, y, th = arc(x, y, th, v, w, h)
    assert_allclose(world.positions[0], [x, y], atol=1e-12)
    assert abs(wrap(world.theta[0] - th)) < 1e-12 and -math.pi < world.theta[0] <= math.pi
    # the speed is the last substep's, the map-frame velocity runs along the heading
    speed = cmds[-1, 0]
    assert world.speed[0] == speed
    assert world.odometry(0)[2:] == (world.theta[0], speed, 0.0)
    c, s = math.cos(world.theta[0]), math.sin(world.theta[0])
    assert_allclose(world.velocities[0], [speed * c, speed * s], atol=1e-15)


def test_double_integrators_beside_unicycles_are_unchanged_bit_for_bit():
    rng = np.random.default_rng(3)
    start = [[1.0, 1.0], [2.0, 2.0], [3.0, 1.0]]
    mixed = W.VorSearchWorld(PRM, PHI, start, kinds=[DI, UNI, DI])
    alone = W.VorSearchWorld(PRM, PHI, start)
    for _ in range(40):
        u = rng.uniform(-0.5, 0.5, (3, 2))
        twist = np.column_stack([rng.uniform(-0.5, 0.5, 10), rng.uniform(-3.0, 3.0, 10)])
        mixed.sense(), alone.sense()
        mixed.advance(u, {1: twist})
        alone.advance(u)
        rows = [0, 2]
        assert_array_equal(mixed.positions[rows], alone.positions[rows])
        assert_array_equal(mixed.velocities[rows], alone.velocities[rows])
        assert np.all((mixed.positions >= 0.0) & (mixed.positions <= [4.0, 3.0]))
    assert mixed.phi.tobytes() != alone.phi.tobytes()  # agent 1 went its own way


def test_at_a_wall_a_unicycle_is_clamped_and_keeps_its_heading_and_speed():
    # agent 0 drives west-north-west out through the west wall at 0.5 m/s; agent 1 north-east
    # into the north-east corner; agent 2 (a double integrator) out of the south wall
    th0 = math.pi - 0.3
    world = W.VorSearchWorld(
        PRM,
        PHI,
        [[0.02, 1.0], [3.99, 2.98], [2.0, 0.01]],
        [[0.0, 0.0], [0.0, 0.0], [0.3, -0.4]],
        kinds=[UNI, UNI, DI],
        headings=[th0, math.pi / 4, 0.0],
    )
    straight = np.tile([0.5, 0.0], (10, 1))
    clamps = world.advance(np.zeros((3, 2)), {0: straight, 1: straight})
    assert clamps == 1 + 2 + 1  # each clamped coordinate counts once (O6-7)
    # x clamped onto the wall, y as driven (0.05 m along th0), heading and speed kept
    assert world.positions[0, 0] == 0.0
    assert world.positions[0, 1] == pytest.approx(1.0 + 0.05 * math.sin(th0), abs=1e-14)
    assert world.positions[1].tolist() == [4.0, 3.0]
    assert world.theta[0] == pytest.approx(th0, abs=1e-15)
    assert world.theta[1] == pytest.approx(math.pi / 4, abs=1e-15)
    assert world.speed.tolist()[:2] == [0.5, 0.5]
    # the unicycles' velocity still points out (their wheels' speed); the double integrator's
    # outward component is zeroed as before
    assert_allclose(world.velocities[0], [0.5 * math.cos(th0), 0.5 * math.sin(th0)], atol=1e-15)
    assert world.velocities[0, 0] < 0.0 and np.all(world.velocities[1] > 0.0)
    assert world.velocities[2].tolist() == [0.3, 0.0]
    assert world.positions[2].tolist() == pytest.approx([2.03, 0.0], abs=1e-15)
    # turned back inward (reversing), the robot leaves the wall: no clamp, moving east
    back = np.tile([-0.5, 0.0], (10, 1))
    assert world.advance(np.zeros((3, 2)), {0: back, 1: back}) == 0
    assert world.positions[0, 0] == pytest.approx(0.05 * math.cos(th0 - math.pi), abs=1e-14)
    assert world.speed.tolist()[:2] == [-0.5, -0.5]


def test_the_world_refuses_bad_wheeled_input():
    with pytest.raises(ValueError, match='kinds must give one of'):
        W.VorSearchWorld(PRM, PHI, [[1.0, 1.0]], kinds=['car'])
    with pytest.raises(ValueError, match='kinds must give one of'):
        W.VorSearchWorld(PRM, PHI, [[1.0, 1.0]], kinds=[UNI, UNI])
    with pytest.raises(ValueError, match='a unicycle starts at rest'):
        W.VorSearchWorld(PRM, PHI, [[1.0, 1.0]], [[0.1, 0.0]], kinds=[UNI])
    with pytest.raises(ValueError, match=r'headings must be finite with shape \(1,\)'):
        W.VorSearchWorld(PRM, PHI, [[1.0, 1.0]], kinds=[UNI], headings=[0.0, 1.0])
    world = W.VorSearchWorld(PRM, PHI, [[1.0, 1.0], [2.0, 2.0]], kinds=[DI, UNI])
    with pytest.raises(ValueError, match='twists must give the'):
        world.advance(np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r'twists\[1\] must be finite'):
        world.advance(np.zeros((2, 2)), {1: [[0.1, np.nan]]})
    with pytest.raises(ValueError, match=r'twists\[1\] must be finite'):
        world.advance(np.zeros((2, 2)), {1: np.zeros((0, 2))})
    assert world.step == 0 and world.positions.tolist() == [[1.0, 1.0], [2.0, 2.0]]
