# The prior uncertainty density phi_0 of a chapter 6 mission (spec 3.1, 3.4, O6-3), on
# /vorsearch/prior (reliable, transient local: latched), published once by the simulator before
# step 0.  Every agent starts its own copy of phi from it, as the simulator's reference does.

std_msgs/Header header          # stamp: 0 (before the first scan); frame_id: "map"
string scenario                 # 'uniform' (scenario 1) or 'gaussians' (scenario 2)
uint32 rows                     # cells along y
uint32 cols                     # cells along x
float64 cell_m                  # cell side h [m]: cell (r, c) is [c h, (c+1) h] x [r h, (r+1) h]
float64 phi_star                # the accepted uncertainty per cell (6-23) [phi]
float64[] phi                   # rows * cols values >= 0, row-major (r * cols + c) [phi per cell]
geometry_msgs/Point[] centres   # scenario 2's Gaussian centres [m], frame map (else empty)
