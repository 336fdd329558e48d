# What the simulator tells one chapter 5 agent at the start of a step (thesis 5.5, spec 2.4
# step 1): its authoritative state on the hex grid and what it senses there.
#
# Hex cells are flat indices `row * width + col` of the odd-r offset grid of the mission
# (width = grid.width); headings are 0..5, heading h pointing 60*h degrees counter-clockwise
# from east in frame `map`.  Published on /agent_<id>/hex_observation, once per step.

std_msgs/Header header          # stamp: simulated time of `step`; frame_id: "map"
uint32 agent_id                 # 1-based
uint32 step                     # step k
uint32 cell                     # the agent's cell
uint8 heading                   # 0..5
float64 fuel                    # fuel left, in action costs (a move costs 1, a turn 0.5)
uint32 refuel_left              # steps still to wait at the base (0: not refuelling)
bool outcome                    # the target sensor's reading of `cell` (true: detection)
int32 front_cell                # the cell one step along the heading, -1 off the grid
bool front_blocked              # an obstacle (or the grid's edge) is in front
