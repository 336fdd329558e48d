# Thesis 5.5, Fig 5-12: three agents search and cover a 30 x 30 hex grid with fuel 1000 and no
# refuelling (L1991); `coopsearch experiment ch5-comm` runs it with (i) no communication limit
# (this file), (ii) hex.comm_range 20 with the range constraint 'all' in the DP (5-6; it also
# holds the range through the simultaneous moves, beyond the thesis; 'all_printed' is (5-6) as
# printed, docs/models.md), (iii) comm_range 20 without it (messages out of range dropped,
# O5-13), and (iv) one agent, over the three structures.  Everything else is
# missions/ch5_refuel.yaml.
name: ch5-comm
seed: 0
steps: 300
grid: {width: 30, height: 30, resolution_m: 1.0}
targets: {count: 4}                      # indistinguishable, number unknown (L1948)
agents: {count: 3}                       # start at their bases (E26)
sensor: {model: bernoulli, gamma: 0.9, epsilon: 0.1, footprint: 1}
belief: {scenario: 1, threshold: 0.9}    # found: p > 0.9 strictly (E47)
planner: {kind: dp, T: 4, lambda: 1.0}   # look-ahead 4 (L1958)
comms: {delay: 0, drop: 0.0}
timing: {mode: lockstep, dt_s: 1.0}
hex:
  enabled: true
  action_model: A                        # F 1, L/R 0.5 (L1946, O5-5)
  structure: open
  zeta0: 1.0                             # (5-1): mu 0.5, eta 1.01 (L1948)
  mu: 0.5
  eta: 1.01
  sigma: 4.0                             # coverage kernel (L1952)
  w_e: 0.9                               # (5-4) weights (L1962)
  w_c: 0.1
  coverage_term: normalised              # E31, O5-8
  vor_w_e: 0.0                           # pure fuel partition (O5-6)
  vor_w_f: 1.0
  region_actions: 4                      # cells reachable in <= 4 actions (E33, O5-4)
  fuel: 1000.0                           # never runs out in 300 steps (O5-3)
  refuelling: false
  mu_f: 1.2
  refuel_steps: 5
  fuel_estimate: exact                   # O5-10
  comm_range: 0.0                        # no limit (variant i)
  comm_constraint: none
