# What a chapter 5 agent tells its teammates in range after sensing (spec 2.4 step 2).
# Sent on /agent_<id>/hex_share; the simulator's channel filters it by the radio range
# (hex.comm_range) and drops or delays it (comms.drop, comms.delay) before delivery.

std_msgs/Header header          # stamp: simulated time of `step`
uint32 agent_id                 # sender, 1-based
uint32 step                     # step k at which it sensed
uint32 cell                     # sender's cell at step k
uint8 heading                   # 0..5
float64 fuel                    # sender's fuel
uint8 mode                      # HexStatus.MODE_*
uint32[] reading_cells          # cells the sender sensed at step k (its own cell)
bool[] reading_outcomes         # their outcomes, same order
uint32[] obstacles              # obstacle cells the sender newly saw at step k
