# Thesis section 3.4.1.2 (Figures 3-3 to 3-5): geometric cooperation on an 80x80 terrain.
# Three targets in random 15x15 uncertainty regions plus the virtual target, three agents with a
# 2x2 footprint, gamma 0.9, epsilon 0.05, threshold 0.9, 25 steps, turns of +-45 degrees, speed 3,
# horizon T = 4, K = 0.25, beta_tau = 0.5. Set planner.cooperation: none for the baseline.
name: ch3-geometric
seed: 0
steps: 25
grid: {width: 80, height: 80}
targets: {count: 3, region_size: 15, virtual: true}
agents: {count: 3, speed: 3.0, phi_deg: 45.0, n_headings: 8,
         start: [[38.5, 0.5, 2], [40.5, 0.5, 2], [42.5, 0.5, 2]]}   # not given in the thesis: together, heading north
sensor: {gamma: 0.9, epsilon: 0.05, footprint: 2}
belief: {scenario: 7, form: relative, threshold: 0.9}
planner: {kind: dp, T: 4, cooperation: geometric, K: 0.25, alpha: 0.0, beta: 0.5, lambda: 1.0}
