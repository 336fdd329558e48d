# What one agent's sensor reported during one step.
#
# The footprint is the set of grid cells the sensor covered while moving from step
# k-1 to step k (the start cell block at k = 0). Cells are flat, row-major indices
# into the mission grid: index = row * width + col, 0 <= index < width * height.

std_msgs/Header header          # stamp: simulated time of `step`; frame_id: "map"

uint8 KIND_PER_CELL = 0         # one outcome per cell (multi-sensor model): len(outcomes) == len(cells)
uint8 KIND_WHOLE_FOOTPRINT = 1  # one outcome for the whole footprint (single-sensor model): len(outcomes) == 1

uint32 agent_id                 # 1-based id of the agent that carries the sensor
uint32 step                     # decision step k
uint64 seq                      # per-agent sequence number, strictly increasing; duplicates and stale values are dropped
geometry_msgs/Pose2D sensor_pose  # sensor position [m] and heading [rad] in `map` at step k
uint8 kind                      # KIND_PER_CELL or KIND_WHOLE_FOOTPRINT
uint32[] cells                  # footprint cells, flat row-major indices, sorted ascending, no duplicates
uint8[] outcomes                # 0 = no detection, 1 = detection; for classifying sensors the class: 0 = none, c = target type c (1..m)
