# A small, fast chapter 6 example (thesis 6.4, scenario 1 scaled down): three double
# integrators clear the uncertainty of a 3 x 3 m room with limited-range sensors (r_gamma 1 m),
# each steering to the centroid of its limited-range Voronoi cell, switching to the most
# uncertain point of its cell when its disc is clean (the latched switch of spec 3.3), and kept
# apart by the collision potential (r_o 0.5 m).  phi = 1 per 0.1 m cell as in L2315; random safe
# starts (O6-5); E reaches 0 at about 35 s.  The thesis's own set-up (10 x 10 m, 3 and 5 agents,
# 50 runs) is `coopsearch experiment ch6-uniform` / `ch6-gaussian`.
#
#   coopsearch run missions/ch6_demo.yaml --out runs/ch6-run        # one process, about 1 s
#   coopsearch launch missions/ch6_demo.yaml --out runs/ch6-launch  # the ROS 2 nodes, recorded
name: ch6-demo
seed: 0
agents: {count: 3}
timing: {mode: lockstep}
vorsearch:
  enabled: true
  width_m: 3.0                  # Q = [0, 3] x [0, 3] m
  height_m: 3.0
  cell_m: 0.1                   # 30 x 30 cells (L2309)
  r_o_m: 0.5                    # safety radius (L2311)
  r_gamma_m: 1.0                # sensing radius (L2311)
  gamma0: 0.9                   # mu0 = 0.8 /m^2 (L2313)
  phi_star: 0.1                 # accepted uncertainty per cell (L2313)
  k_c: 0.5                      # gains of (6-34) and (6-35) (L2313)
  k_p: 2.5
  k_u: 0.5
  u_max: 0.5                    # |u| <= 0.5 m/s^2 (L2361)
  mass_scale: 10.0              # O6-1, E44
  latch: true                   # E41
  conflict: random              # O6-6
  scenario: uniform             # scenario 1: no prior knowledge
  total: 900.0                  # phi = 1 per cell (L2315)
  starts: random                # safe random starts, pairs > 2 r_o apart (O6-5)
  cap_s: 60.0                   # the run stops earlier, at E = 0 (O6-8)
  dt_s: 0.1                     # control and scan period (L2313)
