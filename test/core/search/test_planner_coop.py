"""Tests of the cooperation discounts, the joint planner and delay compensation (3.4, 3.5)."""

import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from coopsearch_agent.core.search import cooperation as C
from coopsearch_agent.core.search import delay as D
from coopsearch_agent.core.search import kernel as K
from coopsearch_agent.core.search import planner as P
from coopsearch_agent.core.search.motion import TURNS, MotionModel

HYP = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _corridor_model():
    """A 4x1 corridor, footprint 1, speed 1, and turns of 180 degrees (4 headings, 2 steps)."""
    return MotionModel(4, 1, 1.0, 4, 2, 1)


def _model(width=20, height=20, speed=1.0, n_headings=16, turn_steps=1, footprint=2):
    return MotionModel(width, height, speed, n_headings, turn_steps, footprint)


@pytest.fixture(scope='module')
def kernel():
    return K.learn_transition_kernel(_model(), np.random.default_rng(1), n_samples=500)


@st.composite
def teams(draw, model_speed=(1.0, 3.0)):
    speed = draw(st.sampled_from(model_speed))
    model = _model(speed=speed, n_headings=draw(st.sampled_from([8, 16])))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = draw(st.integers(1, 3))
    mates = np.column_stack(
        [rng.uniform(0, 20, n), rng.uniform(0, 20, n), rng.integers(0, model.n_headings, n)]
    )
    return model, mates


# ----------------------------------------------------------------------------- geometric


def _presence_oracle(model, mate, n_steps, alpha, beta):
    """(3-15) cell by cell with scalar maths."""
    out = np.zeros((n_steps, model.height, model.width))
    phi = model.phi
    heading = mate[2] * 2 * math.pi / model.n_headings
    for i in range(model.height):
        for j in range(model.width):
            dx, dy = j + 0.5 - mate[0], i + 0.5 - mate[1]
            r = math.hypot(dx, dy)
            off = abs((math.atan2(dy, dx) - heading + math.pi) % (2 * math.pi) - math.pi)
            theta = 2 * phi * (1 + alpha * r)
            ring = max(1, math.ceil(r / model.speed))
            if off <= theta / 2 and ring <= n_steps:
                out[ring - 1, i, j] = min(1.0, beta / (max(r, C.MIN_ARC_RADIUS) * theta))
    return out


@HYP
@given(teams(), st.sampled_from([0.0, 0.05]), st.sampled_from([0.25, 0.5, 1.0]))
def test_geometric_presence_matches_oracle_and_rings_are_disjoint(team, alpha, beta):
    model, mates = team
    pres = C.geometric_presence(model, mates, 5, alpha=alpha, beta=beta)
    for j, mate in enumerate(mates):
        assert_allclose(pres[j], _presence_oracle(model, mate, 5, alpha, beta), rtol=1e-12)
    assert np.all((pres > 0).sum(axis=1) <= 1)  # ERRATA 7: disjoint rings
    assert np.all((pres >= 0) & (pres <= 1))


@HYP
@given(teams(), st.integers(1, 6), st.sampled_from([0.1, 0.25, 1.0]))
def test_geometric_discount_range_and_rings(team, horizon, gain_k):
    model, mates = team
    rho = C.geometric_discount(model, mates, horizon, gain_k=gain_k)
    assert rho.shape == (horizon, model.height, model.width)
    assert np.all((rho >= 0) & (rho <= 1))
    pres = C.geometric_presence(model, mates, horizon)
    # (3-16) with (3-17): the single ring term of every teammate whose ring is <= tau.
    cum = np.cumsum(pres, axis=1).sum(axis=0)
    assert_allclose(rho, np.clip(1 - gain_k * cum, 0, 1), rtol=0, atol=1e-12)
    outside = pres.sum(axis=(0, 1)) == 0
    assert np.all(rho[:, outside] == 1.0)  # no discount outside every ring
    assert np.all(np.diff(rho, axis=0) <= 1e-15)  # more steps, more discount


@HYP
@given(teams(), st.integers(1, 5))
def test_geometric_discount_non_increasing_in_teammate_probability(team, horizon):
    model, mates = team
    lo = C.geometric_discount(model, mates, horizon, beta=0.25)
    hi = C.geometric_discount(model, mates, horizon, beta=0.75)  # larger P everywhere
    assert np.all(hi <= lo)
    more = np.vstack([mates, [[10.0, 10.0, 0]]])
    assert np.all(
        C.geometric_discount(model, more, horizon) <= C.geometric_discount(model, mates, horizon)
    )
    assert np.all(
        C.geometric_discount(model, mates, horizon, gain_k=0.5)
        <= C.geometric_discount(model, mates, horizon, gain_k=0.25)
    )


def test_geometric_no_teammates_is_one():
    assert np.all(C.geometric_discount(_model(), np.zeros((0, 3)), 4) == 1.0)


@pytest.mark.parametrize(
    'kwargs, match',
    [
        pytest.param(dict(teammates=np.ones((2, 2))), 'teammates', id='shape'),
        pytest.param(dict(teammates=[[1.0, 1.0, 16]]), 'heading_index', id='heading'),
        pytest.param(dict(teammates=[[np.nan, 1.0, 0]]), 'finite', id='nan'),
        pytest.param(dict(alpha=-1.0), 'alpha', id='alpha'),
        pytest.param(dict(beta=[0.5, 0.5]), 'beta', id='beta-short'),
        pytest.param(dict(beta=-0.5), 'beta', id='beta-negative'),
        pytest.param(dict(phi=4.0), 'phi', id='phi'),
        pytest.param(dict(gain_k=-0.1), 'gain_k', id='gain-k'),
        pytest.param(dict(delays=[1, 2]), 'delays', id='delays-shape'),
        pytest.param(dict(delays=-1), 'delays', id='delays-negative'),
        pytest.param(dict(horizon=0), 'horizon', id='horizon'),
    ],
)
def test_geometric_validation(kwargs, match):
    args = dict(teammates=[[5.0, 5.0, 0]], horizon=4)
    args.update(kwargs)
    mates, horizon = args.pop('teammates'), args.pop('horizon')
    with pytest.raises(ValueError, match=match):
        C.geometric_discount(_model(), mates, horizon, **args)


# ----------------------------------------------------------------------------- kernel


def test_kernel_reproducible_and_normalised(tmp_path):
    model = _model()
    a = K.learn_transition_kernel(model, np.random.default_rng(5), n_samples=300)
    b = K.learn_transition_kernel(model, np.random.default_rng(5), n_samples=300)
    c = K.learn_transition_kernel(model, np.random.default_rng(6), n_samples=300)
    assert_array_equal(a.eta, b.eta)
    assert not np.array_equal(a.eta, c.eta)
    assert a.eta.shape == (16, 16, 3, 3)
    assert_allclose(a.eta.sum(axis=(1, 2, 3)), 1.0, rtol=0, atol=1e-12)
    # Only the headings reachable with one turn carry probability.
    h0, h1 = np.nonzero(a.eta.sum(axis=(2, 3)))
    assert set(((h1 - h0) % 16).tolist()) <= {15, 0, 1}
    path = tmp_path / 'eta.npz'
    K.save_kernel(path, a)
    loaded = K.load_kernel(path)
    assert_array_equal(loaded.eta, a.eta)
    assert (loaded.speed, loaded.n_headings, loaded.turn_steps, loaded.n_samples) == (
        1.0,
        16,
        1,
        300,
    )


def test_kernel_matches_motion_model_in_the_limit():
    """Straight on from heading 0 with speed 1 always lands one cell east."""
    model = _model()
    k = K.learn_transition_kernel(
        model, np.random.default_rng(0), n_samples=4000, turn_probs=[0.0, 1.0, 0.0]
    )
    assert k.eta[0, 0, 1, 2] == 1.0


def test_kernel_validation(tmp_path):
    model = _model()
    with pytest.raises(ValueError, match='rng'):
        K.learn_transition_kernel(model, 0)
    with pytest.raises(ValueError, match='n_samples'):
        K.learn_transition_kernel(model, np.random.default_rng(0), n_samples=0)
    with pytest.raises(ValueError, match='turn_probs'):
        K.learn_transition_kernel(model, np.random.default_rng(0), turn_probs=[0.5, 0.5, 0.5])
    k = K.learn_transition_kernel(model, np.random.default_rng(0), n_samples=10)
    with pytest.raises(ValueError, match='learned for'):
        k.check(_model(speed=2.0))
    bad = tmp_path / 'bad.npz'
    np.savez(bad, eta=k.eta * 2, speed=1.0, n_headings=16, turn_steps=1, n_samples=10)
    with pytest.raises(ValueError, match='normalised'):
        K.load_kernel(bad)
    np.savez(bad, eta=k.eta)
    with pytest.raises(ValueError, match='missing'):
        K.load_kernel(bad)


# ----------------------------------------------------------------------------- probabilistic


def test_probabilistic_presence_first_step_is_the_kernel(kernel):
    model = _model()
    mate = np.array([[9.3, 7.6, 5]])
    pres = C.probabilistic_presence(model, kernel, mate, 4)
    expected = np.zeros((20, 20))
    expected[6:9, 8:11] = kernel.eta[5].sum(axis=0)
    assert_allclose(pres[0, 0], expected, rtol=0, atol=1e-15)
    assert_allclose(pres[0].sum(axis=(1, 2)), 1.0, atol=1e-12)  # far from walls: no loss


def test_probabilistic_presence_loses_mass_off_grid(kernel):
    pres = C.probabilistic_presence(_model(), kernel, [[0.5, 10.5, 8]], 3)  # facing the wall
    assert np.all(pres.sum(axis=(2, 3)) < 1.0)


def test_probabilistic_discount_is_3_22(kernel):
    model = _model()
    mates = np.array([[5.5, 5.5, 0], [7.5, 6.5, 12]])
    rho = C.probabilistic_discount(model, kernel, mates, 5, gain_k=0.5)
    cum = np.cumsum(C.probabilistic_presence(model, kernel, mates, 5), axis=1).sum(axis=0)
    assert_allclose(rho, np.clip(1 - 0.5 * cum, 0, 1), rtol=0, atol=1e-12)
    assert np.all((rho >= 0) & (rho <= 1))
    assert np.all(np.diff(rho, axis=0) <= 1e-15)


def test_probabilistic_validation(kernel):
    model = _model()
    with pytest.raises(ValueError, match='kernel'):
        C.probabilistic_discount(model, 'eta', [[1.0, 1.0, 0]], 3)
    with pytest.raises(ValueError, match='learned for'):
        C.probabilistic_discount(_model(speed=2.0), kernel, [[1.0, 1.0, 0]], 3)
    with pytest.raises(ValueError, match='in the grid'):
        C.probabilistic_discount(model, kernel, [[25.0, 1.0, 0]], 3)


# ----------------------------------------------------------------------------- full


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 4))
def test_full_with_one_agent_equals_non_cooperative(seed, horizon):
    model = _model(12, 12)
    rng = np.random.default_rng(seed)
    state = (rng.uniform(0, 12), rng.uniform(0, 12), int(rng.integers(16)))
    maps = rng.random((2, 12, 12))
    al = P.miss_posterior_after_look(0.9, 0.1)
    solo = P.plan_vectorised(model, state, maps, horizon, after_look=al)
    joint = P.plan_joint(model, [state], 0, maps, horizon, after_look=al)
    assert (joint.path_index, joint.turns, joint.n_feasible_steps) == (
        solo.path_index,
        solo.turns,
        solo.n_feasible_steps,
    )
    assert joint.expected_gain == solo.expected_gain
    if solo.n_feasible_steps:  # else the documented solo fallback
        assert_array_equal(joint.joint_turns, [solo.turns])
    via = C.plan_cooperative(
        model,
        state,
        maps,
        horizon,
        after_look=al,
        params=C.CoopParams(mode='full'),
        teammates=np.zeros((0, 3)),
    )
    assert via.path_index == solo.path_index


def _joint_oracle(model, agents, maps, horizon, after_look):
    """Brute force over all joint turn sequences with scalar MotionModel calls."""
    n = len(agents)
    values = P.value_table(maps, after_look, n * horizon).reshape(n * horizon, -1)
    best, best_index = -np.inf, None
    for index, digits in enumerate(itertools.product(range(3), repeat=n * horizon)):
        looks = np.zeros(model.n_cells, dtype=int)
        pos = [tuple(a) for a in agents]
        total, ok = 0.0, True
        for lev, d in enumerate(digits):
            a = lev % n
            x, y, h = pos[a]
            x1, y1, h1 = model.step(x, y, int(h), TURNS[d])
            ok &= bool(model.inside(x1, y1))
            cells = model.swept_cells(x, y, float(x1), float(y1))
            total += values[looks[cells], cells].sum()
            looks[cells] += 1
            pos[a] = (float(x1), float(y1), int(h1))
        if ok and (best_index is None or total > best + 1e-12 * max(1, abs(best))):
            best, best_index = total, index
    return best, best_index


@pytest.mark.parametrize('horizon', [1, 2])
def test_full_equals_joint_brute_force(horizon):
    model = _model(10, 10)
    rng = np.random.default_rng(11)
    maps = rng.random((10, 10))
    al = P.dempster_after_look(0.3)
    agents = np.array([[4.2, 4.9, 0], [5.1, 4.4, 2]])
    best, index = _joint_oracle(model, agents, maps, horizon, al)
    for self_index in (0, 1):
        plan = P.plan_joint(model, agents, self_index, maps, horizon, after_look=al)
        assert plan.path_index == index
        assert_allclose(plan.expected_gain, best, rtol=0, atol=1e-9)
        digits = P._digits(index, 2 * horizon).reshape(horizon, 2).T
        assert plan.turns == tuple(TURNS[d] for d in digits[self_index])


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.integers(0, 2**32 - 1),
    st.integers(1, 3),
    st.integers(1, 3),
    st.sampled_from([1, 2]),
    st.booleans(),
)
def test_the_joint_kernel_equals_the_numpy_joint_tree(seed, n, horizon, footprint, with_rho):
    """The compiled depth-first joint tree and the level-by-level numpy one: the same joint
    plan, the same value and states to the last bit, for every agent of the team (near the
    walls too, where the team's plans are cut short)."""
    model = MotionModel(9, 8, 1.3, 8, 1, footprint)
    rng = np.random.default_rng(seed)
    agents = np.column_stack([rng.uniform(0, 9, n), rng.uniform(0, 8, n), rng.integers(0, 8, n)])
    maps = rng.random((2, 8, 9)) * (rng.random((1, 8, 9)) < 0.6)
    rho = rng.random((horizon, 8, 9)) if with_rho else None
    al = P.miss_posterior_after_look(0.9, 0.05)
    for self_index in range(n):
        a, b = (
            P.plan_joint(
                model, agents, self_index, maps, horizon, after_look=al, rho=rho, engine=engine
            )  # fmt: skip
            for engine in ('kernel', 'numpy')
        )
        assert (a.path_index, a.turns, a.n_feasible_steps, a.n_paths) == (
            b.path_index,
            b.turns,
            b.n_feasible_steps,
            b.n_paths,
        )
        assert a.expected_gain.hex() == b.expected_gain.hex()
        assert a.positions.tobytes() == b.positions.tobytes()
        assert_array_equal(a.joint_turns, b.joint_turns)


def _central_oracle(model, agents, self_index, maps, horizon, after_look):
    """The central controller written out: each member's plan by the recursive reference,
    then its looks applied cell by cell with scalar swept_cells calls."""
    current = np.array(maps, dtype=float)
    for j in range(self_index + 1):
        plan = P.plan_recursive(model, tuple(agents[j]), current, horizon, after_look=after_look)
        if j == self_index:
            return plan
        x, y = agents[j][0], agents[j][1]
        for px, py in plan.positions[: plan.n_feasible_steps]:
            for q in model.swept_cells(x, y, px, py):
                r, c = divmod(int(q), model.width)
                current[:, r, c] = after_look(current[:, r, c])
            x, y = px, py


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**32 - 1), st.integers(1, 3), st.integers(1, 4), st.sampled_from([1, 2]))
def test_central_equals_the_member_by_member_oracle(seed, n, horizon, footprint):
    model = MotionModel(10, 9, 1.4, 8, 1, footprint)
    rng = np.random.default_rng(seed)
    agents = np.column_stack([rng.uniform(0, 10, n), rng.uniform(0, 9, n), rng.integers(0, 8, n)])
    maps = rng.random((2, 9, 10)) * (rng.random((1, 9, 10)) < 0.7)
    al = P.dempster_after_look(0.4) if seed % 2 else P.miss_posterior_after_look(0.9, 0.05)
    for self_index in range(n):
        got = P.plan_central(model, agents, self_index, maps, horizon, after_look=al)
        want = _central_oracle(model, agents, self_index, maps, horizon, al)
        assert (got.path_index, got.turns, got.n_feasible_steps) == (
            want.path_index,
            want.turns,
            want.n_feasible_steps,
        )
        assert_allclose(got.expected_gain, want.expected_gain, rtol=1e-12, atol=1e-15)
        assert got.joint_turns.shape == (self_index + 1, horizon)
        assert tuple(got.joint_turns[-1]) == got.turns


def test_central_members_agree_on_the_plans_before_them():
    """Member j's plan depends only on members 0 .. j-1, so every member computes the same
    earlier plans: the team executes one central plan."""
    model = _model(16, 16)
    rng = np.random.default_rng(4)
    agents = np.array([[8.0, 8.0, 0], [8.2, 7.9, 4], [3.0, 3.0, 2]])
    maps = rng.random((3, 16, 16))
    al = P.miss_posterior_after_look(0.9, 0.1)
    plans = [P.plan_central(model, agents, i, maps, 5, after_look=al) for i in range(3)]
    for i in range(3):
        assert_array_equal(plans[i].joint_turns, plans[2].joint_turns[: i + 1])


def test_central_separates_stacked_agents():
    """Three agents in one state on a uniform map: alone they take the same path (they stay
    stacked); the central plan sends each member elsewhere, and the first member plans as if
    alone."""
    model = _model(20, 20)
    maps = np.full((1, 20, 20), 0.01)
    al = P.dempster_after_look(0.1)
    agents = np.array([[10.0, 10.0, 0]] * 3)
    alone = P.plan_kernel(model, (10.0, 10.0, 0), maps, 5, after_look=al)
    plans = [P.plan_central(model, agents, i, maps, 5, after_look=al) for i in range(3)]
    assert plans[0].turns == alone.turns
    assert len({p.turns for p in plans}) == 3
    swept = [
        {tuple(c) for c in np.round(p.positions).tolist()} for p in plans
    ]  # the members' end points differ step by step
    assert swept[0] != swept[1] and swept[1] != swept[2]


def test_apply_planned_looks_counts_each_step_once():
    """A cell swept at two steps of the plan gets two looks, one swept twice within a step
    (the footprint's overlap along one edge) one; the input maps are left alone."""
    model = _corridor_model()
    maps = np.array([[[0.1, 0.2, 0.8, 0.05]]])
    plan = P.plan_kernel(model, (1.5, 0.5, 0), maps, 3, after_look=P.dempster_after_look(0.5))
    assert plan.turns == (0, -1, -1)  # c, then b, then c again (docs of the corridor test)
    after = P.apply_planned_looks(model, maps, (1.5, 0.5, 0), plan, P.dempster_after_look(0.5))
    assert_allclose(after, [[[0.1, 0.1, 0.2, 0.05]]])
    assert_allclose(maps, [[[0.1, 0.2, 0.8, 0.05]]])


def test_central_validation():
    model = _model()
    al = P.dempster_after_look(0.5)
    with pytest.raises(ValueError, match='self_index'):
        P.plan_central(model, [[1.0, 1.0, 0]], 1, np.ones((20, 20)), 2, after_look=al)
    with pytest.raises(ValueError, match='agents'):
        P.plan_central(model, [[1.0, 1.0, 99]], 0, np.ones((20, 20)), 2, after_look=al)


def test_full_agents_spread_out():
    """Two agents at the same spot: jointly they never sweep the same first cells."""
    model = _model(12, 12)
    maps = np.ones((12, 12))
    al = P.dempster_after_look(0.1)
    agents = np.array([[6.0, 6.0, 0], [6.0, 6.0, 0]])
    a = P.plan_joint(model, agents, 0, maps, 3, after_look=al)
    b = P.plan_joint(model, agents, 1, maps, 3, after_look=al)
    assert_array_equal(a.joint_turns, b.joint_turns)  # both agree on the plan
    assert a.joint_turns[0, 0] != a.joint_turns[1, 0]


def test_full_validation():
    model = _model()
    al = P.dempster_after_look(0.5)
    with pytest.raises(ValueError, match='self_index'):
        P.plan_joint(model, [[1.0, 1.0, 0]], 1, np.ones((20, 20)), 2, after_look=al)
    with pytest.raises(ValueError, match='n_agents'):
        P.plan_joint(model, [[1.0, 1.0, 0]] * 3, 0, np.ones((20, 20)), 5, after_look=al)
    with pytest.raises(ValueError, match="engine must be 'kernel' or 'numpy'"):
        P.plan_joint(model, [[1.0, 1.0, 0]], 0, np.ones((20, 20)), 2, after_look=al, engine='x')


# ----------------------------------------------------------------------------- intent


def test_intent_discount_hits_exactly_the_shared_cells():
    model = _model()
    al = P.dempster_after_look(0.5)
    mate = (10.0, 10.0, 3)
    plan = P.plan_vectorised(model, mate, np.ones((20, 20)), 4, after_look=al)
    for age in (0, 1, 2):
        rho = C.intent_discount(model, [mate], [plan.positions], 4, ages=age)
        swept = np.zeros((4, model.n_cells), dtype=bool)
        pts = np.vstack([mate[:2], plan.positions])
        for t in range(1, 5):
            cells = model.swept_cells(*pts[t - 1], *pts[t])
            swept[max(t - age, 1) - 1 :, cells] = True
        swept = np.logical_or.accumulate(swept, axis=0).reshape(4, 20, 20)
        assert_array_equal(rho < 1, swept)
        assert np.all(rho[swept] == 0.0)  # K = 1 removes them
        assert np.all(rho[~swept] == 1.0)


def test_intent_counts_looks_and_empty_plans():
    model = _model()
    pts = np.array([[11.0, 10.0], [10.0, 10.0]])  # out and back
    rho = C.intent_discount(model, [[10.0, 10.0]], [pts], 2, gain_k=0.25)
    back = model.swept_cells(11.0, 10.0, 10.0, 10.0)
    out = model.swept_cells(10.0, 10.0, 11.0, 10.0)
    both = np.intersect1d(out, back)
    assert_allclose(rho[1].ravel()[both], 0.5)  # two looks
    empty = C.intent_discount(model, [[3.0, 3.0]], [np.zeros((0, 2))], 3)
    assert np.all(empty == 1.0)
    with pytest.raises(ValueError, match='plans'):
        C.intent_discount(model, [[3.0, 3.0]], [], 3)
    with pytest.raises(ValueError, match='finite'):
        C.intent_discount(model, [[3.0, 3.0]], [[[np.nan, 1.0]]], 3)


def test_intent_steers_away_from_teammate_plan():
    model = _model()
    al = P.dempster_after_look(0.5)
    maps = np.ones((20, 20))
    mate_plan = P.plan_vectorised(model, (10.0, 10.0, 0), maps, 4, after_look=al)
    params = C.CoopParams(mode='intent')
    own = C.plan_cooperative(
        model,
        (10.0, 10.0, 0),
        maps,
        4,
        after_look=al,
        params=params,
        teammates=[[10.0, 10.0, 0]],
        plans=[mate_plan.positions],
    )
    assert own.turns != mate_plan.turns


# ----------------------------------------------------------------------------- delays


@HYP
@given(teams(), st.integers(1, 5))
def test_delay_zero_equals_undelayed(team, horizon):
    model, mates = team
    assert_array_equal(
        C.geometric_discount(model, mates, horizon, delays=0),
        C.geometric_discount(model, mates, horizon),
    )
    assert np.all(C.geometric_discount(model, mates, horizon, delays=0, future=False) == 1.0)


def test_probabilistic_delay_zero_equals_undelayed(kernel):
    model = _model()
    mates = np.array([[5.5, 5.5, 0], [12.2, 13.9, 7]])
    assert_array_equal(
        C.probabilistic_discount(model, kernel, mates, 4, delays=0),
        C.probabilistic_discount(model, kernel, mates, 4),
    )
    assert np.all(C.probabilistic_discount(model, kernel, mates, 4, delays=0, future=False) == 1.0)


@pytest.mark.parametrize('delay', [1, 2, 4])
def test_delay_shifts_the_window(kernel, delay):
    """(3-25)/(3-27) at tau equal the undelayed cumulative at tau + d; (3-24)/(3-26) at d."""
    model = _model()
    mates = np.array([[5.5, 5.5, 0], [12.2, 13.9, 7]])
    horizon = 3
    long_geo = C.geometric_discount(model, mates, horizon + delay)
    assert_allclose(
        C.geometric_discount(model, mates, horizon, delays=delay),
        long_geo[delay:],
        rtol=0,
        atol=1e-15,
    )
    past = C.geometric_discount(model, mates, horizon, delays=delay, future=False)
    assert_allclose(past, np.broadcast_to(long_geo[delay - 1], past.shape), atol=1e-15)
    long_prob = C.probabilistic_discount(model, kernel, mates, horizon + delay)
    assert_allclose(
        C.probabilistic_discount(model, kernel, mates, horizon, delays=delay),
        long_prob[delay:],
        rtol=0,
        atol=1e-12,
    )
    past = C.probabilistic_discount(model, kernel, mates, horizon, delays=delay, future=False)
    assert_allclose(past, np.broadcast_to(long_prob[delay - 1], past.shape), atol=1e-12)


def test_per_teammate_delays():
    model = _model()
    mates = np.array([[5.5, 5.5, 0], [14.2, 13.9, 7]])
    mixed = C.geometric_discount(model, mates, 3, delays=[0, 2])
    a = C.geometric_discount(model, mates[:1], 3)
    b = C.geometric_discount(model, mates[1:], 3, delays=2)
    # The rings of the two teammates do not overlap here, so the discounts multiply.
    assert_allclose(mixed, a * b, atol=1e-15)


def _estimates(sent, received, window=D.DEFAULT_WINDOW):
    """The running estimate after each message, as the agent core keeps it."""
    est, out = D.DelayEstimate(window=window), []
    for s, r in zip(sent, received):
        est = D.update_delay_estimate(est, int(s), int(r))
        out.append(est.delay)
    return np.array(out)


@pytest.mark.parametrize('delay', [0, 1, 3, 7])
def test_estimator_recovers_constant_delay(delay):
    sent = np.arange(30)
    assert np.all(_estimates(sent, sent + delay) == delay)


def test_estimator_robust_to_jitter():
    rng = np.random.default_rng(4)
    sent = np.arange(200)
    lag = 3 + rng.integers(-1, 2, sent.size)  # +-1 step jitter
    lag[rng.random(sent.size) < 0.1] += 10  # 10 % very late messages
    est = _estimates(sent, sent + lag, window=25)
    assert np.all(np.abs(est[25:] - 3) <= 1)  # outliers never pull it away
    assert np.mean(est[25:] == 3) > 0.8


def test_estimator_state_and_validation():
    est = D.DelayEstimate(window=3)
    assert est.delay is None
    for s, r in [(0, 2), (1, 3), (2, 9), (3, 5)]:
        est = D.update_delay_estimate(est, s, r)
    assert est.lags == (2, 7, 2) and est.delay == 2
    with pytest.raises(ValueError, match='received_step must be >= sent_step'):
        D.update_delay_estimate(est, 5, 4)
    with pytest.raises(ValueError, match='sent_step'):
        D.update_delay_estimate(est, -1, 4)
    with pytest.raises(ValueError, match='received_step'):
        D.update_delay_estimate(est, 1, 2.5)
    with pytest.raises(ValueError, match='window'):
        D.DelayEstimate(window=0)


# ----------------------------------------------------------------------------- dispatch


@pytest.mark.parametrize('mode', C.MODES)
def test_plan_cooperative_every_mode(mode, kernel):
    """Each mode's discount reaches the planner: the dispatched plan is the planner's plan with
    that mode's rho (or the joint tree), and it differs from the plan without cooperation."""
    model = _model()
    al = P.miss_posterior_after_look(0.9, 0.1)
    maps = np.random.default_rng(2).random((2, 20, 20)) * 0.01
    # teammates right beside the agent, so every discount bites on the cells it would sweep
    mates = np.array([[10.0, 11.0, 4], [11.0, 10.0, 4]])
    plans = [P.plan_vectorised(model, m, maps, 4, after_look=al).positions for m in mates]
    horizon = 2 if mode == 'joint' else 4
    delays = 0 if mode in C.TEAM_MODES else 1
    params = C.CoopParams(mode=mode, gain_k=4.0, intent_gain_k=4.0)
    state = (10.0, 10.0, 4)
    got = C.plan_cooperative(
        model,
        state,
        maps,
        horizon,
        after_look=al,
        params=params,
        teammates=mates,
        plans=plans,
        kernel=kernel,
        delays=delays,
    )
    alone = P.plan_vectorised(model, state, maps, horizon, after_look=al)
    rho = {
        'none': None,
        'geometric': C.geometric_discount(model, mates, horizon, gain_k=4.0, delays=delays),
        'probabilistic': C.probabilistic_discount(
            model, kernel, mates, horizon, gain_k=4.0, delays=delays
        ),
        'intent': C.intent_discount(model, mates, plans, horizon, gain_k=4.0, ages=delays),
    }
    if mode in C.TEAM_MODES:
        team_plan = P.plan_joint if mode == 'joint' else P.plan_central
        want = team_plan(
            model, np.insert(mates, 0, state, axis=0), 0, maps, horizon, after_look=al
        )
    else:
        want = P.plan_vectorised(model, state, maps, horizon, after_look=al, rho=rho[mode])
    assert (got.turns, got.expected_gain) == (want.turns, want.expected_gain)
    if mode in ('none', 'full'):  # 'full' at self_index 0: the first member plans alone
        assert got.expected_gain == alone.expected_gain
    else:
        assert got.expected_gain != alone.expected_gain, f'{mode} discount did not reach the plan'


def test_plan_cooperative_validation(kernel):
    model = _model()
    al = P.dempster_after_look(0.5)
    mates = [[8.0, 9.0, 0]]
    with pytest.raises(ValueError, match='mode'):
        C.CoopParams(mode='central')
    with pytest.raises(ValueError, match='kernel is required'):
        C.plan_cooperative(
            model,
            (1.0, 1.0, 0),
            np.ones((20, 20)),
            3,
            after_look=al,
            params=C.CoopParams(mode='probabilistic'),
            teammates=mates,
        )
    with pytest.raises(ValueError, match='plans is required'):
        C.plan_cooperative(
            model,
            (1.0, 1.0, 0),
            np.ones((20, 20)),
            3,
            after_look=al,
            params=C.CoopParams(mode='intent'),
            teammates=mates,
        )
    with pytest.raises(ValueError, match='self_index'):
        C.plan_cooperative(
            model,
            (1.0, 1.0, 0),
            np.ones((20, 20)),
            3,
            after_look=al,
            params=C.CoopParams(mode='full'),
            teammates=mates,
            self_index=3,
        )
    with pytest.raises(ValueError, match='delays must be 0'):
        C.plan_cooperative(
            model,
            (1.0, 1.0, 0),
            np.ones((20, 20)),
            3,
            after_look=al,
            params=C.CoopParams(mode='full'),
            teammates=mates,
            delays=2,
        )
