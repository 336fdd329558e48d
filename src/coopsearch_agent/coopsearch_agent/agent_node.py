"""The search agent node: one per robot, in namespace /agent_<id>.

Receives its pose and sensor readings (from the simulator or, on a robot, from
its drivers) and its teammates' shares, fuses them into its maps, plans its next
action and publishes it, all through :class:`AgentCore`.  Start-up is a state
machine driven by a timer: STARTING until every topic it needs is matched, then
READY (heartbeat on ``state``) until the first step arrives, then SEARCHING.
The step inputs are assembled by :class:`StepAssembler` (``core/lockstep.py``);
this node only converts, checks and publishes.
"""

from __future__ import annotations

import threading
import time
from collections import Counter, deque

import numpy as np
from nav_msgs.msg import OccupancyGrid, Path
from rclpy.node import Node
from rclpy.task import Future
from visualization_msgs.msg import MarkerArray

from coopsearch_agent import conversions as conv
from coopsearch_agent import markers, node_main, qos, topics
from coopsearch_agent.core.lockstep import StepAssembler
from coopsearch_agent.core.mission.schema import Mission, parse_mission, to_dict
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.core.realtime import newest
from coopsearch_agent.core.search.agent import AgentCore, Rejected
from coopsearch_agent.core.search.motion import recall_step_limit
from coopsearch_agent.mission_io import load_mission
from coopsearch_agent.readers import Refused, drop_summary, final_status_problem
from coopsearch_msgs.msg import (
    AgentAction,
    AgentState,
    BeliefMap,
    MissionStatus,
    SensorReading,
    TeamInbox,
    TeamShare,
)

#: Seconds between throttled warnings (dropped input, cooperation fallback).
WARN_PERIOD_S = 5.0
#: Where each input comes from, for the drop warnings; its keys name the inputs in
#: :attr:`AgentNode.dropped`.
TOPIC_OF = {
    'state': topics.SIM_STATE,
    'reading': topics.SIM_READING,
    'inbox': topics.INBOX,
    'status': topics.STATUS,
}


def with_planner_overrides(mission: Mission, overrides: dict) -> Mission:
    """The mission with this robot's planner parameters applied ('' or 0 = keep), validated by
    the mission schema, so a bad value is refused with the key and its allowed range."""
    raw = to_dict(mission)
    raw['planner'].update({k: v for k, v in overrides.items() if v not in ('', 0)})
    return parse_mission(raw)


def _ends_mission(msg: MissionStatus) -> bool:
    """Whether a status ends the mission (a malformed one does not: it is dropped)."""
    try:
        return conv.mission_over(msg)
    except conv.ConversionError:
        return False


class AgentNode(Node):
    """The executor's thread serves the subscriptions and the heartbeat and only queues the
    messages; a thread of the node's own handles them and decides (:meth:`_work`), so a long
    decision never holds up the inputs (the planner's numba kernel releases the GIL).  A plain
    thread, not a multi-threaded executor: rclpy's spins hot while a callback group is busy."""

    def __init__(self, **kwargs):
        super().__init__('agent', **kwargs)
        node_main.declare_int(
            self,
            'agent_id',
            1,
            1,
            64,
            '1-based id of this agent; its namespace should be /agent_<id>',
        )
        node_main.declare_value(
            self, 'mission_file', '', 'mission YAML (the same file the simulator reads)'
        )
        node_main.declare_int(
            self,
            'extra_subscribers',
            0,
            0,
            16,
            'subscribers besides the simulator (e.g. a recorder) to wait for before READY',
        )
        node_main.declare_value(
            self, 'exit_on_done', True, 'shut the node down when the mission ends', read_only=False
        )
        node_main.declare_value(
            self,
            'cooperation',
            '',
            "override planner.cooperation of the mission: none, geometric, "
            "probabilistic, full, "
            "intent ('' = the mission's)",
        )
        node_main.declare_int(
            self, 'horizon', 0, 0, 10, "override planner.T of the mission (0 = the mission's)"
        )
        node_main.declare_value(
            self,
            'delay_compensation',
            '',
            "override planner.delay_compensation: none, known, estimated ('' = the mission's)",
        )
        node_main.declare_value(
            self,
            'min_decision_s',
            0.0,
            'make every decision last at least this long [s] (0 = as long as it takes): '
            'stands in for a slower on-board computer',
        )
        node_main.declare_value(
            self,
            'realtime_backlog',
            'newest',
            "realtime: what an agent behind the clock decides, 'newest' (the newest complete "
            "step, with the readings and inboxes of the ones it passes over) or 'every' (each "
            'step in turn, its actions late)',
        )
        agent_id = self.get_parameter('agent_id').value
        self.backlog = self.get_parameter('realtime_backlog').value
        if self.backlog not in ('newest', 'every'):
            raise ValueError(
                f"parameter realtime_backlog must be 'newest' or 'every', got {self.backlog!r}"
            )
        self.min_decision_s = float(self.get_parameter('min_decision_s').value)
        if not 0.0 <= self.min_decision_s <= 3600.0:
            raise ValueError(
                f'parameter min_decision_s must be in [0, 3600] s, got {self.min_decision_s!r}'
            )
        mission_file = self.get_parameter('mission_file').value
        if not mission_file:
            raise ValueError(
                'parameter mission_file is required (-p mission_file:=missions/demo.yaml)'
            )
        self.mission = resolve(
            with_planner_overrides(
                load_mission(mission_file),
                {
                    'cooperation': self.get_parameter('cooperation').value,
                    'T': self.get_parameter('horizon').value,
                    'delay_compensation': self.get_parameter('delay_compensation').value,
                },
            )
        )
        self.extra = self.get_parameter('extra_subscribers').value
        self.core = AgentCore(self.mission, agent_id)
        self.agent_id = agent_id
        self.res = self.mission.grid.resolution_m
        self.dt = self.mission.timing.dt_s
        self.nh = self.mission.agents.n_headings
        self.mode = AgentState.MODE_STARTING
        # a late joiner's first step is its join step (agents.join_steps): the simulator sends
        # it nothing before.  (A status is not trusted to move it: any process can publish one.)
        # Its subscriptions keep no history, so a restarted process first hears the step the
        # simulator re-sends it (the current one): floating, the assembly starts at the first
        # complete step at or after the join step.
        joins = self.mission.agents.join_steps
        self.steps = StepAssembler(
            first_step=int(joins[self.agent_id - 1]) if joins else 0, floating=True
        )
        self.last_state = None
        self.done = Future()
        self.drop_count = 0
        #: (input, reason) -> how many were refused: inputs from TOPIC_OF, reasons from
        #: Refused, lockstep.Why and search.agent.Rejected (the warnings are throttled).
        self.dropped: Counter = Counter()
        #: (input, reason) -> what the last such input was (same keys: bounded too).
        self.last_drop: dict = {}
        self.realtime = self.mission.timing.mode == 'realtime'
        #: realtime: steps passed over because a newer one was complete when a decision began
        self.skipped = 0
        # Inputs are queued by the subscriptions' thread and handled, in arrival order, by the
        # decision thread: the core is only ever touched there.
        self._inputs: deque = deque()
        self._inputs_lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = False
        self._worker = threading.Thread(target=self._decide_loop, name='decide', daemon=True)

        # every endpoint can be overridden from parameters (qos.OVERRIDES); the sensor inputs
        # (sim/state, sim/reading: on a robot its localisation and sensor drivers) are
        # volatile, and best effort in realtime, so that a driver's publisher always matches
        sensor = qos.sensor(self.mission.timing.mode)
        self.pub_state = qos.publisher(self, AgentState, topics.STATE, qos.STEP)
        self.pub_share = qos.publisher(self, TeamShare, topics.OUTBOX, qos.STEP)
        self.pub_action = qos.publisher(self, AgentAction, topics.ACTION, qos.STEP)
        # never published: its liveliness tells the simulator this process lives, however long
        # a decision takes (timing.failure: liveliness)
        self.pub_alive = node_main.offer_liveliness(self, self.mission.timing.liveliness_lease_s)
        self.pub_belief = qos.publisher(self, BeliefMap, topics.BELIEF, qos.LATCHED)
        self.pub_grid = qos.publisher(self, OccupancyGrid, topics.BELIEF_GRID, qos.LATCHED)
        self.pub_plan = qos.publisher(self, Path, topics.PLAN, qos.STEP)
        self.pub_markers = qos.publisher(self, MarkerArray, topics.MARKERS, qos.LATCHED)
        self.sub_state = qos.subscription(
            self,
            AgentState,
            topics.SIM_STATE,
            self._queue(self._on_state),
            sensor,
        )
        self.sub_reading = qos.subscription(
            self,
            SensorReading,
            topics.SIM_READING,
            self._queue(self._on_reading),
            sensor,
        )
        self.sub_inbox = qos.subscription(
            self,
            TeamInbox,
            topics.INBOX,
            self._queue(self._on_inbox),
            qos.STEP_IN,
        )
        self.sub_status = qos.subscription(
            self,
            MissionStatus,
            topics.STATUS,
            self._queue(self._on_status),
            qos.STEP_IN,
        )
        self.heartbeat = self.create_timer(0.1, self._on_heartbeat)
        self.get_logger().info(
            f'agent {agent_id} up: mission "{self.mission.name}", {self.core.maps.n_maps} maps, '
            f'planner {self.mission.planner.kind} T={self.mission.planner.T}'
        )
        self._worker.start()

    # ---- the decision thread ---------------------------------------------------------------
    def _queue(self, handler):
        """A subscription callback that queues its message for ``handler`` on the decision
        thread."""

        def callback(msg) -> None:
            with self._inputs_lock:
                self._inputs.append((handler, msg))
            self._wake.set()

        return callback

    def _decide_loop(self) -> None:
        """The decision thread: :meth:`_work` whenever input came.  An error ends the node
        (its ``done`` future carries it, so the process exits non-zero), as an error in a
        callback would."""
        try:
            while not self._stop:
                self._wake.wait()
                self._wake.clear()
                if not self._stop:
                    self._work()
        except BaseException as exc:  # noqa: BLE001 - handed to the executor's thread
            if not self.done.done():
                self.done.set_exception(exc)

    def destroy_node(self) -> None:
        self._stop = True
        self._wake.set()
        if self._worker.is_alive() and threading.current_thread() is not self._worker:
            self._worker.join(timeout=30.0)
        super().destroy_node()

    def _work(self) -> None:
        """Handle every queued input in arrival order, deciding the steps they complete once
        the queue is empty, so that in realtime the newest complete step is the one decided;
        the steps complete before a status that ends the mission are decided before it is
        handled (it comes after its last step's inputs)."""
        while True:
            with self._inputs_lock:
                if not self._inputs:
                    break
                handler, msg = self._inputs.popleft()
            if handler == self._on_status and _ends_mission(msg):
                self._try_step()
            handler(msg)
        self._try_step()

    # ---- defensive input handling --------------------------------------------------------
    def _drop(self, kind: str, why, detail: str) -> None:
        """Count one refused input by (``kind``, ``why``) and log ``detail`` (throttled)."""
        self.drop_count += 1
        self.dropped[(kind, why)] += 1
        self.last_drop[(kind, why)] = detail
        self.get_logger().warning(
            f'dropped input on {TOPIC_OF[kind]}: {detail} ({self.drop_count} dropped so far)',
            throttle_duration_sec=WARN_PERIOD_S,
        )

    def _add(self, kind: str, step: int, value) -> None:
        drop = self.steps.add(kind, step, value)
        if drop is not None:
            return self._drop(kind, drop.why, str(drop))

    def _on_state(self, msg: AgentState) -> None:
        try:
            agent_id, step, x, y, h = conv.state_from_msg(msg, self.res)
        except conv.ConversionError as exc:
            return self._drop('state', Refused.MALFORMED, str(exc))
        if agent_id != self.agent_id:
            return self._drop('state', Refused.WRONG_AGENT, f'state of agent {agent_id}')
        reason = self.core.check_state(x, y, h)
        if reason is not None:
            return self._drop('state', reason, f'{reason.value}: ({x}, {y}) heading {h} [cells]')
        self._add('state', step, (x, y, h))

    def _on_reading(self, msg: SensorReading) -> None:
        try:
            reading = conv.reading_from_msg(msg, self.res, self.nh)
        except conv.ConversionError as exc:
            return self._drop('reading', Refused.MALFORMED, str(exc))
        if reading.agent_id != self.agent_id:
            return self._drop('reading', Refused.WRONG_AGENT, f'from agent {reading.agent_id}')
        reason = self.core.check_reading(reading)
        if reason is not None:
            detail = self.core.maps.check(reading) if reason is Rejected.BAD_READING else None
            return self._drop(
                'reading',
                reason,
                f'{detail or reason.value} (step {reading.step}, seq {reading.seq})',
            )
        self._add('reading', reading.step, reading)

    def _on_inbox(self, msg: TeamInbox) -> None:
        if msg.agent_id != self.agent_id:
            return self._drop('inbox', Refused.WRONG_AGENT, f'addressed to agent {msg.agent_id}')
        try:
            shares = tuple(conv.share_from_msg(m, self.res, self.nh) for m in msg.messages)
        except conv.ConversionError as exc:
            # the simulator relays only shares it could convert (sim_node._on_share), so an
            # inbox with a malformed one is not the simulator's: refused whole, it cannot take
            # the slot of the genuine inbox of its step
            return self._drop('inbox', Refused.MALFORMED, f'for step {msg.step}: {exc}')
        for share in shares:
            reason = self.core.check_share(share, msg.step)
            if reason is not None:
                return self._drop(
                    'inbox', reason, f'for step {msg.step}: share of agent {share.agent_id}'
                )
        self._add('inbox', msg.step, shares)

    def _status_problem(self, msg: MissionStatus) -> Refused | None:
        """Why a status that says the mission is over cannot be the simulator's (any process
        can publish one): agents, targets or positions the mission has not, a step beyond the
        last one it can reach (its steps and a recall's flight home), or a step before the
        last one this agent decided (the simulator's statuses never go back).  A well-formed
        final status of a plausible step is taken: plain DDS cannot tell who sent it."""
        m = self.mission
        _, x_m, y_m, heading = conv.status_arrays(msg)
        width_m, height_m = m.grid.width * self.res, m.grid.height * self.res
        if (
            not all(0 <= x < width_m for x in x_m)
            or not all(0 <= y < height_m for y in y_m)
            or not all(0 <= h < self.nh for h in heading)
            or msg.step > m.steps + recall_step_limit(self.core.motion)
        ):
            return Refused.NOT_THIS_MISSION
        joins = m.agents.join_steps
        first = int(joins[self.agent_id - 1]) if joins else 0
        return final_status_problem(
            msg, m.agents.count, m.targets.count, self.steps.next_step, first
        )

    def _on_status(self, msg: MissionStatus) -> None:
        try:
            over = conv.mission_over(msg)
            reason = self._status_problem(msg) if over else None
        except conv.ConversionError as exc:
            return self._drop('status', Refused.MALFORMED, str(exc))
        if reason is not None:
            return self._drop('status', reason, f'{reason.value} (step {msg.step})')
        if over and self.mode != AgentState.MODE_DONE:
            self.mode = AgentState.MODE_DONE
            self._publish_belief(msg.step)
            if self.last_state is not None:
                x, y, h = self.last_state
                self.pub_state.publish(
                    conv.state_msg(
                        self.agent_id,
                        msg.step,
                        x,
                        y,
                        h,
                        self.nh,
                        self.mission.agents.speed,
                        self.mode,
                        self.res,
                        self.dt,
                    )
                )
            self.get_logger().info(
                f'mission over at step {msg.step}: {msg.found_true} found, '
                f'{msg.found_false} falsely found; {self.drop_count} inputs dropped'
                f'{f"; {self.skipped} steps skipped (realtime)" if self.realtime else ""}'
                f'{drop_summary(self.dropped, self.last_drop)}'
            )
            if self.get_parameter('exit_on_done').value:
                self.done.set_result(True)  # node_main then waits for the last acks

    # ---- start-up state machine ----------------------------------------------------------
    def _matched(self) -> bool:
        subs_ok = all(
            s.get_publisher_count() >= 1
            for s in (self.sub_state, self.sub_reading, self.sub_inbox)
        )
        pubs_ok = all(
            p.get_subscription_count() >= 1 + self.extra for p in (self.pub_action, self.pub_share)
        )
        return subs_ok and pubs_ok and self.pub_state.get_subscription_count() >= 1 + self.extra

    def _on_heartbeat(self) -> None:
        if self.mode == AgentState.MODE_STARTING and self._matched():
            self.mode = AgentState.MODE_READY
            self.get_logger().info('matched with the simulator: READY')
        if self.mode == AgentState.MODE_READY:
            x, y, h = self.mission.agents.start[self.agent_id - 1]
            self.pub_state.publish(
                conv.state_msg(
                    self.agent_id,
                    0,
                    x,
                    y,
                    h,
                    self.nh,
                    self.mission.agents.speed,
                    self.mode,
                    self.res,
                    self.dt,
                )
            )
        elif self.mode != AgentState.MODE_STARTING:
            self.heartbeat.cancel()

    # ---- one step ------------------------------------------------------------------------
    def _try_step(self) -> None:
        if self.mode == AgentState.MODE_DONE:
            return
        ready = self.steps.pop_complete()
        if self.realtime and self.backlog == 'newest' and len(ready) > 1:
            # decide the newest step only, with everything the older ones brought
            backlog = newest(ready)
            if self.skipped == 0 or backlog.skipped > 1:
                self.get_logger().warning(
                    f'step {backlog.step}: {backlog.skipped} older step(s) complete too: '
                    f'deciding the newest ({self.skipped + backlog.skipped} skipped so far)',
                    throttle_duration_sec=WARN_PERIOD_S,
                )
            self.skipped += backlog.skipped
            self._step(backlog.step, backlog.state, list(backlog.readings), list(backlog.inbox))
            return
        for inputs in ready:
            self._step(inputs.step, inputs.state, [inputs.reading], list(inputs.inbox))

    def _step(self, step: int, state: tuple, readings: list, inbox: list) -> None:
        t0 = time.monotonic()
        self.mode = AgentState.MODE_SEARCHING
        x, y, h = state
        decision = self.core.decide(step, x, y, h, readings, inbox)
        rest = self.min_decision_s - (time.monotonic() - t0)
        if rest > 0:
            time.sleep(rest)  # on the decision thread: the inputs keep coming in
        if self.core.silent_teammates and step > self.mission.comms.delay:
            # before step 1 + delay no share can have arrived: planning alone is expected then
            self.get_logger().warning(
                f'step {step}: no state from teammate(s) {list(self.core.silent_teammates)}, '
                f"cooperation {self.core.coop.mode!r} fell back to 'none' "
                f'({self.core.fallbacks} times so far)',
                throttle_duration_sec=WARN_PERIOD_S,
            )
        self.last_state = (x, y, h)
        speed = self.mission.agents.speed
        self.pub_share.publish(
            conv.share_msg(decision.share, self.res, self.dt, self.nh, speed, self.mode)
        )
        self.pub_state.publish(
            conv.state_msg(
                self.agent_id, step, x, y, h, self.nh, speed, self.mode, self.res, self.dt
            )
        )
        self.pub_action.publish(conv.action_msg(self.agent_id, decision, self.res, self.dt))
        self.pub_plan.publish(conv.plan_path(decision, x, y, self.res, self.dt))
        self.pub_markers.publish(self._markers(step, x, y, h, decision))
        every = self.mission.record.belief_every
        if every and step % every == 0:
            self._publish_belief(step)

    def _markers(self, step: int, x: float, y: float, h: int, decision) -> MarkerArray:
        """The viewer's picture of this agent after deciding ``step`` (read-only on the core:
        drawing it changes no decision)."""
        return markers.agent_markers(
            self.agent_id,
            step,
            (x, y, h),
            self.nh,
            decision.plan_positions,
            self.core.motion.footprint_cells(x, y),
            [self.core.found[k].cell for k in sorted(self.core.found)],
            self.mission.targets.regions,
            self.mission.grid.width,
            self.res,
            self.dt,
        )

    def _publish_belief(self, step: int) -> None:
        names = list(self.core.maps.names)
        layers = self.core.maps.probabilities()
        if self.core.uncertainty is not None:
            names.append('uncertainty')
            layers = np.concatenate(
                [layers, self.core.uncertainty.reshape((1,) + self.core.maps.shape)]
            )
        self.pub_belief.publish(
            conv.belief_msg(
                self.agent_id,
                step,
                self.core.maps.version,
                layers,
                names,
                self.res,
                self.dt,
                double=self.mission.record.belief_precision == 'double',
            )
        )
        self.pub_grid.publish(
            conv.occupancy_grid(step, self.core.value_layers().sum(axis=0), self.res, self.dt)
        )


def main(args=None) -> int:
    return node_main.run(AgentNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
