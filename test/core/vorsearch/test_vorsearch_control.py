"""The chapter 6 laws (6-18), (6-29), (6-34), (6-35), the saturation, the rest points of the
combined laws, and the switch (6-36) with the latch and both conflict rules (spec 3.3)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from coopsearch_agent.core.coverage.voronoi import GridSpec
from coopsearch_agent.core.vorsearch import collision as K
from coopsearch_agent.core.vorsearch import control as C
from coopsearch_agent.core.vorsearch import geometry as G
from coopsearch_agent.core.vorsearch.control import Mode
from coopsearch_sim.core import plant

P, V = np.array([1.0, 2.0]), np.array([0.1, -0.2])


# ----------------------------------------------------------------------------- laws


def test_the_laws_by_hand():
    # -0.5 * 4 * ((1, 2) - (1.5, 1)) - 2.5 (0.1, -0.2) = (1, -2) - (0.25, -0.5)
    assert_allclose(C.centroid_law(P, V, 4.0, [1.5, 1.0], 0.5, 2.5), [0.75, -1.5])
    # -0.5 ((1, 2) - (3, 2)) - 2.5 (0.1, -0.2) = (1, 0) - (0.25, -0.5)
    assert_allclose(C.point_law(P, V, [3.0, 2.0], 0.5, 2.5), [0.75, 0.5])
    # + k_u G = 0.5 (2, -4)
    g = [2.0, -4.0]
    assert_allclose(C.nominal_law(P, V, 4.0, [1.5, 1.0], g, 0.5, 2.5, 0.5), [1.75, -3.5])
    assert_allclose(C.perturbed_law(P, V, [3.0, 2.0], g, 0.5, 2.5, 0.5), [1.75, -1.5])
    # vectorised over agents
    two = C.centroid_law([P, P], [V, V], [4.0, 0.0], [[1.5, 1.0], [9.0, 9.0]], 0.5, 2.5)
    assert_allclose(two, [[0.75, -1.5], [-0.25, 0.5]])


@settings(max_examples=200, deadline=None)
@given(st.floats(-50, 50), st.floats(-50, 50), st.floats(0.01, 5.0))
def test_saturation_scales_the_vector_and_keeps_its_direction(ux, uy, u_max):
    u = np.array([ux, uy])
    out, over = C.saturate(u, u_max)
    norm = np.hypot(ux, uy)
    assert np.hypot(*out) <= u_max * (1 + 1e-15)
    assert bool(over) == (norm > u_max)
    if norm > u_max:
        assert_allclose(np.hypot(*out), u_max, rtol=1e-14)
        assert_allclose(out * norm / u_max, u, rtol=1e-12, atol=1e-12)  # same direction
    else:
        assert out.tolist() == u.tolist()


def test_saturation_is_not_per_axis():
    out, over = C.saturate([3.0, 4.0], 0.5)  # per-axis clipping would give (0.5, 0.5)
    assert_allclose(out, [0.3, 0.4])
    assert over


# ----------------------------------------------------------------------------- rest points


def test_the_rest_point_of_the_combined_law_6_34():
    # two agents on one density bump, the potential against the pull: at rest (u = 0, v = 0)
    # p_i = C'_i + k_u / (k_c M'_i) G_i, with a shift well away from zero (pairs in the band)
    grid = GridSpec(120, 120, 0.05)
    c = grid.centres()
    r2 = (c[:, 0] - 3.0) ** 2 + (c[:, 1] - 3.0) ** 2
    phi = (20.0 * np.exp(-r2 / (2 * 0.5**2))).reshape(120, 120)
    pts, vel = np.array([[2.3, 2.95], [3.7, 3.1]]), np.zeros((2, 2))
    k_c, k_p, k_u = 0.5, 2.5, 0.5
    for _ in range(2500):
        cells = G.limited_cells(pts, phi, grid, 1.0, 0.0, 1.0)
        mass = np.array([x.mass for x in cells])
        cen = np.stack([x.centroid for x in cells])
        grad = K.repulsion_gradients(pts, 0.5, 1.0)
        u = C.nominal_law(pts, vel, mass, cen, grad, k_c, k_p, k_u)
        pts, vel = plant.double_integrator_step(pts, vel, u, 0.01)
    assert np.abs(vel).max() < 1e-9 and np.abs(u).max() < 1e-9
    shift = k_u / (k_c * mass[:, None]) * grad
    assert np.all(np.hypot(*shift.T) > 0.1)
    assert_allclose(pts, cen + shift, atol=1e-9)


def test_the_rest_point_of_the_perturbed_law_6_35():
    # two agents sent to targets 0.6 m apart (inside 2 r_o): p_i = q*_i + (k_u'/k_c') G'_i.
    # (With k_u' = 0.5 the push at the band's edge, 0.5, beats the pull and the pair hovers on
    # the potential's kink at 2 r_gamma; the formula is for any gains, so a softer k_u'.)
    targets = np.array([[2.8, 3.0], [3.4, 3.05]])
    pts, vel = np.array([[2.2, 2.9], [4.0, 3.2]]), np.zeros((2, 2))
    k_c, k_p, k_u = 0.5, 1.0, 0.1
    for _ in range(9000):
        grad = K.repulsion_gradients(pts, 0.5, 1.0)
        u = C.perturbed_law(pts, vel, targets, grad, k_c, k_p, k_u)
        pts, vel = plant.double_integrator_step(pts, vel, u, 0.01)
    assert np.abs(vel).max() < 1e-9
    shift = (k_u / k_c) * grad
    assert np.all(np.hypot(*shift.T) > 0.1)
    assert_allclose(pts, targets + shift, atol=1e-9)
    d = np.hypot(*(pts[0] - pts[1]))
    assert 1.0 < d < 2.0


# ----------------------------------------------------------------------------- the switch


class FakeCell:
    """A LimitedCell stand-in whose e_i can be made unreadable (to prove it is not read)."""

    def __init__(self, p, mass=1.0, centroid=None, e_in=0.0, e_total=5.0, outer=(7, 8, 9)):
        self.position = np.asarray(p, dtype=float)
        self.mass = mass
        self.centroid = self.position if centroid is None else np.asarray(centroid, float)
        self.error_inner = e_in
        self._e_total = e_total
        self.outer = np.asarray(outer, dtype=np.int64)
        self.ranked = self.outer[::-1].copy()  # 9, 8, 7
        self.q_star = None if not len(self.outer) else self.centre(int(self.ranked[0]))

    @property
    def error_total(self):
        if self._e_total is None:
            raise AssertionError('e_i was read')
        return self._e_total

    @staticmethod
    def centre(cell):
        return np.array([float(cell), 0.0])  # cell k at (k, 0)


GAINS = C.Gains()
ZERO = np.zeros(2)


def step(state, cell, v=ZERO, rule=None, rng=None, outranked=False):
    rule = rule or C.SwitchRule()
    rng = rng or np.random.default_rng(0)
    return C.command(state, cell, v, ZERO, ZERO, GAINS, rule, rng, outranked)


def test_nominal_while_moving_and_e_i_is_not_computed():
    cell = FakeCell([0.0, 0.0], centroid=[1.0, 0.0], e_total=None)
    cmd = step(C.LatchState(), cell)
    assert cmd.mode == Mode.NOMINAL and cmd.q_star is None
    assert_allclose(cmd.u, [0.5, 0.0])  # -0.5 * 1 * (0 - 1), not saturated
    assert not cmd.saturated and not cmd.stalled


def test_a_clean_disc_at_rest_switches_to_the_most_uncertain_point():
    cmd = step(C.LatchState(), FakeCell([0.0, 0.0]))
    assert cmd.mode == Mode.PERTURB and cmd.q_star.tolist() == [9.0, 0.0]
    # (6-35) -0.5 (0 - 9) = 4.5, saturated to 0.5 along +x
    assert_allclose(cmd.u_raw, [4.5, 0.0])
    assert_allclose(cmd.u, [0.5, 0.0])
    assert cmd.saturated


def test_nothing_to_search_outside_the_disc_keeps_the_nominal_law():
    cell = FakeCell([0.0, 0.0], e_total=0.0, outer=())
    assert step(C.LatchState(), cell).mode == Mode.NOMINAL


def test_the_latch_holds_the_perturbation_where_the_printed_rule_drops_it():
    # moving at 0.3 m/s the nominal law is far from 0 (|-2.5 v| = 0.75): as printed Cbar
    # fails and the agent falls back to (6-34); latched, it keeps going to q*
    state = step(C.LatchState(), FakeCell([0.0, 0.0])).state
    moving = FakeCell([0.5, 0.0])
    v = np.array([0.3, 0.0])
    latched = step(state, moving, v)
    assert latched.mode == Mode.PERTURB and latched.q_star.tolist() == [9.0, 0.0]
    naive = step(state, moving, v, rule=C.SwitchRule(latch=False))
    assert naive.mode == Mode.NOMINAL and naive.q_star is None
    assert_allclose(naive.u, [-0.5, 0.0])  # the damping of (6-34), saturated


@pytest.mark.parametrize(
    'e_in, e_total',
    [pytest.param(0.1, 5.0, id='disc-reached-dirt'), pytest.param(0, 0, id='clean')],
)
def test_perturbation_ends_on_dirt_in_the_disc_or_a_clean_cell(e_in, e_total):
    state = step(C.LatchState(), FakeCell([0.0, 0.0])).state
    cmd = step(state, FakeCell([0.5, 0.0], e_in=e_in, e_total=e_total), np.array([0.3, 0.0]))
    assert cmd.mode == Mode.NOMINAL and cmd.state.q_star is None


def test_a_stall_redraws_q_star_uniformly_from_the_generator():
    # at q* with no speed and no pull: Cbar' holds -> conflict, q* from rng over V''_i, e > 0
    state = C.LatchState(Mode.PERTURB, (9.0, 0.0), 0)
    cell = FakeCell([9.0, 0.0])
    cmd = step(state, cell, rng=np.random.default_rng(42))
    want = cell.outer[np.random.default_rng(42).integers(len(cell.outer))]
    assert cmd.mode == Mode.CONFLICT and cmd.stalled
    assert cmd.q_star.tolist() == [float(want), 0.0]
    # a moving agent is not stalled
    moving = step(state, cell, v=np.array([0.02, 0.0]))
    assert moving.mode == Mode.PERTURB and not moving.stalled


def test_the_priority_rule_steps_the_outranked_agent_down_the_list():
    state = C.LatchState(Mode.PERTURB, (9.0, 0.0), 0)
    rule = C.SwitchRule(conflict='priority')
    cell = FakeCell([9.0, 0.0])
    low = step(state, cell, rule=rule, outranked=True)
    assert low.mode == Mode.CONFLICT and low.q_star.tolist() == [8.0, 0.0]
    assert low.state.rank == 1
    again = step(low.state, FakeCell([8.0, 0.0]), rule=rule, outranked=True)
    assert again.q_star.tolist() == [7.0, 0.0] and again.state.rank == 2
    last = step(again.state, FakeCell([7.0, 0.0]), rule=rule, outranked=True)
    assert last.q_star.tolist() == [7.0, 0.0]  # the end of the list
    high = step(state, cell, rule=rule, outranked=False)
    assert high.mode == Mode.CONFLICT and high.q_star.tolist() == [9.0, 0.0]


@pytest.mark.parametrize(
    'make, match',
    [
        pytest.param(lambda: C.Gains(k_c=0.0), 'k_c must be finite and > 0', id='k_c'),
        pytest.param(lambda: C.Gains(k_u=-1.0), 'k_u must be finite and >= 0', id='k_u'),
        pytest.param(lambda: C.SwitchRule(u_tol=0.0), 'u_tol must be', id='u_tol'),
        pytest.param(lambda: C.SwitchRule(conflict='vote'), 'conflict must be one', id='rule'),
        pytest.param(lambda: C.SwitchRule(latch=1), 'latch must be a bool', id='latch'),
        pytest.param(lambda: C.saturate([1.0, np.nan], 0.5), 'u must be finite', id='u-nan'),
        pytest.param(lambda: C.centroid_law(P, V, -1.0, P, 1, 1), 'mass must be', id='mass'),
    ],
)
def test_bad_input_is_refused(make, match):
    with pytest.raises(ValueError, match=match):
        make()
