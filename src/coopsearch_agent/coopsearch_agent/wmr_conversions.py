"""Messages <-> plain values for the wheeled-robot (WMR) node.

In: ``geometry_msgs/AccelStamped`` (the double-integrator command ``u`` of (4-10)/(4-17)) and
``nav_msgs/Odometry`` (the robot's heading and forward speed); out:
``geometry_msgs/Twist(Stamped)`` (the ``(v, w)`` a differential-drive base accepts).  Stamps
are integer nanoseconds, so that pairing by stamp is exact; the time helpers, the command and
odometry builders and the frame names are those of the service team
(:mod:`coopsearch_agent.coverage_conversions`), and the heading is read back with
:func:`coopsearch_agent.core.frames.yaw_from_quaternion`, as every other driver does.

Frames: ``u`` is in the frame named by the accel message (``map``); the yaw is read from the
odometry pose and must be in that same frame (true for the simulator and for a motion-capture
pose; for wheel odometry it holds only while ``odom`` and ``map`` coincide, since this node
does no tf lookup).  The speed is the odometry twist's ``linear.x``, which REP 105 puts in
``child_frame_id`` (the base): the forward speed.

Every ``*_from_msg`` raises :class:`InputError` (a :class:`ConversionError`) on input the
controller must never see; its ``reason`` is a short fixed text the node counts drops by.
"""

from __future__ import annotations

import math

from geometry_msgs.msg import AccelStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry

from coopsearch_agent.conversions import FRAME, ConversionError
from coopsearch_agent.core import frames
from coopsearch_agent.core.control.wmr_sync import AccelCommand, OdomSample
from coopsearch_agent.coverage_conversions import BASE_FRAME, ns_to_time, time_to_ns

#: The reasons an input is refused (the keys the node counts drops by, after the topic name).
NOT_FINITE = 'not finite'
WRONG_FRAME = 'wrong frame'
BAD_QUATERNION = 'zero quaternion'
NEGATIVE_STAMP = 'negative stamp'


class InputError(ConversionError):
    """A message the controller must not see; ``reason`` is one of the module's reasons."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f'{reason}: {detail}')
        self.reason = reason


def _finite(what: str, **values: float) -> None:
    bad = {k: v for k, v in values.items() if not math.isfinite(v)}
    if bad:
        raise InputError(NOT_FINITE, f'{what} {bad}')


def _stamp_ns(msg, what: str) -> int:
    ns = time_to_ns(msg.header.stamp)
    if ns < 0:
        raise InputError(NEGATIVE_STAMP, f'{what} header.stamp {ns} ns')
    return ns


def accel_from_msg(msg: AccelStamped, frame: str = FRAME) -> AccelCommand:
    """``accel.linear.x/y`` as an :class:`AccelCommand`; the header's frame must be ``frame``
    (an empty frame is taken as ``frame``); the other components are ignored (planar)."""
    if msg.header.frame_id not in ('', frame):
        raise InputError(
            WRONG_FRAME, f'accel_cmd frame_id must be {frame!r}, got {msg.header.frame_id!r}'
        )
    a = msg.accel.linear
    _finite('accel.linear', x=a.x, y=a.y)
    return AccelCommand(_stamp_ns(msg, 'accel_cmd'), float(a.x), float(a.y))


def odom_from_msg(msg: Odometry) -> OdomSample:
    """Yaw (from the orientation) and forward speed of an odometry message.  The whole pose
    must be finite (a non-finite position means a broken source, whose heading is not to be
    trusted either), as must the speed, and the orientation must be a rotation."""
    p, q, v = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear.x
    _finite('pose', x=p.x, y=p.y, qx=q.x, qy=q.y, qz=q.z, qw=q.w)
    _finite('twist.linear', x=v)
    try:
        yaw = frames.yaw_from_quaternion(q.x, q.y, q.z, q.w)
    except ValueError as exc:
        raise InputError(BAD_QUATERNION, str(exc)) from None
    return OdomSample(_stamp_ns(msg, 'odom'), yaw, float(v))


def twist_msg(v: float, w: float) -> Twist:
    """``(v [m/s], w [rad/s])`` as ``linear.x`` and ``angular.z``."""
    msg = Twist()
    msg.linear.x = float(v)
    msg.angular.z = float(w)
    return msg


def twist_stamped_msg(stamp_ns: int, v: float, w: float, frame: str = BASE_FRAME) -> TwistStamped:
    """``(v, w)`` to hold from ``stamp_ns`` on, in the base frame (Jazzy diff_drive_controller
    input)."""
    msg = TwistStamped()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = frame
    msg.twist = twist_msg(v, w)
    return msg


def twist_from_msg(msg) -> tuple:
    """``(stamp_ns or None, v, w)`` of a ``TwistStamped`` or a ``Twist`` (no stamp), as the
    simulator reads a wheeled robot's ``cmd_vel``; both values must be finite."""
    if isinstance(msg, TwistStamped):
        stamp_ns, twist = _stamp_ns(msg, 'cmd_vel'), msg.twist
    else:
        stamp_ns, twist = None, msg
    _finite('cmd_vel', linear_x=twist.linear.x, angular_z=twist.angular.z)
    return stamp_ns, float(twist.linear.x), float(twist.angular.z)
