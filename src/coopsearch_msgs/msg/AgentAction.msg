# The action an agent chose at one step, and what it plans beyond it.

std_msgs/Header header              # stamp: simulated time of `step`
uint32 agent_id                     # 1-based id
uint32 step                         # decision step k the action applies from (k -> k+1)
int8 turn                           # -1 = turn by -phi (clockwise), 0 = straight, +1 = turn by +phi
float64 expected_gain               # planner's value of the chosen plan [expected targets or uncertainty]
int8[] plan                         # the chosen T-step plan (turns), plan[0] == turn
geometry_msgs/Point[] plan_positions  # the positions the plan visits at steps k+1..k+T [m]
coopsearch_msgs/FoundTarget[] newly_found   # targets declared found at this step
float64 decision_time_s             # wall time spent planning [s] (diagnostic only)
