"""The simulator node of a chapter 4 mission: the search team's world (as :class:`SimNode`)
and the service team's plants on one clock of ``coverage.dt_s`` control steps.

Lockstep, per control step k (the same order as the in-process runner, spec 1.3):

1. when a search decision is due, the search agents get their step inputs and the node waits
   for every live one's action and share (the chapter 3 protocol), then moves them;
2. every service agent gets its ``odom`` and its ``coverage/tick`` (the snapshot to use and
   the service agents it hears);
3. the node waits for every live service agent's commands of step k (``accel_cmd``, or the
   WMR node's ``cmd_vel`` substeps for a wheeled robot; :class:`CommandBarrier`), integrates
   them and publishes ``/metrics/coverage`` every ``coverage.metrics_period_s``.

All world logic is in :class:`CoverageWorld`; a service agent silent for
``timing.agent_timeout_s`` is declared failed and gets zero commands from then on.

Mission control (:mod:`coopsearch_sim.mission_services`, the services of :class:`SimNode`):
paused, no control step advances (neither a search step nor the service team's integration)
and the watchdogs' clock stands still; an abort ends the mission at its tick (the last metrics
and the search's step again, ``ABORTED``); a recall flies both teams home
(:meth:`CoverageWorld.recall`, :data:`RECALL_STEPS_PER_POLL` ticks per timer period, no agent
asked) and ends ``RECALLED``.
"""

from __future__ import annotations

import time

import numpy as np
from geometry_msgs.msg import AccelStamped, TwistStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock

from coopsearch_agent import conversions as conv
from coopsearch_agent import coverage_conversions as cconv
from coopsearch_agent import node_main, qos, topics
from coopsearch_agent import wmr_conversions as wconv
from coopsearch_agent.core.lockstep import CommandBarrier, Start, StartGate
from coopsearch_agent.readers import Refused
from coopsearch_msgs.msg import AgentState, CoverageMetrics, CoverageTick
from coopsearch_sim.conversions import status_msg
from coopsearch_sim.core.control import Request
from coopsearch_sim.core.coverage_world import UNICYCLE, CoverageWorld
from coopsearch_sim.core.world import MissionState
from coopsearch_sim.gated_sim import CommandInput
from coopsearch_sim.liveliness_watch import AgentLiveliness, start_waits, warn_unheard
from coopsearch_sim.mission_services import RECALL_STEPS_PER_POLL
from coopsearch_sim.sim_node import SimNode


class CoverageSimNode(CommandInput, SimNode):
    COMMAND_PHASE = 'service'

    def __init__(self, *, monotonic=time.monotonic, **kwargs):
        super().__init__(monotonic=monotonic, **kwargs)
        m = self.sim.mission
        if m.coverage.service_count == 0:
            raise ValueError(
                'the mission has no service team (coverage.service_count is 0): run sim_node'
            )
        if not self.lockstep:
            raise ValueError('a coverage mission runs in lockstep (timing.mode: lockstep)')
        self.world = CoverageWorld(m)
        self.sim = self.world.search
        self.gate = StartGate(
            self.sim.ids + self.world.ids, m.timing.start_timeout_s, now_s=monotonic()
        )
        self.commands = CommandBarrier(m.timing.agent_timeout_s)
        self.dt_ns = cconv.dt_ns(m.coverage.dt_s)
        self.substeps = m.coverage.wmr.substeps
        self.service_failed: set[int] = set()
        self.phase = 'starting'  # 'search', 'service', 'returning' (a recall), then 'over'
        self._metrics_tick = -1  # the last tick whose /metrics/coverage went out
        self.pub_odom, self.pub_tick = {}, {}
        for j, kind in zip(self.world.ids, self.world.kinds):
            ns = topics.agent_ns(j)
            self.pub_odom[j] = qos.publisher(self, Odometry, f'{ns}/{topics.ODOM}', qos.STEP)
            self.pub_tick[j] = qos.publisher(
                self, CoverageTick, f'{ns}/{topics.COVERAGE_TICK}', qos.STEP
            )
            qos.subscription(
                self,
                AgentState,
                f'{ns}/{topics.STATE}',
                lambda msg, j=j: self._on_agent_state(j, msg),
                qos.STEP_IN,
            )
            if kind == UNICYCLE:
                qos.subscription(
                    self,
                    TwistStamped,
                    f'{ns}/{topics.CMD_VEL}',
                    lambda msg, j=j: self._on_cmd_vel(j, msg),
                    qos.COMMAND,
                )
            else:
                qos.subscription(
                    self,
                    AccelStamped,
                    f'{ns}/{topics.ACCEL_CMD}',
                    lambda msg, j=j: self._on_accel(j, msg),
                    qos.COMMAND,
                )
        #: the service team's processes (a wheeled robot: its service node and its wmr_node)
        self.service_liveliness = AgentLiveliness(
            self,
            {j: 2 if kind == UNICYCLE else 1 for j, kind in zip(self.world.ids, self.world.kinds)},
            m.timing,
            self._mission_clock,
        )
        self.pub_metrics = qos.publisher(self, CoverageMetrics, topics.METRICS_COVERAGE, qos.STEP)
        self.get_logger().info(
            f'coverage sim up: {len(self.world.ids)} service agents '
            f'({sum(k == UNICYCLE for k in self.world.kinds)} wheeled), '
            f'{m.coverage.duration_s:g} s in steps of {m.coverage.dt_s:g} s'
        )

    # ---- input ----------------------------------------------------------------------------
    def _on_accel(self, j: int, msg: AccelStamped) -> None:
        try:
            cmd = wconv.accel_from_msg(msg)
        except conv.ConversionError as exc:
            return self._drop('accel_cmd', Refused.MALFORMED, f'accel_cmd on /agent_{j}: {exc}')
        self._add_command(j, cmd.stamp_ns, np.array([cmd.ux, cmd.uy]))

    # ---- start gate -----------------------------------------------------------------------
    def _matched(self) -> bool:
        search_ok = all(
            p.get_subscription_count() >= 1 + self.extra
            for pubs in self.pub.values()
            for p in pubs
        )
        service_ok = all(
            self.pub_odom[j].get_subscription_count() >= (2 if k == UNICYCLE else 1) + self.extra
            and self.pub_tick[j].get_subscription_count() >= 1 + self.extra
            for j, k in zip(self.world.ids, self.world.kinds)
        )
        n = len(self.sim.ids) + len(self.world.ids)
        return (
            search_ok
            and service_ok
            and self.pub_status.get_subscription_count() >= n + self.extra + self.status_extra
        )

    def _on_timer(self) -> None:
        m = self.sim.mission
        if self.phase == 'over' or self.gate.state is Start.TIMED_OUT:
            return
        now = self.monotonic()
        if self.control.paused:
            return  # no control step advances, and the watchdogs' clock stands still
        if self.phase == 'returning':
            return self._return_ticks()
        if not self.started:
            ready = (
                self.gate.all_ready
                and self._matched()
                and not start_waits(now, self.liveliness, self.service_liveliness)
            )
            start = self.gate.poll(now, matched=ready)
            if start is Start.OPEN:
                self.get_logger().info('all agents ready: mission starts')
                warn_unheard(self.get_logger(), self.liveliness, self.service_liveliness)
                self.pub_status.publish(status_msg(self.sim.record(), self.dt))
                self._begin_tick()
            elif start is Start.TIMED_OUT:
                self.get_logger().error(
                    f'the team did not come up within {m.timing.start_timeout_s} s '
                    f'(ready: {list(self.gate.ready_ids)})'
                )
                self.done.set_result(False)
            return
        now = self.control.mission_time(now)
        if self.phase == 'search':
            for i, why in self.liveliness.failed(self.barrier.live_ids, self.barrier.silent(now)):
                self.get_logger().error(f'search agent {i} {why}: declared failed')
                self.sim.fail_agent(i)
                self.barrier.retire(i)
            self._try_advance()
        elif self.phase == 'service':
            live = [j for j in self.world.ids if j not in self.service_failed]
            for j, why in self.service_liveliness.failed(live, self.commands.silent(now)):
                self.get_logger().error(
                    f'service agent {j} {why} at step {self.world.tick}: declared failed'
                )
                self.service_failed.add(j)
                self.commands.retire(j)
            if self.commands.complete:
                self._integrate()

    # ---- mission control ------------------------------------------------------------------
    def _mission_progress(self) -> tuple:
        return self.world.state, self.world.status_record().step

    def _apply_request(self, request: Request) -> str:
        """A taken mission control request, applied (:class:`MissionServices`)."""
        w = self.world
        when = f' (t = {w.t_s:g} s)'
        if request is Request.RESUME:  # every answer may have come in while paused
            if self.phase == 'search':
                self._try_advance()
            elif self.phase == 'service' and self.commands.complete:
                self._integrate()
        elif request is Request.ABORT:
            w.abort()
            self._finish()
        elif request is Request.RECALL:
            self.barrier.end()  # the agents' answers no longer count
            self.commands.end()
            last = w.recall()
            if w.over:  # everyone was home already
                self._finish()
                return f'{when[:-1]}; every agent is home already)'
            self.phase = 'returning'
            return f'{when[:-1]}; at most {last - w.tick} control steps, until t = ' + (
                f'{last * w.dt_s:g} s)'
            )
        return when

    def _return_ticks(self) -> None:
        """The flight home: :data:`RECALL_STEPS_PER_POLL` ticks (the clock, a status per step
        of the search team, the metrics when due), and the end."""
        w = self.world
        for _ in range(RECALL_STEPS_PER_POLL):
            self._publish_metrics()
            stepped = w.return_tick()
            clock = Clock()
            clock.clock = cconv.ns_to_time(w.tick * self.dt_ns)
            self.pub_clock.publish(clock)
            if w.over:
                return self._finish()
            if stepped:
                self.pub_status.publish(status_msg(w.status_record(), self.dt))

    def _publish_metrics(self) -> None:
        """This tick's ``/metrics/coverage`` when due and not out yet."""
        w = self.world
        if w.metrics_due and self._metrics_tick != w.tick:
            self._metrics_tick = w.tick
            self.pub_metrics.publish(cconv.metrics_msg(w.tick * self.dt_ns, w.record(), w.ids))

    # ---- one control step -----------------------------------------------------------------
    def _begin_tick(self) -> None:
        clock = Clock()
        clock.clock = cconv.ns_to_time(self.world.tick * self.dt_ns)
        self.pub_clock.publish(clock)
        if self.world.search_due:
            self.phase = 'search'
            now = self.control.mission_time(self.monotonic())
            self.barrier.begin(self.sim.step, self.sim.live_ids(), now)
            self._publish_search_inputs()
            return
        self._service_phase()

    def _advance(self) -> None:
        """Every live search agent answered: move them, then the service team's step."""
        if self.phase != 'search':
            return
        actions, shares = self.barrier.take()
        turns = {i: turn for i, (turn, _, _) in actions.items()}
        found = [f for _, fs, _ in actions.values() for f in fs]
        self.sim.advance(turns, shares, found)
        self.pub_status.publish(status_msg(self.world.status_record(), self.dt))
        self._service_phase()

    def _service_phase(self) -> None:
        w = self.world
        self._publish_metrics()
        if w.over:
            return self._finish()
        stamp = w.tick * self.dt_ns
        source = w.map_source() or 0
        map_step = self.sim.step - 1 if source else -1
        for j in w.ids:
            x, y, yaw, vx, vy = w.odometry(j)
            self.pub_odom[j].publish(cconv.odom_msg(stamp, x, y, yaw, vx, vy))
            ids, pos = w.heard(j)
            self.pub_tick[j].publish(cconv.tick_msg(stamp, w.tick, map_step, source, ids, pos))
        expected = {
            j: (self.substeps if k == UNICYCLE else 1)
            for j, k in zip(w.ids, w.kinds)
            if j not in self.service_failed
        }
        self.phase = 'service'
        now = self.control.mission_time(self.monotonic())
        self.commands.begin(w.tick, stamp, self.dt_ns, expected, now)
        if self.commands.complete:  # every service agent failed
            self._integrate()

    def _integrate(self) -> None:
        got = self.commands.take()
        accels, twists = {}, {}
        for j, k in zip(self.world.ids, self.world.kinds):
            if j in got and k == UNICYCLE:
                twists[j] = got[j]
            elif j in got:
                accels[j] = got[j][0]
        self.world.advance(accels, twists)
        self._begin_tick()

    def _finish(self) -> None:
        """The end: the time is up (a search still running times out), an abort, or the
        recall's end; the tick's metrics if not out yet, and the last status."""
        self.phase = 'over'
        self.commands.end()
        self.barrier.end()
        w = self.world
        if not w.state.final:
            w.finish()
        self._publish_metrics()
        rec = w.status_record()
        self.pub_status.publish(status_msg(rec, self.dt))
        away = w.away() if rec.state is MissionState.RECALLED else ()
        self.get_logger().info(
            f'coverage mission {rec.state.name} at {w.t_s:g} s: {rec.found_true} found, '
            f'{rec.found_false} falsely found; H = {w.cost_exact():.6g}'
            + (f'; agents {list(away)} not home' if away else '')
        )
        if self.get_parameter('exit_on_done').value:
            self.done.set_result(True)  # node_main then waits for the last acks


def main(args=None) -> int:
    return node_main.run(CoverageSimNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
