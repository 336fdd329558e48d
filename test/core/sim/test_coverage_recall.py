"""The chapter 4 world under mission control (CoverageWorld.abort / recall / return_tick): both
teams fly home from random mid-mission states, the search team by chapter 3's recall at its
decision instants (checked against core/recall.py's fly_home run by the test), the service
team by core/homing.py's laws within the bounds the module docstring derives from the
mission (the search team's ground speed)."""

import math

import numpy as np
import pytest

from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_sim.core import recall
from coopsearch_sim.core.coverage_world import CoverageWorld, home_law
from coopsearch_sim.core.world import MissionState

RES, SPEED, PERIOD = 5.0, 2.0, 1.0
V_S = SPEED * RES / PERIOD  # the search team's ground speed: 10 m/s


def mission(seed=4, kinds=('double_integrator', 'unicycle', 'double_integrator')):
    return parse_mission(
        {
            'seed': seed,
            'steps': 30,
            'grid': {'width': 20, 'height': 16, 'resolution_m': RES},
            'targets': {'count': 2, 'region_size': 5},
            # chapter 4's search team: from the south-west corner (missions/ch4_*.yaml)
            'agents': {
                'count': 2,
                'speed': SPEED,
                'phi_deg': 15,
                'n_headings': 24,
                'start': [[0.5, 0.5, 3], [1.5, 0.5, 3]],
            },
            'sensor': {'footprint': 2},
            'record': {'belief_every': 1},
            'coverage': {
                'service_count': 3,
                'kinds': list(kinds),
                'search_start_s': 1.0,
                'decision_period_s': PERIOD,
                'duration_s': 20.0,
                'sigma_m': 15.0,
                'wmr': {'v_max': 3.0, 'w_max': 2.0, 'substeps': 4},
            },
        }
    )


def run_until(w: CoverageWorld, tick: int, rng) -> None:
    """Drive both teams with random commands (random turns, accelerations, twists) to
    ``tick``: a mid-mission state with speeds and headings of all sorts."""
    while w.tick < tick:
        if w.search_due:
            w.search.advance({i: int(rng.integers(-1, 2)) for i in w.search.ids}, {}, [])
        accels = {j: rng.normal(0.0, 3.0, 2) for j in w.ids}
        twists = {j: np.column_stack([rng.uniform(0, 3, 4), rng.uniform(-2, 2, 4)]) for j in w.ids}
        w.advance(accels, twists)


@pytest.mark.parametrize('seed', range(6))
def test_a_recall_brings_both_teams_home_within_its_bound(seed):
    m = mission(seed)
    w = CoverageWorld(m)
    rng = np.random.default_rng(seed)
    run_until(w, int(rng.integers(12, 80)), rng)
    start_tick, s = w.tick, w.search
    # the test's own chapter 3 flight: core/recall.py's rule once per decision instant
    x, y, h = (np.array([getattr(s, a)[i] for i in s.ids]) for a in ('x', 'y', 'h'))
    hx, hy = (np.array([s.home[i][k] for i in s.ids]) for k in (0, 1))
    landed = recall.arrived(s.motion, x, y, hx, hy)
    first_step, limit = s.step, recall.recall_step_limit(s.motion)
    last_tick = w.recall()
    assert w.state is MissionState.RETURNING
    law = home_law(w.mission)
    uni = np.array([k == 'unicycle' for k in w.kinds])
    steps = [first_step]
    while not w.over:
        vel, theta = w.vel.copy(), w.theta.copy()
        due = w.tick >= w.start_tick and (w.tick - w.start_tick) % w.period_ticks == 0
        flies = due and not landed.all() and steps[-1] < first_step + limit
        if flies:
            x, y, h, landed = recall.fly_home(s.motion, x, y, h, hx, hy, landed)
        assert w.return_tick() == flies  # a step home exactly at the decision instants
        if flies:
            rec = w.status_record()
            steps.append(rec.step)
            assert rec.x_m == tuple(x * RES) and rec.heading_index == tuple(h)
            assert rec.positives == 0 and rec.cells_sensed == 0
        # the bounds: |u| of the double integrators, |v| and |w| of the wheeled robots
        du = np.hypot(*(w.vel - vel).T) / w.dt_s
        assert (du[~uni] <= law.u_max * (1 + 1e-9)).all()
        assert (np.abs(w.speed[uni]) <= law.v_max * (1 + 1e-12)).all()
        turn = np.abs((w.theta - theta + np.pi) % (2 * np.pi) - np.pi)
        assert (turn[uni] <= law.w_max * w.dt_s * (1 + 1e-9)).all()
    assert w.state is MissionState.RECALLED and start_tick < w.tick <= last_tick
    assert steps == list(range(first_step, first_step + len(steps)))  # one step at a time
    # every service agent within one cell of its base and at rest; the search team as
    # chapter 3's rule left it (it lands most agents, not all: test_recall.py)
    assert (np.hypot(*(w.pos - w.home).T) <= RES).all()
    assert (w.vel == 0).all() and (w.speed == 0).all()
    assert w.away() == tuple(i for i, ok in zip(s.ids, landed) if not ok)
    assert landed.all() or steps[-1] == first_step + limit
    assert w.status_record().state is MissionState.RECALLED
    assert w.record().search_step == w.status_record().step
    # the search world itself is untouched by the flight
    assert s.step == first_step and s.state in (MissionState.RUNNING, MissionState.TIMED_OUT)


def test_the_bound_of_chapter_4_follows_the_search_teams_ground_speed():
    law = home_law(mission())
    assert law.cruise_mps == pytest.approx(V_S)  # the double integrators cruise at v_s
    assert law.u_max == pytest.approx(6 * V_S / 3)  # 6 lam v_s, lam = 1/3 per second
    assert (law.tol_m, law.tol_mps) == (RES, pytest.approx(V_S / 10))
    assert (law.v_max, law.w_max) == (3.0, 2.0)  # min(v_s, wmr.v_max), wmr.w_max


def test_a_recall_is_the_same_on_every_run():
    def flown(seed=2):
        w = CoverageWorld(mission(seed))
        run_until(w, 40, np.random.default_rng(seed))
        w.recall()
        while not w.over:
            w.return_tick()
        return w.tick, w.pos.tobytes(), w.status_record()

    assert flown() == flown()


def test_a_recall_before_the_search_starts_flies_only_the_service_team():
    w = CoverageWorld(mission())
    rng = np.random.default_rng(0)
    run_until(w, 8, rng)  # the search starts at tick 10
    w.recall()
    while not w.over:
        assert not w.return_tick()  # the search team is at its starts: it never steps
    assert w.state is MissionState.RECALLED and w.status_record().step == 0


def test_a_recall_with_everybody_home_ends_at_once():
    w = CoverageWorld(mission())
    assert w.recall() >= 0 and w.state is MissionState.RECALLED and w.over
    with pytest.raises(RuntimeError, match='not returning'):
        w.return_tick()


def test_a_recall_goes_on_past_the_missions_duration():
    w = CoverageWorld(mission())
    rng = np.random.default_rng(3)
    run_until(w, w.end_tick - 1, rng)
    w.pos[:] = w.home + 60.0  # far from the bases, a tick before the end
    w.recall()
    while not w.over:
        w.return_tick()
        assert not w.metrics_due or w.tick % w.metric_ticks == 0 or w.over
    assert w.tick > w.end_tick and w.state is MissionState.RECALLED


def test_abort_ends_the_mission_where_it_stands():
    w = CoverageWorld(mission())
    run_until(w, 25, np.random.default_rng(1))
    before = w.status_record()
    pos = w.pos.copy()
    w.abort()
    assert w.state is MissionState.ABORTED and w.over and w.metrics_due
    rec = w.status_record()
    assert rec.state is MissionState.ABORTED and rec.step == before.step
    assert rec.x_m == before.x_m and (w.pos == pos).all()
    for call in (lambda: w.advance({}, {}), w.recall, w.abort):
        with pytest.raises(RuntimeError):
            call()


def test_an_abort_stops_a_flight_home():
    w = CoverageWorld(mission())
    run_until(w, 30, np.random.default_rng(5))
    w.recall()
    for _ in range(3):
        w.return_tick()
    w.abort()
    assert w.state is MissionState.ABORTED and w.status_record().state is MissionState.ABORTED
    with pytest.raises(RuntimeError, match='not returning'):
        w.return_tick()


def test_without_the_operator_the_mission_state_is_running_until_its_time_is_up():
    w = CoverageWorld(mission())
    assert w.state is MissionState.RUNNING
    rng = np.random.default_rng(0)
    run_until(w, w.end_tick, rng)
    assert w.over and w.state is w.search.state
    w.finish()
    assert w.state is MissionState.TIMED_OUT
    assert math.isclose(w.t_s, 20.0)
