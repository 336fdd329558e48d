# Thesis 6.4, scenario 2 (Figs 6-8 to 6-13, L2355-L2395): three uncertainty centres uniform in
# the 10 m x 10 m room, phi = sum_j exp(-|q - c_j|^2 / 2 sigma^2) / (sigma sqrt(2 pi)) with
# sigma = 1.5 m, scaled to sum_cells phi = 10000 (E43, O6-3); the team starts at the
# bottom-left corner on a 1.1 m grid from (0.5, 0.5) (spec 3.5: safe, > 2 r_o, but INSIDE the
# repulsion band 2 r_gamma = 2 m).  `coopsearch experiment ch6-gaussian` also runs the corner
# starts spaced 2.2 m along the two walls ('corner_spaced', O6-5) and reports the two apart.
# Everything else as missions/ch6_uniform.yaml.
name: ch6-gaussian
seed: 0
steps: 4000                              # = cap_s / dt_s (the chapter 6 run stops on cap_s)
agents: {count: 3}
vorsearch:
  enabled: true
  width_m: 10.0                          # L2311
  height_m: 10.0
  cell_m: 0.1
  r_o_m: 0.5                             # L2311
  r_gamma_m: 1.0
  gamma0: 0.9                            # L2313
  phi_star: 0.1
  k_c: 0.5                               # L2313
  k_p: 2.5
  k_u: 0.5
  k_c_prime: 0.5
  k_p_prime: 2.5
  k_u_prime: 0.5
  u_max: 0.5                             # L2361
  mass_scale: 10.0                       # O6-1, E44
  u_tol: 0.01                            # O6-4
  v_tol: 0.01
  e_tol: 0.0
  latch: true                            # E41
  conflict: random                       # O6-6
  scenario: gaussians
  sigma_m: 1.5                           # L2357
  n_centres: 3
  total: 10000.0                         # O6-3
  starts: corner                         # O6-5, spec 3.5
  corner_m: 0.5
  corner_spacing_m: 1.1
  spaced_spacing_m: 2.2                  # for 'corner_spaced' (>= 2 r_gamma)
  cap_s: 400.0                           # O6-8
  dt_s: 0.1
