"""The wheeled robot's DFL compensator in time: lockstep pairing and the realtime driver.

ROS-free (the ``wmr_node`` feeds it converted messages and publishes what it returns; the
simulator's lockstep protocol decides when).  Stamps and clock readings are integer
nanoseconds, so pairing a command with its odometry is exact.

* :class:`LockstepPairing` (under the simulator): each ``accel_cmd`` stamped ``t_k`` is stepped
  with the odometry of the same stamp, in whichever order they arrive, and gives a batch of
  ``substeps`` commands stamped ``t_k + j dt / substeps``; odometry more than
  ``cmd_timeout_s`` newer than the newest command brakes (zeros, xi reset).
* :class:`RealtimeDriver` (a real base): one substep per tick with the latest command and the
  latest odometry yaw; a command older than ``cmd_timeout_s`` brakes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coopsearch_agent.core.control.dfl import DflController

NS_PER_S = 1_000_000_000
#: Most lockstep commands or odometry messages kept while waiting for their partner; a
#: partner that far behind is not coming (the oldest is then dropped and counted).
MAX_BUFFERED = 100
#: The topics the drop reasons name (relative to the robot's namespace).
ACCEL_CMD, ODOM = 'accel_cmd', 'odom'
# The drop reasons besides the conversions' own (wmr_conversions: not finite, wrong frame, ...).
STALE = 'stale'
DUPLICATE = 'duplicate'
UNMATCHED = 'no odom at its stamp'
OVERFLOW = 'buffer full'


def dt_ns(dt_s: float) -> int:
    """A duration in whole nanoseconds."""
    return int(round(float(dt_s) * NS_PER_S))


@dataclass(frozen=True)
class SyncConfig:
    """What the pairing and the driver need of the node's parameters."""

    dt_s: float  # command period [s]
    cmd_timeout_s: float  # brake when the newest command is older than this [s]
    substeps: int  # DFL substeps per command period
    resync_from_odom: bool  # set xi from the measured forward speed before each step


@dataclass(frozen=True)
class AccelCommand:
    """A double-integrator command: ``u = (u_x, u_y)`` [m/s^2] in frame ``map``, for the
    control step that starts at ``stamp_ns`` [ns]."""

    stamp_ns: int
    ux: float
    uy: float


@dataclass(frozen=True)
class OdomSample:
    """What the compensator needs of a robot's state at ``stamp_ns`` [ns]: the yaw [rad]
    from the x axis of ``map`` and the forward speed ``v`` [m/s]."""

    stamp_ns: int
    yaw: float
    v: float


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

    def __init__(self, core: DflController, cfg: SyncConfig):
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

    def __init__(self, core: DflController, cfg: SyncConfig):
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
