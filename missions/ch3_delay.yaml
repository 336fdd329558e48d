# Thesis section 3.5 (Figures 3-16 to 3-19): a known communication delay of d steps between agents,
# with geometric compensation (3-23 to 3-25). Vary comms.delay (0, 2, 4), planner.cooperation
# (geometric, probabilistic) and planner.delay_compensation (none, known, estimated).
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
