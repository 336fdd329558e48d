"""The chapter 6 simulator node: the continuous world's truth (poses, the reference density,
walls, spacing) and the team's clock.

Before the start it publishes the mission's prior density on ``/vorsearch/prior`` (latched).
Lockstep, per control step k (spec 3.3, the in-process runner's order):

1. scan the reference density from the true positions of step k (6-5) and publish its truth
   (``/metrics/vorsearch``: E, the smallest pairwise distance, collisions, the wall clamps of
   the move into k, every pose), ``/mission/status`` and ``/clock``; stop when ``E = 0`` or at
   the cap ``vorsearch.cap_s``;
2. publish every agent's ``odom`` (a wheeled robot's with its heading and forward speed) and
   ``vorsearch/tick`` (every teammate's position);
3. wait for every agent's commands of step k (:class:`CommandBarrier`): a double integrator's
   ``accel_cmd``, a wheeled robot's ``vorsearch.wmr.substeps`` ``cmd_vel`` substeps from the
   ``wmr_node`` between it and its agent (chapter 4's protocol); integrate them exactly over
   the step, clamp to the walls (O6-7) and go to k + 1.

All world logic is :class:`~coopsearch_sim.core.vorsearch_world.VorSearchWorld`; this node
converts, checks and publishes.  An agent silent for ``timing.agent_timeout_s`` ends the mission
as failed: a team with a robot that no longer moves is not the mission's team, and its result
would not be the in-process run's.

Mission control (:mod:`coopsearch_sim.mission_services`): paused, no step advances and the
watchdog's clock stands still; an abort ends the mission at its step (its status again,
``ABORTED``); a recall flies the team to its starts under the braking governor
(:mod:`coopsearch_sim.core.vorsearch_recall`; :data:`RECALL_STEPS_PER_POLL` steps per timer
period, no agent asked, nothing sensed, each step's metrics and status) and ends ``RECALLED``.
A team with wheeled robots is not recalled (the reply says why).
"""

from __future__ import annotations

import dataclasses
import time
from collections import Counter

import numpy as np
from geometry_msgs.msg import AccelStamped, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock

from coopsearch_agent import conversions as conv
from coopsearch_agent import coverage_conversions as cconv
from coopsearch_agent import node_main, qos, topics
from coopsearch_agent import vorsearch_conversions as vconv
from coopsearch_agent.core.lockstep import CommandBarrier, Start, StartGate
from coopsearch_agent.mission_io import load_mission
from coopsearch_agent.readers import Refused
from coopsearch_msgs.msg import (
    AgentState,
    CoverageTick,
    MissionStatus,
    VorSearchMetrics,
    VorSearchPrior,
)
from coopsearch_sim import vorsearch_conversions as sconv
from coopsearch_sim.core.control import SERVICES, Request
from coopsearch_sim.core.vorsearch_recall import WHEELED_REFUSAL, VorSearchRecall
from coopsearch_sim.core.world import MissionState
from coopsearch_sim.gated_sim import CommandInput, GatedSim
from coopsearch_sim.liveliness_watch import AgentLiveliness, start_waits, warn_unheard
from coopsearch_sim.mission_services import RECALL_STEPS_PER_POLL, MissionServices
from coopsearch_sim.vorsearch_mission import scan_record, vorsearch_setup

#: Seconds between throttled warnings about dropped input.


class VorSearchSimNode(MissionServices, GatedSim, CommandInput, Node):
    """``monotonic``: the clock of the start and agent timeouts [s] (tests pass a fake one)."""

    def __init__(self, *, monotonic=time.monotonic, **kwargs):
        super().__init__('vorsearch_sim', **kwargs)
        mission_file, self.extra, self.status_extra = node_main.declare_sim_parameters(
            self, 'chapter 6', 'missions/ch6_demo.yaml'
        )
        self.mission = m = load_mission(mission_file)
        if not m.vorsearch.enabled:
            raise ValueError(
                f'mission_file: {mission_file} is not a chapter 6 mission (vorsearch.enabled)'
            )
        if m.timing.mode != 'lockstep':
            raise ValueError('timing.mode: a chapter 6 mission runs in lockstep')
        self.setup = s = vorsearch_setup(m)
        self.world = s.world()
        self.ids = s.ids
        self.dt_ns = cconv.dt_ns(m.vorsearch.dt_s)
        self.done = Future()
        self.monotonic = monotonic
        self.gate = StartGate(self.ids, m.timing.start_timeout_s, now_s=monotonic())
        self.commands = CommandBarrier(m.timing.agent_timeout_s)
        self.wheeled = set(s.unicycles)
        #: commands per agent and step: a wheeled robot's DFL substeps, else one accel_cmd
        self.expected = {i: m.vorsearch.wmr.substeps if i in self.wheeled else 1 for i in self.ids}
        # then 'commands' while a step waits, 'returning' in a recall, 'over' at the end
        self.phase = 'starting'
        #: RUNNING, then the final state (or RETURNING in a recall)
        self.state = MissionState.RUNNING
        self.last_record = None  # the ScanRecord of the current step
        self.recall: VorSearchRecall | None = None
        self.clamps = 0  # coordinates clamped by the last move (O6-7)
        self.clamps_total = 0
        self.drop_count = 0
        self.dropped: Counter = Counter()
        self.last_drop: dict = {}

        self.pub_clock = qos.publisher(self, Clock, topics.CLOCK, qos.CLOCK)
        self.pub_status = qos.publisher(self, MissionStatus, topics.STATUS, qos.STEP)
        self.pub_metrics = qos.publisher(
            self, VorSearchMetrics, topics.METRICS_VORSEARCH, qos.STEP
        )
        self.pub_prior = qos.publisher(self, VorSearchPrior, topics.VORSEARCH_PRIOR, qos.LATCHED)
        self.pub_odom, self.pub_tick = {}, {}
        for i in self.ids:
            ns = topics.agent_ns(i)
            self.pub_odom[i] = qos.publisher(self, Odometry, f'{ns}/{topics.ODOM}', qos.STEP)
            self.pub_tick[i] = qos.publisher(
                self, CoverageTick, f'{ns}/{topics.VORSEARCH_TICK}', qos.STEP
            )
            qos.subscription(
                self,
                AgentState,
                f'{ns}/{topics.STATE}',
                lambda msg, i=i: self._on_agent_state(i, msg),
                qos.STEP_IN,
            )
            if i in self.wheeled:
                qos.subscription(
                    self,
                    TwistStamped,
                    f'{ns}/{topics.CMD_VEL}',
                    lambda msg, i=i: self._on_cmd_vel(i, msg),
                    qos.COMMAND,
                )
            else:
                qos.subscription(
                    self,
                    AccelStamped,
                    f'{ns}/{topics.ACCEL_CMD}',
                    lambda msg, i=i: self._on_accel(i, msg),
                    qos.COMMAND,
                )
        p = s.params
        self.pub_prior.publish(vconv.prior_msg(s.phi0, p.grid, p.phi_star, s.scenario, s.centres))
        #: lockstep: whose process is gone (timing.failure; liveliness_watch.py); a wheeled
        #: robot is two processes, its agent and its wmr_node
        self.liveliness = AgentLiveliness(
            self,
            {i: 2 if i in self.wheeled else 1 for i in self.ids},
            m.timing,
            self._mission_clock,
        )
        self._offer_mission_control(WHEELED_REFUSAL if self.wheeled else None)
        self._publish_mission(m)
        self.timer = self.create_timer(0.05, self._on_timer)
        x = m.vorsearch
        self.get_logger().info(
            f'vorsearch sim up: mission "{m.name}" seed {m.seed}, {len(self.ids)} agents, '
            f'{x.width_m:g} x {x.height_m:g} m ({p.grid.cols} x {p.grid.rows} cells), scenario '
            f'{x.scenario}, E0 = {self.world.e0:.6g}, cap {x.cap_s:g} s in steps of {x.dt_s:g} s'
            f'; wheeled robots: {sorted(self.wheeled) or "none"}; mission control on '
            f'{", ".join(SERVICES.values())}'
        )

    # ---- input ----------------------------------------------------------------------------
    def _on_accel(self, i: int, msg: AccelStamped) -> None:
        try:
            stamp_ns, u = sconv.accel_value(msg)
        except conv.ConversionError as exc:
            return self._drop('accel_cmd', Refused.MALFORMED, f'accel_cmd on /agent_{i}: {exc}')
        self._add_command(i, stamp_ns, u)

    # ---- the steps ------------------------------------------------------------------------
    def _matched(self) -> bool:
        # a wheeled robot's odometry has two readers: its agent and its wmr_node
        per_agent = all(
            self.pub_odom[i].get_subscription_count()
            >= (2 if i in self.wheeled else 1) + self.extra
            and self.pub_tick[i].get_subscription_count() >= 1 + self.extra
            for i in self.ids
        )
        # and its cmd_vel a writer (the wmr_node) and, besides us, the extra readers (the
        # recorder: a volatile command sent before it is there is lost from the bag)
        drivers = all(
            self.count_publishers(name) >= 1 and self.count_subscribers(name) >= 1 + self.extra
            for name in (f'{topics.agent_ns(i)}/{topics.CMD_VEL}' for i in self.wheeled)
        )
        return (
            per_agent
            and drivers
            and self.pub_status.get_subscription_count()
            >= len(self.ids) + self.extra + self.status_extra
        )

    def _on_timer(self) -> None:
        m = self.mission
        if self.phase == 'over' or self.gate.state is Start.TIMED_OUT or self.done.done():
            return
        now = self.monotonic()
        if self.control.paused:
            return  # the lockstep holds, and so does the watchdog: its clock stands still
        if self.phase == 'returning':
            return self._return_steps()
        if not self.started:
            ready = (
                self.gate.all_ready and self._matched() and not start_waits(now, self.liveliness)
            )
            start = self.gate.poll(now, matched=ready)
            if start is Start.OPEN:
                self.get_logger().info('all agents ready: mission starts')
                warn_unheard(self.get_logger(), self.liveliness)
                self._begin_step()
            elif start is Start.TIMED_OUT:
                self.get_logger().error(
                    f'the team did not come up within {m.timing.start_timeout_s} s '
                    f'(ready: {list(self.gate.ready_ids)})'
                )
                self.done.set_result(False)
            return
        t = self.control.mission_time(now)
        failed = self.liveliness.failed(self.ids, self.commands.silent(t))
        if failed:
            self.get_logger().error(
                f'{"; ".join(f"agent {i} {why}" for i, why in failed)} at step '
                f'{self.world.step}: the mission fails'
            )
            self.phase = 'over'
            self.commands.end()
            self.done.set_result(False)

    # ---- mission control ------------------------------------------------------------------
    def _mission_progress(self) -> tuple:
        return self.state, self.world.step

    def _apply_request(self, request: Request) -> str:
        """A taken mission control request, applied (:class:`MissionServices`)."""
        if request is Request.RESUME:  # every command may have come in while paused
            if self.phase == 'commands' and self.commands.complete:
                self._integrate()
        elif request is Request.ABORT:
            self.state = MissionState.ABORTED
            self._publish_status(self.last_record)  # the same step again, ABORTED
            self._finish(self.last_record)
        elif request is Request.RECALL:
            self.commands.end()  # the agents' commands no longer count
            self.state = MissionState.RETURNING
            self.recall = VorSearchRecall(self.world, self.setup.positions)
            if self.recall.over:  # everyone was home already
                self.state = MissionState.RECALLED
                self._publish_status(self.last_record)  # the same step again, RECALLED
                self._finish(self.last_record)
                return ' (every agent is home already)'
            self.phase = 'returning'
            last = self.recall.last_step
            return f' (at most {last - self.world.step} steps, until step {last})'
        return ''

    def _return_steps(self) -> None:
        """The flight home: :data:`RECALL_STEPS_PER_POLL` steps, each published as a step."""
        w, r = self.world, self.recall
        for _ in range(RECALL_STEPS_PER_POLL):
            self.clamps = r.step()
            self.clamps_total += self.clamps
            over = r.over
            if over:
                self.state = MissionState.RECALLED
            rec = scan_record(w, w.survey(), self.clamps, self.clamps_total, self.setup.steps)
            self._publish_scan(dataclasses.replace(rec, done=over))
            if over:
                return self._finish(self.last_record)

    def _publish_scan(self, rec) -> None:
        """A step's clock, metrics and status."""
        self.last_record = rec
        clock = Clock()
        clock.clock = cconv.ns_to_time(rec.step * self.dt_ns)
        self.pub_clock.publish(clock)
        self.pub_metrics.publish(sconv.metrics_msg(rec.step * self.dt_ns, rec))
        self._publish_status(rec)

    def _publish_status(self, rec) -> None:
        """``/mission/status`` of ``rec`` in the mission's state (the operator's, once he has
        stepped in; else RUNNING, FINISHED or TIMED_OUT as the record says)."""
        msg = sconv.status_msg(rec.step * self.dt_ns, rec)
        if self.state is not MissionState.RUNNING:
            msg.state = int(self.state)
        self.pub_status.publish(msg)

    # ---- the steps --------------------------------------------------------------------------
    def _begin_step(self) -> None:
        w = self.world
        scan = w.sense()
        rec = scan_record(w, scan, self.clamps, self.clamps_total, self.setup.steps)
        self._publish_scan(rec)
        stamp = w.step * self.dt_ns
        if rec.done:
            return self._finish(rec)
        p = w.positions
        for k, i in enumerate(self.ids):
            self.pub_odom[i].publish(cconv.odom_msg(stamp, *w.odometry(k)))
            mates = [j for j in range(len(self.ids)) if j != k]
            self.pub_tick[i].publish(
                sconv.tick_msg(stamp, w.step, [self.ids[j] for j in mates], p[mates])
            )
        self.phase = 'commands'
        now = self.control.mission_time(self.monotonic())
        self.commands.begin(w.step, stamp, self.dt_ns, self.expected, now)

    def _integrate(self) -> None:
        got = self.commands.take()
        u = np.zeros((len(self.ids), 2))
        twists = {}
        for k, i in enumerate(self.ids):
            if i in self.wheeled:
                twists[k] = np.array(got[i], dtype=float)
            else:
                u[k] = got[i][0]
        self.clamps = self.world.advance(u, twists)
        self.clamps_total += self.clamps
        self._begin_step()

    def _finish(self, rec) -> None:
        self.phase = 'over'
        self.commands.end()
        if self.state is MissionState.RUNNING:  # the end the record says
            self.state = MissionState.FINISHED if rec.error == 0.0 else MissionState.TIMED_OUT
        away = self.recall.away() if self.state is MissionState.RECALLED else ()
        self.get_logger().info(
            f'mission {self.state.name} at {self.world.step * self.mission.vorsearch.dt_s:g} s '
            f'(step {rec.step}): E = {rec.error:.6g} '
            f'({rec.error / rec.error0 if rec.error0 else 0:.3%} of E0), smallest distance '
            f'{rec.min_distance:.4g} m, {rec.clamps_total} wall clamps'
            + (f'; agents {list(away)} not home' if away else '')
        )
        if self.get_parameter('exit_on_done').value:
            self.done.set_result(True)  # node_main then waits for the last acks


def main(args=None) -> int:
    return node_main.run(VorSearchSimNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
