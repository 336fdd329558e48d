# A chapter 5 agent's action for one step (published on /agent_<id>/hex_action).

std_msgs/Header header          # stamp: simulated time of `step`
uint32 agent_id                 # 1-based
uint32 step                     # step k the action applies at (k -> k+1)

uint8 ACTION_FORWARD = 0        # move one cell along the heading (model B: F)
uint8 ACTION_LEFT = 1           # turn +60 degrees in place (model B: turn then move, LF)
uint8 ACTION_RIGHT = 2          # turn -60 degrees in place (model B: RF)
uint8 ACTION_STAY = 3           # wait (only while refuelling at the base)
uint8 action                    # one of ACTION_*
uint8 mode                      # HexStatus.MODE_* the agent decided in
uint32[] newly_found             # cells the agent declared holding a target at this step (p > threshold)
