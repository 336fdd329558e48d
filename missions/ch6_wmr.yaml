# Chapter 6 on wheeled robots (issue 10: "one variant runs 3 robots through wmr_node"): the
# ch6_demo.yaml search (a 3 x 3 m room, limited-range sensors r_gamma 1 m, the latched switch
# of spec 3.3, the collision potential r_o 0.5 m) with three unicycles instead of double
# integrators.  Each agent's double-integrator command goes through chapter 4's dynamic
# feedback linearisation (4-16)*: in a launch a wmr_node per robot turns accel_cmd into
# `substeps` cmd_vel (v, w) substeps per 0.1 s step, which the simulator integrates exactly
# along their arcs; `coopsearch run` steps the same DflController in process, so both write
# the same files.  The robots start at rest facing the room's centre; one that runs into a
# wall is clamped onto it with its heading and speed kept (O6-7 for a unicycle: see
# coopsearch_sim/core/vorsearch_world.py).  E reaches 0 at 39.4 s (35.2 s as double integrators).
#
#   coopsearch run missions/ch6_wmr.yaml --out runs/ch6-wmr-run        # one process
#   coopsearch launch missions/ch6_wmr.yaml --out runs/ch6-wmr-launch  # + 3 wmr_node, recorded
name: ch6-wmr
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
  kinds: [unicycle, unicycle, unicycle]
  wmr:                          # the DFL compensator (4-16)* (O4-10; QBot-like placeholders)
    xi0: 0.05                   # initial xi = v [m/s] (w divides by it)
    xi_min: 0.02                # floor of |xi| in the divisor [m/s]
    v_max: 0.5                  # [m/s]
    w_max: 3.0                  # [rad/s]
    cmd_timeout_s: 0.3          # [s], >= dt_s
    substeps: 10                # cmd_vel substeps per 0.1 s step
