"""The recall's steering rule (core/recall.py) against a brute-force oracle, by hand-worked
cases, and the flight home of the whole world (MissionSim.recall / return_step)."""

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_agent.core.search.motion import MotionModel
from coopsearch_agent.core.types import Found
from coopsearch_sim.core.recall import (
    ARRIVAL_TOL_CELLS,
    arrived,
    fly_home,
    home_turns,
    recall_step_limit,
)
from coopsearch_sim.core.world import FINAL_STATES, MissionSim, MissionState

#: The demo's kinematics (missions/demo.yaml): 3 cells a step, 8 headings, 45 degree turns.
DEMO = MotionModel(width=40, height=40, speed=3.0, n_headings=8, turn_steps=1, footprint=2)


def oracle_turn(m: MotionModel, x, y, h, hx, hy) -> int:
    """The rule as the docstring states it, by trigonometry of its own (no MotionModel.step):
    the turn whose end point is closest to the start; ties (within 1e-9 cells) in the order
    0, +1, -1.  Only for positions whose moves stay inside the grid (no clip)."""
    best, best_d = None, math.inf
    for t in (0, 1, -1):
        a = 2 * math.pi * ((h + t * m.turn_steps) % m.n_headings) / m.n_headings
        d = math.hypot(x + m.speed * math.cos(a) - hx, y + m.speed * math.sin(a) - hy)
        if d < best_d - 1e-9:
            best, best_d = t, d
    return best


def test_the_oracle_on_hand_worked_cases():
    # heading 0 is +x: a start straight ahead, to the left (+y, counter-clockwise), to the right
    assert oracle_turn(DEMO, 20.0, 20.0, 0, 30.0, 20.0) == 0
    assert oracle_turn(DEMO, 20.0, 20.0, 0, 20.0, 30.0) == 1
    assert oracle_turn(DEMO, 20.0, 20.0, 0, 20.0, 10.0) == -1


@pytest.mark.parametrize(
    'home,heading,want',
    [
        pytest.param((30.0, 20.0), 0, 0, id='ahead-straight'),
        pytest.param((20.0, 30.0), 0, 1, id='left-counter-clockwise'),
        pytest.param((20.0, 10.0), 0, -1, id='right-clockwise'),
        pytest.param((10.0, 20.0), 0, 1, id='dead-astern-tie-goes-counter-clockwise'),
        pytest.param((10.0, 20.0), 4, 0, id='ahead-after-heading-west'),
        pytest.param((20.0, 20.5), 2, 0, id='heading-north-just-ahead'),
    ],
)
def test_home_turn_by_hand(home, heading, want):
    """Expected turns worked out from the geometry (at (20, 20), 3 cells a step)."""
    got = home_turns(DEMO, [20.0], [20.0], [heading], [home[0]], [home[1]])
    assert got.tolist() == [want] and got.dtype == np.int64


@settings(max_examples=300, deadline=None)
@given(
    x=st.floats(4.0, 36.0),
    y=st.floats(4.0, 36.0),
    h=st.integers(0, 7),
    hx=st.floats(0.0, 39.9),
    hy=st.floats(0.0, 39.9),
)
def test_home_turn_matches_the_oracle_away_from_the_walls(x, y, h, hx, hy):
    assert home_turns(DEMO, [x], [y], [h], [hx], [hy]).tolist() == [
        oracle_turn(DEMO, x, y, h, hx, hy)
    ]


def test_home_turns_of_a_team_are_each_agents_own():
    rng = np.random.default_rng(7)
    x, y = rng.uniform(4, 36, 20), rng.uniform(4, 36, 20)
    h, hx, hy = rng.integers(0, 8, 20), rng.uniform(0, 40, 20), rng.uniform(0, 40, 20)
    got = home_turns(DEMO, x, y, h, hx, hy)
    want = [oracle_turn(DEMO, *args) for args in zip(x, y, h, hx, hy)]
    assert got.tolist() == want
    assert home_turns(DEMO, [], [], [], [], []).shape == (0,)


def test_at_a_wall_the_clipped_end_point_counts():
    """At (0.5, 20) heading west (4), the start at (0, 30): straight ends at (-2.5, 20), clipped
    to (0, 20), 10 cells away; +1 (south-west, clipped to (0, 17.9)) is farther; -1 (north-west)
    ends at (0.5 - 2.12, 22.12) -> (0, 22.12), 7.9 cells away: the best."""
    assert home_turns(DEMO, [0.5], [20.0], [4], [0.0], [30.0]).tolist() == [-1]


def test_arrival_is_within_one_step():
    x = [20.0, 23.0, 23.0 + 0.5 * ARRIVAL_TOL_CELLS, 23.0 + 2 * ARRIVAL_TOL_CELLS, 23.001]
    got = arrived(DEMO, x, [20.0] * 5, [20.0] * 5, [20.0] * 5)
    assert got.tolist() == [True, True, True, False, False]
    assert arrived(DEMO, [20.0], [17.0], [20.0], [20.0]).tolist() == [True]  # any direction


def test_fly_home_moves_the_agents_not_landed_and_lands_those_then_home():
    x, y, h = [20.0, 10.0, 30.0], [20.0, 10.0, 30.0], [0, 0, 2]
    hx, hy = [25.0, 10.0, 0.0], [20.0, 10.0, 0.0]
    x1, y1, h1, landed = fly_home(DEMO, x, y, h, hx, hy, [False, True, False])
    # agent 1: straight to (23, 20), 2 cells from its start: lands; agent 2 had landed: stays;
    # agent 3 (start south-west, heading north): turns counter-clockwise to north-west
    s = 3.0 / math.sqrt(2.0)
    np.testing.assert_allclose(x1, [23.0, 10.0, 30.0 - s], rtol=0, atol=1e-12)
    np.testing.assert_allclose(y1, [20.0, 10.0, 30.0 + s], rtol=0, atol=1e-12)
    assert h1.tolist() == [0, 0, 3] and landed.tolist() == [True, True, False]


def test_the_step_limit_is_the_diagonal_and_two_circles():
    # ceil(hypot(40, 40) / 3) = ceil(18.86) = 19 steps across, 8 steps per circle
    assert recall_step_limit(DEMO) == 19 + 2 * 8
    wide = MotionModel(width=100, height=20, speed=2.0, n_headings=16, turn_steps=2, footprint=1)
    assert recall_step_limit(wide) == math.ceil(math.hypot(100, 20) / 2.0) + 2 * 8


def test_from_almost_everywhere_the_demo_team_lands_well_within_the_limit():
    """The claim of the module docstring: from uniformly random positions, headings and
    starts with the demo's kinematics, at least 97% land, all of those within the limit; the
    others circle their start (it lies inside their turning circle)."""
    rng = np.random.default_rng(0)
    n = 1000
    x, y, h = rng.uniform(0, 40, n), rng.uniform(0, 40, n), rng.integers(0, 8, n)
    hx, hy = rng.uniform(0, 40, n), rng.uniform(0, 40, n)
    landed = arrived(DEMO, x, y, hx, hy)
    for _ in range(recall_step_limit(DEMO)):
        x, y, h, landed = fly_home(DEMO, x, y, h, hx, hy, landed)
    assert landed.mean() >= 0.97, landed.mean()


def octagon_centre():
    """The centre of the octagon an agent at (20, 20) heading east flies when it turns left
    at every step (vertices ``P_k = P_{k-1} + 3 (cos k 45 deg, sin k 45 deg)``), and its
    circumradius ``3 / (2 sin(22.5 deg))`` = 3.92 cells, more than one step."""
    p, pts = np.array([20.0, 20.0]), []
    for k in range(1, 9):
        p = p + 3.0 * np.array([math.cos(k * math.pi / 4), math.sin(k * math.pi / 4)])
        pts.append(p)
    cx, cy = np.mean(pts, axis=0)
    return float(cx), float(cy), 3.0 / (2.0 * math.sin(math.pi / 8))


def test_a_start_inside_the_turning_circle_is_circled_for_ever():
    """Why the limit exists: from any vertex of that octagon, straight on or right ends
    farther from its centre than the next vertex, so the rule circles the centre."""
    cx, cy, radius = octagon_centre()
    assert math.hypot(20.0 - cx, 20.0 - cy) == pytest.approx(radius, rel=1e-12)
    x, y, h, landed = [20.0], [20.0], [0], np.array([False])
    seen = []
    for _ in range(3 * recall_step_limit(DEMO)):
        x, y, h, landed = fly_home(DEMO, x, y, h, [cx], [cy], landed)
        seen.append(math.hypot(x[0] - cx, y[0] - cy))
    assert not landed[0]
    np.testing.assert_allclose(seen, radius, rtol=1e-9)


@pytest.mark.parametrize(
    'kwargs,match',
    [
        pytest.param(dict(x=[1.0, 2.0]), r'y must be a \(N,\) array like x \(2,\)', id='ragged'),
        pytest.param(dict(home_x=[math.nan]), 'home_x must be finite', id='nan-home'),
        pytest.param(dict(heading_index=[0.5]), 'heading_index must be integers', id='float-h'),
        pytest.param(dict(x=[[1.0]]), r'x must be a \(N,\) array', id='2-d'),
    ],
)
def test_bad_poses_are_refused_naming_the_argument(kwargs, match):
    args = dict(x=[1.0], y=[1.0], heading_index=[0], home_x=[1.0], home_y=[1.0])
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        home_turns(DEMO, **args)


def test_fly_home_refuses_landed_flags_that_are_not_bools():
    with pytest.raises(ValueError, match=r'landed must be a \(N,\) bool array like x \(1,\)'):
        fly_home(DEMO, [1.0], [1.0], [0], [1.0], [1.0], [0])


# ----------------------------------------------------------------------------- the world


def mission(**sections):
    base = {
        'seed': 3,
        'steps': 30,
        'grid': {'width': 40, 'height': 40},
        'targets': {'count': 2, 'region_size': 5},
        'agents': {'count': 3, 'start': [[10.0, 0.5, 2], [20.0, 0.5, 2], [30.0, 0.5, 2]]},
    }
    for k, v in sections.items():
        base[k] = {**base.get(k, {}), **v} if isinstance(v, dict) else v
    return parse_mission(base)


def flown(steps: int, turns=None) -> MissionSim:
    sim = MissionSim(mission())
    for _ in range(steps):
        sim.advance(turns or {1: 1, 2: 0, 3: -1}, {}, [])
    return sim


def test_the_new_states_end_a_mission_as_the_message_says():
    assert [s.name for s in FINAL_STATES] == ['FINISHED', 'TIMED_OUT', 'ABORTED', 'RECALLED']
    assert [s.value for s in MissionState] == list(range(7))
    assert not MissionState.RETURNING.final and MissionState.RECALLED.final


def test_abort_keeps_the_step_and_ends_the_mission():
    sim = flown(4)
    before = sim.record()
    sim.abort()
    after = sim.record()
    assert after.state is MissionState.ABORTED and sim.done
    assert after == replace(before, state=MissionState.ABORTED)
    with pytest.raises(RuntimeError, match='over'):
        sim.advance({}, {}, [])
    with pytest.raises(RuntimeError, match=r'over \(ABORTED\)'):
        sim.recall()


def test_recall_flies_every_agent_home_without_sensing_or_scoring():
    sim = flown(6)
    sensor_state = sim._sensor_rng.bit_generator.state
    found, start_step = sim.score.found_true, sim.step
    last = sim.recall()
    assert sim.state is MissionState.RETURNING and last == start_step + recall_step_limit(
        sim.motion
    )
    with pytest.raises(RuntimeError, match='recalled'):
        sim.advance({}, {}, [])
    with pytest.raises(RuntimeError, match='already returning'):
        sim.recall()
    path = {i: [(sim.x[i], sim.y[i])] for i in sim.ids}
    while not sim.done:
        sim.return_step()
        rec = sim.record()
        assert rec.positives == 0 and rec.cells_sensed == 0 and not sim.inbox
        for i in sim.ids:
            path[i].append((sim.x[i], sim.y[i]))
    assert sim.state is MissionState.RECALLED and sim.step <= last and sim.away() == ()
    for i, (sx, sy, _) in zip(sim.ids, sim.mission.agents.start):
        assert math.hypot(sim.x[i] - sx, sim.y[i] - sy) <= sim.motion.speed
        steps = np.hypot(*np.diff(np.asarray(path[i]), axis=0).T)
        moving = steps[steps > 0]
        np.testing.assert_allclose(moving, sim.motion.speed, rtol=1e-12)  # no wall here
        assert np.all(steps[len(moving) :] == 0)  # landed: stays
    assert sim.trajectories[1][-1] == (sim.x[1], sim.y[1])
    assert sim._sensor_rng.bit_generator.state == sensor_state  # no sensor draw on the way
    assert sim.score.found_true == found
    with pytest.raises(RuntimeError, match='not returning'):
        sim.return_step()


def test_a_team_already_home_is_recalled_at_once():
    sim = MissionSim(mission())
    assert sim.recall() == recall_step_limit(sim.motion)
    assert sim.state is MissionState.RECALLED and sim.step == 0


def test_a_recall_ends_at_its_step_limit_naming_who_is_away():
    """Agent 1 circles its start for ever (see test_a_start_inside_the_turning_circle...):
    the recall ends at the limit, agents 2 and 3 home, agent 1 named."""
    cx, cy, _ = octagon_centre()
    sim = MissionSim(
        mission(agents={'start': [[cx, cy, 0], [20.0, 0.5, 2], [30.0, 0.5, 2]]}, steps=40)
    )
    sim.x[1], sim.y[1], sim.h[1] = 20.0, 20.0, 0  # where the search left it
    last = sim.recall()
    while not sim.done:
        sim.return_step()
    assert sim.step == last and sim.state is MissionState.RECALLED and sim.away() == (1,)


def test_failed_agents_are_not_waited_for():
    sim = flown(5)
    sim.fail_agent(2)
    sim.recall()
    while not sim.done:
        sim.return_step()
    assert sim.record().agent_ids == (1, 3) and sim.away() == ()


def test_found_declarations_before_the_recall_stay_scored():
    sim = MissionSim(mission())
    t = int(sim.truth[0])
    sim.advance({}, {}, [Found(1, t, 0.95, 0, 1)])
    sim.recall()
    while not sim.done:
        sim.return_step()
    assert sim.record().found_true == 1
