# What an agent shares with its teammates each step (sent to the communication
# channel, which delivers it to every teammate after the mission's delay d).

std_msgs/Header header                      # stamp: simulated time of `step`
uint32 agent_id                             # sender
uint32 step                                 # decision step k of the sender
coopsearch_msgs/AgentState state            # sender's state at step k
coopsearch_msgs/SensorReading[] readings    # the sender's own readings taken at step k (usually one), then any it resends (digest below)
coopsearch_msgs/FoundTarget[] found         # targets the sender has declared found so far
geometry_msgs/Point[] intent                # sender's planned positions for steps k+1..k+T [m] (empty if not shared)
int8[] plan                                 # sender's chosen turns for steps k..k+T-1 (-1, 0, +1); plan[0] is executed at k
# The readings the sender has fused, as ranges of sequence numbers (anti-entropy, comms.resync):
# range r holds the seqs digest_lo[r]..digest_hi[r] of agent digest_agent[r]; by agent, then
# ascending.  Teammates resend in their next shares (in `readings`) what it lacks.  Empty when
# the mission does not resync.
uint32[] digest_agent                       # per range: the agent whose readings it counts
uint64[] digest_lo                          # per range: its first sequence number
uint64[] digest_hi                          # per range: its last sequence number (>= digest_lo)
