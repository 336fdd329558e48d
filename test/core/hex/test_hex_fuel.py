"""The way home: exact costs, the shortest path home, the approximate geodesic and E34.

Exact home costs are checked against the oracle's reverse heap Dijkstra and, independently,
against forward Dijkstras from every state (the least cost to any of the base's states);
paths are replayed with the oracle's step function; the bug walk is replayed cell by cell and
bounded below by the exact cost (it is a feasible model A walk).  E34 is reproduced: the
straight-line (Euclidean) estimate is safe in an open grid and under-estimates behind a wall
with a gap, where the bug walk's estimate stays safe.
"""

import math

import numpy as np
import pytest
from core.hex import hex_oracle as O
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_array_equal

from coopsearch_agent.core.hex import fuel as F
from coopsearch_agent.core.hex import partition as P
from coopsearch_agent.core.hex.grid import N_HEADINGS, HexGrid, state

HYP = settings(max_examples=100, deadline=None)
MU_F, T_REF = 1.2, 5.0  # L1956


@st.composite
def maps_with_base(draw, max_side=7, fractions=(0.0, 0.1, 0.25, 0.4)):
    width, height = draw(st.integers(1, max_side)), draw(st.integers(1, max_side))
    grid = HexGrid(width, height)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    blocked = rng.random(grid.n_cells) < draw(st.sampled_from(fractions))
    base = int(rng.integers(grid.n_cells))
    blocked[base] = False
    return grid, blocked, base, rng


def replay_cost(grid, blocked, start_state, cells):
    """Model A cost of walking ``cells`` from ``start_state``: each move one neighbour along
    the centres (oracle geometry), turning in place the shorter way first."""
    table = O.neighbour_table(grid.width, grid.height)
    heading, cost = start_state % 6, 0.0
    assert cells[0] == start_state // 6
    for a, b in zip(cells, cells[1:]):
        assert not blocked[b]
        h = next(h for h in range(6) if table[(a, h)] == b)
        k = (h - heading) % 6
        cost += 0.5 * min(k, 6 - k) + 1.0
        heading = h
    return cost


# ----------------------------------------------------------------------------- visited


def random_trail(grid, blocked, base, rng, n_moves):
    """The cells of a random walk from the base over truly free cells (the oracle's geometry):
    what an agent that started at its base has stood in."""
    nb = O.neighbour_table(grid.width, grid.height)
    cell, trail = base, [base]
    for _ in range(n_moves):
        options = [nb[(cell, h)] for h in range(6)]
        options = [c for c in options if c is not None and not blocked[c]]
        if not options:
            break
        cell = int(options[rng.integers(len(options))])
        trail.append(cell)
    return trail


@HYP
@given(maps_with_base(), st.integers(0, 30), st.sampled_from([0.0, 0.3, 1.0]))
def test_visited_home_cost_bounds_the_true_one_which_bounds_the_known_maps(m, n_moves, seen):
    """True walls ``blocked``; the agent knows a share ``seen`` of them.  Over its trail
    (a subgraph of the true free graph, itself a subgraph of the known one):
    visited >= true >= exact-on-the-known-map, and the trail always leads home."""
    grid, blocked, base, rng = m
    known = blocked & (rng.random(grid.n_cells) < seen)
    trail = random_trail(grid, blocked, base, rng, n_moves)
    visited = np.zeros(grid.n_cells, dtype=bool)
    visited[trail] = True
    got = F.visited_home_costs(grid, known, visited, base)
    true = np.asarray(O.home_costs(O.Hex(grid.width, grid.height, blocked), 'A', base))
    exact = F.home_costs(grid, known, base)
    on = np.repeat(visited, N_HEADINGS)
    assert np.all(got[on] >= true[on]) and np.all(true >= exact)
    assert np.all(np.isfinite(got[on]))  # every trail cell is joined to the base by the trail
    assert np.all(np.isinf(got[~on]))  # never through a cell nobody stood in
    assert np.all(got[6 * base : 6 * base + 6] == 0.0)
    assert not got.flags.writeable


@HYP
@given(maps_with_base())
def test_visited_home_costs_over_every_free_cell_are_the_exact_ones(m):
    grid, blocked, base, _ = m
    got = F.visited_home_costs(grid, blocked, ~blocked, base)
    assert_array_equal(got, O.home_costs(O.Hex(grid.width, grid.height, blocked), 'A', base))


def test_visited_home_costs_restrict_the_graph_to_the_trail():
    """A 5 x 1 row, base 0: over the trail {0, 1, 2} the costs are the row's (the trail is the
    way), a cell off the trail is unreachable though free, and the base counts as visited even
    when the mask leaves it out."""
    grid = HexGrid(5, 1)
    free = np.zeros(5, dtype=bool)
    visited = np.array([False, True, True, False, False])
    got = F.visited_home_costs(grid, free, visited, 0)
    # heading 3 points west (towards the base) in the row; east-facing turns about (3 x 0.5)
    assert got[state(2, 3)] == 2.0 and got[state(2, 0)] == 3.5
    assert got[state(1, 3)] == 1.0 and np.all(got[0:6] == 0.0)
    assert np.all(np.isinf(got[state(3, 0) : state(4, 5) + 1]))
    assert_array_equal(got[: 3 * 6], F.home_costs(grid, free, 0)[: 3 * 6])


def test_visited_home_costs_need_the_agents_trail_to_join_its_cell_to_the_base():
    """A trail with a hole (a teammate's cell heard far away): that cell is visited, yet no
    way over visited cells joins it to the base, so its cost is inf, not a guess."""
    grid = HexGrid(6, 1)
    visited = np.array([True, True, False, False, True, False])
    got = F.visited_home_costs(grid, None, visited, 0, graph=P.prepare(grid, np.zeros(6, bool)))
    assert np.isfinite(got[state(1, 3)]) and np.all(np.isinf(got[state(4, 0) : state(4, 5) + 1]))


# ----------------------------------------------------------------------------- exact


@HYP
@given(maps_with_base(), st.sampled_from(['A', 'B']))
def test_home_costs_equal_the_oracle(m, model):
    grid, blocked, base, _ = m
    hexmap = O.Hex(grid.width, grid.height, blocked)
    got = F.home_costs(grid, blocked, base, model)
    assert_array_equal(got, O.home_costs(hexmap, model, base))
    edges = hexmap.edges(model)
    for s in range(0, grid.n_states, 5):  # forward, from the state, to any base state
        forward = O.heap_dijkstra(edges, grid.n_states, [s])
        assert got[s] == min(forward[6 * base : 6 * base + 6])
    assert np.all(got[6 * base : 6 * base + 6] == 0.0)
    assert np.all(np.isinf(got.reshape(-1, 6)[blocked]))
    assert not got.flags.writeable


@HYP
@given(maps_with_base(), st.sampled_from(['A', 'B']))
def test_home_path_is_a_feasible_shortest_way_home(m, model):
    grid, blocked, base, rng = m
    costs = F.home_costs(grid, blocked, base, model)
    reachable = np.flatnonzero(np.isfinite(costs))
    hexmap = O.Hex(grid.width, grid.height, blocked)
    for s in rng.choice(reachable, min(8, reachable.size), replace=False):
        path = F.home_path(grid, blocked, int(s), base, model)
        assert path[0] == s and path[-1] // 6 == base
        assert all(p // 6 != base for p in path[:-1])  # stops on arrival
        total = 0.0
        for a, b in zip(path, path[1:]):
            steps = [hexmap.step(a, act, model) for act in O.ACTIONS[model]]
            total += next(c for t, c in steps if t == b)
        assert total == costs[s]
        assert path == O.home_path(hexmap, model, int(s), base)  # F, L, R tie order


def test_home_path_at_the_base_and_unreachable():
    grid = HexGrid(5, 3)
    blocked = np.zeros(15, dtype=bool)
    blocked[grid.index(2, np.arange(3))] = True
    assert F.home_path(grid, blocked, state(0, 4), 0) == [state(0, 4)]
    with pytest.raises(ValueError, match='cannot be reached'):
        F.home_path(grid, blocked, state(4, 0), 0)
    assert np.isinf(F.home_costs(grid, blocked, 0)[state(4, 0)])


def test_home_path_accepts_precomputed_costs_and_a_graph():
    grid = HexGrid(6, 6)
    blocked = np.zeros(36, dtype=bool)
    graph = P.prepare(grid, blocked, 'B')
    costs = F.home_costs(grid, None, 3, 'B', graph=graph)
    assert F.home_path(grid, None, state(14, 0), 3, 'B', graph=graph, costs=costs) == F.home_path(
        grid, blocked, state(14, 0), 3, 'B'
    )
    with pytest.raises(ValueError, match='costs must have shape'):
        F.home_path(grid, blocked, state(14, 0), 3, 'B', costs=costs[:-1])


# ----------------------------------------------------------------------------- approximate


@HYP
@given(maps_with_base())
def test_bug_walk_is_a_feasible_walk_and_never_below_the_exact_cost(m):
    grid, blocked, base, _ = m
    exact = F.home_costs(grid, blocked, base, 'A')
    table = F.approximate_home_costs(grid, blocked, base)
    for s in range(grid.n_states):
        if blocked[s // 6]:
            assert np.isinf(table[s])
            continue
        walk = F.approximate_home_path(grid, blocked, s, base)
        assert walk.cost == F.approximate_home_cost(grid, blocked, s, base)
        assert table[s] == walk.cost  # the memoised table is the same walk
        if math.isfinite(walk.cost):
            assert walk.cells[-1] == base
            assert walk.cost == replay_cost(grid, blocked, s, walk.cells)
            assert walk.cost >= exact[s]
        else:  # it fails only where it loops or is stuck, never in free open space
            assert blocked.any() or grid.n_cells == 1


def test_bug_walk_on_a_heading_line_is_exact_and_zigzags_cost_turns():
    grid = HexGrid(12, 12)
    blocked = np.zeros(grid.n_cells, dtype=bool)
    base = grid.index(0, 6)
    exact = F.home_costs(grid, blocked, base)
    s = state(grid.index(9, 6), 3)  # due east of the base, facing west
    assert F.approximate_home_cost(grid, blocked, s, base) == exact[s] == 9.0
    table = F.approximate_home_costs(grid, blocked, base)
    free = np.isfinite(table)
    assert np.all(free)  # open grid: the walk always gets home
    assert np.all(table >= exact)
    assert np.count_nonzero(table > exact) > 0  # a line through centres zigzags


def test_bug_walk_skirts_a_wall():
    grid = HexGrid(11, 11)
    blocked = np.zeros(grid.n_cells, dtype=bool)
    blocked[grid.index(np.arange(1, 10), 5)] = True
    base = grid.index(5, 0)
    s = state(grid.index(5, 10), 4)
    walk = F.approximate_home_path(grid, blocked, s, base)
    assert math.isfinite(walk.cost) and walk.cells[-1] == base
    assert not blocked[list(walk.cells)].any()
    assert walk.cost >= F.home_costs(grid, blocked, base)[s]


def test_bug_walk_fails_when_the_base_is_walled_in():
    grid = HexGrid(7, 7)
    blocked = np.zeros(grid.n_cells, dtype=bool)
    base = grid.index(3, 3)
    blocked[grid.neighbours()[base]] = True
    s = state(0, 0)
    assert math.isinf(F.approximate_home_cost(grid, blocked, s, base))
    assert math.isinf(F.approximate_home_costs(grid, blocked, base)[s])
    lone = np.ones(grid.n_cells, dtype=bool)
    lone[[0, base]] = False  # an isolated start: no free neighbour at the first hit
    assert math.isinf(F.approximate_home_cost(grid, lone, s, base))


# ----------------------------------------------------------------------------- E34


def _straight_line_bound(grid, base):
    xy = grid.centres()
    euclid = np.hypot(*(xy - xy[base]).T)
    return np.repeat(MU_F * euclid + T_REF, N_HEADINGS)


def test_e34_straight_line_estimate_is_safe_in_an_open_grid():
    grid = HexGrid(20, 20)
    blocked = np.zeros(grid.n_cells, dtype=bool)
    for base in (0, grid.index(10, 10), grid.index(19, 19)):
        exact = F.home_costs(grid, blocked, base)
        assert np.all(_straight_line_bound(grid, base) >= exact)


def test_e34_wall_with_a_gap_the_straight_line_underestimates_the_bug_walk_does_not():
    grid = HexGrid(20, 20)
    blocked = np.zeros(grid.n_cells, dtype=bool)
    blocked[grid.index(np.arange(18), 10)] = True  # an 18-cell wall, a 2-cell gap at the end
    base = grid.index(0, 0)
    exact = F.home_costs(grid, blocked, base)
    reachable = np.isfinite(exact)
    assert reachable.sum() == 2292  # E34's state count
    short = reachable & (_straight_line_bound(grid, base) < exact)
    assert 300 < short.sum() < 1200  # many states would set out with too little fuel
    s = state(grid.index(0, 11), 0)  # just behind the wall, above the base
    assert _straight_line_bound(grid, base)[s] < exact[s]
    approx = F.approximate_home_costs(grid, blocked, base)
    ok = np.isfinite(approx)
    assert ok[s]
    assert np.all(F.return_cost(approx[ok], MU_F, T_REF) >= exact[ok])


# ----------------------------------------------------------------------------- return cost


def test_return_cost():
    assert F.return_cost(10.0, 1.2, 5.0) == pytest.approx(17.0, rel=1e-15)
    assert F.return_cost(math.inf, 1.2, 5.0) == math.inf
    out = F.return_cost(np.array([0.0, 2.5]), 1.0, 0.0)
    assert_array_equal(out, [0.0, 2.5])


@pytest.mark.parametrize(
    'args, match',
    [
        pytest.param((1.0, 0.9, 5.0), 'mu_f must be', id='mu_f-below-1'),
        pytest.param((1.0, math.nan, 5.0), 'mu_f must be', id='mu_f-nan'),
        pytest.param((1.0, 1.2, -1.0), 't_ref must be', id='t_ref-negative'),
        pytest.param((-1.0, 1.2, 5.0), 'd must be', id='d-negative'),
        pytest.param((math.nan, 1.2, 5.0), 'd must be', id='d-nan'),
    ],
)
def test_return_cost_rejects(args, match):
    with pytest.raises(ValueError, match=match):
        F.return_cost(*args)


GRID = HexGrid(3, 3)
BLOCK4 = np.zeros(9, dtype=bool)
BLOCK4[4] = True


@pytest.mark.parametrize(
    'call, match',
    [
        pytest.param(lambda: F.home_costs(GRID, BLOCK4, 4), 'base_cell 4 is blocked', id='base'),
        pytest.param(lambda: F.home_costs(GRID, BLOCK4, 9), r'in \[0, 8\]', id='base-range'),
        pytest.param(lambda: F.home_costs(GRID, BLOCK4, 1.0), 'integer cell', id='base-float'),
        pytest.param(lambda: F.home_costs(GRID, BLOCK4, 0, 'C'), 'model', id='model'),
        pytest.param(lambda: F.home_path(GRID, BLOCK4, 24, 0), 'is blocked', id='state-blocked'),
        pytest.param(lambda: F.home_path(GRID, BLOCK4, 54, 0), r'in \[0, 53\]', id='state-range'),
        pytest.param(lambda: F.home_path(GRID, BLOCK4, True, 0), 'integer state', id='state-bool'),
        pytest.param(lambda: F.approximate_home_cost(GRID, BLOCK4, 0, 4), 'blocked', id='approx'),
        pytest.param(
            lambda: F.approximate_home_cost(GRID, BLOCK4.astype(int), 0, 0),
            'boolean',
            id='approx-mask',
        ),
        pytest.param(lambda: F.approximate_home_costs(GRID, BLOCK4[:5], 0), 'shape', id='table'),
        pytest.param(
            lambda: F.visited_home_costs(GRID, BLOCK4, np.ones(5, bool), 0), 'visited', id='vis'
        ),
        pytest.param(
            lambda: F.visited_home_costs(GRID, BLOCK4, ~BLOCK4, 4), 'blocked', id='vis-base'
        ),
    ],
)
def test_fuel_rejects(call, match):
    with pytest.raises(ValueError, match=match):
        call()
