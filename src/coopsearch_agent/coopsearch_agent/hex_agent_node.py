"""The chapter 5 agent node: one per robot on the hex grid, in namespace /agent_<id>.

Each step has two phases (spec 2.4), sequenced by :class:`PhaseSequencer`:

1. ``hex/observation`` (the simulator's authoritative cell, heading, fuel and refuelling
   countdown, the target reading of the cell and the obstacle flag of the cell in front):
   the core senses and the node publishes its ``hex/share``;
2. ``hex/inbox`` (the teammates' shares the channel delivered for this step): the core fuses,
   ages, partitions and decides; the node publishes ``hex/action``, ``hex/status`` and its
   region as a ``visualization_msgs/MarkerArray`` on ``hex/regions``.

All of it is :class:`HexAgentCore`; this node converts, checks and publishes.  Start-up is the
search agent's: STARTING until matched, then READY heartbeats on ``state`` (the simulator's
start gate counts them) until the first observation.
"""

from __future__ import annotations

from collections import Counter

from rclpy.node import Node
from rclpy.task import Future
from visualization_msgs.msg import MarkerArray

from coopsearch_agent import conversions as conv
from coopsearch_agent import hex_conversions as hconv
from coopsearch_agent import node_main, qos, topics
from coopsearch_agent.core.hex.agent import HexAgentCore, hex_params
from coopsearch_agent.core.lockstep import PhaseSequencer
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.mission_io import load_mission
from coopsearch_agent.readers import Refused, count_drop, drop_summary, final_status_problem
from coopsearch_msgs.msg import (
    AgentState,
    HexAction,
    HexInbox,
    HexObservation,
    HexShare,
    HexStatus,
    MissionStatus,
)

#: Seconds between throttled warnings about dropped input.
WARN_PERIOD_S = 5.0
#: The two inputs of a step, in order.
PHASES = ('observation', 'inbox')


class HexAgentNode(Node):
    def __init__(self, **kwargs):
        super().__init__('hex_agent', **kwargs)
        agent_id = node_main.declare_int(
            self, 'agent_id', 1, 1, 64, '1-based id of this agent; its namespace /agent_<id>'
        )
        mission_file = node_main.declare_value(
            self, 'mission_file', '', 'chapter 5 mission YAML (the one the simulator reads)'
        )
        self.extra = node_main.declare_int(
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
        if not mission_file:
            raise ValueError(
                'parameter mission_file is required (-p mission_file:=missions/ch5_refuel.yaml)'
            )
        self.mission = resolve(load_mission(mission_file))
        if not self.mission.hex.enabled:
            raise ValueError(f'mission_file: {mission_file} is not a chapter 5 mission (hex)')
        if agent_id > self.mission.agents.count:
            raise ValueError(
                f'agent_id: must be in [1, agents.count = {self.mission.agents.count}], '
                f'got {agent_id}'
            )
        self.params = hex_params(self.mission)
        self.core = HexAgentCore(self.params, agent_id - 1)
        self.agent_id = agent_id
        self.grid = self.params.grid
        self.n = self.mission.agents.count
        self.res = self.mission.grid.resolution_m
        self.dt = self.mission.timing.dt_s
        self.mode = AgentState.MODE_STARTING
        self.steps = PhaseSequencer(PHASES)
        self.done = Future()
        self.drop_count = 0
        #: (input, reason) -> how many were refused, and the last one's detail (a fixed set
        #: of keys: readers.count_drop)
        self.dropped: Counter = Counter()
        self.last_drop: dict = {}

        self.pub_state = qos.publisher(self, AgentState, topics.STATE, qos.STEP)
        # never published: tells the simulator this process lives (timing.failure)
        self.pub_alive = node_main.offer_liveliness(self, self.mission.timing.liveliness_lease_s)
        self.pub_share = qos.publisher(self, HexShare, topics.HEX_SHARE, qos.STEP)
        self.pub_action = qos.publisher(self, HexAction, topics.HEX_ACTION, qos.STEP)
        self.pub_status = qos.publisher(self, HexStatus, topics.HEX_STATUS, qos.STEP)
        self.pub_regions = qos.publisher(self, MarkerArray, topics.HEX_REGIONS, qos.LATCHED)
        self.sub_obs = qos.subscription(
            self,
            HexObservation,
            topics.HEX_OBSERVATION,
            self._on_observation,
            qos.sensor(self.mission.timing.mode),
        )
        self.sub_inbox = qos.subscription(
            self, HexInbox, topics.HEX_INBOX, self._on_inbox, qos.STEP_IN
        )
        self.sub_status = qos.subscription(
            self, MissionStatus, topics.STATUS, self._on_status, qos.STEP_IN
        )
        self.heartbeat = self.create_timer(0.1, self._on_heartbeat)
        self.get_logger().info(
            f'hex agent {agent_id} up: mission "{self.mission.name}", '
            f'{self.grid.width}x{self.grid.height} hex cells, T={self.params.horizon}, '
            f'fuel {self.params.fuel:g}'
        )

    # ---- defensive input handling --------------------------------------------------------
    def _drop(self, kind: str, why, detail: str) -> None:
        count_drop(self, kind, why, detail, WARN_PERIOD_S)

    def _add(self, phase: str, step: int, value) -> None:
        if self.mode == AgentState.MODE_DONE:
            return
        drop = self.steps.add(phase, step, value)
        if drop is not None:
            return self._drop(phase, drop.why, str(drop))
        for step, phase, value in self.steps.pop_ready():
            if phase == 'observation':
                self._sense(*value)
            else:
                self._decide(step, value)

    def _on_observation(self, msg: HexObservation) -> None:
        try:
            state, reading = hconv.observation_from_msg(msg, self.grid, self.n)
        except conv.ConversionError as exc:
            return self._drop('observation', Refused.MALFORMED, f'{topics.HEX_OBSERVATION}: {exc}')
        if state.agent != self.agent_id - 1:
            return self._drop(
                'observation',
                Refused.WRONG_AGENT,
                f'{topics.HEX_OBSERVATION} for agent {msg.agent_id}',
            )
        self._add('observation', state.step, (state, reading))

    def _on_inbox(self, msg: HexInbox) -> None:
        if msg.agent_id != self.agent_id:
            return self._drop(
                'inbox',
                Refused.WRONG_AGENT,
                f'{topics.HEX_INBOX} addressed to agent {msg.agent_id}',
            )
        try:
            shares = tuple(hconv.share_from_msg(m, self.grid, self.n) for m in msg.messages)
        except conv.ConversionError as exc:
            # the simulator relays only shares it could convert (hex_sim_node._on_share): an
            # inbox with a malformed one is not the simulator's, and refused whole it cannot
            # take the place of the genuine inbox of its step
            return self._drop(
                'inbox', Refused.MALFORMED, f'{topics.HEX_INBOX} for step {msg.step}: {exc}'
            )
        self._add('inbox', msg.step, shares)

    def _on_status(self, msg: MissionStatus) -> None:
        try:
            over = conv.mission_over(msg)
        except conv.ConversionError as exc:
            return self._drop('status', Refused.MALFORMED, f'{topics.STATUS}: {exc}')
        t = self.mission.targets
        n_targets = len(t.positions) if t.positions else t.count
        reason = over and final_status_problem(
            msg, self.mission.agents.count, n_targets, self.steps.next_input[0]
        )
        if reason:
            return self._drop('status', reason, f'{reason.value} (step {msg.step})')
        if over and self.mode != AgentState.MODE_DONE:
            self.mode = AgentState.MODE_DONE
            self.get_logger().info(
                f'mission over at step {msg.step}; {self.drop_count} inputs dropped'
                f'{drop_summary(self.dropped, self.last_drop)}'
            )
            if self.get_parameter('exit_on_done').value:
                self.done.set_result(True)  # node_main then waits for the last acks

    # ---- start-up state machine ----------------------------------------------------------
    def _matched(self) -> bool:
        subs_ok = all(s.get_publisher_count() >= 1 for s in (self.sub_obs, self.sub_inbox))
        pubs_ok = all(
            p.get_subscription_count() >= 1 + self.extra for p in (self.pub_action, self.pub_share)
        )
        return subs_ok and pubs_ok and self.pub_state.get_subscription_count() >= 1 + self.extra

    def _on_heartbeat(self) -> None:
        if self.mode == AgentState.MODE_STARTING and self._matched():
            self.mode = AgentState.MODE_READY
            self.get_logger().info('matched with the simulator: READY')
        if self.mode == AgentState.MODE_READY:
            self.pub_state.publish(self._state_msg(0, self.core.base, 0))
        elif self.mode != AgentState.MODE_STARTING:
            self.heartbeat.cancel()

    def _state_msg(self, step: int, cell: int, heading: int) -> AgentState:
        ((x, y),) = self.grid.map_xy([cell], 1.0)
        return conv.state_msg(
            self.agent_id, step, x, y, heading, 6, 1.0, self.mode, self.res, self.dt
        )

    # ---- one step ------------------------------------------------------------------------
    def _sense(self, state, reading) -> None:
        self.mode = AgentState.MODE_SEARCHING
        share = self.core.sense(state, reading)
        self.pub_share.publish(hconv.share_msg(share, self.dt))

    def _decide(self, step: int, inbox) -> None:
        d = self.core.decide(list(inbox))
        s = self.core.state
        self.pub_action.publish(hconv.action_msg(d.action, d.newly_found, self.dt))
        self.pub_status.publish(hconv.status_msg(self.agent_id - 1, step, s.fuel, d, self.dt))
        self.pub_state.publish(self._state_msg(step, s.cell, s.heading))
        region = [int(c) for c in (d.region == self.agent_id - 1).nonzero()[0]]
        self.pub_regions.publish(
            hconv.region_markers(
                self.grid, self.agent_id - 1, step, s.cell, s.heading, region, self.res, self.dt
            )
        )


def main(args=None) -> int:
    return node_main.run(HexAgentNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
