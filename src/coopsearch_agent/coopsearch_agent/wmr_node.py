"""The wheeled-robot (WMR) node: dynamic feedback linearisation between a service agent and a
differential-drive base (thesis 4.3.4), one per robot, in namespace /agent_<id>.

In: ``accel_cmd`` (``geometry_msgs/AccelStamped``, ``u = (u_x, u_y)`` [m/s^2] in ``map``,
stamped with the time of its control step) and ``odom`` (``nav_msgs/Odometry``: the yaw, and
the forward speed when ``resync_from_odom``).  Out: ``cmd_vel``, ``geometry_msgs/TwistStamped``
(the Jazzy ``diff_drive_controller`` input) or plain ``Twist`` (``twist_stamped: false``, for
older bases).  The compensator (4-16)* is :class:`~coopsearch_agent.core.control.dfl.
DflController`; this node pairs its inputs, calls it and publishes.

Two modes (parameter ``mode``):

* ``lockstep`` (with the simulator; deterministic, no clock is read): each accel command
  stamped ``t_k`` is paired with the odometry stamped ``t_k`` (buffered by stamp, in either
  arrival order; a command whose odometry is not in yet waits for it), the core runs one
  command period ``dt_s`` and the ``substeps`` commands are published at once, stamped
  ``t_k + j dt_s / substeps`` (j = 0 .. substeps-1), so that the simulator integrates the
  unicycle exactly per substep.  Timeout by stamps: when an odometry message is more than
  ``cmd_timeout_s`` newer than the newest accel command (or than the first odometry, before
  any command), a batch of zeros stamped like a command is published for it and ``xi`` is
  reset to ``xi0``.
* ``realtime`` (a real robot): a timer at ``dt_s / substeps`` (the node clock: wall time, or
  /clock with ``use_sim_time``) runs one substep of the latest accel command with the latest
  odometry yaw (the core with one substep per call, so the measured yaw is re-read every
  substep) and publishes it stamped with the node clock.  A command older than
  ``cmd_timeout_s`` (by the node clock, from its arrival) brakes: ``v = w = 0`` every tick
  and ``xi`` reset to ``xi0`` (stop rather than repeat the last command).  Nothing is
  published before the first command (the node has never moved the robot), and a command
  that arrives before any odometry is held until odometry arrives.

Non-finite, wrongly framed or stale input is dropped with a throttled warning and counted in
:attr:`WmrNode.dropped` by reason (``'<topic>: <reason>'``); it never reaches the core.
"""

from __future__ import annotations

import enum
from collections import Counter
from dataclasses import dataclass

from geometry_msgs.msg import AccelStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from coopsearch_agent import node_main, qos, topics
from coopsearch_agent import wmr_conversions as wconv
from coopsearch_agent.conversions import FRAME
from coopsearch_agent.core.control.dfl import DflController
from coopsearch_agent.core.control.wmr_sync import LockstepPairing, RealtimeDriver, SyncConfig
from coopsearch_agent.coverage_conversions import BASE_FRAME

#: Topic names, relative to the robot's namespace.
ACCEL_CMD, ODOM, CMD_VEL = topics.ACCEL_CMD, topics.ODOM, topics.CMD_VEL

#: Seconds between throttled warnings (dropped input, braking).
WARN_PERIOD_S = 5.0
#: Most substeps per command period: a lockstep batch must fit the COMMAND history.
MAX_SUBSTEPS = qos.COMMAND_DEPTH

MODES = ('lockstep', 'realtime')
RELIABILITIES = {
    'best_effort': ReliabilityPolicy.BEST_EFFORT,
    'reliable': ReliabilityPolicy.RELIABLE,
}


class Phase(enum.Enum):
    """What the node is doing (logged on change)."""

    WAITING = 'waiting for odom and accel_cmd'
    DRIVING = 'driving'
    BRAKING = 'braking (command timeout)'


# ----------------------------------------------------------------------------- parameters


@dataclass(frozen=True)
class WmrConfig:
    """The node's parameters, validated (see :data:`PARAMETERS` for their meaning)."""

    xi0: float
    xi_min: float
    v_max: float
    w_max: float
    cmd_timeout_s: float
    substeps: int
    dt_s: float
    twist_stamped: bool
    mode: str
    resync_from_odom: bool
    odom_reliability: str
    odom_depth: int
    map_frame: str
    base_frame: str
    liveliness_lease_s: float


def _real(lo: float, hi: float, description: str) -> ParameterDescriptor:
    return ParameterDescriptor(
        description=description,
        floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi, step=0.0)],
        read_only=True,
    )


def _int(lo: int, hi: int, description: str) -> ParameterDescriptor:
    return ParameterDescriptor(
        description=description,
        integer_range=[IntegerRange(from_value=lo, to_value=hi, step=1)],
        read_only=True,
    )


def _plain(description: str, constraints: str = '') -> ParameterDescriptor:
    return ParameterDescriptor(
        description=description, additional_constraints=constraints, read_only=True
    )


#: name -> (default, descriptor).  Read-only: the limits and the period shape the compensator
#: state, so they are set at start (restart the node to change them), as in the
#: diff_drive_controller.  Defaults: O4-10 of the spec (QBot limits are placeholders).
PARAMETERS = {
    'xi0': (
        0.05,
        _real(
            1e-4,
            10.0,
            'initial and reset value of the compensator state xi = v [m/s], in (0, v_max]; it '
            'must be non-zero (w divides by xi): too small and the first turns saturate w_max, '
            'too large and the robot lurches forward at every start',
        ),
    ),
    'xi_min': (
        0.02,
        _real(
            1e-4,
            10.0,
            'floor of |xi| in the divisor of w [m/s], sign kept; too small: w spikes '
            '(u_perp / xi) when the robot starts or reverses; too large: turns are '
            'under-commanded at low speed and the linearisation is lost there',
        ),
    ),
    'v_max': (
        0.5,
        _real(
            1e-3,
            10.0,
            "limit of |v| [m/s] (the base's; not in the thesis): above the base's real limit "
            'the base saturates silently and the robot no longer follows u; below it the robot '
            'is slower than it could be',
        ),
    ),
    'w_max': (
        3.0,
        _real(
            1e-3,
            100.0,
            "limit of |w| [rad/s] (the base's; not in the thesis): above the base's real "
            'limit turns are cut short silently and the robot drifts off the commanded path',
        ),
    ),
    'cmd_timeout_s': (
        0.3,
        _real(
            1e-3,
            60.0,
            'an accel_cmd older than this brakes (v = w = 0, xi reset to xi0) [s], >= dt_s; '
            'shorter than the command period and every command times out; much longer and '
            'a robot whose planner died keeps driving on its last command',
        ),
    ),
    'substeps': (
        10,
        _int(
            1,
            MAX_SUBSTEPS,
            'xi integration substeps per command period (lockstep: cmd_vel messages per '
            'accel_cmd; realtime: the timer runs at substeps / dt_s); the discretisation error '
            'is first order in dt_s / substeps, and a base that cannot take commands that '
            'fast holds each one longer than the compensator assumes',
        ),
    ),
    'dt_s': (
        0.1,
        _real(
            1e-3,
            10.0,
            'command period [s] (the thesis: 0.1): must equal the period of accel_cmd, or '
            'each lockstep batch covers the wrong time span',
        ),
    ),
    'twist_stamped': (
        True,
        _plain(
            'publish geometry_msgs/TwistStamped on cmd_vel (the Jazzy diff_drive_controller); '
            'false: plain Twist for older bases (a base expecting the other type never '
            'matches and does not move)'
        ),
    ),
    'mode': (
        'lockstep',
        _plain(
            'lockstep: pair each accel_cmd with the odom of the same stamp and publish its '
            'substeps at once (the simulator); realtime: a timer drives the base (a real '
            'robot); lockstep on a real base would send each whole batch at once',
            "'lockstep' or 'realtime'",
        ),
    ),
    'resync_from_odom': (
        False,
        _plain(
            'set xi to the measured forward speed (odom twist.linear.x) before each step; '
            'helps a base that does not reach the commanded speed, but feeds odometry noise '
            'into v'
        ),
    ),
    'odom_reliability': (
        'best_effort',
        _plain(
            'QoS reliability of the odom subscription: best_effort matches every base '
            '(a reliable subscription never hears a best-effort publisher); reliable makes '
            'a lost message impossible, which lockstep under the simulator needs',
            "'best_effort' or 'reliable'",
        ),
    ),
    'odom_depth': (
        qos.ODOM_DEPTH,
        _int(1, 1000, 'QoS depth of the odom subscription (messages kept before the callback)'),
    ),
    'map_frame': (
        FRAME,
        _plain(
            'the frame accel_cmd must be in (its header.frame_id; empty is taken as this '
            'frame); commands in another frame are dropped: their u would point the wrong way'
        ),
    ),
    'base_frame': (
        BASE_FRAME,
        _plain('frame_id of the published TwistStamped (the robot base)'),
    ),
    'liveliness_lease_s': (
        2.0,
        _real(
            1e-3,
            3600.0,
            "the lease of this process's liveliness on alive [s]: the mission's "
            'timing.liveliness_lease_s, by which a lockstep simulator tells a dead robot from '
            'a slow one',
        ),
    ),
}


# ----------------------------------------------------------------------------- pairing


# ----------------------------------------------------------------------------- node


class WmrNode(Node):
    def __init__(self, **kwargs):
        super().__init__('wmr', **kwargs)
        try:
            self._build()
        except Exception:
            self.destroy_node()
            raise

    def _declare(self) -> WmrConfig:
        values = {}
        for name, (default, descriptor) in PARAMETERS.items():
            try:
                values[name] = self.declare_parameter(name, default, descriptor).value
            except ParameterException as exc:
                raise ValueError(f'parameter {name} refused: {exc}') from None
        cfg = WmrConfig(**values)
        if cfg.mode not in MODES:
            raise ValueError(f"parameter mode must be 'lockstep' or 'realtime', got {cfg.mode!r}")
        if cfg.odom_reliability not in RELIABILITIES:
            raise ValueError(
                "parameter odom_reliability must be 'best_effort' or 'reliable', "
                f'got {cfg.odom_reliability!r}'
            )
        if not cfg.cmd_timeout_s >= cfg.dt_s:
            raise ValueError(
                f'parameter cmd_timeout_s must be >= dt_s = {cfg.dt_s:g} s, got '
                f'{cfg.cmd_timeout_s:g} (every command would time out)'
            )
        return cfg

    def _build(self) -> None:
        cfg = self.config = self._declare()
        realtime = cfg.mode == 'realtime'
        # lockstep: one call per command period; realtime: one call per substep (measured yaw)
        self.core = DflController(
            xi0=cfg.xi0,
            xi_min=cfg.xi_min,
            v_max=cfg.v_max,
            w_max=cfg.w_max,
            cmd_timeout_s=cfg.cmd_timeout_s,
            substeps=1 if realtime else cfg.substeps,
        )
        sync_cfg = SyncConfig(cfg.dt_s, cfg.cmd_timeout_s, cfg.substeps, cfg.resync_from_odom)
        self.sync = (
            RealtimeDriver(self.core, sync_cfg)
            if realtime
            else LockstepPairing(self.core, sync_cfg)
        )
        #: Every refused input's reason -> how often (the warnings are throttled).
        self.dropped: Counter = Counter()
        #: Messages received per topic (before any check) and cmd_vel messages published.
        self.received: Counter = Counter()
        self.published = 0
        #: Realtime timer callbacks so far (a tick before a command and odometry publishes none).
        self.ticks = 0
        self.phase = Phase.WAITING

        odom_qos = QoSProfile(
            history=qos.ODOM.history,
            depth=cfg.odom_depth,
            reliability=RELIABILITIES[cfg.odom_reliability],
            durability=qos.ODOM.durability,
        )
        msg_type = TwistStamped if cfg.twist_stamped else Twist
        self.pub_cmd = qos.publisher(self, msg_type, CMD_VEL, qos.COMMAND)
        # never published: tells a lockstep simulator this process lives (timing.failure)
        self.pub_alive = node_main.offer_liveliness(self, cfg.liveliness_lease_s)
        self.sub_accel = qos.subscription(
            self, AccelStamped, ACCEL_CMD, self._on_accel, qos.COMMAND
        )
        self.sub_odom = qos.subscription(self, Odometry, ODOM, self._on_odom, odom_qos)
        self.timer = (
            self.create_timer(cfg.dt_s / cfg.substeps, self._on_tick) if realtime else None
        )
        self.get_logger().info(
            f'wmr up: {cfg.mode}, {cfg.substeps} substeps per {cfg.dt_s:g} s, xi0 {cfg.xi0:g} '
            f'm/s, |xi| floor {cfg.xi_min:g} m/s, limits {cfg.v_max:g} m/s {cfg.w_max:g} rad/s, '
            f'timeout {cfg.cmd_timeout_s:g} s; odom {cfg.odom_reliability} depth '
            f'{cfg.odom_depth}; cmd_vel {msg_type.__name__}'
        )

    # ---- defensive input handling --------------------------------------------------------
    def _drop(self, reasons) -> None:
        for why in reasons:
            self.dropped[why] += 1
            self.get_logger().warning(
                f'dropped input: {why} ({sum(self.dropped.values())} dropped so far: '
                f'{dict(self.dropped)})',
                throttle_duration_sec=WARN_PERIOD_S,
            )

    def _on_accel(self, msg: AccelStamped) -> None:
        self.received[ACCEL_CMD] += 1
        try:
            cmd = wconv.accel_from_msg(msg, self.config.map_frame)
        except wconv.InputError as exc:
            return self._drop([f'{ACCEL_CMD}: {exc.reason}'])
        if isinstance(self.sync, RealtimeDriver):
            return self._drop(self.sync.add_accel(cmd, self.get_clock().now().nanoseconds))
        batches, drops = self.sync.add_accel(cmd)
        self._drop(drops)
        self._publish(batches)

    def _on_odom(self, msg: Odometry) -> None:
        self.received[ODOM] += 1
        try:
            odom = wconv.odom_from_msg(msg)
        except wconv.InputError as exc:
            return self._drop([f'{ODOM}: {exc.reason}'])
        if isinstance(self.sync, RealtimeDriver):
            return self._drop(self.sync.add_odom(odom))
        batches, drops = self.sync.add_odom(odom)
        self._drop(drops)
        self._publish(batches)

    def _on_tick(self) -> None:
        self.ticks += 1
        batch = self.sync.tick(self.get_clock().now().nanoseconds)
        if batch is not None:
            self._publish([batch])

    # ---- output --------------------------------------------------------------------------
    def _publish(self, batches) -> None:
        for batch in batches:
            self._set_phase(Phase.BRAKING if batch.braked else Phase.DRIVING)
            for stamp_ns, (v, w) in zip(batch.stamps_ns, batch.commands):
                if self.config.twist_stamped:
                    msg = wconv.twist_stamped_msg(stamp_ns, v, w, self.config.base_frame)
                else:
                    msg = wconv.twist_msg(v, w)
                self.pub_cmd.publish(msg)
                self.published += 1

    def _set_phase(self, phase: Phase) -> None:
        if phase is self.phase:
            return
        self.phase = phase
        if phase is Phase.BRAKING:
            self.get_logger().warning(
                f'no accel_cmd for {self.config.cmd_timeout_s:g} s: braking, xi reset to '
                f'{self.config.xi0:g} m/s',
                throttle_duration_sec=WARN_PERIOD_S,
            )
        else:
            self.get_logger().info(f'{phase.value}', throttle_duration_sec=WARN_PERIOD_S)


def main(args=None) -> int:
    return node_main.run(WmrNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
