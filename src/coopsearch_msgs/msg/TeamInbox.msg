# The teammates' shares the communication channel delivers to one agent at one step.
# Published every step, empty when nothing is due, so that an agent in lockstep
# knows when it has all its input for the step.

std_msgs/Header header                  # stamp: simulated time of `step`
uint32 agent_id                         # receiving agent
uint32 step                             # delivery step
coopsearch_msgs/TeamShare[] messages    # sorted by (step, agent_id)
