"""Named QoS profiles for every coopsearch topic, chosen on purpose.

* ``STEP``: lockstep inputs and outputs (readings, shares, actions, states,
  status).  Reliable, because a lost reading changes the map and a lost action
  stalls the lockstep; transient-local with a modest depth, so a reader that
  matches a moment after the writer published still receives the step.
* ``LATCHED``: map snapshots and the ground truth: the last value matters.
* ``CLOCK``: /clock as rosgraph_msgs expects it (best effort is the ROS default
  for high-rate clocks, but at our step rates reliable costs nothing).
* ``ODOM``: a robot base's odometry, as the WMR node reads it.  Best effort and
  volatile: a best-effort reader matches a best-effort writer (what many bases
  publish, like sensor data) as well as a reliable one, and a volatile reader
  matches any durability; a reliable reader would never hear a best-effort base.
  The node can override reliability and depth (in lockstep under the simulator,
  where a lost odometry message stalls the step, use reliable).
* ``COMMAND``: ``accel_cmd`` and ``cmd_vel``.  Reliable, because a lost command
  stalls the lockstep; volatile, so that a late joiner never acts on an old
  command (a transient-local writer such as the agents' ``STEP`` still matches),
  and it matches the ``diff_drive_controller`` cmd_vel subscription (reliable,
  volatile).  The depth holds a whole lockstep batch of ``cmd_vel`` substeps.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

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

PROFILES = {
    'step': STEP,
    'latched': LATCHED,
    'clock': CLOCK,
    'odom': ODOM,
    'command': COMMAND,
}


def with_liveliness(profile: QoSProfile, lease_s: float) -> QoSProfile:
    """``profile`` with AUTOMATIC liveliness and a lease of ``lease_s`` [s] (> 0): for the
    agents' ``action`` topic, whose liveliness tells the simulator that an agent's process is
    alive (``timing.failure: liveliness``).  The middleware asserts it from its own threads, so
    a planner busy for minutes stays alive; a killed or stopped process loses it within the
    lease.  A writer must offer a lease no longer than the reader asks for, or they do not
    match: every publisher of ``action`` uses the mission's ``timing.liveliness_lease_s``."""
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
