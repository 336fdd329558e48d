"""The limited turn-rate Voronoi partition against one-Dijkstra-per-agent oracles (spec 2.7).

Owners, costs and limited owners are compared bit for bit with ``hex_oracle.partition``
(both models, both tie rules, dyadic uncertainties so that sums are exact and ties are many,
zero-cost edges, limited ranges, refuelling agents), then the invariants and the effects of
Figs 5-2 and 5-6 b are checked on constructed layouts.
"""

import math

import numpy as np
import pytest
from core.hex import hex_oracle as O
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_array_equal

from coopsearch_agent.core.hex import partition as P
from coopsearch_agent.core.hex.grid import N_HEADINGS, HexGrid, state

HYP = settings(max_examples=150, deadline=None)
WEIGHTS = [(0.0, 1.0), (1.0, 1.0), (0.5, 2.0), (1.0, 0.0), (2.0, 0.5)]


@st.composite
def layouts(draw, max_side=7, max_agents=4):
    """A map, agents in distinct free cells and dyadic uncertainties (ties are frequent)."""
    width, height = draw(st.integers(1, max_side)), draw(st.integers(1, max_side))
    grid = HexGrid(width, height)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    blocked = rng.random(grid.n_cells) < draw(st.sampled_from([0.0, 0.15, 0.3]))
    free = np.flatnonzero(~blocked)
    n = min(draw(st.integers(1, max_agents)), free.size)
    if n == 0:
        blocked[0], free, n = False, np.array([0]), 1
    cells = rng.choice(free, n, replace=False)
    agents = cells * N_HEADINGS + rng.integers(0, N_HEADINGS, n)
    zeta = rng.integers(0, 5, grid.n_cells) / 4.0
    zeta[rng.random(grid.n_cells) < 0.5] = 0.0  # zero-cost edges when w_f = 0
    return grid, blocked, agents, zeta, rng


def oracle(grid, blocked, agents, model, **kw):
    return O.partition(O.Hex(grid.width, grid.height, blocked), model, list(agents), **kw)


@HYP
@given(
    layouts(),
    st.sampled_from(['A', 'B']),
    st.sampled_from(WEIGHTS),
    st.sampled_from(P.TIES),
    st.sampled_from([0, 1, 2, 4]),
)
def test_partition_equals_the_oracle(lay, model, weights, ties, r):
    grid, blocked, agents, zeta, _ = lay
    w_e, w_f = weights
    kw = dict(zeta=zeta, w_e=w_e, w_f=w_f, ties=ties, region_actions=r)
    got = P.partition(grid, blocked, agents, model=model, **kw)
    owner, cost, limited, _ = oracle(grid, blocked, agents, model, **kw)
    assert_array_equal(got.owner, owner)
    assert_array_equal(got.cost, cost)
    assert_array_equal(got.limited, limited)
    graph = P.prepare(grid, blocked, model)  # the cached path gives the same
    again = P.partition(grid, None, agents, model=model, graph=graph, **kw)
    for a, b in zip(again, got):
        assert_array_equal(a, b)


@HYP
@given(layouts(max_agents=3), st.sampled_from(['A', 'B']), st.sampled_from(P.TIES), st.data())
def test_refuelling_equals_the_oracle(lay, model, ties, data):
    grid, blocked, agents, zeta, rng = lay
    free = np.flatnonzero(~blocked)
    home = rng.choice(free, agents.size)
    refuelling = rng.random(agents.size) < 0.6
    kw = dict(
        ties=ties,
        refuelling=refuelling,
        home=home,
        region_actions=data.draw(st.sampled_from([0, 3])),
    )
    got = P.partition(grid, blocked, agents, model=model, **kw)
    owner, cost, limited, _ = oracle(grid, blocked, agents, model, **kw)
    assert_array_equal(got.owner, owner)
    assert_array_equal(got.cost, cost)
    assert_array_equal(got.limited, limited)


@HYP
@given(layouts(), st.sampled_from(['A', 'B']), st.sampled_from([0, 2, 4]))
def test_partition_invariants(lay, model, r):
    grid, blocked, agents, zeta, _ = lay
    part = P.partition(grid, blocked, agents, model=model, zeta=zeta, w_e=1.0, region_actions=r)
    reach = np.zeros(grid.n_cells, dtype=bool)
    for s in agents:
        reach |= np.isfinite(P.turn_distances(grid, blocked, int(s), model))
    assert_array_equal(part.owner >= 0, reach & ~blocked)  # one owner iff reachable and free
    assert np.all(part.owner[blocked] == -1)
    assert np.all(np.isfinite(part.cost) == (part.owner >= 0))
    assert np.all(part.cost[part.owner >= 0] >= 0)
    inside = part.limited >= 0
    assert_array_equal(part.limited[inside], part.owner[inside])  # a subset, same owners
    if r == 0:
        assert_array_equal(part.limited, part.owner)
    cells = agents // N_HEADINGS
    assert_array_equal(part.owner[cells], np.arange(agents.size))  # d_i(p_i) = 0
    assert_array_equal(part.limited[cells], np.arange(agents.size))
    assert np.all(part.cost[cells] == 0.0)
    for a in part:
        assert not a.flags.writeable


@HYP
@given(layouts(), st.sampled_from(['A', 'B']))
def test_uncertainty_weight_zero_is_the_unweighted_partition(lay, model):
    grid, blocked, agents, zeta, _ = lay
    plain = P.partition(grid, blocked, agents, model=model)
    zero = P.partition(grid, blocked, agents, model=model, zeta=zeta * 7.0 + 3.0, w_e=0.0)
    for a, b in zip(plain, zero):
        assert_array_equal(a, b)


@HYP
@given(layouts(max_agents=5), st.sampled_from(['A', 'B']), st.sampled_from(WEIGHTS))
def test_relabelling_moves_the_owners_away_from_ties(lay, model, weights):
    grid, blocked, agents, zeta, rng = lay
    w_e, w_f = weights
    perm = rng.permutation(agents.size)
    a = P.partition(grid, blocked, agents, model=model, zeta=zeta, w_e=w_e, w_f=w_f)
    b = P.partition(grid, blocked, agents[perm], model=model, zeta=zeta, w_e=w_e, w_f=w_f)
    _, _, _, d = oracle(grid, blocked, agents, model, zeta=zeta, w_e=w_e, w_f=w_f)
    d = np.array(d)
    m = d.min(axis=0)
    unique = np.isfinite(m) & (np.sum(d == m, axis=0) == 1)
    assert_array_equal(perm[b.owner[unique]], a.owner[unique])
    assert_array_equal(a.cost, b.cost)


def test_ties_go_to_the_lowest_or_highest_id_exactly():
    """One row: agents at both ends facing each other; the middle cell costs 2 for both."""
    grid = HexGrid(5, 1)
    agents = np.array([state(0, 0), state(4, 3)])
    low = P.partition(grid, np.zeros(5, dtype=bool), agents, ties='lowest_id')
    high = P.partition(grid, np.zeros(5, dtype=bool), agents, ties='highest_id')
    assert low.owner.tolist() == [0, 0, 0, 1, 1]
    assert high.owner.tolist() == [0, 0, 1, 1, 1]
    assert low.cost.tolist() == high.cost.tolist() == [0.0, 1.0, 2.0, 1.0, 0.0]
    swapped = P.partition(grid, np.zeros(5, dtype=bool), agents[::-1], ties='lowest_id')
    assert swapped.owner.tolist() == [1, 1, 0, 0, 0]  # the tie follows the index, not the agent


def test_a_tie_carried_down_a_corridor_is_resolved_exactly_far_from_where_it_starts():
    """Two agents reach the corridor's mouth in the same state at the same cost (one from the
    north-west turning left, one from the south-west turning right): every corridor cell is
    tied, deep into the tight subgraph, and goes to the tie rule's agent."""
    grid = HexGrid(10, 5)
    blocked = np.zeros(grid.n_cells, dtype=bool)
    blocked[grid.index(np.arange(3, 10), 1)] = True
    blocked[grid.index(np.arange(3, 10), 3)] = True
    mouth = grid.index(2, 2)
    nb = grid.neighbours()
    agents = np.array([state(nb[mouth, 2], 5), state(nb[mouth, 4], 1)])
    corridor = grid.index(np.arange(3, 10), 2)
    d = [P.turn_distances(grid, blocked, int(s)) for s in agents]
    assert_array_equal(d[0][corridor], d[1][corridor])  # the construction: all tied
    for ties, who in (('lowest_id', 0), ('highest_id', 1)):
        part = P.partition(grid, blocked, agents, ties=ties)
        owner, *_ = oracle(grid, blocked, agents, 'A', ties=ties)
        assert_array_equal(part.owner, owner)
        assert np.all(part.owner[corridor] == who)


def test_zero_cost_edges_do_not_lose_cells():
    grid = HexGrid(8, 6)
    blocked = np.zeros(grid.n_cells, dtype=bool)
    agents = np.array([state(grid.index(1, 1), 0), state(grid.index(6, 4), 2)])
    part = P.partition(grid, blocked, agents, zeta=np.zeros(grid.n_cells), w_e=1.0, w_f=0.0)
    assert np.all(part.owner >= 0) and np.all(part.cost == 0.0)  # everything tied at 0
    assert_array_equal(
        part.owner, oracle(grid, blocked, agents, 'A', zeta=np.zeros(48), w_e=1.0, w_f=0.0)[0]
    )


def test_headings_change_the_partition_fig_5_2():
    grid = HexGrid(15, 11)
    blocked = np.zeros(grid.n_cells, dtype=bool)
    cells = grid.index(np.array([4, 10]), np.array([5, 5]))
    east = P.partition(grid, blocked, cells * 6 + 0)
    west = P.partition(grid, blocked, cells * 6 + 3)
    changed = np.count_nonzero(east.owner != west.owner)
    assert changed > 0
    assert np.bincount(east.owner).tolist() != np.bincount(west.owner).tolist()


def test_uncertainty_pulls_uncertain_cells_to_the_agent_in_certain_territory_fig_5_6b():
    grid = HexGrid(15, 11)
    blocked = np.zeros(grid.n_cells, dtype=bool)
    _, row = grid.col_row(np.arange(grid.n_cells))
    zeta = np.where(row < 5, 1.0, 0.0)  # the lower half uncertain
    agents = np.array([state(grid.index(7, 8), 0), state(grid.index(7, 2), 0)])
    fuel_only = P.partition(grid, blocked, agents, zeta=zeta, w_e=0.0, w_f=1.0)
    weighted = P.partition(grid, blocked, agents, zeta=zeta, w_e=1.0, w_f=1.0)
    share = [float(zeta[p.owner == 0].sum()) for p in (fuel_only, weighted)]
    assert share[1] > share[0]  # agent 0 (certain half) takes more uncertainty


def test_refuelling_agent_owns_its_path_and_own_cell_exactly():
    grid = HexGrid(10, 8)
    blocked = np.zeros(grid.n_cells, dtype=bool)
    blocked[grid.index(np.arange(2, 8), 4)] = True
    base = grid.index(0, 0)
    s0 = state(grid.index(5, 6), 0)
    others = [state(grid.index(8, 2), 3), state(grid.index(3, 7), 1)]
    agents = np.array([s0, *others])
    path = O.home_path(O.Hex(10, 8, blocked), 'A', s0, base)
    path_cells = {s // 6 for s in path}
    part = P.partition(
        grid,
        blocked,
        agents,
        refuelling=np.array([True, False, False]),
        home=np.array([base, 0, 0]),
    )
    assert set(np.flatnonzero(part.owner == 0).tolist()) == path_cells
    assert np.all(part.cost[list(path_cells)] == 0.0)
    # an agent standing on the path keeps its own cell
    on_path = sorted(path_cells - {s0 // 6, base})[0]
    agents[2] = on_path * 6
    part = P.partition(
        grid,
        blocked,
        agents,
        refuelling=np.array([True, False, False]),
        home=np.array([base, 0, 0]),
    )
    assert set(np.flatnonzero(part.owner == 0).tolist()) == path_cells - {on_path}
    assert part.owner[on_path] == 2


def test_refuelling_agent_alone_in_a_pocket_takes_it():
    """Literal L1902 costs: cells no normal agent reaches go to the refuelling agent."""
    grid = HexGrid(7, 3)
    blocked = np.zeros(grid.n_cells, dtype=bool)
    blocked[grid.index(3, np.arange(3))] = True  # a wall: two pockets
    agents = np.array([state(grid.index(0, 1), 0), state(grid.index(5, 1), 0)])
    part = P.partition(
        grid,
        blocked,
        agents,
        refuelling=np.array([True, False]),
        home=np.array([grid.index(0, 0), 0]),
        refuel_cost=1e6,
    )
    left = grid.index(np.arange(3)[:, None], np.arange(3)[None, :]).ravel()
    assert np.all(part.owner[left] == 0)
    assert np.all(part.cost[left] % 1e6 == 0)


# ----------------------------------------------------------------------------- right of way


def _ways(grid, blocked, agents, bases):
    """Each agent's way home (cells) by the oracle's shortest path."""
    hexmap = O.Hex(grid.width, grid.height, blocked)
    return [
        {s // 6 for s in O.home_path(hexmap, 'A', int(a), int(b))} for a, b in zip(agents, bases)
    ]


@pytest.mark.parametrize('ties', P.TIES)
def test_of_two_refuelling_agents_on_each_others_way_the_lower_ranked_yields(ties):
    """Agent 0 on agent 1's base and agent 1 on agent 0's (adjacent bases): each way home
    holds the other's cell.  The higher-ranked one goes and claims its way; the other yields
    and is partitioned with normal costs, so it owns cells off the way to step into."""
    grid = HexGrid(8, 6)
    blocked = np.zeros(grid.n_cells, dtype=bool)
    bases = np.array([grid.index(2, 0), grid.index(3, 0)])
    agents = np.array([state(bases[1], 3), state(bases[0], 0)])
    refuel = np.array([True, True])
    way = P.right_of_way(grid, blocked, agents, refuel, bases, ties=ties)
    first = 0 if ties == 'lowest_id' else 1
    other = 1 - first
    assert way.going.tolist() == [i == first for i in range(2)]
    assert way.yielding.tolist() == [i == other for i in range(2)]
    want = _ways(grid, blocked, agents, bases)[first]
    assert set(np.flatnonzero(way.claim == first).tolist()) == want
    assert set(np.flatnonzero(way.claim >= 0).tolist()) == want
    assert way.paths[other].size == 0 and way.paths[first][0] == agents[first]
    part = P.partition(grid, blocked, agents, refuelling=way.going, home=bases, ties=ties)
    mine = set(np.flatnonzero(part.owner == other).tolist())
    assert not mine & (want - {agents[other] // 6})  # the yielder owns nothing on the way
    assert len(mine) > grid.n_cells // 2  # ... but a normal region to step into


def test_overlapping_ways_go_to_the_higher_ranked_and_an_agent_at_its_base_always_goes():
    grid = HexGrid(10, 8)
    blocked = np.zeros(grid.n_cells, dtype=bool)
    # agent 1's way home runs through agent 0's cell and then along agent 0's way; agent 2
    # stands on agent 0's way
    bases = np.array([grid.index(0, 0), grid.index(1, 0), grid.index(0, 2)])
    agents = np.array(
        [state(grid.index(0, 3), 2), state(grid.index(1, 5), 2), state(grid.index(0, 2), 0)]
    )
    ways = _ways(grid, blocked, agents, bases)
    assert agents[0] // 6 in ways[1] and agents[2] // 6 in ways[0]  # the layout is as said
    refuel = np.array([True, True, True])
    way = P.right_of_way(grid, blocked, agents, refuel, bases)
    # agent 2 is on its own base: it refuels there now, so it goes (its way is its cell)
    assert way.going.tolist() == [True, True, True] and not way.yielding.any()
    assert set(np.flatnonzero(way.claim == 0).tolist()) == ways[0]
    assert set(np.flatnonzero(way.claim == 1).tolist()) == ways[1] - ways[0]
    assert (way.claim == 2).sum() == 0 and way.paths[2].tolist() == [agents[2]]
    # the same agent 2 away from its base yields
    bases[2] = grid.index(9, 7)
    way = P.right_of_way(grid, blocked, agents, refuel, bases)
    assert way.going.tolist() == [True, True, False] and way.yielding.tolist() == [0, 0, 1]
    # a normal agent there neither goes nor yields: the agent core moves it off the way
    way = P.right_of_way(grid, blocked, agents, np.array([True, True, False]), bases)
    assert way.going.tolist() == [True, True, False] and not way.yielding.any()
    assert way.claim[agents[2] // 6] == 0


def test_partition_with_the_right_of_ways_paths_is_the_partition_without():
    grid = HexGrid(9, 7)
    rng = np.random.default_rng(3)
    blocked = rng.random(grid.n_cells) < 0.15
    free = np.flatnonzero(~blocked)
    cells = rng.choice(free, 5, replace=False)
    agents = cells * 6 + rng.integers(0, 6, 5)
    bases = rng.choice(free, 5, replace=False)
    refuel = np.array([True, False, True, True, False])
    way = P.right_of_way(grid, blocked, agents, refuel, bases)
    kw = dict(refuelling=way.going, home=bases, region_actions=3)
    a = P.partition(grid, blocked, agents, **kw)
    b = P.partition(grid, blocked, agents, paths=way.paths, **kw)
    for x, y in zip(a, b):
        assert_array_equal(x, y)
    bad = list(way.paths)
    bad[int(np.flatnonzero(way.going)[0])] = np.array([], dtype=np.int64)
    with pytest.raises(ValueError, match=r'paths\[\d\] must be agent'):
        P.partition(grid, blocked, agents, paths=bad, **kw)
    with pytest.raises(ValueError, match='paths must hold one way per agent'):
        P.partition(grid, blocked, agents, paths=way.paths[:2], **kw)
    with pytest.raises(ValueError, match='ties must be one of'):
        P.right_of_way(grid, blocked, agents, refuel, bases, ties='random')
    with pytest.raises(ValueError, match='home: the base cells are needed'):
        P.right_of_way(grid, blocked, agents, refuel, None)


def test_turn_distances_is_one_agent():
    grid = HexGrid(6, 5)
    blocked = np.zeros(grid.n_cells, dtype=bool)
    s = state(grid.index(2, 2), 4)
    part = P.partition(grid, blocked, [s])
    assert_array_equal(P.turn_distances(grid, blocked, s), part.cost)
    with pytest.raises(ValueError, match='one state'):
        P.turn_distances(grid, blocked, [s, s + 6])


G56 = HexGrid(3, 2)
FREE = np.zeros(6, dtype=bool)
ONE_BLOCKED = np.array([False, True, False, False, False, False])
BAD = [
    pytest.param(dict(agent_states=[36]), r'agent_states must be in \[0, 35\]', id='range'),
    pytest.param(dict(agent_states=[-1]), 'must be in', id='negative'),
    pytest.param(dict(agent_states=[1.5]), '1-d integer', id='float'),
    pytest.param(dict(agent_states=[]), '1-d integer', id='empty-list'),
    pytest.param(dict(agent_states=np.array([], dtype=int)), 'at least one', id='empty'),
    pytest.param(dict(agent_states=[6]), 'blocked', id='blocked'),
    pytest.param(dict(agent_states=[0, 3]), 'share a cell', id='same-cell'),
    pytest.param(dict(ties='random'), 'ties must be one of', id='ties'),
    pytest.param(dict(region_actions=-1), 'region_actions', id='range-negative'),
    pytest.param(dict(region_actions=True), 'region_actions', id='range-bool'),
    pytest.param(dict(region_actions=2.0), 'region_actions', id='range-float'),
    pytest.param(dict(refuelling=[1, 0]), 'refuelling must be', id='refuel-int'),
    pytest.param(dict(refuelling=np.array([True])), 'refuelling must be', id='refuel-shape'),
    pytest.param(dict(refuelling=np.array([True, False])), 'home: the base', id='no-home'),
    pytest.param(dict(home=[0]), 'home must be', id='home-shape'),
    pytest.param(dict(home=[0, 6]), 'home must be cells', id='home-range'),
    pytest.param(dict(home=[0, 1]), 'home: base cells', id='home-blocked'),
    pytest.param(dict(refuel_cost=0.0), 'refuel_cost', id='refuel-cost-zero'),
    pytest.param(dict(refuel_cost=math.inf), 'refuel_cost', id='refuel-cost-inf'),
    pytest.param(dict(zeta=np.zeros(5), w_e=1.0), 'zeta must have shape', id='zeta-shape'),
    pytest.param(dict(zeta=np.full(6, np.nan), w_e=1.0), 'finite', id='zeta-nan'),
    pytest.param(dict(w_e=0.0, w_f=0.0), 'at least one', id='no-weight'),
    pytest.param(dict(model='C'), 'model must be one of', id='model'),
]


@pytest.mark.parametrize('kwargs, match', BAD)
def test_partition_rejects(kwargs, match):
    args = dict(agent_states=[0, 30])
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        P.partition(G56, ONE_BLOCKED, args.pop('agent_states'), **args)


def test_partition_rejects_a_graph_of_another_map():
    graph = P.prepare(G56, FREE)
    with pytest.raises(ValueError, match='another blocked map'):
        P.partition(G56, ONE_BLOCKED, [0], graph=graph)


def test_with_free_cells_the_ways_home_run_over_them_and_may_cross_where_they_did_not():
    """An open 10 x 8 grid; agent 0's shortest way home runs up the left edge, but only a
    U-shaped trail (along row 5 to column 4, up column 4, back along row 0) is known free: its
    way follows the trail and claims the trail's cells; agent 1, standing on the shortest way
    in row 2, is then off agent 0's way and goes too (without ``free`` it would yield)."""
    grid = HexGrid(10, 8)
    blocked = np.zeros(grid.n_cells, dtype=bool)
    bases = np.array([grid.index(0, 0), grid.index(9, 7)])
    s0 = state(grid.index(0, 5), 0)
    straight = O.home_path(O.Hex(10, 8, blocked), 'A', s0, int(bases[0]))
    middle = next(s // 6 for s in straight if s // 6 // 10 == 2)  # its cell in row 2
    agents = np.array([s0, state(middle, 0)])
    trail = {grid.index(c, 5) for c in range(5)} | {grid.index(4, r) for r in range(6)}
    trail |= {grid.index(c, 0) for c in range(5)} | {int(agents[1] // 6)}
    free = np.zeros(grid.n_cells, dtype=bool)
    free[list(trail)] = True
    refuel = np.array([True, True])
    plain = P.right_of_way(grid, blocked, agents, refuel, bases)
    assert plain.going.tolist() == [True, False]  # agent 1 is on agent 0's straight way
    way = P.right_of_way(grid, blocked, agents, refuel, bases, free=free)
    assert way.going.tolist() == [True, True]
    cells0 = {int(s) // 6 for s in way.paths[0]}
    assert cells0 <= trail and agents[1] // 6 not in cells0
    assert {grid.index(4, 3), grid.index(2, 0)} <= cells0  # up column 4, back along row 0
    hexmap = O.Hex(grid.width, grid.height, ~free)  # the oracle on the trail as the only map
    assert way.paths[0].tolist() == O.home_path(hexmap, 'A', int(agents[0]), int(bases[0]))
    with pytest.raises(ValueError, match='free'):
        P.right_of_way(grid, blocked, agents, refuel, bases, free=free[:5])
