"""Chapter 5 messages <-> the hex cores' values (coopsearch_agent.hex_conversions), both ways:
every reader round-trips what its writer wrote and refuses a bad field with a ConversionError
naming it; the region markers draw each cell as six triangles and the pose as an arrow.

Expected values come from the message definitions (ids 1-based, stamps = step * dt, frame
``map``) and the odd-r geometry (centre ``(col + (row & 1) / 2, row sqrt(3) / 2)`` plus half a
cell, times the resolution), not from the functions under test."""

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from hypothesis import given, settings
from hypothesis import strategies as st
from visualization_msgs.msg import Marker

from coopsearch_agent import hex_conversions as hconv
from coopsearch_agent.conversions import ConversionError
from coopsearch_agent.core.hex.grid import HexGrid
from coopsearch_agent.core.hex.types import (
    HexAction,
    HexActionKind,
    HexMode,
    HexReading,
    HexShare,
    HexState,
)

GRID = HexGrid(7, 5)  # 35 cells
N = 3
DT = 0.25
RES = 2.0
FUEL = st.floats(0.0, 1e4, allow_nan=False, allow_infinity=False)


def state_reading(agent=1, step=4, cell=9, heading=2, fuel=12.5, refuel_left=0, outcome=1,
                  front=16, blocked=True):  # fmt: skip
    return (
        HexState(agent, step, cell, heading, fuel, refuel_left),
        HexReading(agent, step, cell, outcome, front, blocked),
    )


SHARE = HexShare(2, 6, 20, 5, 7.5, HexMode.REFUEL, ((20, 1),), (21, 27))
ACTION = HexAction(0, 6, HexActionKind.RIGHT, HexMode.NORMAL)


# ----------------------------------------------------------------------------- observation


def test_observation_fields_follow_the_message_definition():
    msg = hconv.observation_msg(*state_reading(), DT)
    assert (msg.agent_id, msg.step, msg.cell, msg.heading, msg.fuel) == (2, 4, 9, 2, 12.5)
    assert (msg.refuel_left, msg.outcome, msg.front_cell, msg.front_blocked) == (0, True, 16, True)
    assert msg.header.stamp == Time(sec=1, nanosec=0) and msg.header.frame_id == 'map'


@settings(max_examples=60, deadline=None)
@given(
    agent=st.integers(0, N - 1),
    step=st.integers(0, 10**6),
    cell=st.integers(0, GRID.n_cells - 1),
    heading=st.integers(0, 5),
    fuel=FUEL,
    refuel_left=st.integers(0, 20),
    outcome=st.integers(0, 1),
    front=st.integers(-1, GRID.n_cells - 1),
    blocked=st.booleans(),
)
def test_observation_round_trip(agent, step, cell, heading, fuel, refuel_left, outcome, front,
                                blocked):  # fmt: skip
    sr = state_reading(agent, step, cell, heading, fuel, refuel_left, outcome, front, blocked)
    assert hconv.observation_from_msg(hconv.observation_msg(*sr, DT), GRID, N) == sr


OBSERVATION_ERRORS = [
    pytest.param('agent_id', 0, r'agent_id: must be in \[1, 3\], got 0', id='agent-0'),
    pytest.param('agent_id', 4, r'agent_id: must be in \[1, 3\], got 4', id='agent-4'),
    pytest.param('cell', 35, r'cell: must be in \[0, 34\], got 35', id='cell'),
    pytest.param('front_cell', 35, r'front_cell: must be in \[-1, 34\], got 35', id='front'),
    pytest.param('front_cell', -2, r'front_cell: must be in \[-1, 34\], got -2', id='front-2'),
    pytest.param('heading', 6, r'heading: must be in \[0, 5\], got 6', id='heading'),
    pytest.param('fuel', math.nan, r'fuel: must be finite and >= 0, got nan', id='fuel-nan'),
    pytest.param('fuel', -0.5, r'fuel: must be finite and >= 0, got -0.5', id='fuel-neg'),
    pytest.param('fuel', math.inf, r'fuel: must be finite and >= 0, got inf', id='fuel-inf'),
]


@pytest.mark.parametrize('field,value,match', OBSERVATION_ERRORS)
def test_observation_reader_refuses(field, value, match):
    msg = hconv.observation_msg(*state_reading(), DT)
    setattr(msg, field, value)
    with pytest.raises(ConversionError, match=match):
        hconv.observation_from_msg(msg, GRID, N)


# ----------------------------------------------------------------------------- share, inbox


def test_share_fields_and_round_trip():
    msg = hconv.share_msg(SHARE, DT)
    assert (msg.agent_id, msg.step, msg.cell, msg.heading, msg.fuel, msg.mode) == (
        3,
        6,
        20,
        5,
        7.5,
        1,
    )
    assert list(msg.reading_cells) == [20] and list(msg.reading_outcomes) == [True]
    assert list(msg.obstacles) == [21, 27] and msg.header.stamp == Time(sec=1, nanosec=5 * 10**8)
    assert hconv.share_from_msg(msg, GRID, N) == SHARE


@settings(max_examples=60, deadline=None)
@given(
    sender=st.integers(0, N - 1),
    cell=st.integers(0, GRID.n_cells - 1),
    heading=st.integers(0, 5),
    fuel=FUEL,
    mode=st.sampled_from(list(HexMode)),
    readings=st.lists(st.tuples(st.integers(0, GRID.n_cells - 1), st.integers(0, 1)), max_size=4),
    obstacles=st.lists(st.integers(0, GRID.n_cells - 1), max_size=4),
)
def test_share_round_trip(sender, cell, heading, fuel, mode, readings, obstacles):
    share = HexShare(sender, 3, cell, heading, fuel, mode, tuple(readings), tuple(obstacles))
    back = hconv.share_from_msg(hconv.share_msg(share, DT), GRID, N)
    assert back == share and isinstance(back.mode, HexMode)


SHARE_ERRORS = [
    pytest.param('agent_id', 0, r'agent_id: must be in \[1, 3\], got 0', id='agent-0'),
    pytest.param('agent_id', 9, r'agent_id: must be in \[1, 3\], got 9', id='agent-9'),
    pytest.param('cell', 35, r'cell: must be in \[0, 34\], got 35', id='cell'),
    pytest.param('heading', 6, r'heading: must be in \[0, 5\], got 6', id='heading'),
    pytest.param('fuel', math.nan, r'fuel: must be finite and >= 0, got nan', id='fuel-nan'),
    pytest.param('fuel', -1.0, r'fuel: must be finite and >= 0, got -1.0', id='fuel-neg'),
    pytest.param('mode', 3, r'mode: must be one of \[0, 1, 2\], got 3', id='mode'),
    pytest.param('reading_cells', [99], r'reading_cells: must be in \[0, 34\], got 99',
                 id='reading-cell'),
    pytest.param('reading_outcomes', [True, False],
                 r'reading_cells: 1 cells but 2 reading_outcomes', id='ragged-readings'),
    pytest.param('reading_outcomes', [], r'reading_cells: 1 cells but 0 reading_outcomes',
                 id='missing-outcome'),
    pytest.param('obstacles', [35], r'obstacles: must be in \[0, 34\], got 35', id='obstacle'),
]  # fmt: skip


@pytest.mark.parametrize('field,value,match', SHARE_ERRORS)
def test_share_reader_refuses(field, value, match):
    msg = hconv.share_msg(SHARE, DT)
    setattr(msg, field, value)
    with pytest.raises(ConversionError, match=match):
        hconv.share_from_msg(msg, GRID, N)


def test_inbox_holds_the_shares_sorted_by_step_then_sender():
    late = SHARE._replace(step=5, sender=1)
    same_step = SHARE._replace(sender=0, cell=3)
    msg = hconv.inbox_msg(1, 6, [SHARE, late, same_step], DT)
    assert (msg.agent_id, msg.step) == (2, 6)
    got = [hconv.share_from_msg(m, GRID, N) for m in msg.messages]
    assert got == [late, same_step, SHARE]
    assert hconv.inbox_msg(0, 0, [], DT).messages == []


# ----------------------------------------------------------------------------- action, status


def test_action_fields_and_round_trip():
    msg = hconv.action_msg(ACTION, (4, 30), DT)
    assert (msg.agent_id, msg.step, msg.action, msg.mode) == (1, 6, msg.ACTION_RIGHT, 0)
    assert list(msg.newly_found) == [4, 30]
    assert hconv.action_from_msg(msg, GRID, N) == (ACTION, (4, 30))
    for kind in HexActionKind:
        for mode in HexMode:
            a = HexAction(2, 0, kind, mode)
            back, found = hconv.action_from_msg(hconv.action_msg(a, (), DT), GRID, N)
            assert back == a and found == ()
            assert isinstance(back.action, HexActionKind) and isinstance(back.mode, HexMode)


ACTION_ERRORS = [
    pytest.param('agent_id', 0, r'agent_id: must be in \[1, 3\], got 0', id='agent-0'),
    pytest.param('agent_id', 4, r'agent_id: must be in \[1, 3\], got 4', id='agent-4'),
    pytest.param('action', 4, r'action: must be one of \[0, 1, 2, 3\], got 4', id='action'),
    pytest.param('mode', 7, r'mode: must be one of \[0, 1, 2\], got 7', id='mode'),
    pytest.param('newly_found', [3, 35], r'newly_found: must be in \[0, 34\], got 35',
                 id='found-cell'),
]  # fmt: skip


@pytest.mark.parametrize('field,value,match', ACTION_ERRORS)
def test_action_reader_refuses(field, value, match):
    msg = hconv.action_msg(ACTION, (), DT)
    setattr(msg, field, value)
    with pytest.raises(ConversionError, match=match):
        hconv.action_from_msg(msg, GRID, N)


class _Step:
    """The fields of a HexStep that status_msg reads."""

    def __init__(self, region, found=(3, 17)):
        self.action = HexAction(1, 8, HexActionKind.FORWARD, HexMode.REFUEL)
        self.plan = (0, 1, 1, 2)
        self.value = -1.75
        self.region = np.asarray(region)
        self.coverage_cost = 12.25
        self.total_uncertainty = 30.5
        self.found = found
        self.known_obstacles = 4


def test_status_carries_the_decision_and_the_agents_region():
    region = np.full(GRID.n_cells, -1)
    region[[2, 9, 10, 16]] = 1  # agent index 1's cells
    region[[0, 1]] = 0
    msg = hconv.status_msg(1, 8, 6.5, _Step(region), DT)
    assert (msg.agent_id, msg.step, msg.mode, msg.fuel) == (2, 8, msg.MODE_REFUEL, 6.5)
    assert (msg.plan_value, msg.coverage_cost, msg.total_uncertainty) == (-1.75, 12.25, 30.5)
    assert list(msg.plan) == [0, 1, 1, 2] and msg.known_obstacles == 4
    assert list(msg.region_cells) == [2, 9, 10, 16] and list(msg.found_cells) == [3, 17]
    assert msg.header.stamp == Time(sec=2, nanosec=0) and msg.header.frame_id == 'map'


# ----------------------------------------------------------------------------- markers


def centre_m(cell, res):
    row, col = divmod(cell, GRID.width)
    return ((col + 0.5 * (row % 2) + 0.5) * res, (row * math.sqrt(3) / 2 + 0.5) * res)


def _area(a, b, c):
    return abs((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])) / 2


@pytest.mark.parametrize('agent,heading', [(0, 0), (1, 2), (2, 5)])
def test_region_markers_draw_the_region_and_the_pose(agent, heading):
    cells = [0, 8, 9, 34]
    arr = hconv.region_markers(GRID, agent, 7, 9, heading, cells, RES, DT)
    region, pose = arr.markers
    assert (region.ns, region.id, region.type) == ('hex_region', agent + 1, Marker.TRIANGLE_LIST)
    assert (pose.ns, pose.id, pose.type) == ('hex_pose', agent + 1, Marker.ARROW)
    for mk in (region, pose):
        assert mk.header.frame_id == 'map' and mk.action == Marker.ADD
        assert mk.header.stamp == Time(sec=1, nanosec=75 * 10**7)
    pts = [(p.x, p.y) for p in region.points]
    assert len(pts) == 18 * len(cells)
    a = RES / math.sqrt(3)  # circumradius
    for i, cell in enumerate(cells):
        c = centre_m(cell, RES)
        tris = [pts[18 * i + 3 * t : 18 * i + 3 * t + 3] for t in range(6)]
        for t in tris:
            assert t[0] == pytest.approx(c, abs=1e-12)
            assert math.dist(t[1], c) == pytest.approx(a) and math.dist(t[2], c) == pytest.approx(
                a
            )
        # six triangles tile the hexagon: area (3 sqrt 3 / 2) a^2
        assert sum(_area(*t) for t in tris) == pytest.approx(1.5 * math.sqrt(3) * a * a)
    x, y = centre_m(9, RES)
    assert (pose.pose.position.x, pose.pose.position.y) == (pytest.approx(x), pytest.approx(y))
    q = pose.pose.orientation
    yaw = 2 * math.atan2(q.z, q.w)
    assert math.isclose(math.remainder(yaw - math.radians(60 * heading), 2 * math.pi), 0,
                        abs_tol=1e-12)  # fmt: skip
    assert (q.x, q.y) == (0.0, 0.0) and q.z**2 + q.w**2 == pytest.approx(1.0)
    assert region.color.a < 1.0 and pose.color.a == 1.0


def test_region_markers_keep_their_ids_across_steps_and_agents_apart():
    first = hconv.region_markers(GRID, 1, 0, 9, 0, [9, 10], RES, DT)
    later = hconv.region_markers(GRID, 1, 30, 20, 3, [20], RES, DT)
    assert [(m.ns, m.id) for m in first.markers] == [(m.ns, m.id) for m in later.markers]
    assert len(later.markers[0].points) == 18  # the region is replaced, not added to
    others = [hconv.region_markers(GRID, i, 0, 9, 0, [9], RES, DT) for i in range(3)]
    ids = {(m.ns, m.id) for arr in others for m in arr.markers}
    assert len(ids) == 6
    colours = {(a.markers[0].color.r, a.markers[0].color.g, a.markers[0].color.b) for a in others}
    assert len(colours) == 3
    empty = hconv.region_markers(GRID, 0, 0, 9, 0, [], RES, DT)
    assert empty.markers[0].points == []
