# Thesis 4.3.3 (Table 4-1, Figs 4-2 to 4-4): 3 search UAVs find 3 targets while 10 service
# quadrotors cover them by centroidal Voronoi control on double integrators.  1 km x 1 km,
# 100 x 100 cells of 10 m.  The service team spreads on the prior from t = 0; the search
# starts at 100 s (O4-3); H is reported at 0, 120, 160, 200 and 240 s.  `coopsearch experiment
# ch4-table41` repeats this with the communication ranges of the table.
name: ch4-table41
seed: 0
steps: 100
grid: {width: 100, height: 100, resolution_m: 10.0}
targets: {count: 3, region_size: 20, prior_mass: 1.0, virtual: true}
# fixed-wing UAVs from the south-west corner, heading north-east; straight, 15 deg left or
# right every 5 s, 2 cells (20 m) per decision (L1610, L1618)
agents:
  count: 3
  speed: 2.0
  phi_deg: 15.0
  n_headings: 24
  start: [[0.5, 0.5, 3], [1.5, 0.5, 3], [0.5, 1.5, 3]]
sensor: {model: bernoulli, gamma: 0.9, epsilon: 0.1, footprint: 4}
belief: {scenario: 7, form: relative, threshold: 0.9}
# "similar to 3.4.1.2" (L1618): geometric cooperation, T = 5, K = 0.25, beta = 0.5 cells (E23)
planner: {kind: dp, T: 5, cooperation: geometric, K: 0.25, alpha: 0.0, beta: 0.5}
record: {belief_every: 1}
timing: {mode: lockstep, dt_s: 5.0}
coverage:
  service_count: 10          # bases evenly spaced on the border (O4-1)
  k1: 1.0                    # k1' = k1 M = 1 (ERRATA 12)
  k2: 5.0
  normalised: true
  sigma_m: 70.0              # (4-15b), L1626
  range_m: 0.0               # no limit; the experiment varies it
  search_start_s: 100.0
  decision_period_s: 5.0
  dt_s: 0.1
  duration_s: 240.0
  metrics_period_s: 1.0
