"""Named QoS profiles for every coopsearch topic, chosen on purpose, and the two calls every
node creates its endpoints with (:func:`publisher`, :func:`subscription`), so that each
endpoint's QoS can be overridden from parameters.

A publisher offers the most any reader may want; a subscription asks only for what it needs.
DDS matches a reader only with writers that offer at least what it asks: a reliable reader
never hears a best-effort writer and a transient-local reader never hears a volatile one, and
both fail silently (no data, no error).  So our publishers stay reliable (and keep history
where a late reader needs it), and our subscriptions are volatile unless they need a latched
value, and best effort is accepted for sensor-type inputs.

Publishers:

* ``STEP``: lockstep inputs and outputs (readings, shares, actions, states, status).
  Reliable, because a lost reading changes the map and a lost action stalls the lockstep;
  transient-local with a modest depth, so a tool (the recorder, a viewer) that matches a
  moment after the writer published still receives the step.
* ``LATCHED``: map snapshots, the ground truth and the mission's configuration: the last value
  matters.  Reliable, transient-local, depth 1.
* ``CLOCK``: /clock as rosgraph_msgs expects it (best effort is the ROS default for high-rate
  clocks, but at our step rates reliable costs nothing).
* ``COMMAND``: ``accel_cmd`` and ``cmd_vel``.  Reliable, because a lost command stalls the
  lockstep; volatile, so that a late joiner never acts on an old command, and it matches the
  ``diff_drive_controller`` cmd_vel subscription (reliable, volatile).  The depth holds a whole
  lockstep batch of ``cmd_vel`` substeps.  Also the subscription of both.

Subscriptions:

* ``STEP_IN``: a step input whose writer is one of ours (an inbox, a tick, an action, a share,
  an agent's state, the mission status).  Reliable (lockstep needs every message) and
  volatile: it needs no history, and a volatile reader matches a volatile writer too.  A
  restarted agent does not need the step topics' history either: the simulator re-sends a
  live agent the current step's inputs when it announces READY again (``sim_node``).
* ``SENSOR_LOCKSTEP`` and ``SENSOR_REALTIME`` (:func:`sensor`): an agent's own state, pose or
  odometry and its sensor readings, which on a robot come from its localisation and sensor
  drivers, often volatile and best effort.  Volatile always; reliable in
  ``timing.mode: lockstep``, where the simulator is the writer and a lost message would stall
  the step (and change a deterministic result), best effort in ``realtime``, the mode of a
  real robot, where a best-effort reader hears reliable and best-effort drivers alike and the
  newest reading matters more than a lost one.  Either way one parameter switches it (below).
* ``LATCHED`` as a subscription: configuration topics whose writers are ours and latched (the
  prior, the teammates' belief snapshots): a reader that starts later still gets the value.
* ``ODOM``: the ``wmr_node``'s odometry (its own ``odom_reliability`` and ``odom_depth``
  parameters choose the reliability and depth): best effort and volatile by default.

Overrides: every endpoint is created with :data:`OVERRIDES` (history, depth, reliability and
durability), so ``--ros-args -p qos_overrides./agent_1/sim/reading.subscription.reliability:=
best_effort`` (or a ``--params-file`` with ``qos_overrides: {<topic>: {subscription: {...}}}``)
changes it; the parameters are read-only, read once when the endpoint is created.
"""

import copy

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSPolicyKind, QoSProfile, ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions

STEP_DEPTH = 50

STEP = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=STEP_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
CLOCK = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

ODOM_DEPTH = 10
ODOM = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=ODOM_DEPTH,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
#: At least the largest number of cmd_vel substeps the WMR node publishes at once.
COMMAND_DEPTH = 100
COMMAND = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=COMMAND_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
STEP_IN = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=STEP_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
SENSOR_LOCKSTEP = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=STEP_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
SENSOR_REALTIME = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=STEP_DEPTH,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)

#: Publisher profiles by the names ``topics`` gives them.
PROFILES = {
    'step': STEP,
    'latched': LATCHED,
    'clock': CLOCK,
    'odom': ODOM,
    'command': COMMAND,
}
#: Subscription profiles by the names ``topics.SUBSCRIBED_WITH`` gives them.
SUBSCRIPTION_PROFILES = {
    'step_in': STEP_IN,
    'sensor_lockstep': SENSOR_LOCKSTEP,
    'sensor_realtime': SENSOR_REALTIME,
    'latched': LATCHED,
    'command': COMMAND,
}

#: The policies a parameter can override on every endpoint of ours.
OVERRIDABLE = (
    QoSPolicyKind.HISTORY,
    QoSPolicyKind.DEPTH,
    QoSPolicyKind.RELIABILITY,
    QoSPolicyKind.DURABILITY,
)
OVERRIDES = QoSOverridingOptions(OVERRIDABLE)


def sensor(mode: str, reliability: str = '') -> QoSProfile:
    """The subscription profile of a sensor-type input (a copy).

    ``mode``: the mission's ``timing.mode``, ``'lockstep'`` (reliable) or ``'realtime'``
    (best effort); ``reliability``: ``'reliable'`` or ``'best_effort'`` to choose it instead
    ('' = by the mode; a node's ``odom_reliability`` shortcut).
    """
    if reliability not in ('', 'reliable', 'best_effort'):
        raise ValueError(
            f"reliability must be '', 'reliable' or 'best_effort', got {reliability!r}"
        )
    if mode not in ('lockstep', 'realtime'):
        raise ValueError(f"mode must be 'lockstep' or 'realtime', got {mode!r}")
    if reliability:
        mode = 'lockstep' if reliability == 'reliable' else 'realtime'
    return copy.copy(SENSOR_LOCKSTEP if mode == 'lockstep' else SENSOR_REALTIME)


def publisher(node, msg_type, topic: str, profile: QoSProfile, **kwargs):
    """``node.create_publisher`` with the parameter overrides of :data:`OVERRIDES`.

    rclpy writes the overridden policies into the profile it is given, so each endpoint gets
    its own copy: an override of one topic never leaks into another's profile."""
    return node.create_publisher(
        msg_type, topic, copy.copy(profile), qos_overriding_options=OVERRIDES, **kwargs
    )


def subscription(node, msg_type, topic: str, callback, profile: QoSProfile, **kwargs):
    """``node.create_subscription`` with the parameter overrides of :data:`OVERRIDES` (on a
    copy of ``profile``, as :func:`publisher`)."""
    return node.create_subscription(
        msg_type,
        topic,
        callback,
        copy.copy(profile),
        qos_overriding_options=OVERRIDES,
        **kwargs,
    )


def with_liveliness(profile: QoSProfile, lease_s: float) -> QoSProfile:
    """``profile`` with AUTOMATIC liveliness and a lease of ``lease_s`` [s] (> 0): for the
    agents' ``alive`` topic, whose liveliness tells the simulator that an agent's process is
    alive (``timing.failure: liveliness``).  The middleware asserts it from its own threads, so
    a planner busy for minutes stays alive; a killed or stopped process loses it within the
    lease.  A writer must offer a lease no longer than the reader asks for, or they do not
    match: both ends use the mission's ``timing.liveliness_lease_s``."""
    from rclpy.duration import Duration
    from rclpy.qos import LivelinessPolicy

    if not lease_s > 0:
        raise ValueError(f'lease_s must be > 0, got {lease_s!r}')
    return QoSProfile(
        history=profile.history,
        depth=profile.depth,
        reliability=profile.reliability,
        durability=profile.durability,
        liveliness=LivelinessPolicy.AUTOMATIC,
        liveliness_lease_duration=Duration(seconds=float(lease_s)),
    )
