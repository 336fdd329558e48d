"""The chapter 5 simulator node: the hex world's truth, sensing, radio, actions and fuel.

Lockstep, two phases per step (spec 2.4), each behind a :class:`StepBarrier`:

1. publish every agent's ``hex/observation``; collect every agent's ``hex/share``;
2. route the shares through the channel (:meth:`HexWorld.route`), publish every agent's
   ``hex/inbox``; collect every agent's ``hex/action``; apply them all, publish the step's
   ``/metrics/hex``, ``/mission/status`` and ``/clock``, and begin the next step.

All world logic is :class:`HexWorld`; this node converts, checks and publishes.  An agent silent
for ``timing.agent_timeout_s`` ends the mission as failed: the hex world has no way to go on
without a robot (its cell stays occupied), and a result with a missing agent is not the
mission's.

Mission control (:mod:`coopsearch_sim.mission_services`): paused, no phase advances and the
watchdog's clock stands still; an abort ends the mission at its step (its status again,
``ABORTED``); a recall flies every agent to its base (:meth:`HexWorld.recall`,
:mod:`coopsearch_sim.core.hex_recall`; :data:`RECALL_STEPS_PER_POLL` steps per timer period,
no agent asked, each with its metrics and status) and ends ``RECALLED``.
"""

from __future__ import annotations

import time
from collections import Counter

from geometry_msgs.msg import PoseArray
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import MarkerArray

from coopsearch_agent import conversions as conv
from coopsearch_agent import hex_conversions as hconv
from coopsearch_agent import node_main, qos, topics
from coopsearch_agent.core.lockstep import Start, StartGate, StepBarrier
from coopsearch_agent.mission_io import load_mission
from coopsearch_agent.readers import Refused
from coopsearch_msgs.msg import (
    AgentState,
    HexAction,
    HexInbox,
    HexMetrics,
    HexObservation,
    HexShare,
    MissionStatus,
)
from coopsearch_sim import hex_conversions as sconv
from coopsearch_sim.core.control import SERVICES, Request
from coopsearch_sim.core.hex_world import HexRecord, HexWorld
from coopsearch_sim.core.world import MissionState
from coopsearch_sim.gated_sim import GatedSim
from coopsearch_sim.liveliness_watch import AgentLiveliness, start_waits, warn_unheard
from coopsearch_sim.mission_services import RECALL_STEPS_PER_POLL, MissionServices

#: Seconds between throttled warnings about dropped input.


class HexSimNode(MissionServices, GatedSim, Node):
    """``monotonic``: the clock of the start and agent timeouts [s] (tests pass a fake one)."""

    def __init__(self, *, monotonic=time.monotonic, **kwargs):
        super().__init__('hex_sim', **kwargs)
        mission_file, self.extra, self.status_extra = node_main.declare_sim_parameters(
            self, 'chapter 5', 'missions/ch5_refuel.yaml'
        )
        mission = load_mission(mission_file)
        if not mission.hex.enabled:
            raise ValueError(f'mission_file: {mission_file} is not a chapter 5 mission (hex)')
        self.world = w = HexWorld(mission)
        m = w.mission
        self.mission = m
        self.grid = w.grid
        self.n = w.n_agents
        self.ids = tuple(range(1, self.n + 1))
        self.res, self.dt = m.grid.resolution_m, m.timing.dt_s
        if m.timing.mode != 'lockstep':
            raise ValueError('timing.mode: a chapter 5 mission runs in lockstep')
        self.done = Future()
        self.monotonic = monotonic
        self.gate = StartGate(self.ids, m.timing.start_timeout_s, now_s=monotonic())
        self.shares = StepBarrier(m.timing.agent_timeout_s, kinds=('share',))
        self.actions = StepBarrier(m.timing.agent_timeout_s, kinds=('action',))
        self.phase = None  # 'share' or 'action' once started, 'returning' in a recall
        self.declared = [set() for _ in self.ids]
        self.drop_count = 0
        self.dropped: Counter = Counter()
        self.last_drop: dict = {}

        self.pub_clock = qos.publisher(self, Clock, topics.CLOCK, qos.CLOCK)
        self.pub_status = qos.publisher(self, MissionStatus, topics.STATUS, qos.STEP)
        self.pub_metrics = qos.publisher(self, HexMetrics, topics.METRICS_HEX, qos.STEP)
        self.pub_targets = qos.publisher(self, PoseArray, topics.TARGETS, qos.LATCHED)
        self.pub_obstacles = qos.publisher(self, MarkerArray, topics.HEX_OBSTACLES, qos.LATCHED)
        self.pub = {}
        for i in self.ids:
            ns = topics.agent_ns(i)
            self.pub[i] = (
                qos.publisher(self, HexObservation, f'{ns}/{topics.HEX_OBSERVATION}', qos.STEP),
                qos.publisher(self, HexInbox, f'{ns}/{topics.HEX_INBOX}', qos.STEP),
            )
            qos.subscription(
                self,
                HexShare,
                f'{ns}/{topics.HEX_SHARE}',
                lambda msg, i=i: self._on_share(i, msg),
                qos.STEP_IN,
            )
            qos.subscription(
                self,
                HexAction,
                f'{ns}/{topics.HEX_ACTION}',
                lambda msg, i=i: self._on_action(i, msg),
                qos.STEP_IN,
            )
            qos.subscription(
                self,
                AgentState,
                f'{ns}/{topics.STATE}',
                lambda msg, i=i: self._on_agent_state(i, msg),
                qos.STEP_IN,
            )
        self.pub_targets.publish(sconv.hex_targets_msg(self.grid, list(w.targets), self.res))
        self.pub_obstacles.publish(
            sconv.obstacle_markers(self.grid, w.blocked.nonzero()[0], list(w.bases), self.res)
        )
        #: lockstep: whose process is gone (timing.failure; liveliness_watch.py)
        self.liveliness = AgentLiveliness(
            self, dict.fromkeys(self.ids, 1), m.timing, self._mission_clock
        )
        self._offer_mission_control()
        self._publish_mission(m)
        self.timer = self.create_timer(0.05, self._on_timer)
        self.get_logger().info(
            f'hex sim up: mission "{m.name}" seed {m.seed}, {self.n} agents, '
            f'{self.grid.width}x{self.grid.height} hex cells, {int(w.blocked.sum())} obstacles, '
            f'{len(w.targets)} targets; mission control on {", ".join(SERVICES.values())}'
        )

    # ---- input ---------------------------------------------------------------------------
    def _on_share(self, i: int, msg: HexShare) -> None:
        try:
            share = hconv.share_from_msg(msg, self.grid, self.n)
        except conv.ConversionError as exc:
            return self._drop('share', Refused.MALFORMED, f'share on /agent_{i}: {exc}')
        if share.sender != i - 1:
            return self._drop(
                'share', Refused.WRONG_AGENT, f'share on /agent_{i} claims agent {msg.agent_id}'
            )
        self._add(self.shares, 'share', i, share.step, share)

    def _on_action(self, i: int, msg: HexAction) -> None:
        try:
            action, found = hconv.action_from_msg(msg, self.grid, self.n)
        except conv.ConversionError as exc:
            return self._drop('action', Refused.MALFORMED, f'action on /agent_{i}: {exc}')
        if action.agent != i - 1:
            return self._drop(
                'action', Refused.WRONG_AGENT, f'action on /agent_{i} claims agent {msg.agent_id}'
            )
        self._add(self.actions, 'action', i, action.step, (action, found))

    def _add(self, barrier: StepBarrier, kind: str, i: int, step: int, value) -> None:
        drop = barrier.add(kind, i, step, value)
        if drop is not None:
            return self._drop(kind, drop.why, str(drop))
        self._try_advance()

    # ---- the steps -----------------------------------------------------------------------
    def _matched(self) -> bool:
        per_agent = all(
            p.get_subscription_count() >= 1 + self.extra
            for pubs in self.pub.values()
            for p in pubs
        )
        return (
            per_agent
            and self.pub_status.get_subscription_count() >= self.n + self.extra + self.status_extra
        )

    def _on_timer(self) -> None:
        m = self.mission
        if self.world.done or self.gate.state is Start.TIMED_OUT or self.done.done():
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
        barrier = self.shares if self.phase == 'share' else self.actions
        t = self.control.mission_time(now)
        failed = self.liveliness.failed(barrier.live_ids, barrier.silent(t))
        if failed:
            self.get_logger().error(
                f'{"; ".join(f"agent {i} {why}" for i, why in failed)} at step '
                f'{self.world.step} ({self.phase}): the mission fails'
            )
            self.shares.end()
            self.actions.end()
            self.done.set_result(False)

    # ---- mission control ------------------------------------------------------------------
    def _mission_progress(self) -> tuple:
        return self.world.state, self.world.step

    def _apply_request(self, request: Request) -> str:
        """A taken mission control request, applied (:class:`MissionServices`)."""
        w = self.world
        if request is Request.RESUME:
            self._try_advance()  # every answer may have come in while paused
        elif request is Request.ABORT:
            w.abort()
            self._publish_step(clock=False)  # the same step again, ABORTED
        elif request is Request.RECALL:
            self.shares.end()  # the agents' answers no longer count
            self.actions.end()
            last = w.recall()
            if w.done:  # everyone was home already
                self._publish_step(clock=False)  # the same step again, RECALLED
                return ' (every agent is on its base already)'
            self.phase = 'returning'
            return f' (at most {last - w.step} steps, until step {last})'
        return ''

    def _return_steps(self) -> None:
        """The flight home: :data:`RECALL_STEPS_PER_POLL` steps, each published as a step."""
        for _ in range(RECALL_STEPS_PER_POLL):
            self.world.return_step()
            self._publish_step()
            if self.world.done:
                return

    # ---- the lockstep ---------------------------------------------------------------------
    def _try_advance(self) -> None:
        if self.control.paused:
            return  # the lockstep holds: every answer waits for the resume
        if self.phase == 'share' and self.shares.complete:
            (shares,) = self.shares.take()
            inboxes = self.world.route([shares[i] for i in self.ids])
            self.phase = 'action'
            now = self.control.mission_time(self.monotonic())
            self.actions.begin(self.world.step, self.ids, now)
            for i in self.ids:
                self.pub[i][1].publish(
                    hconv.inbox_msg(i - 1, self.world.step, inboxes[i - 1], self.dt)
                )
        elif self.phase == 'action' and self.actions.complete:
            (actions,) = self.actions.take()
            for i in self.ids:
                self.declared[i - 1].update(actions[i][1])
            self.world.apply([actions[i][0] for i in self.ids])
            self._begin_step()

    def _begin_step(self) -> None:
        w = self.world
        self._publish_step()
        if w.done:
            return
        self.phase = 'share'
        self.shares.begin(w.step, self.ids, self.control.mission_time(self.monotonic()))
        for i, (state, reading) in zip(self.ids, w.observe()):
            self.pub[i][0].publish(hconv.observation_msg(state, reading, self.dt))

    def _publish_step(self, clock: bool = True) -> None:
        """The step's clock (``clock``: False for a status that ends the step already
        published), metrics and status, in the world's state; at the end, the summary."""
        w = self.world
        record = HexRecord(w.metrics(), w.score(self.declared))
        if clock:
            tick = Clock()
            tick.clock = conv.stamp(w.step, self.dt)
            self.pub_clock.publish(tick)
            self.pub_metrics.publish(sconv.metrics_msg(record, self.dt))
        status = sconv.hex_status_msg(record, self.grid, len(w.targets), w.done, self.res, self.dt)
        status.state = int(w.state)  # RUNNING or TIMED_OUT as it says, or the operator's
        self.pub_status.publish(status)
        if not w.done:
            return
        self.phase = None
        self.shares.end()
        self.actions.end()
        s = record.score
        away = w.away() if w.state is MissionState.RECALLED else ()
        self.get_logger().info(
            f'mission {w.state.name} at step {w.step}: {s.true_first} found on agent 1 map '
            f'({s.false_first} falsely), {s.true_union} on any map; '
            f'{record.metrics.fuel_outs} fuel-outs, {record.metrics.collision} collisions'
            + (f'; agents {list(away)} not on their base' if away else '')
        )
        if self.get_parameter('exit_on_done').value:
            self.done.set_result(True)  # node_main then waits for the last acks


def main(args=None) -> int:
    return node_main.run(HexSimNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
