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

import numpy as np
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
from coopsearch_agent.coverage_conversions import BASE_FRAME, NS_PER_S, dt_ns
from coopsearch_agent.wmr_conversions import AccelCommand, OdomSample

#: Topic names, relative to the robot's namespace.
ACCEL_CMD, ODOM, CMD_VEL = topics.ACCEL_CMD, topics.ODOM, topics.CMD_VEL

#: Seconds between throttled warnings (dropped input, braking).
WARN_PERIOD_S = 5.0
#: Most lockstep commands or odometry messages kept while waiting for their partner; a
#: partner that far behind is not coming (the oldest is then dropped and counted).
MAX_BUFFERED = 100
#: Most substeps per command period: a lockstep batch must fit the COMMAND history.
MAX_SUBSTEPS = qos.COMMAND_DEPTH

MODES = ('lockstep', 'realtime')
RELIABILITIES = {
    'best_effort': ReliabilityPolicy.BEST_EFFORT,
    'reliable': ReliabilityPolicy.RELIABLE,
}

# The drop reasons besides the conversions' own (wmr_conversions: not finite, wrong frame, ...).
STALE = 'stale'
DUPLICATE = 'duplicate'
UNMATCHED = 'no odom at its stamp'
OVERFLOW = 'buffer full'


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
}


# ----------------------------------------------------------------------------- pairing


@dataclass(frozen=True)
class Batch:
    """Commands to publish: row ``j`` of ``commands`` is ``(v [m/s], w [rad/s])``, held from
    ``stamps_ns[j]``; ``braked`` when they are the zeros of a timeout."""

    stamps_ns: tuple
    commands: np.ndarray
    braked: bool


class LockstepPairing:
    """Lockstep: accel commands and odometry paired by stamp, without a clock.

    The caller feeds :meth:`add_accel` and :meth:`add_odom` in arrival order and publishes
    the batches they return; each also returns the reasons of what it refused.  A command is
    stepped once its odometry (same stamp) is in; commands and odometry at or before the last
    stamp published are stale.  Odometry comes in stamp order (one writer), so a command
    whose stamp was passed by newer odometry without its own will never be paired: it is
    dropped as unmatched.
    """

    def __init__(self, core: DflController, cfg: WmrConfig):
        self.core = core
        self.dt_s = cfg.dt_s
        self.substeps = core.substeps
        self.resync = cfg.resync_from_odom
        self.dt_ns = dt_ns(cfg.dt_s)
        self.timeout_ns = dt_ns(cfg.cmd_timeout_s)
        self._odom: dict[int, OdomSample] = {}
        self._pending: dict[int, AccelCommand] = {}
        self.last_out_ns: int | None = None
        self.newest_accel_ns: int | None = None
        self.first_odom_ns: int | None = None

    @property
    def buffered(self) -> tuple:
        """``(odometry stamps, command stamps)`` waiting, ascending [ns]."""
        return tuple(sorted(self._odom)), tuple(sorted(self._pending))

    def _stale(self, stamp_ns: int) -> bool:
        return self.last_out_ns is not None and stamp_ns <= self.last_out_ns

    def _stamps(self, t_ns: int) -> tuple:
        return tuple(t_ns + (j * self.dt_ns) // self.substeps for j in range(self.substeps))

    def _emit(self, t_ns: int, commands: np.ndarray, braked: bool) -> tuple:
        """Batch at ``t_ns``; everything at or before it is now stale (a command still waiting
        from before ``t_ns`` will never be stepped: unmatched)."""
        self.last_out_ns = t_ns
        drops = [f'{ACCEL_CMD}: {UNMATCHED}' for s in self._pending if s < t_ns]
        self._pending = {s: c for s, c in self._pending.items() if s > t_ns}
        self._odom = {s: o for s, o in self._odom.items() if s > t_ns}
        return Batch(self._stamps(t_ns), commands, braked), drops

    def _run(self, cmd: AccelCommand, odom: OdomSample) -> tuple:
        if self.resync:
            self.core.resync(odom.v)
        commands = self.core.step((cmd.ux, cmd.uy), odom.yaw, self.dt_s, 0.0)
        return self._emit(cmd.stamp_ns, commands, braked=False)

    def add_accel(self, cmd: AccelCommand) -> tuple:
        """``(batches, drop reasons)`` after command ``cmd`` arrived."""
        t = cmd.stamp_ns
        if self._stale(t):
            return [], [f'{ACCEL_CMD}: {STALE}']
        if t in self._pending:
            return [], [f'{ACCEL_CMD}: {DUPLICATE}']
        self.newest_accel_ns = t if self.newest_accel_ns is None else max(self.newest_accel_ns, t)
        if t in self._odom:
            batch, drops = self._run(cmd, self._odom[t])
            return [batch], drops
        if self._odom and t < max(self._odom):
            return [], [f'{ACCEL_CMD}: {UNMATCHED}']
        self._pending[t] = cmd
        if len(self._pending) > MAX_BUFFERED:
            del self._pending[min(self._pending)]
            return [], [f'{ACCEL_CMD}: {OVERFLOW}']
        return [], []

    def add_odom(self, odom: OdomSample) -> tuple:
        """``(batches, drop reasons)`` after odometry ``odom`` arrived."""
        t = odom.stamp_ns
        if self._stale(t):
            return [], [f'{ODOM}: {STALE}']
        if self.first_odom_ns is None:
            self.first_odom_ns = t
        self._odom[t] = odom
        drops = []
        if len(self._odom) > MAX_BUFFERED:
            del self._odom[min(self._odom)]
            drops.append(f'{ODOM}: {OVERFLOW}')
        if t in self._pending:
            batch, more = self._run(self._pending[t], odom)
            return [batch], drops + more
        # commands older than this odometry whose own odometry never came cannot be paired
        lost = [s for s in self._pending if s < t and s not in self._odom]
        for s in lost:
            del self._pending[s]
        drops += [f'{ACCEL_CMD}: {UNMATCHED}'] * len(lost)
        ref = self.first_odom_ns if self.newest_accel_ns is None else self.newest_accel_ns
        if t - ref > self.timeout_ns:
            self.core.reset()
            batch, more = self._emit(t, np.zeros((self.substeps, 2)), braked=True)
            return [batch], drops + more
        return [], drops


class RealtimeDriver:
    """Realtime: the latest command and odometry, one substep per :meth:`tick`.

    ``core`` must have one substep per call (it is called once per tick with the substep
    length ``dt_s / substeps``); times are integer nanoseconds of the caller's clock.
    """

    def __init__(self, core: DflController, cfg: WmrConfig):
        if core.substeps != 1:
            raise ValueError(f'core.substeps must be 1 in realtime, got {core.substeps}')
        self.core = core
        self.h_s = cfg.dt_s / cfg.substeps
        self.timeout_s = cfg.cmd_timeout_s
        self.resync = cfg.resync_from_odom
        self.accel: AccelCommand | None = None
        self.accel_arrival_ns: int | None = None
        self.odom: OdomSample | None = None
        self._odom_new = False

    def add_accel(self, cmd: AccelCommand, now_ns: int) -> list:
        """Drop reasons (none or one) after command ``cmd`` arrived at ``now_ns``."""
        if self.accel is not None and cmd.stamp_ns < self.accel.stamp_ns:
            return [f'{ACCEL_CMD}: {STALE}']
        self.accel, self.accel_arrival_ns = cmd, int(now_ns)
        return []

    def add_odom(self, odom: OdomSample) -> list:
        """Drop reasons (none or one) after odometry ``odom`` arrived."""
        if self.odom is not None and odom.stamp_ns < self.odom.stamp_ns:
            return [f'{ODOM}: {STALE}']
        self.odom, self._odom_new = odom, True
        return []

    def tick(self, now_ns: int) -> Batch | None:
        """The command to hold from ``now_ns`` on, or None before a command and odometry."""
        if self.accel is None or self.odom is None:
            return None
        age_s = max(0, int(now_ns) - self.accel_arrival_ns) / NS_PER_S
        if self.resync and self._odom_new and age_s <= self.timeout_s:
            self.core.resync(self.odom.v)
        self._odom_new = False
        u = (self.accel.ux, self.accel.uy)
        commands = self.core.step(u, self.odom.yaw, self.h_s, age_s)
        return Batch((int(now_ns),), commands, braked=age_s > self.timeout_s)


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
        self.sync = RealtimeDriver(self.core, cfg) if realtime else LockstepPairing(self.core, cfg)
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
        self.pub_cmd = self.create_publisher(msg_type, CMD_VEL, qos.COMMAND)
        self.sub_accel = self.create_subscription(
            AccelStamped, ACCEL_CMD, self._on_accel, qos.COMMAND
        )
        self.sub_odom = self.create_subscription(Odometry, ODOM, self._on_odom, odom_qos)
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
