# Thesis section 3.5 in the 20x20 setting of 3.4.2.2: a communication delay of d steps between
# agents, here geometric with the known-delay compensation (3-23 to 3-25). The experiment
# ch3-delay-probabilistic (Figure 3-19) runs it with probabilistic cooperation and d = 0, 4;
# the geometric delay experiment ch3-delay (Figures 3-16 to 3-18) uses ch3_geometric.yaml.
# Vary comms.delay, planner.cooperation and planner.delay_compensation (none, known, estimated).
name: ch3-delay
seed: 0
steps: 30
grid: {width: 20, height: 20}
targets: {count: 4, region_size: 5, virtual: true}
agents: {count: 3, speed: 1.0, phi_deg: 22.5, n_headings: 16,
         start: [[0.5, 0.5, 2], [1.5, 0.5, 2], [0.5, 1.5, 2]]}
sensor: {gamma: 0.9, epsilon: 0.1, footprint: 2}
belief: {scenario: 7, form: relative, threshold: 0.9}
planner: {kind: dp, T: 5, cooperation: geometric, K: 0.25, beta: 0.5, delay_compensation: known}
comms: {delay: 2}
