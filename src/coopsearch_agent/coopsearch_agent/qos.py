"""Named QoS profiles for every coopsearch topic, chosen on purpose.

* ``STEP``: lockstep inputs and outputs (readings, shares, actions, states,
  status).  Reliable, because a lost reading changes the map and a lost action
  stalls the lockstep; transient-local with a modest depth, so a reader that
  matches a moment after the writer published still receives the step.
* ``LATCHED``: map snapshots and the ground truth: the last value matters.
* ``CLOCK``: /clock as rosgraph_msgs expects it (best effort is the ROS default
  for high-rate clocks, but at our step rates reliable costs nothing).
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

PROFILES = {'step': STEP, 'latched': LATCHED, 'clock': CLOCK}
