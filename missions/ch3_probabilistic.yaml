# Thesis section 3.4.2.2 (Figures 3-7 to 3-10, Table 3-1): probabilistic cooperation on a 20x20
# terrain. Four targets in random 5x5 regions plus the virtual target, three UAVs from the
# south-west corner, 2x2 footprint, gamma 0.9, epsilon 0.1, threshold 0.9, turns of +-22.5 degrees
# (16 headings), speed 1, horizon T = 5, at most 30 steps.
name: ch3-probabilistic
seed: 0
steps: 30
grid: {width: 20, height: 20}
targets: {count: 4, region_size: 5, virtual: true}
# all three start from the south-west corner (3.4.2.2), one pose, heading north-east
agents: {count: 3, speed: 1.0, phi_deg: 22.5, n_headings: 16,
         start: [[0.5, 0.5, 2], [0.5, 0.5, 2], [0.5, 0.5, 2]]}
sensor: {gamma: 0.9, epsilon: 0.1, footprint: 2}
belief: {scenario: 7, form: relative, threshold: 0.9}
# decision_order: sequential is ours: agents in one pose take identical decisions when they
# decide at once (the discounts are symmetric) and stay stacked; the thesis's agents parted, as
# a loop over the agents, each seeing its predecessors' choices of the step, would make them
planner: {kind: dp, T: 5, cooperation: probabilistic, K: 0.25, beta: 0.5,
          decision_order: sequential}
