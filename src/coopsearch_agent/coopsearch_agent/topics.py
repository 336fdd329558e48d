"""Topic names and their (type, QoS profile name), in one place.

Per-agent topics are relative names under the agent's namespace ``/agent_<id>``.
"""

SIM_STATE = 'sim/state'  # coopsearch_msgs/AgentState     sim -> agent (true pose)
SIM_READING = 'sim/reading'  # coopsearch_msgs/SensorReading  sim -> agent (emulated sensor)
INBOX = 'comms/inbox'  # coopsearch_msgs/TeamInbox      sim (channel) -> agent
OUTBOX = 'comms/outbox'  # coopsearch_msgs/TeamShare      agent -> sim (channel)
STATE = 'state'  # coopsearch_msgs/AgentState     agent -> team, tools
ACTION = 'action'  # coopsearch_msgs/AgentAction    agent -> sim
# std_msgs/Empty agent -> sim, never published: the DDS liveliness of its writer says that the
# agent's process lives (timing.failure: liveliness; qos.with_liveliness); not recorded
ALIVE = 'alive'
BELIEF = 'belief'  # coopsearch_msgs/BeliefMap      agent -> tools (latched)
BELIEF_GRID = 'belief_grid'  # nav_msgs/OccupancyGrid         agent -> RViz / Foxglove (latched)
PLAN = 'plan'  # nav_msgs/Path                  agent -> tools (the chosen plan)
MARKERS = 'markers'  # visualization_msgs/MarkerArray agent -> RViz / Foxglove (markers.py)

# chapter 4: the service team (and the wheeled robots' DFL node)
ODOM = 'odom'  # nav_msgs/Odometry              sim (or a robot base) -> service agent, WMR
COVERAGE_TICK = 'coverage/tick'  # coopsearch_msgs/CoverageTick   sim -> service agent
ACCEL_CMD = 'accel_cmd'  # geometry_msgs/AccelStamped     service agent -> sim or WMR node
CMD_VEL = 'cmd_vel'  # geometry_msgs/TwistStamped     WMR node -> sim or robot base
COVERAGE_STATUS = 'coverage_status'  # coopsearch_msgs/CoverageStatus service agent -> tools
COVERAGE_MARKERS = 'coverage/markers'  # visualization_msgs/MarkerArray service agent -> RViz
METRICS_COVERAGE = '/metrics/coverage'  # coopsearch_msgs/CoverageMetrics sim (ground truth)

# chapter 5: the hex-grid team
HEX_OBSERVATION = 'hex/observation'  # coopsearch_msgs/HexObservation sim -> agent (state, reading)
HEX_SHARE = 'hex/share'  # coopsearch_msgs/HexShare       agent -> sim (channel)
HEX_INBOX = 'hex/inbox'  # coopsearch_msgs/HexInbox       sim (channel) -> agent
HEX_ACTION = 'hex/action'  # coopsearch_msgs/HexAction      agent -> sim
HEX_STATUS = 'hex/status'  # coopsearch_msgs/HexStatus      agent -> tools
HEX_REGIONS = 'hex/regions'  # visualization_msgs/MarkerArray agent -> RViz / Foxglove (its region)
METRICS_HEX = '/metrics/hex'  # coopsearch_msgs/HexMetrics     sim (ground truth)
HEX_OBSTACLES = '/mission/obstacles'  # visualization_msgs/MarkerArray sim (truth, latched)

# chapter 6: the continuous team (odom, accel_cmd and state as the service team's, so that a
# wmr_node can sit between an agent and the simulator)
VORSEARCH_TICK = 'vorsearch/tick'  # coopsearch_msgs/CoverageTick   sim -> agent (teammates' poses)
VORSEARCH_STATUS = 'vorsearch/status'  # coopsearch_msgs/VorSearchStatus agent -> tools
VORSEARCH_MARKERS = 'vorsearch/markers'  # visualization_msgs/MarkerArray agent -> RViz (its cell)
VORSEARCH_PRIOR = '/vorsearch/prior'  # coopsearch_msgs/VorSearchPrior  sim -> agents (latched)
METRICS_VORSEARCH = '/metrics/vorsearch'  # coopsearch_msgs/VorSearchMetrics sim (ground truth)

CLOCK = '/clock'  # rosgraph_msgs/Clock            sim
STATUS = '/mission/status'  # coopsearch_msgs/MissionStatus  sim
TARGETS = '/mission/targets'  # geometry_msgs/PoseArray        sim (ground truth, latched)
MISSION_CONFIG = '/mission/config'  # std_msgs/String          sim (the mission's YAML, latched)
PAUSED = '/mission/paused'  # std_msgs/Bool                   sim (paused by the operator, latched)

# relative name -> (type, qos profile name)
AGENT_TOPICS = {
    SIM_STATE: ('coopsearch_msgs/msg/AgentState', 'step'),
    SIM_READING: ('coopsearch_msgs/msg/SensorReading', 'step'),
    INBOX: ('coopsearch_msgs/msg/TeamInbox', 'step'),
    OUTBOX: ('coopsearch_msgs/msg/TeamShare', 'step'),
    STATE: ('coopsearch_msgs/msg/AgentState', 'step'),
    ACTION: ('coopsearch_msgs/msg/AgentAction', 'step'),
    BELIEF: ('coopsearch_msgs/msg/BeliefMap', 'latched'),
    BELIEF_GRID: ('nav_msgs/msg/OccupancyGrid', 'latched'),
    PLAN: ('nav_msgs/msg/Path', 'step'),
    MARKERS: ('visualization_msgs/msg/MarkerArray', 'latched'),
}
SERVICE_TOPICS = {
    ODOM: ('nav_msgs/msg/Odometry', 'step'),
    COVERAGE_TICK: ('coopsearch_msgs/msg/CoverageTick', 'step'),
    ACCEL_CMD: ('geometry_msgs/msg/AccelStamped', 'step'),
    STATE: ('coopsearch_msgs/msg/AgentState', 'step'),
    COVERAGE_STATUS: ('coopsearch_msgs/msg/CoverageStatus', 'step'),
    COVERAGE_MARKERS: ('visualization_msgs/msg/MarkerArray', 'latched'),
}
HEX_TOPICS = {
    HEX_OBSERVATION: ('coopsearch_msgs/msg/HexObservation', 'step'),
    HEX_SHARE: ('coopsearch_msgs/msg/HexShare', 'step'),
    HEX_INBOX: ('coopsearch_msgs/msg/HexInbox', 'step'),
    HEX_ACTION: ('coopsearch_msgs/msg/HexAction', 'step'),
    HEX_STATUS: ('coopsearch_msgs/msg/HexStatus', 'step'),
    HEX_REGIONS: ('visualization_msgs/msg/MarkerArray', 'latched'),
    STATE: ('coopsearch_msgs/msg/AgentState', 'step'),
}
VORSEARCH_TOPICS = {
    ODOM: ('nav_msgs/msg/Odometry', 'step'),
    VORSEARCH_TICK: ('coopsearch_msgs/msg/CoverageTick', 'step'),
    ACCEL_CMD: ('geometry_msgs/msg/AccelStamped', 'step'),
    STATE: ('coopsearch_msgs/msg/AgentState', 'step'),
    VORSEARCH_STATUS: ('coopsearch_msgs/msg/VorSearchStatus', 'step'),
    VORSEARCH_MARKERS: ('visualization_msgs/msg/MarkerArray', 'latched'),
}
WMR_TOPICS = {CMD_VEL: ('geometry_msgs/msg/TwistStamped', 'command')}
GLOBAL_TOPICS = {
    CLOCK: ('rosgraph_msgs/msg/Clock', 'clock'),
    STATUS: ('coopsearch_msgs/msg/MissionStatus', 'step'),
    TARGETS: ('geometry_msgs/msg/PoseArray', 'latched'),
    MISSION_CONFIG: ('std_msgs/msg/String', 'latched'),
    PAUSED: ('std_msgs/msg/Bool', 'latched'),
}


#: The subscription profile (a key of ``qos.SUBSCRIPTION_PROFILES``) every node of ours asks
#: with on each topic (relative names for per-agent topics); ``'sensor'`` is
#: ``sensor_lockstep`` or ``sensor_realtime`` by the mission's ``timing.mode``
#: (:func:`subscribed_with`).  A topic not here has no subscriber among our nodes (only tools,
#: which ask for what its publisher offers).  The ``wmr_node`` reads ``odom`` with its own
#: ``odom_reliability`` and ``odom_depth`` (``qos.ODOM``).
SUBSCRIBED_WITH = {
    SIM_STATE: 'sensor',
    SIM_READING: 'sensor',
    INBOX: 'step_in',
    OUTBOX: 'step_in',
    STATE: 'step_in',
    ACTION: 'step_in',
    BELIEF: 'latched',
    ODOM: 'sensor',
    COVERAGE_TICK: 'step_in',
    ACCEL_CMD: 'command',
    CMD_VEL: 'command',
    HEX_OBSERVATION: 'sensor',
    HEX_SHARE: 'step_in',
    HEX_INBOX: 'step_in',
    HEX_ACTION: 'step_in',
    VORSEARCH_TICK: 'step_in',
    VORSEARCH_PRIOR: 'latched',
    STATUS: 'step_in',
    PAUSED: 'latched',
}


def relative_name(name: str) -> str:
    """``name`` without its ``/agent_<id>/`` namespace (a global name unchanged)."""
    parts = name.split('/')
    if len(parts) > 2 and parts[0] == '' and parts[1].startswith('agent_'):
        return '/'.join(parts[2:])
    return name


def subscribed_with(name: str, mode: str = 'lockstep') -> str | None:
    """The ``qos.SUBSCRIPTION_PROFILES`` key our nodes subscribe topic ``name`` (absolute or
    relative) with in ``timing.mode`` ``mode``; None when no node of ours subscribes it."""
    key = SUBSCRIBED_WITH.get(relative_name(name))
    return f'sensor_{mode}' if key == 'sensor' else key


def agent_ns(agent_id: int) -> str:
    return f'/agent_{agent_id}'


def mission_topics(n_agents: int) -> dict:
    """Every topic of a mission: absolute name -> (type, qos profile name)."""
    out = dict(GLOBAL_TOPICS)
    for i in range(1, n_agents + 1):
        for rel, spec in AGENT_TOPICS.items():
            out[f'{agent_ns(i)}/{rel}'] = spec
    return out


def coverage_topics(mission) -> dict:
    """Every topic of a chapter 4 mission: the search team's, the service team's (and the
    wheeled robots' cmd_vel) and the coverage metrics."""
    out = mission_topics(mission.agents.count)
    c = mission.coverage
    kinds = c.kinds or ('double_integrator',) * c.service_count
    for k, kind in enumerate(kinds):
        ns = agent_ns(mission.agents.count + 1 + k)
        for rel, spec in SERVICE_TOPICS.items():
            out[f'{ns}/{rel}'] = spec
        if kind == 'unicycle':
            for rel, spec in WMR_TOPICS.items():
                out[f'{ns}/{rel}'] = spec
    out[METRICS_COVERAGE] = ('coopsearch_msgs/msg/CoverageMetrics', 'step')
    return out


def hex_topics(mission) -> dict:
    """Every topic of a chapter 5 mission: the hex agents', the mission's and the metrics."""
    out = dict(GLOBAL_TOPICS)
    for i in range(1, mission.agents.count + 1):
        for rel, spec in HEX_TOPICS.items():
            out[f'{agent_ns(i)}/{rel}'] = spec
    out[METRICS_HEX] = ('coopsearch_msgs/msg/HexMetrics', 'step')
    out[HEX_OBSTACLES] = ('visualization_msgs/msg/MarkerArray', 'latched')
    return out


def vorsearch_topics(mission) -> dict:
    """Every topic of a chapter 6 mission: the agents' (and the wheeled robots' cmd_vel), the
    mission's (no targets: chapter 6 searches for uncertainty), the prior and the metrics."""
    out = {name: spec for name, spec in GLOBAL_TOPICS.items() if name != TARGETS}
    x = mission.vorsearch
    kinds = x.kinds or ('double_integrator',) * mission.agents.count
    for i, kind in enumerate(kinds, 1):
        for rel, spec in VORSEARCH_TOPICS.items():
            out[f'{agent_ns(i)}/{rel}'] = spec
        if kind == 'unicycle':
            for rel, spec in WMR_TOPICS.items():
                out[f'{agent_ns(i)}/{rel}'] = spec
    out[METRICS_VORSEARCH] = ('coopsearch_msgs/msg/VorSearchMetrics', 'step')
    out[VORSEARCH_PRIOR] = ('coopsearch_msgs/msg/VorSearchPrior', 'latched')
    return out


def topics_of(mission) -> dict:
    """Every topic of ``mission``, whichever chapter's team it runs (the table the recorder
    records and the viewers show): absolute name -> (type, qos profile name)."""
    if mission.hex.enabled:
        return hex_topics(mission)
    if mission.vorsearch.enabled:
        return vorsearch_topics(mission)
    if mission.coverage.service_count:
        return coverage_topics(mission)
    return mission_topics(mission.agents.count)
