# What an agent shares with its teammates each step (sent to the communication
# channel, which delivers it to every teammate after the mission's delay d).

std_msgs/Header header                      # stamp: simulated time of `step`
uint32 agent_id                             # sender
uint32 step                                 # decision step k of the sender
coopsearch_msgs/AgentState state            # sender's state at step k
coopsearch_msgs/SensorReading[] readings    # the sender's own readings taken at step k (usually one)
coopsearch_msgs/FoundTarget[] found         # targets the sender has declared found so far
geometry_msgs/Point[] intent                # sender's planned positions for steps k+1..k+T [m] (empty if not shared)
int8[] plan                                 # sender's chosen turns for steps k..k+T-1 (-1, 0, +1); plan[0] is executed at k
