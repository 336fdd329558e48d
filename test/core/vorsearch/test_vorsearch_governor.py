"""The braking governor (beyond the thesis, ``vorsearch.safety: brake``): the half-planes of
:func:`collision.braking_limits`, the least-distance command of :func:`control.govern` against a
brute-force search of the disc, the pair invariant it keeps, and avoidance where the
saturated thesis law collides (spec 3.2, L2397)."""

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from coopsearch_agent.core.coverage.voronoi import GridSpec
from coopsearch_agent.core.vorsearch import collision as K
from coopsearch_agent.core.vorsearch import control as C
from coopsearch_agent.core.vorsearch.agent import VorSearchAgentCore, VorSearchParams
from coopsearch_sim.core import plant

HYP = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
U_MAX, DT, R_O, MARGIN = 0.5, 0.1, 0.5, 0.05
A = U_MAX / 2

# the disc |u| <= 0.5 on a polar grid (radius step 2.5 mm/s^2, angle step 0.5 degree)
_R, _T = np.meshgrid(np.linspace(0.0, U_MAX, 201), np.linspace(0.0, 2 * np.pi, 721))
DISC = np.stack([(_R * np.cos(_T)).ravel(), (_R * np.sin(_T)).ravel()], 1)
GRID_STEP = 2 * np.pi * U_MAX / 720  # the largest gap between neighbouring grid points


@st.composite
def half_planes(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    m = draw(st.integers(1, 5))
    ang = rng.uniform(0, 2 * np.pi, m)
    normals = np.stack([np.cos(ang), np.sin(ang)], 1)
    bounds = rng.uniform(-0.6, 0.6, m)
    u = rng.uniform(-U_MAX, U_MAX, 2)
    u *= min(1.0, U_MAX / np.hypot(*u))
    return u, normals, bounds


@HYP
@given(half_planes())
@example(  # two lines meet just inside the rim, between the grid points
    (
        np.array([-0.30675408, -0.35943117]),
        np.array([[0.56643585, -0.82410583], [0.52514778, 0.85101105], [0.92152481, -0.38831948]]),
        np.array([-0.16811577, -0.36160645, 0.51401536]),
    )
)
def test_the_governor_is_the_nearest_feasible_command(case):
    u, normals, bounds = case
    out = C.govern(u, normals, bounds, U_MAX)
    excess = np.max(DISC @ normals.T - bounds, axis=1)
    assert np.hypot(*out.u) <= U_MAX * (1 + 1e-12)
    if np.any(excess <= 0.0):  # brute force: the nearest grid point that meets every limit
        best = np.min(np.sum((DISC[excess <= 0.0] - u) ** 2, axis=1))
        assert out.feasible
        assert np.all(normals @ out.u <= bounds + 1e-9)
        assert np.sum((out.u - u) ** 2) <= best + 1e-12
        assert np.sqrt(best) <= np.sqrt(np.sum((out.u - u) ** 2)) + 2 * GRID_STEP
    elif out.feasible:  # a sliver between the grid points: the command must meet every limit
        assert np.all(normals @ out.u <= bounds + 1e-9)
    else:  # none meets them all: the smallest largest excess (no grid point does better)
        assert np.max(normals @ out.u - bounds) <= excess.min() + 1e-9


def test_a_command_inside_every_limit_is_kept_bit_for_bit():
    u = np.array([0.3, -0.2])
    out = C.govern(u, [[1.0, 0.0], [0.0, -1.0]], [0.3, 0.5], U_MAX)  # 0.3 <= 0.3: on the edge
    assert not out.changed and out.feasible and out.u.tobytes() == u.tobytes()
    out = C.govern(u, np.zeros((0, 2)), np.zeros(0), U_MAX)
    assert not out.changed and out.u.tobytes() == u.tobytes()


def test_one_limit_by_hand():
    # u = (0.4, 0) against n = (1, 0), beta = 0.1: the projection (0.1, 0)
    out = C.govern([0.4, 0.0], [[1.0, 0.0]], [0.1], U_MAX)
    assert out.changed and out.feasible and out.u.tolist() == pytest.approx([0.1, 0.0], abs=1e-15)
    # beta = -0.6 is beyond the disc: infeasible; the least excess is full braking (-0.5, 0)
    out = C.govern([0.4, 0.0], [[1.0, 0.0]], [-0.6], U_MAX)
    assert not out.feasible and out.u.tolist() == pytest.approx([-0.5, 0.0])


def test_bad_input_names_the_argument():
    with pytest.raises(ValueError, match='normals'):
        C.govern([0.0, 0.0], [[1.0, 0.0]], [0.1, 0.2], U_MAX)
    with pytest.raises(ValueError, match='u_max'):
        C.govern([0.0, 0.0], [[1.0, 0.0]], [0.1], 0.0)
    with pytest.raises(ValueError, match='brake_mps2'):
        K.braking_limits(0, [[0, 0], [2, 0]], [[0, 0], [0, 0]], R_O, MARGIN, 0.0, DT)
    with pytest.raises(ValueError, match='margin_m'):
        K.braking_limits(0, [[0, 0], [2, 0]], [[0, 0], [0, 0]], R_O, -1.0, A, DT)
    with pytest.raises(ValueError, match='slack_mps'):
        K.braking_limits(0, [[0, 0], [2, 0]], [[0, 0], [0, 0]], R_O, 0.0, A, DT, -0.1)
    with pytest.raises(ValueError, match='velocities'):
        K.braking_limits(0, [[0, 0], [2, 0]], [[np.nan, 0], [0, 0]], R_O, MARGIN, A, DT)
    with pytest.raises(ValueError, match='velocities'):
        K.braking_limits(0, [[0, 0], [2, 0]], [0, 0], R_O, MARGIN, A, DT)


def test_the_limit_by_hand():
    # d = 3.05: gap s = 3.05 - 1.05 = 2, B = 2 sqrt(0.25 * 2); s_lo = 2 - 0.1 B; the closing
    # speed (0.4 - (-0.1)) . (1, 0) = 0.5, plus the slack 0.02; each agent takes half
    vel = [[0.4, 0.3], [-0.1, 7.0]]
    normals, bounds = K.braking_limits(0, [[0.0, 0.0], [3.05, 0.0]], vel, R_O, MARGIN, A, DT,
                                       0.02)  # fmt: skip
    s_lo = 2.0 - DT * 2 * np.sqrt(A * 2.0)
    assert normals.tolist() == [[1.0, 0.0]]
    assert bounds[0] == pytest.approx((2 * np.sqrt(A * s_lo) - 0.52) / (2 * DT), rel=1e-12)
    # the mirror: agent 1 sees n = (-1, 0) and the same closing speed
    normals, bounds1 = K.braking_limits(1, [[0.0, 0.0], [3.05, 0.0]], vel, R_O, MARGIN, A, DT,
                                        0.02)  # fmt: skip
    assert normals.tolist() == [[-1.0, 0.0]] and bounds1[0] == pytest.approx(bounds[0])
    # coincident agents: the lower index sees the other towards +x (the potential's convention)
    rest = np.zeros((2, 2))
    normals, _ = K.braking_limits(0, [[1.0, 1.0], [1.0, 1.0]], rest, R_O, MARGIN, A, DT)
    assert normals.tolist() == [[1.0, 0.0]]
    normals, _ = K.braking_limits(1, [[1.0, 1.0], [1.0, 1.0]], rest, R_O, MARGIN, A, DT)
    assert normals.tolist() == [[-1.0, 0.0]]


@HYP
@given(st.integers(0, 2**32 - 1), st.floats(0.0, 1.0))
def test_a_governed_pair_keeps_its_invariant_and_never_comes_within_the_margin(seed, push):
    # two agents anywhere, closing at up to B(s) = 2 sqrt(a s) (split at random between them)
    # with any sideways speeds up to 1 m/s, each driven by any law (straight at the other at
    # the bound, or a random command), both governed at once with their true velocities and
    # a = u_max / 2: every step's limits can be met, the invariant c <= B(s) holds, and the
    # gap never closes below the margin (less the last step's a dt^2)
    rng = np.random.default_rng(seed)
    d = rng.uniform(1.05, 6.0)
    theta = rng.uniform(0, 2 * np.pi)
    p = np.array([[0.0, 0.0], [d * np.cos(theta), d * np.sin(theta)]])
    n = (p[1] - p[0]) / d
    budget = 2 * np.sqrt(A * max(0.0, d - 2 * R_O - MARGIN))
    share = rng.uniform(0, 1)
    tang = np.array([-n[1], n[0]])
    v = np.stack(
        [
            share * budget * n + rng.uniform(-1, 1) * tang,
            -(1 - share) * budget * n + rng.uniform(-1, 1) * tang,
        ]
    )
    for _ in range(40):
        u = []
        for k in (0, 1):
            toward = p[1 - k] - p[k]
            law = U_MAX * toward / np.hypot(*toward) if push > 0.5 else rng.uniform(-0.35, 0.35, 2)
            normals, bounds = K.braking_limits(k, p, v, R_O, MARGIN, A, DT)
            g = C.govern(law, normals, bounds, U_MAX)
            assert g.feasible
            u.append(g.u)
        p, v = plant.double_integrator_step(p, v, np.stack(u), DT)
        d = np.hypot(*(p[1] - p[0]))
        assert d > 2 * R_O + MARGIN - A * DT * DT - 1e-9
        closing = float((v[0] - v[1]) @ (p[1] - p[0])) / d
        assert closing <= 2 * np.sqrt(A * max(0.0, d - 2 * R_O - MARGIN)) + 1e-9


def _params(safety):
    return VorSearchParams(grid=GridSpec(40, 80, 0.1), safety=safety, mass_scale=10.0)


def _head_on(safety, steps=120):
    """Two agents 6 m apart at rest, a heavy strip of uncertainty between them: each one's
    centroid term (6-34) is far above u_max and points at the other (scenario 2's mechanism
    near a Gaussian peak, docs/results.md), so the saturated law drives them together."""
    prm = _params(safety)
    phi = np.zeros((40, 80))
    phi[:, 10:70] = 1000.0  # x in [1, 7] m
    cores = [VorSearchAgentCore(i + 1, prm, phi, np.random.default_rng(i)) for i in range(2)]
    p = np.array([[1.0, 2.0], [7.0, 2.0]])
    v = np.zeros((2, 2))
    closest, governed = np.inf, 0
    for _ in range(steps):
        outs = [c.step(p[k], v[k], {2 - k: p[1 - k]}) for k, c in enumerate(cores)]
        governed += sum(o.governed for o in outs)
        assert all(np.hypot(*o.command) <= U_MAX * (1 + 1e-12) for o in outs)
        p, v = plant.double_integrator_step(p, v, np.stack([o.command for o in outs]), DT)
        closest = min(closest, np.hypot(*(p[1] - p[0])))
    return closest, governed


@HYP
@given(
    st.floats(0.0, 10.0),
    st.floats(0.0, 1.0),
    st.floats(0.01, 2.0),
    st.floats(0.001, 0.5),
)
def test_the_stop_bound_keeps_the_invariant_exactly_and_braking_always_meets_it(s, k, a, dt):
    # any state on or inside the invariant c <= sqrt(2 a s): braking at a is allowed, the
    # bound itself lands exactly on the invariant after the step, and beyond it the step
    # would break it (checked against the exact zero-order-hold gap)
    c = k * np.sqrt(2 * a * s)
    bound = float(K.stop_bound(s, c, a, dt))
    assert c - a * dt <= bound + 1e-12
    s_next = s - dt * (c + bound) / 2
    assert s_next >= -1e-12 and bound**2 == pytest.approx(2 * a * max(s_next, 0.0), abs=1e-12)
    over = bound + 1e-6
    assert over**2 > 2 * a * (s - dt * (c + over) / 2)


def test_the_stop_bound_refuses_what_it_cannot_mean():
    with pytest.raises(ValueError, match='gap_m'):
        K.stop_bound(-0.1, 0.0, A, DT)
    with pytest.raises(ValueError, match='closing_mps'):
        K.stop_bound(1.0, np.inf, A, DT)
    with pytest.raises(ValueError, match='brake_mps2'):
        K.stop_bound(1.0, 0.0, 0.0, DT)
    with pytest.raises(ValueError, match='dt_s'):
        K.stop_bound(1.0, 0.0, A, -1.0)


def test_the_saturated_thesis_law_collides_head_on_and_the_governor_does_not():
    closest, governed = _head_on('none')
    assert closest <= 2 * R_O and governed == 0
    closest, governed = _head_on('brake')
    assert closest > 2 * R_O + MARGIN - A * DT * DT and governed > 0


def test_far_apart_agents_are_never_governed():
    closest, governed = _head_on('brake', steps=10)  # 10 steps from rest: 6 - 0.5 m apart
    assert governed == 0 and closest > 5.0


def test_params_refuse_a_braking_rate_the_proof_does_not_cover():
    with pytest.raises(ValueError, match=r'brake_mps2 must be in \(0, 3 u_max / 8 = 0.1875\]'):
        VorSearchParams(grid=GridSpec(10, 10, 0.1), safety='brake', brake_mps2=0.19)
    with pytest.raises(ValueError, match='safety must be one of'):
        VorSearchParams(grid=GridSpec(10, 10, 0.1), safety='cbf')


def test_the_wall_limits_by_hand():
    # at (0.5, 2.0) in a 4 x 3 m room moving (-0.3, 0.1): the wall x = 0 is 0.5 m away
    normals, bounds = K.wall_limits([0.5, 2.0], [-0.3, 0.1], 4.0, 3.0, A, DT)
    assert normals.tolist() == [[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]]
    s = np.array([0.5, 3.5, 2.0, 1.0])
    closing = np.array([0.3, -0.3, -0.1, 0.1])
    c_next = closing + DT * bounds  # the agent brakes alone: the whole change is its own
    assert c_next**2 == pytest.approx(2 * A * (s - DT * (closing + c_next) / 2), rel=1e-12)
    with pytest.raises(ValueError, match='height_m'):
        K.wall_limits([0.5, 2.0], [0.0, 0.0], 4.0, 0.0, A, DT)


@HYP
@given(st.integers(0, 2**32 - 1))
@example(3838347)  # into a corner at both walls' bounds: the s_lo bound asked 0.51 > u_max
def test_a_governed_agent_stops_before_every_wall(seed):
    # one agent anywhere in a 3 x 2 m room, speed towards each wall within sqrt(2 a s), driven
    # by any command: governed it never needs the clamp (it stays in Q) and every limit holds
    rng = np.random.default_rng(seed)
    w, h = 3.0, 2.0
    p = rng.uniform([0.0, 0.0], [w, h])
    s = np.array([p[0], w - p[0], p[1], h - p[1]])
    lim = np.sqrt(2 * A * s)
    v = np.array([rng.uniform(-lim[0], lim[1]), rng.uniform(-lim[2], lim[3])])
    law = rng.uniform(-U_MAX, U_MAX, 2)
    law *= min(1.0, U_MAX / np.hypot(*law))
    for _ in range(60):
        normals, bounds = K.wall_limits(p, v, w, h, A, DT)
        g = C.govern(law, normals, bounds, U_MAX)
        assert g.feasible
        p, v = plant.double_integrator_step(p[None], v[None], g.u[None], DT)
        p, v = p[0], v[0]
        assert -1e-9 <= p[0] <= w + 1e-9 and -1e-9 <= p[1] <= h + 1e-9


def test_the_agent_core_keeps_off_the_walls_and_counts_nothing_when_free():
    # a lone agent at rest 0.3 m from the wall x = 0, its heavy cell pulling it into the wall
    prm = _params('brake')
    phi = np.zeros((40, 80))
    phi[:, :3] = 1000.0  # x in [0, 0.3] m
    core = VorSearchAgentCore(1, prm, phi, np.random.default_rng(0))
    p, v = np.array([0.3, 2.0]), np.zeros(2)
    xs = []
    for _ in range(80):
        out = core.step(p, v, {})
        p, v = plant.double_integrator_step(p[None], v[None], out.command[None], DT)
        p, v = p[0], v[0]
        xs.append(p[0])
    assert min(xs) >= -1e-9  # never past the wall: no clamp needed
    free = VorSearchAgentCore(1, prm, np.ones((40, 80)), np.random.default_rng(0))
    assert not free.step([4.0, 2.0], [0.0, 0.0], {}).governed  # at rest, far from everything


def test_the_mission_keys_reach_the_agents():
    from coopsearch_agent.core.mission.schema import parse_mission
    from coopsearch_agent.core.vorsearch.agent import vorsearch_params

    m = parse_mission({'vorsearch': {'enabled': True, 'safety': 'brake', 'u_max': 0.8}})
    prm = vorsearch_params(m)
    assert (prm.safety, prm.brake_margin_m) == ('brake', 0.05)
    assert prm.brake_mps2 == pytest.approx(0.3, rel=1e-15)  # 3 / 8 of 0.8
    m = parse_mission({'vorsearch': {'enabled': True, 'brake_mps2': 0.1, 'brake_margin_m': 0}})
    prm = vorsearch_params(m)
    assert (prm.safety, prm.brake_mps2, prm.brake_margin_m) == ('none', 0.1, 0.0)
