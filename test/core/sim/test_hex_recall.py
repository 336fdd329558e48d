"""The chapter 5 recall (core/hex_recall.py, HexWorld.recall / return_step): the next action
home by hand on an open grid, the fuel of a lone agent's flight against a uniform-cost search
of the test's own (the spec's action model: F one cell along the heading for 1, L and R turns
on the spot for 0.5), and whole teams flown home from random mid-mission states of their own
planners, without a collision, within the bound, the same on every run."""

import heapq
import math

import numpy as np
import pytest

from coopsearch_agent.core.hex.agent import HexAgentCore, hex_params
from coopsearch_agent.core.hex.types import HexActionKind
from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_sim.core.hex_recall import hex_recall_limit, home_actions
from coopsearch_sim.core.hex_world import HexWorld
from coopsearch_sim.core.world import MissionState

F, L, R = HexActionKind.FORWARD, HexActionKind.LEFT, HexActionKind.RIGHT


def mission(agents=3, structure='open', seed=0, width=12, height=10, steps=200, **hexkw):
    return parse_mission(
        {
            'seed': seed,
            'steps': steps,
            'grid': {'width': width, 'height': height},
            'targets': {'count': 2, 'region_size': 1},
            'agents': {'count': agents},
            'sensor': {'footprint': 1, 'gamma': 0.9, 'epsilon': 0.1},
            'belief': {'scenario': 1},
            'planner': {'kind': 'dp', 'T': 3},
            'hex': {'enabled': True, 'structure': structure, 'fuel': 40.0, **hexkw},
        }
    )


def fly_team(w: HexWorld, steps: int) -> None:
    """``steps`` steps of the agents' own planners (spread out, some on their way home)."""
    cores = [HexAgentCore(hex_params(w.mission), i) for i in range(w.n_agents)]
    for _ in range(steps):
        shares = [a.sense(s, r) for a, (s, r) in zip(cores, w.observe())]
        inbox = w.route(shares)
        w.apply([a.decide(b).action for a, b in zip(cores, inbox)])


def oracle_cost_home(w: HexWorld, cell: int, heading: int, base: int) -> float:
    """Uniform-cost search over (cell, heading) with the spec's model A: F to the neighbour
    along the heading (cost 1), L / R to the next heading on the spot (0.5)."""
    nb = w.grid.neighbours()
    best = {(cell, heading): 0.0}
    todo = [(0.0, cell, heading)]
    while todo:
        d, c, h = heapq.heappop(todo)
        if c == base:
            return d
        if d > best[(c, h)]:
            continue
        moves = [((int(nb[c, h]), h), 1.0), ((c, (h + 1) % 6), 0.5), ((c, (h - 1) % 6), 0.5)]
        for (c2, h2), cost in moves:
            if c2 < 0 or w.blocked[c2]:
                continue
            if d + cost < best.get((c2, h2), math.inf):
                best[(c2, h2)] = d + cost
                heapq.heappush(todo, (d + cost, c2, h2))
    return math.inf


def test_the_next_action_home_by_hand():
    w = HexWorld(mission(agents=1, width=8, height=6, bases=[[1, 2]]))
    g = w.grid
    base = g.index(1, 2)
    free = np.zeros(g.n_cells, dtype=bool)
    east = g.index(3, 2)  # two cells east of the base, same row
    # heading west (3): straight home
    assert home_actions(g, free, [east], [3], [base], [False]) == [F]
    # heading east (0): a half turn first, three L or three R at the same cost: L first (F, L, R)
    assert home_actions(g, free, [east], [0], [base], [False]) == [L]
    # heading north-west (2): one turn to the left (to 3) beats two to the right
    assert home_actions(g, free, [east], [2], [base], [False]) == [L]
    # heading south-west (4): one turn to the right (to 3)
    assert home_actions(g, free, [east], [4], [base], [False]) == [R]
    # on the base, or landed: no action
    assert home_actions(g, free, [base], [0], [base], [False]) == [None]
    assert home_actions(g, free, [east], [3], [base], [True]) == [None]


def test_a_teammate_in_the_way_is_gone_round_and_two_never_take_one_cell():
    w = HexWorld(mission(agents=2, width=8, height=6, bases=[[0, 2], [6, 2]]))
    g, free = w.grid, np.zeros(w.grid.n_cells, dtype=bool)
    a, b = g.index(2, 2), g.index(4, 2)  # facing each other on row 2, homes behind the other
    acts = home_actions(g, free, [a, b], [0, 3], [g.index(6, 2), g.index(0, 2)], [False, False])
    # each heads for the cell between them; the second may not take the first's
    nb = g.neighbours()
    first = nb[a, 0] if acts[0] is F else a
    second = nb[b, 3] if acts[1] is F else b
    assert first != second and first != b and second != a


def test_an_agent_goes_round_a_teammate_that_does_not_move():
    w = HexWorld(mission(agents=2, width=8, height=6, bases=[[0, 2], [7, 2]]))
    g = w.grid
    w.cell = np.array([g.index(4, 2), g.index(2, 2)])  # agent 2 on agent 1's way west
    w.heading = np.array([3, 0])
    w.fuel[1] = 0.0  # agent 2 is stranded: it never moves
    w.recall()
    while not w.done:
        w.return_step()
    assert w.away() == (2,) and w.cell[0] == w.bases[0]  # agent 1 went round it


def test_a_lone_agent_flies_home_on_a_shortest_way():
    for seed in range(4):
        w = HexWorld(mission(agents=1, structure='scattered', seed=seed, fuel=200.0))
        fly_team(w, 25)
        want = oracle_cost_home(w, int(w.cell[0]), int(w.heading[0]), int(w.bases[0]))
        fuel = w.fuel[0]
        w.recall()
        while not w.done:
            w.return_step()
        assert w.state is MissionState.RECALLED and w.away() == ()
        assert fuel - w.fuel[0] == want  # the shortest way home, to the half unit


@pytest.mark.parametrize('structure', ['open', 'scattered', 'rooms'])
@pytest.mark.parametrize('seed', range(4))
def test_a_team_flies_home_within_the_bound_without_a_collision(structure, seed):
    w = HexWorld(mission(structure=structure, seed=seed))
    fly_team(w, 10 + 7 * seed)
    before = w.metrics()
    last = w.recall()
    assert last == w.step + hex_recall_limit(w.grid, w.blocked, w.cell, w.heading, w.bases)
    assert w.state is MissionState.RETURNING
    while not w.done:
        out = w.return_step()
        assert len(set(int(c) for c in w.cell)) == w.n_agents  # one agent a cell
        assert all(o.accepted for o in out), out  # nothing refused: no collision
    after = w.metrics()
    assert w.state is MissionState.RECALLED and w.step <= last
    assert w.away() == () and (w.cell == w.bases).all()
    assert (after.collision, after.refused) == (before.collision, before.refused)
    assert after.fuel_outs == before.fuel_outs


def test_a_recall_is_the_same_on_every_run():
    def flown():
        w = HexWorld(mission(structure='scattered', seed=3))
        fly_team(w, 20)
        w.recall()
        trail = []
        while not w.done:
            w.return_step()
            trail.append(tuple(w.cell))
        return trail

    assert flown() == flown()


def test_an_agent_out_of_fuel_is_left_away_and_named():
    w = HexWorld(mission(agents=2, seed=1))
    fly_team(w, 12)
    assert (w.cell != w.bases).all()
    w.fuel[1] = 0.0  # stranded
    last = w.recall()
    while not w.done:
        w.return_step()
    assert w.state is MissionState.RECALLED and w.step == last
    assert w.away() == (2,) and w.cell[0] == w.bases[0]


def test_at_the_bases_a_recall_ends_at_once_and_refuelling_goes_on():
    w = HexWorld(mission(agents=2))
    assert w.recall() >= 1 and w.state is MissionState.RECALLED and w.done
    with pytest.raises(RuntimeError, match='not returning'):
        w.return_step()


def test_abort_and_the_states_of_the_world():
    w = HexWorld(mission())
    assert w.state is MissionState.RUNNING and not w.done
    fly_team(w, 3)
    cells = w.cell.copy()
    w.abort()
    assert w.state is MissionState.ABORTED and w.done and (w.cell == cells).all()
    for call in (w.abort, w.recall, lambda: w.apply([None] * 3), w.return_step):
        with pytest.raises(RuntimeError):
            call()
    r = HexWorld(mission())
    fly_team(r, 5)
    r.recall()
    with pytest.raises(RuntimeError, match='recalled'):
        r.apply([None] * 3)
    r.return_step()
    r.abort()  # an abort stops the flight home where it is
    assert r.state is MissionState.ABORTED
    t = HexWorld(mission(steps=4))
    fly_team(t, 4)
    assert t.state is MissionState.TIMED_OUT and t.done


@pytest.mark.parametrize(
    'kwargs,match',
    [
        pytest.param(dict(cells=[0, 1]), r'headings must be a \(2,\) array', id='shapes'),
        pytest.param(dict(headings=[6]), r'headings must be a \(1,\) array of integers',
                     id='heading-range'),
        pytest.param(dict(cells=[999]), 'cells must be free cells', id='cell-range'),
        pytest.param(dict(landed=[1]), r'landed must be a \(1,\) bool array', id='landed-type'),
    ],
)  # fmt: skip
def test_bad_team_input_is_refused_naming_the_argument(kwargs, match):
    w = HexWorld(mission(agents=1))
    args = dict(cells=[5], headings=[0], bases=[0], landed=[False]) | kwargs
    with pytest.raises(ValueError, match=match):
        home_actions(w.grid, w.blocked, **args)
