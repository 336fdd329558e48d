"""The chapter 5 DP (core/hex/planner.py) against the recursive brute-force oracle, its tie order,
its constraint ladder, the REFUEL choice, E31 and input validation."""

import math

import numpy as np
import pytest
from core.hex.hex_plan_oracle import Problem, cells_within, centre, decide, home_costs
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from coopsearch_agent.core.hex import planner as P
from coopsearch_agent.core.hex.graph import action_model, transitions
from coopsearch_agent.core.hex.grid import HexGrid, state
from coopsearch_agent.core.hex.maps import CoverageDensity
from coopsearch_agent.core.hex.types import HexMode

R = P.DecisionReason


def _mask(grid, cells):
    m = np.zeros(grid.n_cells, dtype=bool)
    m[list(cells)] = True
    return m


def _run(pb: Problem, grid: HexGrid):
    """The production decision for an oracle Problem."""
    return P.decide(
        np.array(pb.succ),
        pb.s0,
        grid=grid,
        costs=pb.costs,
        fuel=pb.fuel,
        region=np.array(pb.region),
        zeta=np.array(pb.zeta),
        gc=np.array(pb.gc),
        w_e=pb.w_e,
        w_c=pb.w_c,
        lam=pb.lam,
        mu=pb.mu,
        horizon=pb.horizon,
        teammates=np.array(pb.teammates, dtype=np.int64),
        comm_range=pb.comm_range,
        constraint=pb.comm_constraint,
        home=None if pb.home is None else np.array(pb.home),
        mu_f=pb.mu_f,
        t_ref=pb.t_ref,
        forbidden=np.array(pb.forbidden, dtype=np.int64),
        range_margins=np.array(pb.range_margins, dtype=float),
    )


@st.composite
def problems(draw, fuel=None, give_way=None, margined=False):
    """Small random grids, obstacles, maps, teammates, range modes, with and without fuel,
    with the agent's own cell in its region or not (giving way); ``margined``: 'all' with a
    one-move margin to each of one or two teammates, and a range that binds on these grids."""
    w, h = draw(st.integers(3, 7)), draw(st.integers(3, 7))
    grid = HexGrid(w, h)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    model = draw(st.sampled_from('AB'))
    blocked = rng.random(grid.n_cells) < draw(st.sampled_from([0.0, 0.15, 0.3]))
    own = int(rng.integers(grid.n_cells))
    blocked[own] = False
    succ = transitions(grid, blocked, model)
    free = np.flatnonzero(~blocked)
    others = free[free != own]
    n_mates = draw(st.integers(int(margined), min(2, others.size)))
    mates = rng.choice(others, n_mates, replace=False).tolist()
    extra = []
    if rng.random() < 0.3 and others.size > n_mates:
        extra = [int(rng.choice(np.setdiff1d(others, mates)))]
    horizon = draw(st.integers(1, 4))
    if draw(st.booleans()):
        region = rng.random(grid.n_cells) < 0.7
    else:  # a limited region: within `horizon` (or one fewer) actions
        s0 = state(own, int(rng.integers(6)))
        region = _mask(grid, cells_within(succ.tolist(), s0, max(horizon - 1, 1)))
    # the agent's cell outside its region: it stands on a teammate's way home and gives way
    region[own] = not draw(st.booleans() if give_way is None else st.just(give_way))
    if draw(st.booleans()):  # a few levels: exact ties are common
        zeta = rng.choice([0.0, 0.5, 1.0], grid.n_cells)
        gc = rng.choice([0.0, 1.0, 2.0], grid.n_cells)
    else:
        zeta = rng.random(grid.n_cells) * 2.0
        gc = rng.random(grid.n_cells) * 10.0
    with_fuel = draw(st.booleans()) if fuel is None else fuel
    home = None
    if with_fuel:
        base = int(rng.choice(free))
        home = home_costs(succ.tolist(), list(action_model(model).cost), base)
    return grid, Problem(
        width=w,
        succ=succ.tolist(),
        s0=state(own, int(rng.integers(6))),
        costs=list(action_model(model).cost),
        fuel=0.5 * draw(st.integers(0, 40)),
        region=region.tolist(),
        zeta=zeta.tolist(),
        gc=gc.tolist(),
        w_e=draw(st.sampled_from([0.0, 0.9, 1.0])),
        w_c=draw(st.sampled_from([0.0, 0.1, 1.0])),
        lam=draw(st.sampled_from([1.0, 0.9, 0.5])),
        mu=draw(st.sampled_from([0.5, 1.0, 0.25])),
        horizon=horizon,
        teammates=mates,
        comm_range=draw(st.sampled_from([1.5, 2.0, 2.5] if margined else [0.9, 1.5, 2.5, 5.0])),
        comm_constraint='all' if margined else draw(st.sampled_from(P.COMM_CONSTRAINTS)),
        home=home,
        mu_f=draw(st.sampled_from([1.0, 1.2])),
        t_ref=draw(st.sampled_from([0.0, 2.0, 5.0])),
        forbidden=extra,
        # none (5-6 as printed) or a margin per teammate (0, a move, half a move)
        range_margins=[P.MOVE_LENGTH] * n_mates if margined else draw(
            st.just([]) | st.lists(st.sampled_from([0.0, 1.0, 0.5]), min_size=n_mates,
                                   max_size=n_mates)
        ),
    )  # fmt: skip


# ----------------------------------------------------------------------------- the DP oracle


@settings(max_examples=400, deadline=None)
@given(problems())
def test_decision_equals_the_recursive_oracle(case):
    grid, pb = case
    got = _run(pb, grid)
    want = decide(pb)
    assert (got.action, got.mode, got.reason) == (want['action'], want['mode'], want['reason'])
    assert got.plan == want['actions']
    assert_array_equal(got.states, want['states'])
    assert got.n_feasible == want['n_feasible']
    if math.isfinite(want['value']):
        assert_allclose(got.value, want['value'], rtol=1e-12, atol=1e-12)
    else:
        assert got.value == want['value']


@settings(max_examples=200, deadline=None)
@given(problems(fuel=True))
def test_a_normal_plan_never_breaks_the_fuel_rule(case):
    grid, pb = case
    got = _run(pb, grid)
    if got.mode != HexMode.NORMAL or got.action == P.NO_ACTION:
        return
    fuel = pb.fuel
    for a, s in zip(got.plan, got.states):
        fuel -= pb.costs[a]
        assert pb.mu_f * pb.home[s] + pb.t_ref <= fuel


@settings(max_examples=200, deadline=None)
@given(problems() | problems(margined=True))
def test_a_dp_plan_keeps_every_constraint_on_every_step(case):
    grid, pb = case
    got = _run(pb, grid)
    if got.reason != R.DP:
        return
    xy = grid.centres()
    here, moved = pb.s0 // 6, False
    for s in got.states:
        cell = int(s) // 6
        moved |= cell != here
        # giving way (own cell outside the region), only the turns before leaving stay in it
        assert pb.region[cell] or (cell == here and not moved)
        assert cell not in pb.teammates and cell not in pb.forbidden
        if pb.comm_constraint != 'none' and pb.teammates:
            d = np.hypot(*(xy[pb.teammates] - xy[cell]).T)
            # the margins hold for every planned cell but the agent's own
            margin = np.array(pb.range_margins or [0.0] * len(pb.teammates)) * (cell != here)
            near = d <= pb.comm_range * (1 + P.RANGE_RTOL) - margin
            assert near.all() if pb.comm_constraint == 'all' else near.any()
    assert moved or pb.region[here]  # giving way: the plan leaves the cell


def test_the_oracle_enumerates_every_sequence_of_an_open_grid():
    grid = HexGrid(9, 9)
    succ = transitions(grid, np.zeros(grid.n_cells, dtype=bool), 'A')
    pb = Problem(
        9,
        succ.tolist(),
        state(40, 0),
        [1.0, 0.5, 0.5],
        0.0,
        [True] * 81,
        [0.0] * 81,
        [0.0] * 81,
        1.0,
        1.0,
        1.0,
        0.5,
        3,
        [],
        math.inf,
        'none',
        None,
        1.2,
        5.0,
        [],
    )
    got = decide(pb)
    assert got['n_feasible'] == 27 and got['actions'] == (0, 0, 0) and got['value'] == 0.0


# ----------------------------------------------------------------------------- stage values


def _open(width=9, height=9, model='A'):
    grid = HexGrid(width, height)
    return grid, transitions(grid, np.zeros(grid.n_cells, dtype=bool), model)


def _plan(grid, succ, s0, **kw):
    args = dict(
        costs=action_model('A').cost,
        fuel=100.0,
        region=np.ones(grid.n_cells, bool),
        zeta=np.zeros(grid.n_cells),
        gc=np.zeros(grid.n_cells),
        w_e=0.9,
        w_c=0.1,
        lam=1.0,
        mu=0.5,
        horizon=4,
    )
    args.update(kw)
    return P.decide(succ, s0, grid=grid, **args)


def test_in_plan_zeta_is_taken_before_each_visits_reduction():
    # O5-9: rotating in place T times visits the own cell T times: 1 + mu + mu^2 + mu^3
    grid, succ = _open()
    zeta = np.zeros(grid.n_cells)
    zeta[40] = 1.0
    d = _plan(grid, succ, state(40, 0), zeta=zeta, w_c=0.0, mu=0.5, horizon=4)
    assert d.plan[0] in (1, 2) and all(int(s) // 6 == 40 for s in d.states)
    assert d.value == pytest.approx(-0.9 * (1 + 0.5 + 0.25 + 0.125), rel=1e-15)


def test_the_discount_exponent_counts_the_actions_taken():
    grid, succ = _open()
    zeta = np.zeros(grid.n_cells)
    front = int(succ[state(40, 0), 0]) // 6
    zeta[front] = 1.0
    d = _plan(grid, succ, state(40, 0), zeta=zeta, w_c=0.0, w_e=1.0, lam=0.5, horizon=1)
    assert d.plan == (0,) and d.value == pytest.approx(-0.5)  # lam^1 at the first action


# ----------------------------------------------------------------------------- ties F < L < R


@pytest.mark.parametrize(
    'own_zeta, front_zeta, block_front, want',
    [
        pytest.param(0.0, 0.0, False, (0, 0, 0, 0), id='all-zero: F F F F'),
        pytest.param(1.0, 1.0, False, (0,), id='F ties L and R: F'),
        pytest.param(1.0, 0.0, False, (1,), id='L ties R, F worse: L'),
        pytest.param(0.0, 0.0, True, (1,), id='F blocked, L ties R: L'),
    ],
)
def test_ties_go_to_f_then_l_then_r(own_zeta, front_zeta, block_front, want):
    grid = HexGrid(9, 9)
    s0 = state(40, 0)
    blocked = np.zeros(grid.n_cells, dtype=bool)
    open_succ = transitions(grid, blocked, 'A')
    front = int(open_succ[s0, 0]) // 6
    blocked[front] = block_front
    succ = transitions(grid, blocked, 'A')
    zeta = np.zeros(grid.n_cells)
    zeta[40], zeta[front] = own_zeta, front_zeta
    # one step, so only the first action counts and the cells beyond do not break the tie
    d = _plan(grid, succ, s0, zeta=zeta, w_c=0.0, horizon=len(want))
    assert d.plan == want


def test_sequences_are_lexicographic_first_action_first():
    seq = P.sequences(3)
    assert seq.shape == (27, 3) and not seq.flags.writeable
    assert [tuple(r) for r in seq[:4]] == [(0, 0, 0), (0, 0, 1), (0, 0, 2), (0, 1, 0)]
    assert tuple(seq[-1]) == (2, 2, 2)


# ----------------------------------------------------------------------------- the ladder


def test_out_of_range_now_drops_the_range_and_stays_normal():
    # the teammate is 4 cells east and R = 2: every plan, even in place, is out of range
    grid, succ = _open()
    d = _plan(grid, succ, state(40, 0), teammates=[44], comm_range=2.0, constraint='all')
    assert (d.mode, d.reason) == (HexMode.NORMAL, R.DP_RANGE_RELAXED)
    d = _plan(grid, succ, state(40, 0), teammates=[44], comm_range=4.0, constraint='all')
    assert d.reason == R.DP


# ----------------------------------------------------------------------------- range margins


@pytest.mark.parametrize('model', ['A', 'B'])
def test_no_action_moves_a_centre_farther_than_move_length(model):
    """The margin of the range rule is one move: every action of both models keeps the cell or
    enters a neighbour, whose centre (odd-r geometry, written here) is exactly 1 away."""
    grid = HexGrid(7, 6)
    blocked = np.random.default_rng(3).random(grid.n_cells) < 0.2
    succ = transitions(grid, blocked, model)
    lengths = []
    for s, row in enumerate(succ.tolist()):
        for nxt in row:
            if nxt >= 0:
                (x0, y0), (x1, y1) = centre(s // 6, 7), centre(nxt // 6, 7)
                lengths.append(math.hypot(x1 - x0, y1 - y0))
    assert max(lengths) == pytest.approx(P.MOVE_LENGTH, rel=1e-15)
    assert all(v == 0.0 or v == pytest.approx(1.0, rel=1e-15) for v in lengths)


def test_a_margin_keeps_new_cells_inside_r_and_the_own_cell_at_r():
    # the teammate exactly R = 3 east; the uncertain cells are those between R - 1 and R of it
    grid, succ = _open()
    xy = grid.centres()
    d = np.hypot(*(xy - xy[43]).T)
    zeta = np.where((d > 2.0 + 1e-9) & (d <= 3.0 + 1e-9), 1.0, 0.0)
    kw = dict(zeta=zeta, w_c=0.0, teammates=[43], comm_range=3.0, constraint='all')
    printed = _plan(grid, succ, state(40, 3), **kw)
    assert printed.reason == R.DP and any(zeta[int(s) // 6] for s in printed.states)
    kept = _plan(grid, succ, state(40, 3), range_margins=[P.MOVE_LENGTH], **kw)
    assert kept.reason == R.DP  # staying 3 away is allowed: the range is not dropped
    for s in kept.states:
        assert int(s) // 6 == 40 or d[int(s) // 6] <= 2.0 + 1e-9


def test_a_pair_near_r_with_a_margin_on_both_sides_freezes_with_one_it_does_not():
    """Why one margin per pair: (2, 0) and (2, 23) are 19.92 apart and no neighbour of either
    is within R - 1 = 19 of the other (19.05 at best).  With the margin on both sides neither
    agent can ever move (a fixed point); the agent without it can step towards the other."""
    grid = HexGrid(6, 25)
    succ = transitions(grid, np.zeros(grid.n_cells, dtype=bool), 'A')
    a, b = grid.index(2, 0), grid.index(2, 23)
    xy = grid.centres()
    assert 19.0 < math.dist(xy[a], xy[b]) <= 20.0
    for me, mate in ((a, b), (b, a)):
        nbrs = {int(n) // 6 for h in range(6) for n in succ[state(me, h)] if n >= 0} - {me}
        assert min(math.dist(xy[c], xy[mate]) for c in nbrs) > 19.0
        zeta = np.ones(grid.n_cells)
        zeta[me] = 0.0  # every other cell is worth entering
        kw = dict(zeta=zeta, w_c=0.0, teammates=[mate], comm_range=20.0, constraint='all')
        for h in range(6):
            frozen = _plan(grid, succ, state(me, h), range_margins=[P.MOVE_LENGTH], **kw)
            assert frozen.reason == R.DP and {int(s) // 6 for s in frozen.states} == {me}
            free = _plan(grid, succ, state(me, h), range_margins=[0.0], **kw)
            assert free.reason == R.DP and {int(s) // 6 for s in free.states} != {me}


def _pair_step(grid, succ, a, b, h, margins, zeta, r):
    """Both agents' decisions (one action) when they decide at once against each other."""
    kw = dict(zeta=zeta, w_c=0.0, comm_range=r, constraint='all', horizon=1)
    d1 = _plan(grid, succ, state(a, h[0]), teammates=[b], range_margins=[margins[0]], **kw)
    d2 = _plan(grid, succ, state(b, h[1]), teammates=[a], range_margins=[margins[1]], **kw)
    return int(d1.states[0]) // 6, int(d2.states[0]) // 6


def test_the_printed_rule_lets_two_agents_step_apart_and_one_margin_does_not():
    # on one row, 2 apart with R = 3, facing away from each other, the uncertainty outside:
    # (5-6) as printed lets both step out, each 3 from the other's cell, and they end 4 apart;
    # with the second agent's margin only the first may step out
    grid, succ = _open()
    a, b = grid.index(3, 4), grid.index(5, 4)
    zeta = np.ones(grid.n_cells)
    zeta[a : b + 1] = 0.0
    xy = grid.centres()
    c1, c2 = _pair_step(grid, succ, a, b, (3, 0), (0.0, 0.0), zeta, 3.0)
    assert (c1, c2) == (a - 1, b + 1) and math.dist(xy[c1], xy[c2]) == 4.0
    c1, c2 = _pair_step(grid, succ, a, b, (3, 0), (0.0, P.MOVE_LENGTH), zeta, 3.0)
    assert (c1, c2) == (a - 1, b) and math.dist(xy[c1], xy[c2]) == 3.0


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from('AB'), st.sampled_from([1.0, 1.5, 2.0, 4.5]))
def test_two_agents_within_r_moving_at_once_stay_within_r(seed, model, r):
    """Two agents within R decide at once against each other's current cell, the first with
    no margin, the second with one move (the agent core's rule); where both keep the range
    (reason DP) they are within R after both actions, whatever the maps.  Distances from the
    oracle's centres; a move into the same cell is refused for both (the world's rule)."""
    second_margin = P.MOVE_LENGTH
    rng = np.random.default_rng(seed)
    grid = HexGrid(8, 7)
    blocked = rng.random(grid.n_cells) < 0.15
    free = np.flatnonzero(~blocked)
    if free.size < 2:
        return
    a, b = (int(c) for c in rng.choice(free, 2, replace=False))
    (xa, ya), (xb, yb) = centre(a, 8), centre(b, 8)
    if math.hypot(xa - xb, ya - yb) > r:
        return
    succ = transitions(grid, blocked, model)
    zeta = rng.random(grid.n_cells)
    kw = dict(
        zeta=zeta,
        w_c=0.0,
        costs=action_model(model).cost,
        comm_range=r,
        constraint='all',
        horizon=int(rng.integers(1, 5)),
    )
    d1 = _plan(grid, succ, state(a, int(rng.integers(6))), teammates=[b], range_margins=[0.0],
               forbidden=[b], **kw)  # fmt: skip
    d2 = _plan(grid, succ, state(b, int(rng.integers(6))), teammates=[a],
               range_margins=[second_margin], forbidden=[a], **kw)  # fmt: skip
    if d1.reason != R.DP or d2.reason != R.DP:
        assert model == 'B'  # model A can always turn in place, which keeps the range
        return
    c1, c2 = int(d1.states[0]) // 6, int(d2.states[0]) // 6
    if c1 == c2:
        c1, c2 = a, b
    (x1, y1), (x2, y2) = centre(c1, 8), centre(c2, 8)
    assert math.hypot(x1 - x2, y1 - y2) <= r * (1 + 1e-9), (c1, c2)


def test_low_fuel_switches_to_refuel():
    grid, succ = _open()
    home = np.array(home_costs(succ.tolist(), [1.0, 0.5, 0.5], 0))
    s0 = state(40, 0)
    need = 1.2 * home[s0] + 5.0
    # at the rule's edge a NORMAL plan home still exists (each step lowers mu_f h by more than
    # the fuel it costs); below it every first action breaks the rule
    ok = _plan(grid, succ, s0, home=home, fuel=need)
    low = _plan(grid, succ, s0, home=home, fuel=need - 0.5)
    assert ok.mode == HexMode.NORMAL and ok.reason == R.DP
    assert low.mode == HexMode.REFUEL and low.reason == R.REFUEL
    assert low.value == pytest.approx(home[s0])  # on a shortest way home


def test_model_b_boxed_in_has_no_action():
    grid = HexGrid(5, 5)
    s0 = state(12, 0)
    blocked = np.zeros(grid.n_cells, dtype=bool)
    for s in transitions(grid, blocked, 'B')[s0]:
        blocked[int(s) // 6] = True
    succ = transitions(grid, blocked, 'B')
    d = _plan(grid, succ, s0, costs=action_model('B').cost)
    assert d.action == P.NO_ACTION and d.reason == R.BOXED_IN and d.states.size == 0


# ----------------------------------------------------------------------------- REFUEL


def _walls(seed):
    grid = HexGrid(10, 8)
    rng = np.random.default_rng(seed)
    blocked = rng.random(grid.n_cells) < 0.2
    base = int(np.flatnonzero(~blocked)[0])
    succ = transitions(grid, blocked, 'A')
    return grid, blocked, base, succ, np.array(home_costs(succ.tolist(), [1.0, 0.5, 0.5], base))


@pytest.mark.parametrize('seed', range(4))
def test_refuel_steps_follow_a_shortest_way_home(seed):
    grid, _, base, succ, home = _walls(seed)
    costs = action_model('A').cost
    for s0 in np.flatnonzero(np.isfinite(home) & (home > 0))[::7]:
        s, spent = int(s0), 0.0
        while s // 6 != base:
            d = P.refuel_step(
                succ, s, grid=grid, costs=costs, home=home, region=np.ones(grid.n_cells, bool)
            )
            assert d.mode == HexMode.REFUEL and d.reason == R.REFUEL
            assert costs[d.action] + home[d.states[0]] == home[s]  # Bellman: a shortest step
            spent += costs[d.action]
            s = int(d.states[0])
        assert spent == home[s0]


def test_refuel_is_not_the_literal_min_of_the_successors_home_cost():
    # min home[s'] alone can move where the move ties a turn and so go 0.5 the long way
    # (docstring); seed 1's obstacles have 12 such states (an open grid has none)
    grid, _, base, succ, home = _walls(1)
    costs = np.asarray(action_model('A').cost)
    differ = 0
    for s in np.flatnonzero(np.isfinite(home) & (home > 0)):
        nxt = succ[s]
        h = np.where(nxt >= 0, home[np.maximum(nxt, 0)], np.inf)
        literal = int(np.argmin(h))
        d = P.refuel_step(
            succ, int(s), grid=grid, costs=costs, home=home, region=np.ones(grid.n_cells, bool)
        )
        if literal != d.action:
            differ += 1
            assert costs[literal] + h[literal] > home[s] == d.value
    assert differ > 0


def test_refuel_drops_range_then_region():
    grid, succ = _open()
    home = np.array(home_costs(succ.tolist(), [1.0, 0.5, 0.5], 0))
    s0 = state(40, 3)  # heading west, towards the base
    common = dict(costs=action_model('A').cost, home=home)
    free = P.refuel_step(succ, s0, grid=grid, region=np.ones(81, bool), **common)
    # only F brings it closer to home, and then only actions that do compete (no turning on
    # the spot while the way home is open)
    assert free.reason == R.REFUEL and free.n_feasible == 1
    # teammate 4 cells east, R = 1: no successor in range
    d = P.refuel_step(
        succ,
        s0,
        grid=grid,
        region=np.ones(81, bool),
        teammates=[44],
        comm_range=1.0,
        constraint='all',
        **common,
    )
    assert d.reason == R.REFUEL_RANGE_RELAXED and d.action == free.action
    # ... and a region holding none of the successors' cells
    d = P.refuel_step(
        succ,
        s0,
        grid=grid,
        region=_mask(grid, [0]),
        teammates=[44],
        comm_range=1.0,
        constraint='all',
        **common,
    )
    assert d.reason == R.REFUEL_REGION_RELAXED and d.action == free.action
    # the front cell taken by a teammate is never entered, whatever is relaxed
    d = P.refuel_step(succ, s0, grid=grid, region=_mask(grid, [0]), teammates=[39], **common)
    assert d.action != 0 and d.n_feasible == 2


# ----------------------------------------------------------------------------- E31


def _e31_setup():
    """30 x 30 open grid, p = 0.5, sigma = 4; three agents in a corner, V_i by hex distance."""
    grid = HexGrid(30, 30)
    succ = transitions(grid, np.zeros(grid.n_cells, dtype=bool), 'A')
    phi = CoverageDensity(grid, 4.0, np.full(grid.n_cells, 0.5)).phi
    agents = [grid.index(2, 2), grid.index(5, 2), grid.index(2, 5)]
    dist = np.stack([grid.hex_distance(np.arange(grid.n_cells), a) for a in agents])
    owner = np.argmin(dist, axis=0)  # lowest id on ties
    return grid, succ, phi, agents, owner


@pytest.mark.parametrize('heading', [0, 2, 4])
def test_e31_printed_coverage_decides_every_move_and_the_normalised_one_does_not(heading):
    grid, succ, phi, agents, owner = _e31_setup()
    s0 = state(agents[1], heading)
    v = owner == 1
    region = v & _mask(grid, cells_within(succ.tolist(), s0, 4))
    rng = np.random.default_rng(heading)
    printed = P.coverage_terms(grid, v, phi)
    normal = P.coverage_terms(grid, np.flatnonzero(v), phi, normalised=True)
    # one move changes w_c g_c by more than the whole exploration term can (w_e zeta <= 0.9)
    step = 0.1 * np.abs(printed[int(succ[s0, 0]) // 6] - printed[agents[1]])
    assert step > 0.9
    changed = 0
    for _ in range(10):
        zeta = rng.random(grid.n_cells)
        kw = dict(region=region, zeta=zeta, mu=0.5, lam=1.0, horizon=4)
        both = _plan(grid, succ, s0, gc=printed, w_e=0.9, w_c=0.1, **kw)
        cover = _plan(grid, succ, s0, gc=printed, w_e=0.0, w_c=0.1, **kw)
        assert both.plan == cover.plan  # exploration never matters
        both = _plan(grid, succ, s0, gc=normal, w_e=0.9, w_c=0.1, **kw)
        cover = _plan(grid, succ, s0, gc=normal, w_e=0.0, w_c=0.1, **kw)
        changed += both.plan != cover.plan
    assert changed >= 5


# ----------------------------------------------------------------------------- coverage term


def _centres(grid):
    out = []
    for c in range(grid.n_cells):
        col, row = c % grid.width, c // grid.width
        out.append((col + 0.5 * (row % 2), row * math.sqrt(3) / 2))
    return out


@pytest.mark.parametrize('size', [(8, 6), (5, 9), (1, 4), (13, 1)])
def test_coverage_terms_printed_and_normalised_equal_the_double_sum(size):
    grid = HexGrid(*size)
    rng = np.random.default_rng(5)
    v = rng.random(grid.n_cells) < 0.5
    v[0] = True
    phi = rng.random(grid.n_cells)
    xy = _centres(grid)
    got = P.coverage_terms(grid, v, phi)
    norm = P.coverage_terms(grid, np.flatnonzero(v), phi, normalised=True)
    mass = sum(phi[q] for q in range(grid.n_cells) if v[q])
    for c in range(grid.n_cells):
        want = sum(math.dist(xy[q], xy[c]) * phi[q] for q in range(grid.n_cells) if v[q])
        # FFT rounding: ~1e-16 of the largest term, relative to the sum
        assert got[c] == pytest.approx(want, rel=1e-12, abs=1e-12)
        assert norm[c] == pytest.approx(want / mass, rel=1e-12, abs=1e-12)


def test_coverage_terms_of_a_vanishing_density_are_zero():
    grid = HexGrid(4, 4)
    assert_array_equal(P.coverage_terms(grid, np.ones(16, bool), np.zeros(16), True), 0.0)
    assert_array_equal(P.coverage_terms(grid, [], np.ones(16)), 0.0)


@pytest.mark.parametrize(
    'region, phi, match',
    [
        pytest.param([16], np.ones(16), 'region_cells', id='cell off grid'),
        pytest.param(np.ones(15, bool), np.ones(16), 'region_cells', id='mask shape'),
        pytest.param([0], -np.ones(16), 'phi', id='negative phi'),
        pytest.param([0], np.ones(15), 'phi', id='phi shape'),
    ],
)
def test_coverage_terms_reject_bad_input(region, phi, match):
    with pytest.raises(ValueError, match=match):
        P.coverage_terms(HexGrid(4, 4), region, phi)


# ----------------------------------------------------------------------------- validation


def _valid():
    grid, succ = _open(4, 4)
    return (
        grid,
        succ,
        dict(
            costs=(1.0, 0.5, 0.5),
            fuel=10.0,
            region=np.ones(16, bool),
            zeta=np.zeros(16),
            gc=np.zeros(16),
            w_e=0.9,
            w_c=0.1,
            lam=1.0,
            mu=0.5,
            horizon=2,
        ),
    )


@pytest.mark.parametrize(
    'change, match',
    [
        pytest.param(dict(horizon=0), 'horizon', id='horizon 0'),
        pytest.param(dict(horizon=9), 'horizon', id='horizon 9'),
        pytest.param(dict(horizon=2.0), 'horizon', id='horizon float'),
        pytest.param(dict(costs=(1.0, 0.5)), 'costs', id='two costs'),
        pytest.param(dict(costs=(1.0, -0.5, 0.5)), 'costs', id='negative cost'),
        pytest.param(dict(fuel=-1.0), 'fuel', id='negative fuel'),
        pytest.param(dict(region=np.ones(15, bool)), 'region', id='region shape'),
        pytest.param(dict(region=np.ones(16)), 'region', id='region not bool'),
        pytest.param(dict(zeta=np.full(16, -1.0)), 'zeta', id='negative zeta'),
        pytest.param(dict(zeta=np.full(16, np.nan)), 'zeta', id='NaN zeta'),
        pytest.param(dict(gc=np.full(16, np.nan)), 'gc', id='NaN gc where used'),
        pytest.param(dict(w_e=-0.1), 'w_e', id='negative w_e'),
        pytest.param(dict(lam=0.0), 'lam', id='lam 0'),
        pytest.param(dict(lam=1.5), 'lam', id='lam > 1'),
        pytest.param(dict(mu=0.0), 'mu', id='mu 0'),
        pytest.param(dict(constraint='some'), 'constraint', id='constraint'),
        pytest.param(dict(comm_range=-1.0), 'comm_range', id='negative range'),
        pytest.param(dict(comm_range=np.nan), 'comm_range', id='NaN range'),
        pytest.param(
            dict(teammates=[0], range_margins=[1.0, 1.0]), 'range_margins', id='margins per mate'
        ),
        pytest.param(dict(teammates=[0], range_margins=[-1.0]), 'range_margins', id='margin < 0'),
        pytest.param(
            dict(teammates=[0], range_margins=[np.nan]), 'range_margins', id='NaN margin'
        ),
        pytest.param(dict(range_margins=[1.0]), 'range_margins', id='margin, no teammate'),
        pytest.param(dict(teammates=[16]), 'teammates', id='teammate off grid'),
        pytest.param(dict(teammates=[5]), 'own cell', id='teammate on own cell'),
        pytest.param(dict(home=np.zeros(16)), 'home', id='home per cell'),
        pytest.param(dict(home=np.full(96, np.nan)), 'home', id='NaN home'),
        pytest.param(dict(forbidden=[-1]), 'forbidden', id='forbidden off grid'),
    ],
)
def test_plan_rejects_bad_input(change, match):
    grid, succ, kw = _valid()
    kw.update(change)
    with pytest.raises(ValueError, match=match):
        P.decide(succ, state(5, 0), grid=grid, **kw)


@pytest.mark.parametrize(
    'args, match',
    [
        pytest.param(dict(s0=96), 's0', id='state off grid'),
        pytest.param(dict(s0=True), 's0', id='bool state'),
        pytest.param(dict(succ=np.zeros((96, 2), np.int64)), 'succ', id='succ shape'),
        pytest.param(dict(succ=np.full((96, 3), 96)), 'succ', id='succ range'),
        pytest.param(dict(grid=(4, 4)), 'grid', id='grid not a HexGrid'),
    ],
)
def test_plan_rejects_bad_tables(args, match):
    grid, succ, kw = _valid()
    call = dict(grid=grid, succ=succ, s0=state(5, 0))
    call.update(args)
    with pytest.raises(ValueError, match=match):
        P.decide(call['succ'], call['s0'], grid=call['grid'], **kw)


def test_refuel_step_needs_home():
    grid, succ, _ = _valid()
    with pytest.raises(ValueError, match='home'):
        P.refuel_step(succ, 0, grid=grid, costs=(1, 0.5, 0.5), region=np.ones(16, bool), home=None)


def test_the_decision_is_frozen():
    grid, succ, kw = _valid()
    d = P.decide(succ, state(5, 0), grid=grid, **kw)
    assert not d.states.flags.writeable
    with pytest.raises(AttributeError):
        d.action = 1


# ----------------------------------------------------------------------------- trail bound


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 4), st.integers(0, 25))
def test_the_trail_bound_is_an_upper_bound_of_the_way_home_over_the_plans_own_cells(
    seed, horizon, n_moves
):
    """For every sequence, at each step up to its first impossible action, the bound is >= the
    least cost home over the visited cells plus the cells the plan has entered so far (what the
    agent will have stood in): computed by a restricted Dijkstra, not by the bound's recursion.
    Where the plan stays on visited cells with the trail's cost, it is that cost exactly."""
    from coopsearch_agent.core.hex import fuel as hex_fuel

    rng = np.random.default_rng(seed)
    grid = HexGrid(int(rng.integers(3, 7)), int(rng.integers(3, 7)))
    blocked = rng.random(grid.n_cells) < 0.2
    base = int(rng.choice(np.flatnonzero(~blocked)))
    succ = transitions(grid, blocked, 'A')
    s, trail = state(base, int(rng.integers(6))), {base}
    for _ in range(n_moves):  # a random walk from the base: the agent's trail
        nxt = succ[s, int(rng.integers(3))]
        s = s if nxt < 0 else int(nxt)
        trail.add(s // 6)
    visited = _mask(grid, trail)
    home = hex_fuel.visited_home_costs(grid, blocked, visited, base)
    c = P._common(grid, succ, s, action_model('A').cost, np.ones(grid.n_cells, bool), home,
                  (), (), math.inf, 'none')  # fmt: skip
    seq = P.sequences(horizon)
    states = P._rollout(c, seq)
    bound = P._trail_bound(c, seq, np.where(states < 0, s, states))
    assert bound.shape == seq.shape
    for i in range(0, seq.shape[0], max(1, seq.shape[0] // 20)):
        stood = visited.copy()
        for t in range(horizon):
            if states[i, t] < 0:
                break
            stood[states[i, t] // 6] = True
            truth = hex_fuel.visited_home_costs(grid, blocked, stood, base)[states[i, t]]
            assert np.isfinite(bound[i, t]) and bound[i, t] >= truth, (i, t)
            if np.isfinite(home[states[i, t]]):
                assert bound[i, t] <= home[states[i, t]]


def test_the_trail_bound_lets_an_agent_explore_where_the_visited_costs_alone_would_not():
    """On an open row of visited cells, the cells off it have no visited cost: with
    ``home`` alone every plan that leaves the trail breaks the fuel rule (inf), so the agent
    only turns in place; the trail bound prices the way back over the plan's own cells."""
    from coopsearch_agent.core.hex import fuel as hex_fuel

    grid, succ = _open()
    visited = _mask(grid, range(0, 5))  # the first row, base 0
    home = hex_fuel.visited_home_costs(grid, np.zeros(grid.n_cells, bool), visited, 0)
    s0 = state(4, 1)  # heading 1 leaves the row
    zeta = np.ones(grid.n_cells)
    zeta[:5] = 0.0  # nothing left to learn on the trail
    kw = dict(home=home, fuel=100.0, zeta=zeta)
    plain = _plan(grid, succ, s0, **kw)
    trail = _plan(grid, succ, s0, trail=True, **kw)
    assert plain.mode == HexMode.NORMAL and all(st_ // 6 < 5 for st_ in plain.states)
    assert trail.mode == HexMode.NORMAL and trail.plan[0] == 0 and trail.states[0] // 6 >= 5
    # and the bound still binds: with little fuel the same agent goes home
    low = _plan(grid, succ, s0, trail=True, **{**kw, 'fuel': 1.2 * home[s0] + 5.0 - 0.5})
    assert low.mode == HexMode.REFUEL and low.value == pytest.approx(home[s0])
