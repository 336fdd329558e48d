# What the simulator tells one service agent at one control step of a chapter 4 mission,
# besides its odometry: which maps to use and which service agents it hears.
#
# Published on <ns>/coverage/tick (reliable, transient local) once per control step, after
# the step's search decision. The agent computes its command only when it holds this, its
# odometry stamped header.stamp, and (map_step >= 0) the snapshot of search agent map_source
# at search step map_step.

std_msgs/Header header            # stamp: simulated time t_k = tick * dt; frame_id: "map"
uint32 tick                       # control step k (0 = start)
int32 map_step                    # search step of the snapshot to use; -1 = the prior maps
uint32 map_source                 # agent id of the search agent whose snapshot to use (0 = none)
uint32[] heard_ids                # the service agents this one hears now (ascending)
geometry_msgs/Point[] heard_positions   # their positions [m], frame map (z unused), same order
