"""The simulator node: ground truth, agent kinematics, sensors and the channel.

Lockstep mode (default): step k+1 starts when every live agent has sent its
action and its share for step k, so a run is deterministic for a given seed.
Realtime mode: a timer advances the world at a fixed rate with whatever
arrived.  All world logic lives in :class:`MissionSim`; the start gate, the
step barrier and the silent-agent watchdog in ``core/lockstep.py``, which this
node feeds with its monotonic clock (injectable, so tests need not wait).

Mission control: ``std_srvs/Trigger`` services ``/mission/pause``, ``/mission/resume``,
``/mission/abort`` and ``/mission/recall`` (``mission_services.py`` offers them,
``core/control.py`` decides, ``core/recall.py`` flies the team home).  While paused no step
advances and the watchdog's clock stands still, and the simulator says so on
``/mission/paused`` (``topics.PAUSED``; ``MissionStatus`` has no paused state), so that the
launcher leaves the paused time out of its own deadline.
"""

from __future__ import annotations

import math
import time
from collections import Counter

from geometry_msgs.msg import PoseArray
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock

from coopsearch_agent import conversions as conv
from coopsearch_agent import node_main, qos, topics
from coopsearch_agent.core.belief.scenario import Belief
from coopsearch_agent.core.lockstep import Start, StartGate, StepBarrier, Why
from coopsearch_agent.core.realtime import HeldActions
from coopsearch_agent.core.search.agent import action_problem, share_problem
from coopsearch_agent.mission_io import load_mission
from coopsearch_agent.readers import Refused, drop_summary
from coopsearch_msgs.msg import (
    AgentAction,
    AgentState,
    MissionStatus,
    SensorReading,
    TeamInbox,
    TeamShare,
)
from coopsearch_sim.conversions import status_msg, targets_msg
from coopsearch_sim.core.control import SERVICES, Request
from coopsearch_sim.core.world import MissionSim, MissionState
from coopsearch_sim.liveliness_watch import AgentLiveliness, start_waits, warn_unheard
from coopsearch_sim.mission_services import MissionServices

#: Seconds between throttled warnings about dropped input.
WARN_PERIOD_S = 5.0
#: The modes an agent's state may have (``AgentState.MODE_*``).
AGENT_MODES = tuple(range(AgentState.MODE_STARTING, AgentState.MODE_FAILED + 1))
#: Whether the operator holds the mission (``/mission/pause`` until ``/mission/resume``, an abort
#: or a recall): ``std_msgs/Bool``, latched, False from the start.  (Its name belongs beside the
#: others in ``coopsearch_agent.topics``.)


class SimNode(MissionServices, Node):
    """``monotonic``: the clock of the start and agent timeouts, in seconds (tests pass a fake
    one); the ROS clock would not do, since this node is the source of /clock."""

    def __init__(self, *, monotonic=time.monotonic, **kwargs):
        super().__init__('sim', **kwargs)
        node_main.declare_value(self, 'mission_file', '', 'mission YAML')
        node_main.declare_int(
            self,
            'extra_subscribers',
            0,
            0,
            16,
            'subscribers besides the agents (e.g. a recorder) to wait for before the start',
        )
        node_main.declare_int(
            self,
            'status_subscribers',
            0,
            0,
            16,
            "subscribers of /mission/status only (e.g. the launcher's progress display) to wait "
            'for before the start; too few and they miss the first steps',
        )
        node_main.declare_value(
            self, 'exit_on_done', True, 'shut the node down when the mission ends', read_only=False
        )
        mission_file = self.get_parameter('mission_file').value
        if not mission_file:
            raise ValueError(
                'parameter mission_file is required (-p mission_file:=missions/demo.yaml)'
            )
        self.extra = self.get_parameter('extra_subscribers').value
        self.status_extra = self.get_parameter('status_subscribers').value
        # a node may run for as long as the robots fly: no trajectory kept (flat memory)
        self.sim = MissionSim(load_mission(mission_file), trajectory_window=1)
        m = self.sim.mission
        self.res, self.dt, self.nh = m.grid.resolution_m, m.timing.dt_s, m.agents.n_headings
        self.lockstep = m.timing.mode == 'lockstep'
        self.done = Future()
        self.monotonic = monotonic
        self.gate = StartGate(self.sim.ids, m.timing.start_timeout_s, now_s=monotonic())
        self.barrier = StepBarrier(m.timing.agent_timeout_s)
        #: realtime: each agent's newest action that came after its step (flown on its plan)
        self.held = HeldActions()
        self.drop_count = 0
        #: (input, reason) -> how many were refused: inputs 'state', 'action' and 'share'
        #: (of any agent), reasons from Refused, lockstep.Why and search.agent.Rejected, a
        #: fixed set (the warnings, throttled, say which agent and what was wrong).
        self.dropped: Counter = Counter()
        #: (input, reason) -> what the last such input was (same keys: bounded too).
        self.last_drop: dict = {}
        #: planner.decision_order: sequential: this step's decisions relayed to each receiver,
        #: the agents whose share of this step is in, and those whose inbox is out
        self._told: dict[int, list] = {}
        self._shared: set = set()
        self._inbox_out: set = set()
        #: agent -> [step, state, reading, inbox (None until out)] it was last sent, which
        #: :meth:`_resend_on_ready` sends again to a restarted process
        self._sent: dict[int, list] = {}
        #: the agents that have decided a step (said SEARCHING): a READY from one is a restart
        self._searching: set = set()

        self.pub_clock = qos.publisher(self, Clock, topics.CLOCK, qos.CLOCK)
        self.pub_status = qos.publisher(self, MissionStatus, topics.STATUS, qos.STEP)
        self.pub_targets = qos.publisher(self, PoseArray, topics.TARGETS, qos.LATCHED)
        self.pub = {}
        for i in self.sim.ids:
            ns = topics.agent_ns(i)
            self.pub[i] = (
                qos.publisher(self, AgentState, f'{ns}/{topics.SIM_STATE}', qos.STEP),
                qos.publisher(self, SensorReading, f'{ns}/{topics.SIM_READING}', qos.STEP),
                qos.publisher(self, TeamInbox, f'{ns}/{topics.INBOX}', qos.STEP),
            )
            qos.subscription(
                self,
                AgentAction,
                f'{ns}/{topics.ACTION}',
                lambda msg, i=i: self._on_action(i, msg),
                qos.STEP_IN,
            )
            qos.subscription(
                self,
                TeamShare,
                f'{ns}/{topics.OUTBOX}',
                lambda msg, i=i: self._on_share(i, msg),
                qos.STEP_IN,
            )
            qos.subscription(
                self,
                AgentState,
                f'{ns}/{topics.STATE}',
                lambda msg, i=i: self._on_agent_state(i, msg),
                qos.STEP_IN,
            )
        #: lockstep: which agents to declare failed (timing.failure; liveliness_watch.py)
        self.liveliness = AgentLiveliness(
            self, dict.fromkeys(self.sim.ids, 1), m.timing, self._mission_clock
        )
        self.pub_targets.publish(targets_msg(self.sim.truth, m.grid.width, self.res))
        self._offer_mission_control()
        self._publish_mission(m)
        # lockstep: the period of the start gate's and the watchdog's polls, and of the steps
        # of a recall's flight home (which waits for no agent)
        self.timer = self.create_timer(
            0.05 if self.lockstep else 1.0 / m.timing.rate_hz, self._on_timer
        )
        self.get_logger().info(
            f'sim up: mission "{m.name}" seed {m.seed}, {len(self.sim.ids)} agents, '
            f'{m.targets.count} targets, {m.timing.mode}, delay {m.comms.delay}; '
            f'mission control on {", ".join(SERVICES.values())}'
        )

    @property
    def started(self) -> bool:
        return self.gate.state is Start.OPEN

    def _drop(self, kind: str, why, detail: str) -> None:
        self.drop_count += 1
        self.dropped[(kind, why)] += 1
        self.last_drop[(kind, why)] = detail
        self.get_logger().warning(
            f'dropped input: {detail} ({self.drop_count} dropped so far)',
            throttle_duration_sec=WARN_PERIOD_S,
        )

    # ---- input ---------------------------------------------------------------------------
    #: An agent's maps of the mission, built at the first share, only to check the readings
    #: of the shares the channel relays (never updated).
    _belief = None

    def _on_agent_state(self, i: int, msg: AgentState) -> None:
        if msg.agent_id != i:
            return self._drop(
                'state', Refused.WRONG_AGENT, f'state on /agent_{i} claims agent {msg.agent_id}'
            )
        # a READY counts the agent in at the start gate (or back after a failure): only from a
        # state its agent could have sent
        try:
            conv.state_from_msg(msg, self.res)
            if msg.mode not in AGENT_MODES:
                raise conv.ConversionError(f'mode must be one of {AGENT_MODES}, got {msg.mode}')
        except conv.ConversionError as exc:
            return self._drop('state', Refused.MALFORMED, f'state on /agent_{i}: {exc}')
        if msg.mode == AgentState.MODE_READY and self.gate.ready(i):
            n_ready, n = len(self.gate.ready_ids), len(self.gate.ids)
            self.get_logger().info(f'agent {i} ready ({n_ready}/{n})')
        sim = self.sim
        if (
            msg.mode in (AgentState.MODE_READY, AgentState.MODE_SEARCHING)
            and self.started
            and not sim.done
            and sim.state is MissionState.RUNNING
            and i in sim.live  # a chapter 4 service agent is not the search world's
            and not sim.live[i]
            and sim.join_step[i] <= sim.step
        ):
            # a failed agent's process is back (restarted: READY, or already deciding the
            # steps its topics' history gave it): it rejoins at the next step
            k = sim.rejoin_agent(i)
            self.get_logger().warning(
                f'agent {i} is back (READY after failing): rejoins at step {k}'
            )
        self._resend_on_ready(i, msg.mode)

    def _resend_on_ready(self, i: int, mode: int) -> None:
        """A live agent that said SEARCHING before and READY now was restarted: its
        subscriptions keep no history (volatile), so it is sent the current step's inputs
        again, on each READY until it decides (a copy that crosses its decision is dropped
        by its assembler as stale).  Its first complete step starts its assembly."""
        if mode == AgentState.MODE_SEARCHING:
            self._searching.add(i)
            return
        sim, sent = self.sim, self._sent.get(i)
        if (
            mode != AgentState.MODE_READY
            or i not in self._searching
            or sent is None
            or sent[0] != sim.step
            or sim.state is not MissionState.RUNNING
            or not sim.live.get(i)
        ):
            return
        for pub, msg in zip(self.pub[i], sent[1:]):
            if msg is not None:
                pub.publish(msg)

    def _on_action(self, i: int, msg: AgentAction) -> None:
        try:
            agent_id, step, turn, found = conv.action_from_msg(msg)
        except conv.ConversionError as exc:
            return self._drop('action', Refused.MALFORMED, f'action on /agent_{i}: {exc}')
        if agent_id != i:
            return self._drop(
                'action', Refused.WRONG_AGENT, f'action on /agent_{i} claims agent {agent_id}'
            )
        reason = action_problem(self.sim.mission, i, step, found)
        if reason is not None:
            return self._drop('action', reason, f'action on /agent_{i}: {reason.value}')
        # action_from_msg checked the plan: turns -1, 0, +1 from this one (realtime flies it)
        plan = tuple(int(t) for t in msg.plan) or (turn,)
        self._add('action', i, step, (turn, found, plan))

    def _on_share(self, i: int, msg: TeamShare) -> None:
        if msg.agent_id != i:
            return self._drop(
                'share', Refused.WRONG_AGENT, f'share on /agent_{i} claims agent {msg.agent_id}'
            )
        # the channel relays the message itself (the receiving agents convert it), but only a
        # share its receivers will take: else a malformed one, first for its step, would take
        # the genuine share's place in the barrier and its receivers would refuse the inbox
        try:
            share = conv.share_from_msg(msg, self.res, self.nh)
        except conv.ConversionError as exc:
            return self._drop('share', Refused.MALFORMED, f'share on /agent_{i}: {exc}')
        if self._belief is None:  # the receivers' maps, to check the share's readings
            self._belief = Belief(self.sim.mission)
        reason = share_problem(self.sim.mission, share, share.step + 1, self._belief)
        if reason is not None:
            return self._drop('share', reason, f'share on /agent_{i}: {reason.value}')
        self._add('share', i, msg.step, msg)

    def _add(self, kind: str, i: int, step: int, value) -> None:
        drop = self.barrier.add(kind, i, step, value)
        if drop is not None and drop.why is Why.STALE and not self.lockstep:
            return self._hold_late(kind, i, step, value)
        if drop is not None:
            return self._drop(kind, drop.why, str(drop))
        if kind == 'action' and not self.lockstep:
            self.held.on_time(i, step)
        if kind == 'share' and self.sim.sequential and step == self.sim.step:
            self._relay_decision(i, value)
        self._try_advance()

    def _hold_late(self, kind: str, i: int, step: int, value) -> None:
        """Realtime: an action of agent ``i`` for a step already past is kept, to be flown on
        its plan (core/realtime.py); a late share is dropped as in lockstep (its readings
        come back by ``comms.resync``)."""
        if kind == 'action':
            turn, found, plan = value
            if self.held.hold(i, step, plan, found):
                return
        self._drop(kind, Why.STALE, f'{kind} from agent {i} for step {step} is stale')

    # ---- decision order: sequential --------------------------------------------------------
    def _relay_decision(self, i: int, msg: TeamShare) -> None:
        """Agent ``i``'s decision of this step (its share without readings and found targets,
        :func:`~coopsearch_agent.core.search.agent.decision_share`) to the agents after it
        that the channel lets it reach now, then the inboxes that were waiting for it."""
        told = TeamShare(
            header=msg.header,
            agent_id=msg.agent_id,
            step=msg.step,
            state=msg.state,
            intent=msg.intent,
            plan=msg.plan,
        )
        for j in self.sim.relay_decision(i, told):
            self._told.setdefault(j, []).append(told)
        self._shared.add(i)
        self._release_inboxes()

    def _release_inboxes(self) -> None:
        """Publish, in id order, the inbox of every live agent whose predecessors have all
        decided (or failed) this step: its regular inbox and the decisions relayed to it."""
        sim = self.sim
        for i in sim.live_ids():
            if i in self._inbox_out:
                continue
            if any(j < i and j not in self._shared for j in sim.live_ids()):
                return
            self._inbox_out.add(i)
            # its wait starts now: a slow predecessor does not make it look silent
            self.barrier.start_clock(i, self.control.mission_time(self.monotonic()))
            shares = sim.inbox.get(i, []) + self._told.pop(i, [])
            inbox = conv.inbox_msg(i, sim.step, shares, self.dt)
            self.pub[i][2].publish(inbox)
            if i in self._sent:
                self._sent[i][3] = inbox

    # ---- start gate and clock ------------------------------------------------------------
    def _matched(self) -> bool:
        """Every publisher has its subscribers (the agents, plus the extra ones)."""
        per_agent = all(
            p.get_subscription_count() >= 1 + self.extra
            for pubs in self.pub.values()
            for p in pubs
        )
        return (
            per_agent
            and self.pub_status.get_subscription_count()
            >= len(self.sim.ids) + self.extra + self.status_extra
        )

    def _mission_progress(self) -> tuple:
        return self.sim.state, self.sim.step

    def _apply_request(self, request: Request) -> str:
        """A taken mission control request, applied (:class:`MissionServices`)."""
        sim = self.sim
        if request is Request.RESUME:
            self._try_advance()  # every answer may have come in while paused
        elif request is Request.ABORT:
            sim.abort()
            self._publish_step(clock=False)  # the same step again, ABORTED
        elif request is Request.RECALL:
            self.barrier.end()  # the agents' answers no longer count
            last = sim.recall()
            if sim.done:  # everyone was home already
                self._publish_step(clock=False)  # the same step again, RECALLED
                return ' (every agent is within one step of it already)'
            return f' (at most {last - sim.step} steps, until step {last})'
        return ''

    def _on_timer(self) -> None:
        m = self.sim.mission
        if self.sim.done or self.gate.state is Start.TIMED_OUT:
            return
        now = self.monotonic()
        if self.control.paused:
            return  # the lockstep holds, and so does the watchdog: its clock stands still
        if self.sim.state is MissionState.RETURNING:
            self.sim.return_step()
            self._publish_step()
            return
        if not self.started:
            # matching is only asked once everyone is ready: the counts are DDS queries
            ready = (
                self.gate.all_ready and self._matched() and not start_waits(now, self.liveliness)
            )
            start = self.gate.poll(now, matched=ready)
            if start is Start.OPEN:
                self.get_logger().info('all agents ready: mission starts')
                warn_unheard(self.get_logger(), self.liveliness)
                self._publish_step()
            elif start is Start.TIMED_OUT:
                self.get_logger().error(
                    f'the team did not come up within {m.timing.start_timeout_s} s '
                    f'(ready: {list(self.gate.ready_ids)})'
                )
                self.done.set_result(False)
            return
        if not self.lockstep:
            self._advance()
            return
        t = self.control.mission_time(now)
        for i, why in self.liveliness.failed(self.barrier.live_ids, self.barrier.silent(t)):
            self.get_logger().error(f'agent {i} {why} at step {self.sim.step}: declared failed')
            self.sim.fail_agent(i)
            self.barrier.retire(i)
            if self.sim.sequential:
                self._release_inboxes()  # its successors wait no longer
        self._try_advance()

    def _try_advance(self) -> None:
        if self.lockstep and not self.control.paused and self.barrier.complete:
            self._advance()

    def _advance(self) -> None:
        actions, shares = self.barrier.take()
        if not self.lockstep:
            actions = self._with_late(actions)
        turns = {i: turn for i, (turn, _, _) in actions.items()}
        found = [f for _, fs, _ in actions.values() for f in fs]  # ascending agent id
        self.sim.advance(turns, shares, found)
        self._publish_step()

    def _with_late(self, actions: dict) -> dict:
        """Realtime: the actions of this step, where a live agent without one flies its newest
        late action's plan; ascending by id, as :meth:`MissionSim.advance` takes them."""
        sim = self.sim
        actions = dict(actions)
        for i in sim.live_ids():
            if i not in actions:
                turn, found = self.held.take(i, sim.step)
                if turn is not None or found:
                    actions[i] = (0 if turn is None else turn, found, ())
        return dict(sorted(actions.items()))

    def _publish_step(self, clock: bool = True) -> None:
        """The step's clock (``clock``: False for a status that ends the step already
        published) and status, and while searching the agents' inputs."""
        sim = self.sim
        searching = sim.state is MissionState.RUNNING
        if sim.done:
            self.barrier.end()
        elif searching:
            now = self.control.mission_time(self.monotonic())
            self.barrier.begin(sim.step, sim.live_ids(), now)
        if clock:
            tick = Clock()
            tick.clock = conv.stamp(sim.step, self.dt)
            self.pub_clock.publish(tick)
        rec = sim.record()
        self.pub_status.publish(status_msg(rec, self.dt))
        if sim.done:
            away = sim.away() if rec.state is MissionState.RECALLED else ()
            away_text = f'; agents {list(away)} not back within one step of their start'
            self.get_logger().info(
                f'mission {rec.state.name} at step {rec.step}: {rec.found_true} found, '
                f'{rec.found_false} falsely found; channel sent {sim.channel.sent}, '
                f'dropped {sim.channel.dropped}{drop_summary(self.dropped, self.last_drop)}'
                f'{away_text if away else ""}{self._late_text()}'
            )
            if self.get_parameter('exit_on_done').value:
                self.done.set_result(True)  # node_main then waits for the last acks
            return
        if searching:
            self._publish_search_inputs()

    def _late_text(self) -> str:
        """Realtime: how many steps each agent flew on a plan it sent late."""
        late = self.held.applied
        if not late:
            return ''
        return '; steps flown on a late plan: ' + ', '.join(
            f'agent {i} {late[i]}' for i in sorted(late)
        )

    def _publish_search_inputs(self) -> None:
        """Every live agent's state, reading and inbox of the current step."""
        sim, m = self.sim, self.sim.mission
        for i in sim.live_ids():
            pub_state, pub_reading, pub_inbox = self.pub[i]
            state = conv.state_msg(
                i,
                sim.step,
                sim.x[i],
                sim.y[i],
                sim.h[i],
                self.nh,
                m.agents.speed,
                AgentState.MODE_SEARCHING,
                self.res,
                self.dt,
            )
            reading = conv.reading_msg(sim.readings[i], self.res, self.dt, self.nh)
            pub_state.publish(state)
            pub_reading.publish(reading)
            self._sent[i] = [sim.step, state, reading, None]
            if not sim.sequential:
                inbox = conv.inbox_msg(i, sim.step, sim.inbox.get(i, []), self.dt)
                pub_inbox.publish(inbox)
                self._sent[i][3] = inbox
        if sim.sequential:  # in id order, each after its predecessors' decisions
            self._told, self._shared, self._inbox_out = {}, set(), set()
            for i in sim.live_ids():
                self.barrier.start_clock(i, math.inf)  # held until its inbox goes out
            self._release_inboxes()


def main(args=None) -> int:
    return node_main.run(SimNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
