# One service agent's coverage state at one control step (thesis 4.2, eqs. 4-3 to 4-5).
#
# Published by the service agent on <ns>/coverage_status with its command, for tools and
# viewers.

std_msgs/Header header            # stamp: simulated time of `tick`; frame_id: "map"
uint32 agent_id                   # this service agent (its namespace is /agent_<agent_id>)
uint32 tick                       # control step k
float64 mass                      # M_i of its local Voronoi cell (4-4) [density * m^2]
geometry_msgs/Point centroid      # C_i (4-5) [m], frame map; its own position when mass = 0
uint32 n_cells                    # grid cells in its local cell
float64 cost                      # H_i: the cell's share of (4-3) under its own density
uint32[] neighbour_ids            # service agents it heard
int32 map_step                    # search step of the maps behind its density (-1 = prior)
