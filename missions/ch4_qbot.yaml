# Thesis 4.3.4 (Figs 4-5 to 4-7): the QBot experiment.  3 m x 3 m, 100 x 100 cells of 3 cm;
# 3 virtual search vehicles (20 cm/s, decisions every 5 s: 1 m = 33.3 cells per step, O4-9);
# 10 service agents, the last 3 of them wheeled robots driven through `wmr_node` (dynamic
# feedback linearisation, 4-16); sigma 20 cm; the search starts at 30 s; snapshots at 30, 50,
# 65 and 80 s (L1715-L1728).
name: ch4-qbot
seed: 0
steps: 20
grid: {width: 100, height: 100, resolution_m: 0.03}
targets: {count: 3, region_size: 20, prior_mass: 1.0, virtual: true}
agents:
  count: 3
  speed: 33.333333333333336
  phi_deg: 15.0
  n_headings: 24
  start: [[0.5, 0.5, 3], [1.5, 0.5, 3], [0.5, 1.5, 3]]
sensor: {model: bernoulli, gamma: 0.9, epsilon: 0.1, footprint: 4}
belief: {scenario: 7, form: relative, threshold: 0.9}
planner: {kind: dp, T: 5, cooperation: geometric, K: 0.25, alpha: 0.0, beta: 0.5}
record: {belief_every: 1}
timing: {mode: lockstep, dt_s: 5.0}
coverage:
  service_count: 10
  kinds: [double_integrator, double_integrator, double_integrator, double_integrator,
          double_integrator, double_integrator, double_integrator, unicycle, unicycle, unicycle]
  k1: 1.0
  k2: 5.0
  sigma_m: 0.2               # L1717
  search_start_s: 30.0
  decision_period_s: 5.0
  dt_s: 0.1
  duration_s: 80.0
  metrics_period_s: 1.0
  # QBot limits are not in the thesis (O4-10): placeholders
  wmr: {xi0: 0.05, xi_min: 0.02, v_max: 0.5, w_max: 3.0, cmd_timeout_s: 0.3, substeps: 10}
