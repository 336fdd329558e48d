"""The service agent node of thesis chapter 4: one per service robot, in /agent_<id>.

Each control step it holds its odometry (``odom``), the simulator's tick (``coverage/tick``:
which snapshot of the search team's maps to use and which service agents it hears) and, when
the tick names a new snapshot, that search agent's ``belief``; it then computes its command
with :class:`ServiceCore` and publishes it on ``accel_cmd`` (``geometry_msgs/AccelStamped``:
the double integrator's input, or the WMR node's) with its ``coverage_status``, and, every
``markers_every`` steps, its position, local cell and centroid as a
``visualization_msgs/MarkerArray`` on ``coverage/markers`` (latched, for RViz and Foxglove).
Inputs are buffered by step and stamp, so the order in which they arrive does not matter;
start-up is a state machine on a timer (STARTING until matched, READY heartbeat on ``state``, then
SEARCHING), as for the search agents.
"""

from __future__ import annotations

from collections import Counter

from geometry_msgs.msg import AccelStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.task import Future
from visualization_msgs.msg import MarkerArray

from coopsearch_agent import conversions as conv
from coopsearch_agent import coverage_conversions as cconv
from coopsearch_agent import node_main, qos, topics
from coopsearch_agent.accel_agent import AccelAgent
from coopsearch_agent.core.belief.scenario import layer_names
from coopsearch_agent.core.coverage.service import (
    ServiceCore,
    prior_maps,
    real_target_layers,
    service_params,
)
from coopsearch_agent.core.lockstep import Why
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.mission_io import load_mission
from coopsearch_agent.readers import Refused, drop_summary
from coopsearch_msgs.msg import (
    AgentState,
    BeliefMap,
    CoverageStatus,
    CoverageTick,
    MissionStatus,
)

#: Seconds between throttled warnings.
#: Ticks ahead of the next expected one that are still buffered (older ones are stale).
MAX_AHEAD = 1000


class ServiceNode(AccelAgent, Node):
    def __init__(self, **kwargs):
        super().__init__('service_agent', **kwargs)
        self.agent_id = node_main.declare_int(
            self,
            'agent_id',
            4,
            1,
            320,
            "id of this service agent (after the search agents' ids); its namespace should be "
            '/agent_<id>',
        )
        mission_file = node_main.declare_value(
            self, 'mission_file', '', "mission YAML with a coverage section (the simulator's file)"
        )
        self.extra = node_main.declare_int(
            self,
            'extra_subscribers',
            0,
            0,
            16,
            'subscribers of accel_cmd besides the simulator or WMR node (e.g. a recorder) to wait '
            'for before READY',
        )
        reliability = node_main.declare_value(
            self,
            'odom_reliability',
            'reliable',
            "'reliable' (the simulator: a lost odometry stalls the step) or 'best_effort' (a "
            'robot base that publishes best effort); '
            'qos_overrides.<namespace>/odom.subscription.reliability, if given, wins',
        )
        self.markers_every = node_main.declare_int(
            self,
            'markers_every',
            10,
            0,
            1_000_000,
            'control steps between two coverage/markers arrays (10: every second at the '
            "thesis's dt of 0.1 s; 0: none); the first step's is always sent",
        )
        node_main.declare_value(
            self, 'exit_on_done', True, 'shut down when the mission ends', read_only=False
        )
        if not mission_file:
            raise ValueError('parameter mission_file is required (-p mission_file:=...)')
        self.mission = m = resolve(load_mission(mission_file))
        c = m.coverage
        first = m.agents.count + 1
        if not first <= self.agent_id < first + c.service_count:
            raise ValueError(
                f'agent_id must be a service agent id in [{first}, '
                f'{first + c.service_count - 1}] for this mission, got {self.agent_id}'
            )
        if reliability not in ('reliable', 'best_effort'):
            raise ValueError(
                f"odom_reliability must be 'reliable' or 'best_effort', got {reliability!r}"
            )
        self.core = ServiceCore(service_params(m), self.agent_id, prior_maps(m))
        self.names = layer_names(m)
        self.dt_ns = cconv.dt_ns(c.dt_s)
        self.mode = AgentState.MODE_STARTING
        self.next_tick = 0
        self.odoms: dict[int, cconv.OdomView] = {}
        self.ticks: dict[int, cconv.TickView] = {}
        self.snapshots: dict[tuple, object] = {}
        self.dropped: Counter = Counter()
        self.last_drop: dict = {}
        self.done = Future()

        # a shortcut: the parameter qos_overrides.<ns>/odom.subscription.reliability wins
        odom_qos = qos.sensor(m.timing.mode, reliability)
        self.pub_accel = qos.publisher(self, AccelStamped, topics.ACCEL_CMD, qos.STEP)
        self.pub_status = qos.publisher(self, CoverageStatus, topics.COVERAGE_STATUS, qos.STEP)
        self.pub_state = qos.publisher(self, AgentState, topics.STATE, qos.STEP)
        # never published: tells the simulator this process lives (timing.failure)
        self.pub_alive = node_main.offer_liveliness(self, self.mission.timing.liveliness_lease_s)
        self.pub_markers = qos.publisher(self, MarkerArray, topics.COVERAGE_MARKERS, qos.LATCHED)
        self.sub_odom = qos.subscription(self, Odometry, topics.ODOM, self._on_odom, odom_qos)
        self.sub_tick = qos.subscription(
            self, CoverageTick, topics.COVERAGE_TICK, self._on_tick, qos.STEP_IN
        )
        self.sub_beliefs = [
            qos.subscription(
                self,
                BeliefMap,
                f'{topics.agent_ns(i)}/{topics.BELIEF}',
                self._on_belief,
                qos.LATCHED,
            )
            for i in range(1, m.agents.count + 1)
        ]
        self.sub_status = qos.subscription(
            self, MissionStatus, topics.STATUS, self._on_status, qos.STEP_IN
        )
        self.heartbeat = self.create_timer(0.1, self._on_heartbeat)
        self.get_logger().info(
            f'service agent {self.agent_id} up: mission "{m.name}", sigma {c.sigma_m:g} m, '
            f'k1 {c.k1:g}, k2 {c.k2:g}'
        )

    # ---- defensive input handling ---------------------------------------------------------
    def _on_tick(self, msg: CoverageTick) -> None:
        try:
            view = cconv.tick_from_msg(msg)
        except conv.ConversionError as exc:
            return self._drop('tick', Refused.MALFORMED, f'{topics.COVERAGE_TICK}: {exc}')
        if not self.next_tick <= view.tick <= self.next_tick + MAX_AHEAD:
            return self._drop(
                'tick',
                Why.STALE if view.tick < self.next_tick else Why.AHEAD,
                f'{topics.COVERAGE_TICK}: tick {view.tick} is stale or too far '
                f'ahead of {self.next_tick}',
            )
        if view.stamp_ns != view.tick * self.dt_ns or self.agent_id in view.heard_ids:
            return self._drop(
                'tick',
                Refused.INCONSISTENT,
                f'{topics.COVERAGE_TICK}: inconsistent tick {view.tick}',
            )
        self.ticks[view.tick] = view
        self._try_tick()

    def _on_belief(self, msg: BeliefMap) -> None:
        try:
            layers = real_target_layers(conv.belief_layers(msg), list(msg.layer_names))
        except (ValueError, conv.ConversionError) as exc:
            return self._drop(
                'belief', Refused.MALFORMED, f'belief of agent {msg.agent_id}: {exc}'
            )
        if list(msg.layer_names) != self.names or layers.shape[1:] != self.core.params.shape:
            return self._drop(
                'belief',
                Refused.NOT_THIS_MISSION,
                f"belief of agent {msg.agent_id}: not this mission's maps",
            )
        if int(msg.step) > self.core.map_step:
            self.snapshots[(int(msg.agent_id), int(msg.step))] = layers
        self._try_tick()

    def _on_status(self, msg: MissionStatus) -> None:
        try:
            over = conv.mission_over(msg)
        except conv.ConversionError as exc:
            return self._drop('status', Refused.MALFORMED, f'{topics.STATUS}: {exc}')
        if over and self.mode != AgentState.MODE_DONE:
            self.mode = AgentState.MODE_DONE
            self.get_logger().info(
                f'mission over at tick {self.next_tick}; '
                f'{sum(self.dropped.values())} inputs dropped'
                f'{drop_summary(self.dropped, self.last_drop)}'
            )
            if self.get_parameter('exit_on_done').value:
                self.done.set_result(True)  # node_main then waits for the last acks

    # ---- one control step -----------------------------------------------------------------
    def _try_tick(self) -> None:
        while self.mode != AgentState.MODE_DONE and self.next_tick in self.ticks:
            tick = self.ticks[self.next_tick]
            odom = self.odoms.get(tick.stamp_ns)
            if odom is None:
                return
            if tick.map_step > self.core.map_step:
                snapshot = self.snapshots.get((tick.map_source, tick.map_step))
                if snapshot is None:
                    return  # the search agent's snapshot is on its way
                self.core.set_maps(tick.map_step, snapshot)
                self.snapshots = {k: v for k, v in self.snapshots.items() if k[1] > tick.map_step}
            self._step(tick, odom)

    def _step(self, tick: cconv.TickView, odom: cconv.OdomView) -> None:
        self.mode = AgentState.MODE_SEARCHING
        cmd = self.core.command(odom.position, odom.velocity, tick.heard_ids, tick.heard_positions)
        self.pub_accel.publish(cconv.accel_msg(tick.stamp_ns, cmd.accel))
        self.pub_status.publish(cconv.status_msg(tick.stamp_ns, self.agent_id, tick.tick, cmd))
        if self.markers_every and tick.tick % self.markers_every == 0:
            p = self.core.params
            self.pub_markers.publish(
                cconv.service_markers(
                    self.agent_id, tick.stamp_ns, odom.position, cmd, p.shape, p.resolution_m
                )
            )
        del self.ticks[tick.tick]
        self.odoms = {k: v for k, v in self.odoms.items() if k > tick.stamp_ns}
        self.next_tick = tick.tick + 1
        if self.next_tick == 1:
            self.pub_state.publish(self._state_msg())


def main(args=None) -> int:
    return node_main.run(ServiceNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
