"""The chapter 6 agent node: one per robot of a continuous search team, in /agent_<id>.

Before step 0 it takes the mission's prior density from ``/vorsearch/prior`` (latched) and
starts its :class:`VorSearchAgentCore` on it.  Each control step k it holds its odometry
(``odom``: its position and velocity) and its tick (``vorsearch/tick``: the teammates'
positions it knows at k), paired by stamp in either arrival order; the core senses, computes
its limited-range cell and its command (spec 3.3), and the node publishes ``accel_cmd``
(``geometry_msgs/AccelStamped``: the double integrator's input, or a ``wmr_node``'s),
``vorsearch/status`` and its cell and sensing disc on ``vorsearch/markers``.

These are the service agent's topics and types, so a wheeled robot runs the same node behind
``wmr_node``.  Start-up is the other agents': STARTING until matched (and the prior is in),
READY heartbeats on ``state`` (the simulator's start gate counts them), then SEARCHING.
Malformed input is dropped with a throttled warning and counted by reason in
:attr:`VorSearchAgentNode.dropped`; it never reaches the core.
"""

from __future__ import annotations

from collections import Counter

import numpy as np
from geometry_msgs.msg import AccelStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.task import Future
from visualization_msgs.msg import MarkerArray

from coopsearch_agent import conversions as conv
from coopsearch_agent import coverage_conversions as cconv
from coopsearch_agent import node_main, qos, topics
from coopsearch_agent import vorsearch_conversions as vconv
from coopsearch_agent.accel_agent import AccelAgent
from coopsearch_agent.core.lockstep import Why
from coopsearch_agent.core.vorsearch.agent import VorSearchAgentCore, vorsearch_params
from coopsearch_agent.mission_io import load_mission
from coopsearch_agent.readers import Refused, drop_summary, final_status_problem
from coopsearch_msgs.msg import (
    AgentState,
    CoverageTick,
    MissionStatus,
    VorSearchPrior,
    VorSearchStatus,
)

#: Seconds between throttled warnings.
#: Ticks ahead of the next expected one that are still buffered (older ones are stale).
MAX_AHEAD = 1000


class VorSearchAgentNode(AccelAgent, Node):
    def __init__(self, **kwargs):
        super().__init__('vorsearch_agent', **kwargs)
        self.agent_id = node_main.declare_int(
            self, 'agent_id', 1, 1, 64, '1-based id of this agent; its namespace /agent_<id>'
        )
        mission_file = node_main.declare_value(
            self, 'mission_file', '', 'chapter 6 mission YAML (the one the simulator reads)'
        )
        self.extra = node_main.declare_int(
            self,
            'extra_subscribers',
            0,
            0,
            16,
            'subscribers of accel_cmd and state besides the simulator or WMR node (e.g. a '
            'recorder) to wait for before READY',
        )
        reliability = node_main.declare_value(
            self,
            'odom_reliability',
            'reliable',
            "'reliable' (the simulator: a lost odometry stalls the step) or 'best_effort' (a "
            'robot base that publishes best effort); '
            'qos_overrides.<namespace>/odom.subscription.reliability, if given, wins',
        )
        node_main.declare_value(
            self, 'exit_on_done', True, 'shut down when the mission ends', read_only=False
        )
        if not mission_file:
            raise ValueError(
                'parameter mission_file is required (-p mission_file:=missions/ch6_demo.yaml)'
            )
        self.mission = m = load_mission(mission_file)
        if not m.vorsearch.enabled:
            raise ValueError(
                f'mission_file: {mission_file} is not a chapter 6 mission (vorsearch.enabled)'
            )
        if self.agent_id > m.agents.count:
            raise ValueError(
                f'agent_id: must be in [1, agents.count = {m.agents.count}], got {self.agent_id}'
            )
        if reliability not in ('reliable', 'best_effort'):
            raise ValueError(
                f"odom_reliability must be 'reliable' or 'best_effort', got {reliability!r}"
            )
        self.params = vorsearch_params(m)
        self.n = m.agents.count
        self.dt_ns = cconv.dt_ns(m.vorsearch.dt_s)
        self.core: VorSearchAgentCore | None = None  # once the prior is in
        self._prior = None  # (rows, cols) the prior it started from
        self.mode = AgentState.MODE_STARTING
        self.next_tick = 0
        self.odoms: dict[int, cconv.OdomView] = {}
        self.ticks: dict[int, cconv.TickView] = {}
        self.dropped: Counter = Counter()
        self.last_drop: dict = {}
        self.done = Future()

        # a shortcut: the parameter qos_overrides.<ns>/odom.subscription.reliability wins
        odom_qos = qos.sensor(m.timing.mode, reliability)
        self.pub_accel = qos.publisher(self, AccelStamped, topics.ACCEL_CMD, qos.STEP)
        self.pub_status = qos.publisher(self, VorSearchStatus, topics.VORSEARCH_STATUS, qos.STEP)
        self.pub_markers = qos.publisher(self, MarkerArray, topics.VORSEARCH_MARKERS, qos.LATCHED)
        self.pub_state = qos.publisher(self, AgentState, topics.STATE, qos.STEP)
        # never published: tells the simulator this process lives (timing.failure)
        self.pub_alive = node_main.offer_liveliness(self, self.mission.timing.liveliness_lease_s)
        self.sub_odom = qos.subscription(self, Odometry, topics.ODOM, self._on_odom, odom_qos)
        self.sub_tick = qos.subscription(
            self, CoverageTick, topics.VORSEARCH_TICK, self._on_tick, qos.STEP_IN
        )
        self.sub_prior = qos.subscription(
            self, VorSearchPrior, topics.VORSEARCH_PRIOR, self._on_prior, qos.LATCHED
        )
        self.sub_status = qos.subscription(
            self, MissionStatus, topics.STATUS, self._on_status, qos.STEP_IN
        )
        self.heartbeat = self.create_timer(0.1, self._on_heartbeat)
        x = m.vorsearch
        self.get_logger().info(
            f'vorsearch agent {self.agent_id} up: mission "{m.name}", {x.width_m:g} x '
            f'{x.height_m:g} m in {x.cell_m:g} m cells, r_gamma {x.r_gamma_m:g} m, r_o '
            f'{x.r_o_m:g} m, mass scale {x.mass_scale:g}, conflict rule {x.conflict}'
        )

    # ---- defensive input handling ---------------------------------------------------------
    def _on_prior(self, msg: VorSearchPrior) -> None:
        try:
            phi0 = vconv.prior_from_msg(msg, self.params.grid)
        except conv.ConversionError as exc:
            return self._drop('prior', Refused.MALFORMED, f'{topics.VORSEARCH_PRIOR}: {exc}')
        if self.core is None:
            rng = vconv.conflict_rng(self.mission.seed, self.agent_id)
            self.core = VorSearchAgentCore(self.agent_id, self.params, phi0, rng)
            self._prior = phi0
        elif not np.array_equal(phi0, self._prior):
            self._drop(
                'prior',
                Refused.INCONSISTENT,
                f'{topics.VORSEARCH_PRIOR}: a different prior after the first',
            )

    def _on_tick(self, msg: CoverageTick) -> None:
        try:
            view = vconv.tick_view(msg, self.agent_id, self.n, self.dt_ns)
        except conv.ConversionError as exc:
            return self._drop('tick', Refused.MALFORMED, f'{topics.VORSEARCH_TICK}: {exc}')
        if not self.next_tick <= view.tick <= self.next_tick + MAX_AHEAD:
            return self._drop(
                'tick',
                Why.STALE if view.tick < self.next_tick else Why.AHEAD,
                f'{topics.VORSEARCH_TICK}: tick {view.tick} is stale or too far ahead of '
                f'{self.next_tick}',
            )
        self.ticks[view.tick] = view
        self._try_tick()

    def _on_status(self, msg: MissionStatus) -> None:
        try:
            over = conv.mission_over(msg)
        except conv.ConversionError as exc:
            return self._drop('status', Refused.MALFORMED, f'{topics.STATUS}: {exc}')
        # the chapter 6 simulator counts no targets (vorsearch_conversions.status_msg)
        reason = over and final_status_problem(msg, self.mission.agents.count, 0, self.next_tick)
        if reason:
            return self._drop('status', reason, f'{reason.value} (step {msg.step})')
        if over and self.mode != AgentState.MODE_DONE:
            self.mode = AgentState.MODE_DONE
            self.get_logger().info(
                f'mission over at step {msg.step}; {sum(self.dropped.values())} inputs dropped'
                f'{drop_summary(self.dropped, self.last_drop)}'
            )
            if self.get_parameter('exit_on_done').value:
                self.done.set_result(True)  # node_main then waits for the last acks

    # ---- start-up state machine -----------------------------------------------------------
    READY_NOTE = 'prior in, matched with the simulator: READY'

    def _ready_to_match(self) -> bool:
        return self.core is not None

    # ---- one control step -----------------------------------------------------------------
    def _try_tick(self) -> None:
        while (
            self.core is not None
            and self.mode != AgentState.MODE_DONE
            and self.next_tick in self.ticks
        ):
            tick = self.ticks[self.next_tick]
            odom = self.odoms.get(tick.stamp_ns)
            if odom is None:
                return
            self._step(tick, odom)

    def _step(self, tick: cconv.TickView, odom: cconv.OdomView) -> None:
        self.mode = AgentState.MODE_SEARCHING
        out = self.core.step(odom.position, odom.velocity, vconv.teammates(tick))
        stamp = tick.stamp_ns
        self.pub_accel.publish(cconv.accel_msg(stamp, out.command))
        self.pub_status.publish(vconv.status_msg(stamp, self.agent_id, out, tick.heard_ids))
        p = self.params
        self.pub_markers.publish(
            vconv.cell_markers(
                p.grid, self.agent_id, stamp, odom.position, out, p.r_gamma_m, p.r_o_m
            )
        )
        del self.ticks[tick.tick]
        self.odoms = {k: v for k, v in self.odoms.items() if k > stamp}
        self.next_tick = tick.tick + 1
        if self.next_tick == 1:
            self.pub_state.publish(self._state_msg())


def main(args=None) -> int:
    return node_main.run(VorSearchAgentNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
