# The kinematic state of one search agent at one decision step.
#
# Published by the simulator (ground truth, on <ns>/sim/state) and by each agent
# (its own estimate, on <ns>/state). Positions are in the `map` frame, whose origin
# is the corner of grid cell (row 0, col 0); x runs along columns, y along rows.

std_msgs/Header header      # stamp: simulated time of `step`; frame_id: "map"

uint8 MODE_STARTING = 0     # node up, waiting for its first input
uint8 MODE_READY = 1        # matched with the simulator, waiting for the mission start
uint8 MODE_SEARCHING = 2    # taking part in the mission
uint8 MODE_DONE = 3         # mission over (all targets found or step limit)
uint8 MODE_FAILED = 4       # declared dead (timeout) or out of service

uint32 agent_id             # 1-based id; the node's namespace is /agent_<agent_id>
uint32 step                 # decision step k this state belongs to (0 = start)
geometry_msgs/Pose2D pose   # x, y [grid cells * resolution = m]; theta = heading [rad], CCW from +x
int32 heading_index         # heading as an index into n_headings equally spaced headings (theta = index * 2 pi / n)
float64 speed               # distance covered per step [m/step]
uint8 mode                  # one of MODE_*
