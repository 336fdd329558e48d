# One chapter 5 agent's view after deciding a step: its mode, its region and its maps' totals
# (published on /agent_<id>/hex_status, for tools and viewers).

std_msgs/Header header          # stamp: simulated time of `step`; frame_id: "map"
uint32 agent_id                 # 1-based
uint32 step                     # step k

uint8 MODE_NORMAL = 0           # the multi-objective DP (5-5)-(5-7)
uint8 MODE_REFUEL = 1           # going home (5-8)-(5-11)
uint8 MODE_REFUELLING = 2       # waiting at the base
uint8 mode                      # one of MODE_*
float64 fuel                    # the agent's fuel
float64 plan_value              # J of the chosen plan (5-7)
uint8[] plan                    # the chosen action sequence (HexAction.ACTION_*), plan[0] applied at k
uint32[] region_cells           # the cells of its limited-range region V_i^r, ascending
float64 coverage_cost           # its term of H (5-3): sum over its region of |q - p_i| phi(q)
float64 total_uncertainty       # sum of its uncertainty map (5-1)
uint32[] found_cells            # cells it has declared holding a target (p > threshold), ascending
uint32 known_obstacles          # obstacle cells on its occupancy map
