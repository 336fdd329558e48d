"""The wheeled-robot node with real rclpy, driven by a fake robot base in the same process.

The fake base publishes odometry best effort and volatile, as a real base's drivers do; the
expected commands come from a separate :class:`DflController` fed the same inputs.
"""

import math
import time

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import AccelStamped, Quaternion, Twist, TwistStamped
from nav_msgs.msg import Odometry
from numpy.testing import assert_array_equal
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from scipy.spatial.transform import Rotation
from testing_utils import wait_for

from coopsearch_agent import coverage_conversions as cconv
from coopsearch_agent import wmr_conversions as wconv
from coopsearch_agent.core import frames
from coopsearch_agent.core.control.dfl import DflController
from coopsearch_agent.wmr_node import (
    PARAMETERS,
    Phase,
    WmrNode,
)
from coopsearch_sim.core.plant import unicycle_step

pytestmark = pytest.mark.node

NS = '/agent_1'
DT_NS = 100_000_000  # the 0.1 s command period
T0_NS = 12_300_000_000  # an arbitrary start, so that stamps are not simply j * h
#: What a real base's odometry publisher offers (written out, not taken from coopsearch's qos).
BASE_ODOM_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
RELIABLE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
CORE_ARGS = ('xi0', 'xi_min', 'v_max', 'w_max', 'cmd_timeout_s')


class FakeBase:
    """Publishes odom and accel_cmd into the robot's namespace and records its cmd_vel."""

    def __init__(self, ros, stamped=True, odom_qos=BASE_ODOM_QOS):
        self.node = n = ros.node('fake_base', namespace=NS)
        self.ros = ros
        self.odom = n.create_publisher(Odometry, 'odom', odom_qos)
        self.accel = n.create_publisher(AccelStamped, 'accel_cmd', RELIABLE_QOS)
        self.cmds = []
        n.create_subscription(
            TwistStamped if stamped else Twist, 'cmd_vel', self.cmds.append, RELIABLE_QOS
        )

    def wait_matched(self, wmr):
        wait_for(
            lambda: (
                self.odom.get_subscription_count() >= 1
                and self.accel.get_subscription_count() >= 1
                and wmr.pub_cmd.get_subscription_count() >= 1
                and wmr.sub_odom.get_publisher_count() >= 1
                and wmr.sub_accel.get_publisher_count() >= 1
            ),
            10,
            self.ros.spin,
            'discovery between the fake base and the wmr node',
        )

    def _deliver(self, pub, msg, wmr, topic, resend_s=None, timeout_s=10.0):
        """Publish, and again every ``resend_s`` (best effort may lose a message), until the
        node has received it."""
        want = wmr.received[topic] + 1
        deadline = time.monotonic() + timeout_s
        next_send = time.monotonic()
        while wmr.received[topic] < want:
            now = time.monotonic()
            if now > deadline:
                pytest.fail(f'{topic} did not reach the node within {timeout_s} s')
            if now >= next_send:
                pub.publish(msg)
                next_send = math.inf if resend_s is None else now + resend_s
            self.ros.spin()

    def send_odom(self, wmr, t_ns, yaw, v=0.0, x=0.0, y=0.0, msg=None):
        msg = msg or cconv.odom_msg(t_ns, x, y, yaw, v, 0.0)  # body-frame twist: (v, 0)
        self._deliver(self.odom, msg, wmr, 'odom', resend_s=0.5)

    def send_accel(self, wmr, t_ns, u, frame='map'):
        msg = cconv.accel_msg(t_ns, u)
        msg.header.frame_id = frame
        self._deliver(self.accel, msg, wmr, 'accel_cmd')

    def wait_cmds(self, n, what='cmd_vel'):
        wait_for(lambda: len(self.cmds) >= n, 10, self.ros.spin, f'{n} {what} messages')

    def values(self, stamped=True):
        twists = [m.twist if stamped else m for m in self.cmds]
        return np.array([[t.linear.x, t.angular.z] for t in twists]).reshape(-1, 2)

    def stamps(self):
        return [cconv.time_to_ns(m.header.stamp) for m in self.cmds]


def make_wmr(ros, **params):
    return ros.add(
        WmrNode(
            context=ros.context,
            namespace=NS,
            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()],
        )
    )


def reference_core(params, substeps):
    defaults = {k: PARAMETERS[k][0] for k in CORE_ARGS}
    return DflController(
        **{**defaults, **{k: params[k] for k in CORE_ARGS if k in params}}, substeps=substeps
    )


def decoded_yaw(yaw):
    """The yaw a reader gets back from the quaternion the fake base sends (the node's reading
    is checked against scipy below)."""
    return frames.yaw_round_trip(yaw)


# ----------------------------------------------------------------------------- conversions


@pytest.mark.parametrize(
    'xyzw',
    [
        pytest.param([0.0, 0.0, 0.0, 1.0], id='identity'),
        pytest.param([0.0, 0.0, math.sin(1.3), math.cos(1.3)], id='pure-yaw-2.6'),
        pytest.param([0.0, 0.0, 1.0, 0.0], id='yaw-pi'),
        pytest.param([0.1, -0.2, 0.7, 0.4], id='with-roll-and-pitch'),
        pytest.param([0.3, 0.1, -0.9, 0.2], id='with-roll-and-pitch-2'),
    ],
)
def test_odometry_yaw_matches_scipy_whatever_the_norm(xyzw):
    want = Rotation.from_quat(np.asarray(xyzw) / np.linalg.norm(xyzw)).as_euler('ZYX')[0]
    for scale in (1.0, 3.7, 1e-3):
        msg = cconv.odom_msg(T0_NS, 1.0, 2.0, 0.0, 0.25, 0.0)
        q = scale * np.asarray(xyzw)
        msg.pose.pose.orientation = Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])
        got = wconv.odom_from_msg(msg)
        assert math.remainder(got.yaw - want, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
        assert (got.stamp_ns, got.v) == (T0_NS, 0.25)


def test_odometry_with_a_zero_quaternion_is_refused():
    msg = cconv.odom_msg(T0_NS, 0.0, 0.0, 0.0, 0.0, 0.0)
    msg.pose.pose.orientation = Quaternion(x=0.0, y=0.0, z=0.0, w=0.0)
    with pytest.raises(wconv.InputError, match='zero quaternion') as info:
        wconv.odom_from_msg(msg)
    assert info.value.reason == wconv.BAD_QUATERNION


def test_cmd_vel_reads_back_with_and_without_stamp():
    assert wconv.twist_from_msg(wconv.twist_stamped_msg(T0_NS + 7, 0.25, -1.5)) == (
        T0_NS + 7,
        0.25,
        -1.5,
    )
    assert wconv.twist_from_msg(wconv.twist_msg(-0.1, 2.0)) == (None, -0.1, 2.0)
    with pytest.raises(wconv.InputError, match='not finite'):
        wconv.twist_from_msg(wconv.twist_msg(math.nan, 0.0))


# ----------------------------------------------------------------------------- lockstep


@pytest.mark.parametrize('resync', [False, True], ids=['xi-integrated', 'xi-resynced'])
def test_lockstep_commands_equal_the_core_and_are_stamped_per_substep(ros, resync):
    """Odometry buffered ahead (pairing by stamp, not the latest), a command before its
    odometry (it waits), and the usual order; best-effort volatile odometry as a real base."""
    params = dict(xi0=0.1, substeps=4, resync_from_odom=resync)
    base = FakeBase(ros)
    wmr = make_wmr(ros, **params)
    base.wait_matched(wmr)
    steps = [
        (T0_NS + k * DT_NS, -2.5 + 1.1 * k, (0.3 * math.cos(k), -0.2 + 0.1 * k), 0.05 * k - 0.1)
        for k in range(6)
    ]
    order = (
        [('odom', 0), ('odom', 1), ('odom', 2), ('accel', 0), ('accel', 1), ('accel', 2)]
        + [('accel', 3), ('odom', 3)]  # the command waits for its odometry
        + [('odom', 4), ('accel', 4), ('accel', 5), ('odom', 5)]
    )
    for topic, k in order:
        t, yaw, u, v = steps[k]
        if topic == 'odom':
            base.send_odom(wmr, t, yaw, v=v)
        else:
            base.send_accel(wmr, t, u)
    base.wait_cmds(6 * 4)

    core = reference_core(params, substeps=4)
    want, want_stamps = [], []
    for t, yaw, u, v in steps:
        if resync:
            core.resync(v)
        want.append(core.step(u, decoded_yaw(yaw), 0.1))
        want_stamps += [t + j * 25_000_000 for j in range(4)]
    assert_array_equal(base.values(), np.vstack(want))
    assert base.stamps() == want_stamps
    assert all(m.header.frame_id == 'base_link' for m in base.cmds)
    if resync:  # the first substep of each step runs at the measured speed
        assert_array_equal(base.values()[::4, 0], [s[3] for s in steps])
    assert not wmr.dropped and wmr.core.xi == core.xi


def test_plain_twist_when_twist_stamped_is_false(ros):
    params = dict(twist_stamped=False, substeps=2)
    base = FakeBase(ros, stamped=False)
    wmr = make_wmr(ros, **params)
    base.wait_matched(wmr)
    base.send_odom(wmr, T0_NS, 0.7)
    base.send_accel(wmr, T0_NS, (0.2, 0.4))
    base.wait_cmds(2)
    assert all(type(m) is Twist for m in base.cmds)
    want = reference_core(params, substeps=2).step((0.2, 0.4), decoded_yaw(0.7), 0.1)
    assert_array_equal(base.values(stamped=False), want)


def _nan_accel(base, wmr):
    base.send_accel(wmr, T0_NS, (math.nan, 0.1))


def _inf_accel(base, wmr):
    base.send_accel(wmr, T0_NS, (0.1, -math.inf))


def _framed_accel(base, wmr):
    base.send_accel(wmr, T0_NS, (0.1, 0.1), frame='odom')


def _odom_with(mutate):
    def send(base, wmr):
        msg = cconv.odom_msg(T0_NS, 0.0, 0.0, 0.7, 0.0, 0.0)
        mutate(msg)
        base.send_odom(wmr, T0_NS, 0.0, msg=msg)

    return send


@pytest.mark.parametrize(
    'send_bad,reason',
    [
        pytest.param(_nan_accel, 'accel_cmd: not finite', id='accel-nan'),
        pytest.param(_inf_accel, 'accel_cmd: not finite', id='accel-inf'),
        pytest.param(_framed_accel, 'accel_cmd: wrong frame', id='accel-other-frame'),
        pytest.param(
            _odom_with(lambda m: setattr(m.pose.pose.orientation, 'z', math.nan)),
            'odom: not finite',
            id='odom-nan-yaw',
        ),
        pytest.param(
            _odom_with(lambda m: setattr(m.twist.twist.linear, 'x', math.inf)),
            'odom: not finite',
            id='odom-inf-speed',
        ),
        pytest.param(
            _odom_with(lambda m: setattr(m.pose.pose.position, 'y', math.nan)),
            'odom: not finite',
            id='odom-nan-position',
        ),
        pytest.param(
            _odom_with(lambda m: setattr(m.pose.pose, 'orientation', Quaternion(w=0.0))),
            'odom: zero quaternion',
            id='odom-zero-quaternion',
        ),
    ],
)
def test_bad_input_is_dropped_counted_and_never_applied(ros, send_bad, reason):
    params = dict(substeps=2)
    base = FakeBase(ros)
    wmr = make_wmr(ros, **params)
    base.wait_matched(wmr)
    send_bad(base, wmr)  # returns once the node has received (and refused) it
    assert wmr.dropped == {reason: 1}
    # the same step, now with good input: one batch, exactly a fresh core's output
    base.send_accel(wmr, T0_NS, (0.2, -0.3))
    base.send_odom(wmr, T0_NS, 0.7)
    base.wait_cmds(2)
    want = reference_core(params, substeps=2).step((0.2, -0.3), decoded_yaw(0.7), 0.1)
    assert_array_equal(base.values(), want)
    assert base.stamps() == [T0_NS, T0_NS + 50_000_000]
    assert wmr.dropped == {reason: 1}


def test_lockstep_timeout_by_stamps_brakes_resets_xi_and_refuses_late_commands(ros):
    """No command for more than cmd_timeout_s of odometry time: a batch of zeros stamped like
    a command, xi back to xi0; a late command is stale; a command whose odometry was lost is
    unmatched."""
    params = dict(xi0=0.1, substeps=2, cmd_timeout_s=0.3)
    base = FakeBase(ros)
    wmr = make_wmr(ros, **params)
    base.wait_matched(wmr)
    t = [T0_NS + k * DT_NS for k in range(10)]
    base.send_odom(wmr, t[0], 0.0)
    base.send_accel(wmr, t[0], (0.5, 0.0))
    base.wait_cmds(2)
    assert wmr.core.xi > 0.1  # accelerated along the heading
    for k in (1, 2, 3):  # 0.3 s after the last command: not yet
        base.send_odom(wmr, t[k], 0.0)
    assert len(base.cmds) == 2 and wmr.phase is Phase.DRIVING
    base.send_odom(wmr, t[4], 0.0)  # 0.4 s > 0.3 s
    base.wait_cmds(4, 'braking')
    assert_array_equal(base.values()[2:], np.zeros((2, 2)))
    assert base.stamps()[2:] == [t[4], t[4] + 50_000_000]
    assert wmr.core.xi == 0.1 and wmr.phase is Phase.BRAKING
    base.send_accel(wmr, t[2], (0.5, 0.0))  # older than the brake: stale
    assert wmr.dropped == {'accel_cmd: stale': 1}
    base.send_accel(wmr, t[5], (0.5, 0.0))  # its odometry is "lost" ...
    base.send_odom(wmr, t[6], 0.0)  # ... newer odometry arrives: it can never be paired
    assert wmr.dropped == {'accel_cmd: stale': 1, 'accel_cmd: no odom at its stamp': 1}
    base.send_accel(wmr, t[6], (0.5, 0.0))  # driving again, from xi0
    base.wait_cmds(6)
    assert base.values()[4, 0] == 0.1 and wmr.phase is Phase.DRIVING


# ----------------------------------------------------------------------------- realtime


def test_realtime_timeout_publishes_zero_and_resets_xi(ros):
    params = dict(mode='realtime', xi0=0.1, substeps=2, cmd_timeout_s=0.25)
    base = FakeBase(ros)
    wmr = make_wmr(ros, **params)
    base.wait_matched(wmr)
    base.send_odom(wmr, T0_NS, 0.0)
    ticked = wmr.ticks + 3
    wait_for(lambda: wmr.ticks >= ticked, 10, ros.spin, 'three ticks')
    assert not base.cmds and wmr.published == 0  # nothing before the first command
    base.send_accel(wmr, T0_NS, (0.4, 0.0))  # along the heading: xi grows 0.02 per tick
    wait_for(lambda: any(m.twist.linear.x > 0.12 for m in base.cmds), 10, ros.spin, 'speed-up')
    wait_for(lambda: base.values()[-1, 0] == 0.0, 10, ros.spin, 'the timeout')
    vals, stamps = base.values(), base.stamps()
    first_zero = int(np.flatnonzero(vals[:, 0] == 0.0)[0])
    assert np.all(np.diff(vals[:first_zero, 0]) > 0)  # it followed the command until then
    assert stamps[first_zero] - stamps[0] >= (0.25 - 0.05) * 1e9  # not before the timeout
    assert_array_equal(vals[first_zero], [0.0, 0.0])
    assert wmr.core.xi == 0.1 and wmr.phase is Phase.BRAKING
    n = len(base.cmds)
    base.wait_cmds(n + 3, 'more ticks')
    assert_array_equal(base.values()[first_zero:], 0.0)  # stops, never repeats the command
    base.send_accel(wmr, T0_NS + DT_NS, (0.4, 0.0))
    wait_for(lambda: base.values()[-1, 0] > 0.0, 10, ros.spin, 'driving again')
    restart = base.values()[first_zero:, 0]
    assert restart[restart > 0.0][0] == 0.1  # restarted from xi0


def test_realtime_holds_a_command_until_odometry_arrives(ros):
    base = FakeBase(ros)
    wmr = make_wmr(ros, mode='realtime', xi0=0.1, substeps=2, cmd_timeout_s=5.0)
    base.wait_matched(wmr)
    base.send_accel(wmr, T0_NS, (0.0, 0.3))
    ticked = wmr.ticks + 3
    wait_for(lambda: wmr.ticks >= ticked, 10, ros.spin, 'three ticks')
    assert wmr.phase is Phase.WAITING and wmr.published == 0  # held: no odometry yet
    base.send_odom(wmr, T0_NS, 0.0)
    base.wait_cmds(1)
    # heading 0, u perpendicular: xi' = 0, w = u_y / xi0 = 3.0
    assert_array_equal(base.values()[0], [0.1, 0.3 / 0.1])


@pytest.mark.parametrize('resync,v0', [(False, 0.1), (True, 0.3)], ids=['integrated', 'resynced'])
def test_realtime_resync_starts_from_the_measured_speed(ros, resync, v0):
    base = FakeBase(ros)
    wmr = make_wmr(ros, mode='realtime', xi0=0.1, substeps=2, resync_from_odom=resync)
    base.wait_matched(wmr)
    base.send_odom(wmr, T0_NS, 0.0, v=0.3)
    base.send_accel(wmr, T0_NS, (0.0, 0.0))  # xi' = 0: xi stays where it starts
    base.wait_cmds(1)
    assert_array_equal(base.values()[0], [v0, 0.0])


# ----------------------------------------------------------------------------- parameters


@pytest.mark.parametrize(
    'params,match',
    [
        pytest.param({'xi0': -0.1}, r'xi0.*Min', id='xi0-negative'),
        pytest.param({'xi0': 0.6, 'v_max': 0.5}, r'xi0 must be in \(0, v_max', id='xi0>v_max'),
        pytest.param({'xi_min': 0.0}, r'xi_min.*Min', id='xi_min-zero'),
        pytest.param({'v_max': 0.0}, r'v_max.*Min', id='v_max-zero'),
        pytest.param({'w_max': 1e9}, r'w_max.*Max', id='w_max-huge'),
        pytest.param({'w_max': math.nan}, r'w_max.*Min', id='w_max-nan'),
        pytest.param({'cmd_timeout_s': 0.05}, r'cmd_timeout_s must be >= dt_s', id='timeout<dt'),
        pytest.param({'substeps': 0}, r'substeps.*Min', id='substeps-zero'),
        pytest.param({'substeps': 101}, r'substeps.*Max', id='substeps-above-qos-depth'),
        pytest.param({'substeps': 2.5}, r'substeps', id='substeps-not-int'),
        pytest.param({'dt_s': 0.0}, r'dt_s.*Min', id='dt-zero'),
        pytest.param({'mode': 'fast'}, r"mode must be 'lockstep' or 'realtime'", id='mode'),
        pytest.param(
            {'odom_reliability': 'sometimes'},
            r"odom_reliability must be 'best_effort' or 'reliable'",
            id='reliability',
        ),
        pytest.param({'odom_depth': 0}, r'odom_depth.*Min', id='depth-zero'),
    ],
)
def test_parameters_out_of_range_are_refused_at_start(ros, params, match):
    with pytest.raises(ValueError, match=match):
        make_wmr(ros, **params)


def test_the_shipped_parameter_file_starts_the_node(ros, root):
    path = root / 'src' / 'coopsearch_agent' / 'config' / 'wmr_params.yaml'
    shipped = yaml.safe_load(path.read_text())['/**']['ros__parameters']
    assert set(shipped) == set(PARAMETERS)  # every parameter documented there
    wmr = make_wmr(ros, **shipped)
    assert {k: getattr(wmr.config, k) for k in shipped} == shipped
    assert wmr.timer is not None  # realtime, for a real base


# ----------------------------------------------------------------------------- closed loop


def test_closed_loop_over_dds_reaches_the_goal_from_a_heading_pointing_away(ros):
    """A test-side unicycle (the simulator's exact plant per substep) publishes odometry; a
    test-side controller publishes u = (goal - p) - 5 pdot, clipped to 0.5; lockstep."""
    substeps, h = 10, 0.01
    base = FakeBase(ros, odom_qos=RELIABLE_QOS)
    wmr = make_wmr(ros, odom_reliability='reliable', substeps=substeps)
    base.wait_matched(wmr)
    goal = np.array([1.0, 0.8])
    x, y, th = 0.0, 0.0, math.atan2(0.8, 1.0) + math.pi  # facing straight away
    v = 0.0
    for k in range(301):  # 30 s of sim time
        t = T0_NS + k * DT_NS
        if math.hypot(goal[0] - x, goal[1] - y) < 0.05:
            break
        base.send_odom(wmr, t, th, v=v, x=x, y=y)
        pdot = v * np.array([math.cos(th), math.sin(th)])
        u = np.clip((goal - (x, y)) - 5.0 * pdot, -0.5, 0.5)
        base.send_accel(wmr, t, u)
        base.wait_cmds((k + 1) * substeps)
        batch = base.cmds[k * substeps :]
        assert [cconv.time_to_ns(m.header.stamp) for m in batch] == [
            t + j * 10_000_000 for j in range(substeps)
        ]
        for m in batch:
            v, w = m.twist.linear.x, m.twist.angular.z  # held over the substep
            x, y, th = (float(a) for a in unicycle_step(x, y, th, v, w, h))
    else:
        pytest.fail(f'30 s and still {math.hypot(goal[0] - x, goal[1] - y):.3f} m from the goal')
    assert k > 20 and not wmr.dropped  # it had to turn around first
