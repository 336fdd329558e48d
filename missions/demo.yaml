# The demo: three agents search a 40x40 terrain for three targets (thesis chapter 3 setting,
# scaled down so it finishes in seconds). Every key is documented in README.md.
name: demo
seed: 3
steps: 80
grid: {width: 40, height: 40, resolution_m: 1.0}
targets: {count: 3, region_size: 10, prior_mass: 1.0, virtual: true}
agents: {count: 3, speed: 3.0, phi_deg: 45.0, n_headings: 8}
sensor: {model: bernoulli, gamma: 0.9, epsilon: 0.05, footprint: 2}
belief: {scenario: 7, form: relative, threshold: 0.9}
planner: {kind: dp, T: 4, cooperation: geometric, K: 0.25, alpha: 0.0, beta: 0.5}
comms: {delay: 0, drop: 0.0, range_m: 0.0}
record: {belief_every: 5}
timing: {mode: lockstep, dt_s: 1.0}
