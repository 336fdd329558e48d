# Thesis 6.4, scenario 1 (Figs 6-2 to 6-7, L2309-L2353): a 10 m x 10 m room of 100 x 100 cells
# of 0.1 m, no prior (phi = 1 per cell: the total 10000 of L2315, E0 = 9000 at phi* = 0.1),
# agents from random starts with every pair more than 2 r_o apart (O6-5), double integrators
# at rest (O6-10).  `coopsearch experiment ch6-uniform` runs 3 and 5 agents, 50 seeds each.
# Mass unit (E44, O6-1): M' = mass_scale * sum phi A_c; 10 is the only scale found to match the
# thesis's claims (1 and 100 are the sensitivity).  Latch, tolerances and the random conflict
# redraw as spec 3.5 (O6-4, O6-6); stop at E = 0 or at the 400 s cap (O6-8).
name: ch6-uniform
seed: 0
steps: 4000                              # = cap_s / dt_s (the chapter 6 run stops on cap_s)
agents: {count: 3}
vorsearch:
  enabled: true
  width_m: 10.0                          # L2311
  height_m: 10.0
  cell_m: 0.1
  r_o_m: 0.5                             # safety disc (L2311)
  r_gamma_m: 1.0                         # sensing radius (L2311)
  gamma0: 0.9                            # mu0 = 0.8 /m^2 (L2313)
  phi_star: 0.1                          # L2313
  k_c: 0.5                               # gains of (6-34) and (6-35), L2313
  k_p: 2.5
  k_u: 0.5
  k_c_prime: 0.5
  k_p_prime: 2.5
  k_u_prime: 0.5
  u_max: 0.5                             # |u| <= 0.5 m/s^2, the vector scaled (L2361)
  mass_scale: 10.0                       # O6-1, E44
  u_tol: 0.01                            # O6-4
  v_tol: 0.01
  e_tol: 0.0                             # e_tol > 0 never lets E reach 0 (spec 3.5)
  latch: true                            # E41
  conflict: random                       # O6-6
  scenario: uniform
  total: 10000.0                         # L2315
  starts: random                         # O6-5
  cap_s: 400.0                           # O6-8
  dt_s: 0.1                              # L2309
