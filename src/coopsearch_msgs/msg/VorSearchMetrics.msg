# The simulator's ground truth of one chapter 6 scan (one row of steps.csv), on
# /metrics/vorsearch (reliable, transient local): the reference uncertainty after the scan from
# the true positions of step k (6-5), its error E (O6-2), the team's spacing (O6-9) and the wall
# clamps of the move into step k (O6-7).  The agents' commands of step k follow it.

std_msgs/Header header          # stamp: simulated time t_k = step * dt_s; frame_id: "map"
uint32 step                     # scan k (0 = the start positions)
float64 error                   # E = sum over the cells of max(0, phi - phi*) (O6-2) [phi]
float64 error0                  # E of the prior, before the first scan [phi]
float64 error_fraction          # E / E0 (0 when E0 = 0)
float64 phi_min                 # smallest phi over the cells after the scan (>= 0) [phi]
float64 min_distance            # smallest distance between two agents [m]; +inf for one agent
uint32 collisions               # pairs at d <= 2 r_o at this scan (O6-9)
uint32 clamps                   # coordinates clamped onto a wall moving into scan k (0 at k = 0)
uint32 clamps_total             # clamped coordinates so far
bool done                       # E = 0 or the cap vorsearch.cap_s: no command follows this scan
uint32[] agent_ids              # 1-based, ascending; the arrays below in the same order
float64[] x                     # positions p_i [m], frame map
float64[] y                     # [m]
float64[] vx                    # velocities p_i' [m/s], frame map
float64[] vy                    # [m/s]
