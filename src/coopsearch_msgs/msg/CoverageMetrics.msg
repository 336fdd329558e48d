# The simulator's view of a chapter 4 mission at one control step (ground truth).
#
# Published on /metrics/coverage every coverage.metrics_period_s and at the end.

std_msgs/Header header            # stamp: simulated time; frame_id: "map"
uint32 tick                       # control step k
uint32 search_step                # search steps done so far
float64 cost_exact                # H (4-3) of the true Voronoi partition of every service agent, exact density of the real targets (L1647)
uint32 found_true                 # targets declared at their true cell
uint32 found_false                # declarations at a wrong cell
uint32[] agent_ids                # service agents, ascending
float64[] x_m                     # their positions [m], frame map, same order
float64[] y_m                     # [m], frame map, same order
