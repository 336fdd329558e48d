# The teammates' shares the channel delivers to one chapter 5 agent for one step's decision.
# Published every step on /agent_<id>/hex_inbox, empty when nothing is due, so that an agent
# in lockstep knows when it has all its input for the step.

std_msgs/Header header                  # stamp: simulated time of `step`
uint32 agent_id                         # receiving agent, 1-based
uint32 step                             # the decision step the shares are for
coopsearch_msgs/HexShare[] messages     # sorted by (step, agent_id)
