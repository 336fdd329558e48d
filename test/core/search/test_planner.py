"""Tests of the rolling-horizon DP planner (thesis eqs. 3-3 to 3-12)."""

import pathlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from coopsearch_agent.core.search import planner as P
from coopsearch_agent.core.search import tree_kernel
from coopsearch_agent.core.search.motion import TURNS, MotionModel

HYP = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


ROOT = pathlib.Path(__file__).resolve().parents[3]


def _model(width=12, height=10, speed=1.0, n_headings=16, turn_steps=1, footprint=2):
    return MotionModel(width, height, speed, n_headings, turn_steps, footprint)


@st.composite
def scenarios(draw, max_horizon=4):
    """A random model, agent state, maps, horizon, after-look and discount."""
    model = _model(
        width=draw(st.integers(4, 14)),
        height=draw(st.integers(4, 14)),
        speed=draw(st.sampled_from([0.6, 1.0, 1.5, 2.3])),
        n_headings=draw(st.sampled_from([4, 8, 16])),
        turn_steps=1,
        footprint=draw(st.integers(1, 3)),
    )
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, model.width)
    y = rng.uniform(0, model.height)
    h = int(rng.integers(model.n_headings))
    n_maps = draw(st.integers(1, 3))
    maps = rng.random((n_maps, model.height, model.width)) ** 3
    maps[rng.random(maps.shape) < 0.3] = 0.0
    maps /= max(1.0, maps.sum())
    horizon = draw(st.integers(1, max_horizon))
    if draw(st.booleans()):
        after_look = P.dempster_after_look(draw(st.sampled_from([0.1, 0.5, 0.9])))
    else:
        after_look = P.miss_posterior_after_look(0.9, draw(st.sampled_from([0.0, 0.05, 0.3])))
    rho = rng.random((horizon, model.height, model.width)) if draw(st.booleans()) else None
    kwargs = dict(
        after_look=after_look,
        rho=rho,
        discount=draw(st.sampled_from([1.0, 0.9])),
        delta=draw(st.sampled_from([1.0, 0.8])),
    )
    return model, (x, y, h), maps, horizon, kwargs


# ----------------------------------------------------------------------------- swept cells


@HYP
@given(st.integers(0, 2**32 - 1), st.sampled_from([0.3, 1.0, 1.7, 3.0]), st.integers(1, 3))
def test_segment_cells_equal_motion_model(seed, speed, footprint):
    model = _model(speed=speed, footprint=footprint)
    rng = np.random.default_rng(seed)
    x0 = rng.uniform(-2, model.width + 2, 50)
    y0 = rng.uniform(-2, model.height + 2, 50)
    x1, y1, _ = model.step(x0, y0, rng.integers(0, 16, 50), rng.choice(TURNS, 50))
    got = P.segment_cells(model, x0, y0, x1, y1)
    for i in range(50):
        row = got[i]
        assert_array_equal(np.unique(row[row >= 0]), model.swept_cells(x0[i], y0[i], x1[i], y1[i]))


@HYP
@given(
    st.integers(0, 2**32 - 1),
    st.sampled_from([0.5, 1.0, 2.0, 2**0.5]),
    st.integers(1, 3),
    st.sampled_from([4, 8]),
)
def test_segment_cells_on_lattice_points(seed, speed, footprint, n_headings):
    """Starts on a quarter-cell lattice with axis and diagonal headings: crossings of both
    axes at the same instant, segments along cell edges."""
    model = _model(speed=speed, footprint=footprint, n_headings=n_headings)
    rng = np.random.default_rng(seed)
    x0 = rng.integers(0, 4 * model.width, 50) / 4.0
    y0 = rng.integers(0, 4 * model.height, 50) / 4.0
    x1, y1, _ = model.step(x0, y0, rng.integers(0, n_headings, 50), rng.choice(TURNS, 50))
    got = P.segment_cells(model, x0, y0, x1, y1)
    for i in range(50):
        row = got[i]
        assert_array_equal(np.unique(row[row >= 0]), model.swept_cells(x0[i], y0[i], x1[i], y1[i]))


@HYP
@given(scenarios(max_horizon=4))
def test_tree_swept_cells_equal_motion_model(scenario):
    """Every edge of the vectorised tree sweeps exactly MotionModel.swept_cells."""
    model, (x, y, h), maps, horizon, _ = scenario
    rho = np.ones((horizon, model.height, model.width))
    tree = P._expand_tree(
        model,
        np.array([x]),
        np.array([y]),
        np.array([h]),
        horizon,
        maps,
        P.dempster_after_look(0.5),
        rho,
        np.ones(horizon),
        keep_cells=True,
    )
    px, py, ph = np.array([x]), np.array([y]), np.array([h])
    for lev, (_, x1, y1, h1) in enumerate(tree.levels):
        parent = np.arange(x1.size) // 3
        turns = np.tile(TURNS, px.size)
        ex, ey, eh = model.step(px[parent], py[parent], ph[parent], turns)
        assert_array_equal(x1, ex)
        assert_array_equal(y1, ey)
        assert_array_equal(h1, eh)
        for c in range(x1.size):
            row = tree.cells[lev][c]
            expected = model.swept_cells(px[parent[c]], py[parent[c]], x1[c], y1[c])
            assert_array_equal(np.unique(row[row >= 0]), expected)
        px, py, ph = x1, y1, h1


# ----------------------------------------------------------------------------- vs reference


#: The production planner (the compiled kernel) and its two references.
PLANNERS = [P.plan_kernel, P.plan_vectorised, P.plan_recursive]
PLANNER_IDS = ['kernel', 'vec', 'rec']


def _same_decision(a: P.Plan, b: P.Plan) -> None:
    """The same path, value and states to the last bit: the three planners sum every gain
    left to right in ascending cell order, so not even the rounding differs."""
    assert (a.turn, a.turns, a.path_index, a.n_feasible_steps, a.n_paths) == (
        b.turn,
        b.turns,
        b.path_index,
        b.n_feasible_steps,
        b.n_paths,
    )
    assert a.expected_gain.hex() == b.expected_gain.hex()
    assert a.positions.tobytes() == b.positions.tobytes()
    assert a.headings.tobytes() == b.headings.tobytes()


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios(max_horizon=4))
def test_kernel_equals_vectorised_and_recursive(scenario):
    model, state, maps, horizon, kwargs = scenario
    kernel = P.plan_kernel(model, state, maps, horizon, **kwargs)
    fast = P.plan_vectorised(model, state, maps, horizon, **kwargs)
    ref = P.plan_recursive(model, state, maps, horizon, **kwargs)
    assert kernel.n_paths == 3**horizon
    _same_decision(kernel, ref)
    _same_decision(fast, ref)


@HYP
@given(scenarios(max_horizon=7))
def test_kernel_equals_vectorised_at_longer_horizons(scenario):
    model, state, maps, horizon, kwargs = scenario
    _same_decision(
        P.plan_kernel(model, state, maps, horizon, **kwargs),
        P.plan_vectorised(model, state, maps, horizon, **kwargs),
    )


def test_the_planners_agree_at_horizon_5_and_on_ties():
    model = _model(20, 20)
    rng = np.random.default_rng(3)
    maps = rng.random((2, 20, 20)) * 0.01
    al = P.miss_posterior_after_look(0.9, 0.1)
    for state in [(10.3, 10.7, 3), (1.2, 18.5, 6), (19.5, 0.4, 14)]:
        a, b, c = (planner(model, state, maps, 5, after_look=al) for planner in PLANNERS)
        _same_decision(a, c)
        _same_decision(b, c)
    # An all-zero map ties every path: all pick the lowest feasible index.
    zero = np.zeros((20, 20))
    for planner in PLANNERS:
        plan = planner(model, (10.5, 10.5, 0), zero, 3, after_look=al)
        assert plan.path_index == 0 and plan.turns == (-1, -1, -1)


def test_near_ties_go_to_the_lowest_index():
    """Two paths whose values differ by less than TIE_RTOL: the lower index wins, whatever
    comes first in the walk; a larger difference is not a tie."""
    model = _corridor()
    al = P.dempster_after_look(0.5)
    # From x = 1.5 heading east, T = 1: index 0 and 2 (either reverse) reach cell a, index 1
    # (straight) reaches cell c.
    for c_value, want in [(0.4 * (1 + 1e-13), 0), (0.4 * (1 + 1e-9), 1), (0.4, 0)]:
        grid = np.array([[0.4, 0.0, c_value, 0.0]])
        for planner in PLANNERS:
            assert planner(model, (1.5, 0.5, 0), grid, 1, after_look=al).path_index == want


def _offer_all(value, depth):
    rec_v = np.empty(tree_kernel._RECORDS)
    rec_i = np.empty(tree_kernel._RECORDS, dtype=np.int64)
    state = np.array([-1, 0, 0], dtype=np.int64)
    best = -np.inf
    for i in range(len(value)):
        rec_v, rec_i, best = tree_kernel._offer(
            rec_v, rec_i, state, best, i, value[i], int(depth[i]), P.TIE_RTOL
        )
    return int(state[0]), int(rec_i[state[1]]), rec_v.size


@HYP
@given(st.integers(0, 2**32 - 1), st.integers(1, 400), st.sampled_from([0.0, 1e-13, 1e-6]))
def test_the_kernels_running_selection_equals_select(seed, n, spread):
    """The kernel keeps only the leaves that can still win (records of the deepest class
    within the tie tolerance of the running best) and must pick what ``_select`` picks from
    all of them: deepest class first, then the lowest index within TIE_RTOL of the best.
    Values rising in steps far below the tolerance overflow the initial buffer."""
    rng = np.random.default_rng(seed)
    depth = rng.integers(0, 3, n)
    value = 1.0 + np.cumsum(rng.random(n)) * spread if spread else rng.random(n).round(1)
    deepest, index, _ = _offer_all(value, depth)
    assert deepest == depth.max()
    assert index == P._select(value, depth, min_depth=0)


def test_the_running_selection_grows_its_buffer():
    """A hundred leaves, each a hair better than the last, all within the tie tolerance of
    the best: every one is a candidate, the buffer grows past its initial size, and the
    first still wins; past the tolerance the first candidates are dropped."""
    value = 1.0 + 1e-15 * np.arange(100)
    deepest, index, size = _offer_all(value, np.zeros(100, dtype=np.int64))
    assert (deepest, index) == (0, 0) and size > tree_kernel._RECORDS
    value = 1.0 + 1e-14 * np.arange(300)  # the best, 1 + 2.99e-12, is 3e-12 above the first
    want = P._select(value, np.ones(300, dtype=np.int64))
    assert want > 0 and _offer_all(value, np.ones(300, dtype=np.int64))[1] == want


def test_a_last_step_off_the_grid_does_not_count_as_feasible():
    """On an all-zero map every path is worth 0; the lowest index (a turn west, off the grid)
    must still lose to the first path that stays in: feasibility comes before value."""
    model = MotionModel(3, 3, 1.0, 4, 1, 1)
    for planner in PLANNERS:
        plan = planner(model, (0.5, 1.5, 3), np.zeros((3, 3)), 1, after_look=lambda v: v)
        assert (plan.path_index, plan.n_feasible_steps, plan.turn) == (1, 1, 0)


def test_reproducible_bit_for_bit_across_processes():
    """The same decision in a fresh interpreter (another process, its own numpy state) is the
    same to the last bit: what makes launch = run hold."""
    import subprocess
    import sys

    code = (
        'import numpy as np\n'
        'from coopsearch_agent.core.search import planner as P\n'
        'from coopsearch_agent.core.search.motion import MotionModel\n'
        'm = MotionModel(20, 20, 3.0, 8, 1, 2)\n'
        'maps = np.random.default_rng(7).random((3, 20, 20))\n'
        'p = P.plan_kernel(m, (4.2, 7.9, 5), maps, 6, after_look=P.dempster_after_look(0.5))\n'
        'print(p.path_index, p.expected_gain.hex(), p.positions.tobytes().hex())\n'
    )
    src = [str(ROOT / 'src' / 'coopsearch_agent')]
    runs = [
        subprocess.run(
            [sys.executable, '-c', f'import sys; sys.path[:0] = {src!r}\n' + code],
            check=True,
            capture_output=True,
            text=True,
        ).stdout
        for _ in range(2)
    ]
    model = MotionModel(20, 20, 3.0, 8, 1, 2)
    maps = np.random.default_rng(7).random((3, 20, 20))
    here = P.plan_kernel(model, (4.2, 7.9, 5), maps, 6, after_look=P.dempster_after_look(0.5))
    mine = f'{here.path_index} {here.expected_gain.hex()} {here.positions.tobytes().hex()}\n'
    assert runs[0] == runs[1] == mine


# ----------------------------------------------------------------------------- hand-checked map


def _corridor():
    """A 4x1 corridor, footprint 1, speed 1, and turns of 180 degrees (4 headings, 2 steps)."""
    return MotionModel(4, 1, 1.0, 4, 2, 1)


def test_no_double_counting_by_hand():
    """Cells a = 0.1, b = 0.2, c = 0.8, d = 0.05; agent at x = 1.5 heading east, T = 3.

    S = straight, R = reverse (either turn).  Each step sweeps the cell it enters:
    S S S: off the grid                                    -> infeasible
    S S R: {c}, {d}, back into {c}    -> 0.8 + 0.05 + mu 0.8 = 1.25 (mu = 0.5)
    S R S: {c}, {b}, {a}              -> 0.8 + 0.2 + 0.1     = 1.1
    S R R: {c}, {b}, back into {c}    -> 0.8 + 0.2 + mu 0.8  = 1.4
    R S S: {a}, off the grid                               -> infeasible
    R R S: {a}, {b}, {c}              -> 1.1
    R R R: {a}, {b}, back into {a}    -> 0.1 + 0.2 + mu 0.1  = 0.35
    Best is S R R; the lowest of its four turn sequences is (0, -1, -1), index 9.  Counting
    the re-crossed cell at its prior value would give 1.8.
    """
    model = _corridor()
    grid = np.array([[0.1, 0.2, 0.8, 0.05]])
    assert_array_equal(model.swept_cells(1.5, 0.5, 2.5, 0.5), [2])
    assert_array_equal(model.swept_cells(2.5, 0.5, 1.5, 0.5), [1])
    for planner in PLANNERS:
        plan = planner(model, (1.5, 0.5, 0), grid, 3, after_look=P.dempster_after_look(0.5))
        assert plan.turns == (0, -1, -1)
        assert plan.path_index == 9
        assert_allclose(plan.expected_gain, 0.8 + 0.2 + 0.4, rtol=0, atol=1e-12)
        assert_allclose(plan.positions, [[2.5, 0.5], [1.5, 0.5], [2.5, 0.5]], atol=1e-12)
        counted_twice = planner(model, (1.5, 0.5, 0), grid, 3, after_look=lambda v: v)
        assert_allclose(counted_twice.expected_gain, 1.8, rtol=0, atol=1e-12)


def test_miss_posterior_after_look_values():
    f = P.miss_posterior_after_look(0.9, 0.1)
    p = np.array([0.0, 0.5, 1.0])
    assert_allclose(f(p), [0.0, 0.05 / (0.05 + 0.45), 1.0])
    assert_allclose(P.miss_posterior_after_look(1.0, 0.0)(np.array([1.0, 0.5])), [0.0, 0.0])
    assert_allclose(P.dempster_after_look(0.25)(np.array([1.0, 0.4])), [0.25, 0.1])


def test_value_table_sums_maps_after_looks():
    maps = np.array([[[0.5, 0.2]], [[0.1, 0.0]]])
    v = P.value_table(maps, P.dempster_after_look(0.5), 3)
    assert_allclose(v, [[[0.6, 0.2]], [[0.3, 0.1]], [[0.15, 0.05]]])


@pytest.mark.parametrize('planner', PLANNERS, ids=PLANNER_IDS)
def test_time_discount_and_delta_weights(planner):
    model = _corridor()
    grid = np.array([[0.1, 0.2, 0.8, 0.05]])
    al = P.dempster_after_look(0.5)
    plan = planner(model, (1.5, 0.5, 0), grid, 2, after_look=al, discount=0.5, delta=[1.0, 0.5])
    # Second step weighted 0.5 * 0.5: (0, -1): 0.8 + 0.25 * 0.2 beats (0, 0): 0.8 + 0.25 * 0.05.
    assert plan.turns == (0, -1)
    assert_allclose(plan.expected_gain, 0.85, atol=1e-12)


@pytest.mark.parametrize('planner', PLANNERS, ids=PLANNER_IDS)
def test_rho_discounts_gain(planner):
    model = _corridor()
    grid = np.array([[0.1, 0.2, 0.8, 0.05]])
    rho = np.ones((2, 1, 4))
    rho[:, 0, 2] = 0.0  # a teammate takes cell c
    plan = planner(model, (1.5, 0.5, 0), grid, 2, after_look=P.dempster_after_look(0.5), rho=rho)
    # (0, 0): 0 + 0.05; (0, -1): 0 + 0.2; (-1, -1): 0.1 + 0.2 = 0.3 -> best.
    assert plan.turns == (-1, -1)
    assert_allclose(plan.expected_gain, 0.3, atol=1e-12)


# ----------------------------------------------------------------------------- feasibility


@HYP
@given(st.integers(0, 2**32 - 1), st.integers(1, 5), st.sampled_from(PLANNERS[:2]))
def test_infeasible_moves_never_chosen(seed, horizon, planner):
    model = _model(8, 8, speed=1.0)
    rng = np.random.default_rng(seed)
    # Near the border, heading roughly outward, so many paths leave the grid.
    x = float(rng.choice([rng.uniform(0, 1.5), rng.uniform(6.5, 8)]))
    y = float(rng.uniform(0, 8))
    state = (x, y, int(rng.integers(16)))
    maps = rng.random((8, 8))
    plan = planner(model, state, maps, horizon, after_look=P.dempster_after_look(0.5))
    # Brute force: is there any path that stays in the grid?
    any_feasible = False
    for index in range(3**horizon):
        digits = P._digits(index, horizon)
        cx, cy, ch, ok = x, y, state[2], True
        for d in digits:
            cx, cy, ch = model.step(cx, cy, ch, TURNS[d])
            ok &= bool(model.inside(cx, cy))
        any_feasible |= ok
    assert plan.feasible == any_feasible
    if any_feasible:
        assert np.all(model.inside(plan.positions[:, 0], plan.positions[:, 1]))


def test_all_first_moves_infeasible_heads_for_centre():
    model = _model(8, 8, speed=1.0)
    # In the corner, heading 180 deg: every first move ends at x < 0.
    for planner in PLANNERS:
        plan = planner(
            model, (0.2, 0.2, 8), np.ones((8, 8)), 3, after_look=P.dempster_after_look(0.5)
        )
        assert plan.n_feasible_steps == 0
        assert not plan.feasible
        assert plan.turn == -1  # heading 157.5 deg, towards the centre
        assert plan.expected_gain == 0.0


@pytest.mark.parametrize('planner', PLANNERS, ids=PLANNER_IDS)
def test_boxed_in_takes_longest_feasible_prefix(planner):
    model = _model(8, 8, speed=1.0)
    # Heading straight at the wall from 1.5 cells away: the first step is feasible, but with
    # 22.5 deg turns no 4-step path stays in the grid.
    plan = planner(model, (1.5, 4.0, 8), np.ones((8, 8)), 4, after_look=P.dempster_after_look(0.5))
    assert 1 <= plan.n_feasible_steps < 4
    k = plan.n_feasible_steps
    assert np.all(model.inside(plan.positions[:k, 0], plan.positions[:k, 1]))


# ----------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    'kwargs, match',
    [
        pytest.param(dict(horizon=0), 'horizon', id='horizon-zero'),
        pytest.param(dict(horizon=P.MAX_HORIZON + 1), 'horizon', id='horizon-big'),
        pytest.param(dict(horizon=2.5), 'horizon', id='horizon-float'),
        pytest.param(dict(state=(1.0, 2.0)), 'state', id='state-shape'),
        pytest.param(dict(state=(1.0, 2.0, 16)), 'heading_index', id='state-heading'),
        pytest.param(dict(state=(1.0, 2.0, 1.5)), 'heading_index', id='state-heading-float'),
        pytest.param(dict(state=(12.0, 2.0, 0)), 'positions', id='state-outside'),
        pytest.param(dict(state=(np.nan, 2.0, 0)), 'finite', id='state-nan'),
        pytest.param(dict(state=[(1.0, 2.0, 0), (2.0, 2.0, 0)]), 'single', id='state-many'),
        pytest.param(dict(maps=np.ones((5, 5))), 'maps', id='maps-shape'),
        pytest.param(dict(maps=-np.ones((10, 12))), 'maps', id='maps-negative'),
        pytest.param(dict(maps=np.full((10, 12), np.nan)), 'maps', id='maps-nan'),
        pytest.param(dict(rho=np.ones((3, 10, 12))), 'rho', id='rho-shape'),
        pytest.param(dict(rho=np.full((2, 10, 12), 1.5)), 'rho', id='rho-range'),
        pytest.param(dict(discount=0.0), 'discount', id='discount-zero'),
        pytest.param(dict(discount=1.5), 'discount', id='discount-big'),
        pytest.param(dict(delta=[1.0]), 'delta', id='delta-shape'),
        pytest.param(dict(delta=-0.1), 'delta', id='delta-range'),
        pytest.param(dict(after_look=None), 'after_look', id='after-look'),
        pytest.param(dict(model='grid'), 'model', id='model'),
    ],
)
@pytest.mark.parametrize('planner', PLANNERS, ids=PLANNER_IDS)
def test_validation(planner, kwargs, match):
    args = dict(
        model=_model(),
        state=(1.0, 2.0, 0),
        maps=np.ones((10, 12)),
        horizon=2,
        after_look=P.dempster_after_look(0.5),
    )
    args.update(kwargs)
    model, state, maps, horizon = (args.pop(k) for k in ('model', 'state', 'maps', 'horizon'))
    with pytest.raises(ValueError, match=match):
        planner(model, state, maps, horizon, **args)


@pytest.mark.parametrize(
    'args, match',
    [
        pytest.param((0.0,), 'mu', id='mu-zero'),
        pytest.param((1.0,), 'mu', id='mu-one'),
    ],
)
def test_dempster_validation(args, match):
    with pytest.raises(ValueError, match=match):
        P.dempster_after_look(*args)


@pytest.mark.parametrize(
    'args, match',
    [
        pytest.param((0.0, 0.0), 'true_positive', id='g-zero'),
        pytest.param((0.9, 1.0), 'false_positive', id='e-one'),
        pytest.param((0.5, 0.6), 'false_positive must be <', id='e-above-g'),
    ],
)
def test_miss_posterior_validation(args, match):
    with pytest.raises(ValueError, match=match):
        P.miss_posterior_after_look(*args)


def test_value_table_validation():
    with pytest.raises(ValueError, match='n_looks'):
        P.value_table(np.ones((2, 2)), P.dempster_after_look(0.5), 0)
    with pytest.raises(ValueError, match='after_look must return'):
        P.value_table(np.ones((2, 2)), lambda v: v[..., :1], 2)


@pytest.mark.parametrize('planner', PLANNERS, ids=PLANNER_IDS)
def test_plan_is_frozen_and_read_only(planner):
    plan = planner(
        _model(), (5.0, 5.0, 0), np.ones((10, 12)), 3, after_look=P.dempster_after_look(0.5)
    )
    with pytest.raises(AttributeError):
        plan.turn = 1
    with pytest.raises(ValueError):
        plan.positions[0, 0] = 0.0
    assert plan.positions.shape == (3, 2) and plan.headings.shape == (3,)
