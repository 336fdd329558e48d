"""Dynamic feedback linearisation (4-16)* (ERRATA 10, E18): exactness, discretisation, guards."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.integrate import solve_ivp

from coopsearch_agent.core.control.dfl import MAX_SUBSTEPS, DflController, dfl_rates
from coopsearch_sim.core.plant import double_integrator_step, unicycle_step

# A smooth test input whose double-integrator response is known in closed form.  Its y
# velocity never drops below v0_y = 0.19 m/s, so the speed (= |xi|) stays away from 0 and
# the xi floor never acts.
AX, WX, AY, WY = 0.1, 0.3, 0.1, 0.2
XI0, TH0 = 0.5, 0.4
V0 = XI0 * np.array([np.cos(TH0), np.sin(TH0)])
T_END = 20.0


def u_of(t):
    return np.array([AX * np.cos(WX * t), AY * np.sin(WY * t)])


def double_integrator_exact(t):
    """Position (2, len(t)) of p'' = u_of(t), p(0) = 0, p'(0) = V0."""
    x = V0[0] * t + AX / WX**2 * (1.0 - np.cos(WX * t))
    y = V0[1] * t + AY / WY * (t - np.sin(WY * t) / WY)
    return np.array([x, y])


def printed_rates(u, th):
    """(4-16) as printed at L1707: the numerator of w has its terms swapped (E18)."""
    return u[0] * np.cos(th) + u[1] * np.sin(th), u[0] * np.cos(th) - u[1] * np.sin(th)


def unicycle_dfl_ode(rates):
    def rhs(t, s):
        _, _, th, xi = s
        xi_dot, w = rates(u_of(t), th, xi)
        return [xi * np.cos(th), xi * np.sin(th), float(w), float(xi_dot)]

    return rhs


def tracking_error(rates):
    t = np.linspace(0.0, T_END, 801)
    sol = solve_ivp(
        unicycle_dfl_ode(rates),
        (0.0, T_END),
        [0.0, 0.0, TH0, XI0],
        method='DOP853',
        rtol=1e-11,
        atol=1e-12,
        t_eval=t,
    )
    assert sol.success
    ref = double_integrator_exact(t)
    return np.hypot(sol.y[0] - ref[0], sol.y[1] - ref[1]).max(), np.abs(sol.y[3]).min()


def test_the_analytic_double_integrator_reference_solves_the_ode():
    t = np.linspace(0.0, T_END, 201)
    sol = solve_ivp(
        lambda t, s: [s[2], s[3], *u_of(t)],
        (0.0, T_END),
        [0.0, 0.0, *V0],
        method='DOP853',
        rtol=1e-12,
        atol=1e-13,
        t_eval=t,
    )
    assert_allclose(sol.y[:2], double_integrator_exact(t), rtol=0, atol=1e-9)


# ----------------------------------------------------------------------------- continuous time


def test_continuous_unicycle_with_dfl_tracks_the_double_integrator():
    err, min_xi = tracking_error(lambda u, th, xi: dfl_rates(u, th, xi, 1e-3))
    assert min_xi > 0.1  # the floor (1e-3) never acted
    assert err <= 1e-8  # [m] over 20 s (measured 2.3e-10)


def test_printed_omega_drifts_metres_regression_guard_for_E18():
    def rates(u, th, xi):
        xi_dot, num = printed_rates(u, th)
        return xi_dot, num / xi

    err, _ = tracking_error(rates)
    assert err > 1.0  # [m] (measured 13 m with this input)


# ----------------------------------------------------------------------------- discrete time


def open_loop_error(substeps):
    """u held over each 0.1 s; the controller's substep commands drive the exact unicycle arc;
    the reference is the exact ZOH double integrator under the same held u."""
    ctrl = DflController(
        xi0=XI0, xi_min=1e-3, v_max=np.inf, w_max=np.inf, cmd_timeout_s=np.inf, substeps=substeps
    )
    x, y, th = 0.0, 0.0, TH0
    p, v = np.zeros((1, 2)), V0[None].copy()
    h = 0.1 / substeps
    err = 0.0
    for k in range(int(round(T_END / 0.1))):
        u = u_of(0.1 * k)
        for vj, wj in ctrl.step(u, th, 0.1):
            x, y, th = unicycle_step(x, y, th, vj, wj, h)
        p, v = double_integrator_step(p, v, u[None], 0.1)
        err = max(err, float(np.hypot(x - p[0, 0], y - p[0, 1])))
    return err


def test_discrete_open_loop_error_is_first_order_in_the_substep():
    errs = [open_loop_error(n) for n in (1, 10, 100)]
    ratios = errs[0] / errs[1], errs[1] / errs[2]
    assert 7.0 < ratios[0] < 14.0 and 7.0 < ratios[1] < 14.0, (errs, ratios)
    assert errs[2] < 2e-3  # [m] over 20 s (measured 9.8e-2, 9.8e-3, 9.8e-4)


def test_substep_commands_follow_the_euler_recursion():
    ctrl = DflController(xi0=0.2, xi_min=0.02, v_max=1.0, w_max=10.0, substeps=4)
    u, th0, dt = np.array([0.3, -0.1]), 0.7, 0.1
    got = ctrl.step(u, th0, dt)
    xi, th, h = 0.2, th0, dt / 4
    for j in range(4):
        w = (u[1] * np.cos(th) - u[0] * np.sin(th)) / xi
        assert_allclose(got[j], [xi, w], rtol=1e-14)
        xi += h * (u[0] * np.cos(th) + u[1] * np.sin(th))
        th += h * w
    assert ctrl.xi == pytest.approx(xi, rel=1e-14)


# ----------------------------------------------------------------------------- closed loop

GOAL = np.array([1.0, 0.8])
HEADINGS = [pytest.param(k * np.pi / 4, id=f'heading{45 * k}deg') for k in range(8)]


@pytest.mark.parametrize('theta0', HEADINGS)
def test_closed_loop_reaches_a_fixed_goal_from_any_heading(theta0):
    """(4-17) with k1' = 1, k2 = 5, |u_x|, |u_y| <= 0.5 and the O4-10 defaults (xi0 = 0.05,
    xi_min = 0.02, v_max = 0.5, w_max = 3, 10 substeps); velocity xi (cos th, sin th)."""
    ctrl = DflController()
    x, y, th = 0.0, 0.0, theta0
    h = 0.1 / ctrl.substeps
    min_xi = np.inf
    for _ in range(600):  # 60 s
        pdot = ctrl.xi * np.array([np.cos(th), np.sin(th)])
        u = np.clip((GOAL - [x, y]) - 5.0 * pdot, -0.5, 0.5)
        cmds = ctrl.step(u, th, 0.1)
        assert np.all(np.abs(cmds[:, 0]) <= 0.5) and np.all(np.abs(cmds[:, 1]) <= 3.0)
        min_xi = min(min_xi, cmds[:, 0].min())
        for vj, wj in cmds:
            x, y, th = unicycle_step(x, y, th, vj, wj, h)
    assert np.hypot(x - GOAL[0], y - GOAL[1]) < 1e-3  # measured ~5e-6 m
    if np.cos(theta0 - np.arctan2(GOAL[1], GOAL[0])) < -0.5:
        assert min_xi < 0.0  # goal behind: the robot reverses


# ----------------------------------------------------------------------------- guards


@pytest.mark.parametrize(
    'xi,divisor',
    [
        pytest.param(-0.5, -0.5, id='negative-large'),
        pytest.param(-0.001, -0.02, id='negative-small-keeps-sign'),
        pytest.param(0.0, 0.02, id='zero-counts-as-positive'),
        pytest.param(-0.0, 0.02, id='minus-zero-counts-as-positive'),
        pytest.param(0.001, 0.02, id='positive-small'),
        pytest.param(0.3, 0.3, id='positive-large'),
    ],
)
def test_sign_preserving_floor_of_xi(xi, divisor):
    u, th = np.array([0.2, 0.5]), 0.3
    xi_dot, w = dfl_rates(u, th, xi, 0.02)
    num = u[1] * np.cos(th) - u[0] * np.sin(th)
    assert w == pytest.approx(num / divisor, rel=1e-15)
    assert xi_dot == pytest.approx(u[0] * np.cos(th) + u[1] * np.sin(th), rel=1e-15)


def test_the_floor_acts_in_the_divisor_only():
    ctrl = DflController(xi0=0.01, xi_min=0.02, substeps=1, w_max=np.inf)
    v, w = ctrl.step([0.0, 0.1], 0.0, 0.1)[0]
    assert v == 0.01 and w == pytest.approx(0.1 / 0.02)


def test_dfl_rates_are_vectorised():
    u = np.array([[0.1, 0.2], [0.3, -0.4], [0.0, 0.0]])
    th = np.array([0.0, 1.0, 2.0])
    xi = np.array([0.5, -0.01, 0.2])
    xi_dot, w = dfl_rates(u, th, xi, 0.02)
    for k in range(3):
        a, b = dfl_rates(u[k], th[k], xi[k], 0.02)
        assert xi_dot[k] == a and w[k] == b


@pytest.mark.parametrize(
    'age,timed_out',
    [
        pytest.param(0.0, False, id='fresh'),
        pytest.param(0.3, False, id='at-the-limit'),
        pytest.param(0.3000001, True, id='just-stale'),
        pytest.param(5.0, True, id='stale'),
    ],
)
def test_a_stale_command_brakes_and_resets_xi(age, timed_out):
    ctrl = DflController(xi0=0.05, cmd_timeout_s=0.3)
    ctrl.step([0.5, 0.5], 0.2, 0.1)
    ctrl.step([0.5, 0.5], 0.2, 0.1)
    moved = ctrl.xi
    assert moved != 0.05
    out = ctrl.step([0.5, 0.5], 0.2, 0.1, cmd_age_s=age)
    assert out.shape == (ctrl.substeps, 2)
    if timed_out:
        assert_array_equal(out, 0.0)
        assert ctrl.xi == 0.05
    else:
        assert np.all(out[:, 0] != 0.0) and ctrl.xi != 0.05


def test_saturation_clips_w_and_keeps_xi_equal_to_the_commanded_speed():
    ctrl = DflController(xi0=0.45, v_max=0.5, w_max=1.0, substeps=10)
    for _ in range(5):
        out = ctrl.step([2.0, 0.0], 0.0, 0.1)  # full throttle along the heading
    assert ctrl.xi == 0.5 and np.all(out[1:, 0] == 0.5)
    out = ctrl.step([0.0, 2.0], 0.0, 0.1)  # hard sideways
    assert np.all(np.abs(out[:, 1]) <= 1.0) and out[0, 1] == 1.0
    out = ctrl.step([-50.0, 0.0], 0.0, 0.1)  # brake hard and reverse
    assert ctrl.xi == -0.5 and out[-1, 0] == -0.5


def test_resync_sets_xi_from_a_measured_speed():
    ctrl = DflController(v_max=0.5)
    ctrl.resync(0.3)
    assert ctrl.xi == 0.3 and ctrl.step([0.0, 0.0], 0.0, 0.1)[0, 0] == 0.3
    ctrl.resync(-2.0)
    assert ctrl.xi == -0.5
    ctrl.reset()
    assert ctrl.xi == 0.05


NON_FINITE = [
    pytest.param(dict(u=[np.nan, 0.0]), 'u must be finite', id='u-nan'),
    pytest.param(dict(u=[0.0, np.inf]), 'u must be finite', id='u-inf'),
    pytest.param(dict(theta=np.nan), 'theta must be finite', id='theta-nan'),
    pytest.param(dict(theta=-np.inf), 'theta must be finite', id='theta-inf'),
    pytest.param(dict(u=[1.0, 2.0, 3.0]), r'u must be \(u_x, u_y\)', id='u-3'),
    pytest.param(dict(u=[[1.0, 2.0]]), r'u must be a pair', id='u-2d'),
    pytest.param(dict(theta=[0.0, 1.0]), 'theta must be a scalar', id='theta-array'),
    pytest.param(dict(dt_s=0.0), r'dt_s must be in \(0, inf\)', id='dt-zero'),
    pytest.param(dict(dt_s=np.nan), r'dt_s must be in \(0, inf\)', id='dt-nan'),
    pytest.param(dict(cmd_age_s=-0.1), r'cmd_age_s must be in \[0, inf\)', id='age-neg'),
    pytest.param(dict(cmd_age_s=np.nan), r'cmd_age_s must be in \[0, inf\)', id='age-nan'),
]


@pytest.mark.parametrize('change,match', NON_FINITE)
def test_bad_input_raises_and_leaves_xi_unchanged(change, match):
    ctrl = DflController()
    ctrl.step([0.3, 0.1], 0.5, 0.1)
    before = ctrl.xi
    args = dict(u=[0.1, 0.2], theta=0.0, dt_s=0.1, cmd_age_s=0.0)
    with pytest.raises(ValueError, match=match):
        ctrl.step(**{**args, **change})
    assert ctrl.xi == before


@pytest.mark.parametrize(
    'kwargs,match',
    [
        pytest.param(dict(xi0=0.0), r'xi0 must be in \(0, v_max = 0.5\]', id='xi0-zero'),
        pytest.param(dict(xi0=-0.05), r'xi0 must be in \(0, v_max = 0.5\]', id='xi0-neg'),
        pytest.param(dict(xi0=0.6), r'xi0 must be in \(0, v_max = 0.5\]', id='xi0-above-vmax'),
        pytest.param(dict(xi0=np.nan), r'xi0 must be in', id='xi0-nan'),
        pytest.param(dict(xi_min=0.0), r'xi_min must be in \(0, inf\)', id='ximin-zero'),
        pytest.param(dict(xi_min=np.inf), r'xi_min must be in \(0, inf\)', id='ximin-inf'),
        pytest.param(dict(v_max=0.0), r'v_max must be in \(0, inf\]', id='vmax-zero'),
        pytest.param(dict(v_max='fast'), r'v_max must be in \(0, inf\]', id='vmax-str'),
        pytest.param(dict(w_max=-1.0), r'w_max must be in \(0, inf\]', id='wmax-neg'),
        pytest.param(
            dict(cmd_timeout_s=0.0), r'cmd_timeout_s must be in \(0, inf\]', id='timeout-zero'
        ),
        pytest.param(
            dict(substeps=0),
            rf'substeps must be an integer in \[1, {MAX_SUBSTEPS}\]',
            id='substeps-zero',
        ),
        pytest.param(
            dict(substeps=MAX_SUBSTEPS + 1), 'substeps must be an integer', id='substeps-big'
        ),
        pytest.param(dict(substeps=2.5), 'substeps must be an integer', id='substeps-float'),
        pytest.param(dict(substeps=True), 'substeps must be an integer', id='substeps-bool'),
    ],
)
def test_controller_rejects_bad_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        DflController(**kwargs)


@pytest.mark.parametrize(
    'args,match',
    [
        pytest.param(([0.1, 0.2], 0.0, np.nan, 0.02), 'xi must be finite', id='xi-nan'),
        pytest.param(([0.1, 0.2], 0.0, 0.1, 0.0), r'xi_min must be in \(0, inf\)', id='ximin'),
        pytest.param(([0.1, np.nan], 0.0, 0.1, 0.02), 'u must be finite', id='u-nan'),
        pytest.param(([0.1, 0.2], np.inf, 0.1, 0.02), 'theta must be finite', id='theta-inf'),
    ],
)
def test_dfl_rates_reject_bad_input(args, match):
    with pytest.raises(ValueError, match=match):
        dfl_rates(*args)


def test_resync_rejects_non_finite_speed():
    ctrl = DflController()
    with pytest.raises(ValueError, match='v_measured must be finite'):
        ctrl.resync(np.nan)
    assert ctrl.xi == 0.05
