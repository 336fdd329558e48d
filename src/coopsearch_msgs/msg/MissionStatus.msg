# The simulator's record of one mission step (one row of steps.csv).

std_msgs/Header header          # stamp: simulated time of `step`

uint8 STATE_WAITING = 0         # waiting for agents to come up
uint8 STATE_RUNNING = 1
uint8 STATE_FINISHED = 2        # all targets found
uint8 STATE_TIMED_OUT = 3       # step limit reached
uint8 STATE_ABORTED = 4         # stopped by the operator (/mission/abort) at `step`
uint8 STATE_RETURNING = 5       # recalled (/mission/recall): the agents fly to their starts
uint8 STATE_RECALLED = 6        # the recall is over: every agent home, or its step limit reached
# FINISHED, TIMED_OUT, ABORTED and RECALLED end a mission: the last status has one of them.

uint32 step                     # decision step k (state after the agents moved to k)
uint8 state                     # one of STATE_*
uint32 n_targets                # number of real targets
uint32 found_true               # targets declared found at their true cell so far
uint32 found_false              # targets declared found at a wrong cell so far
uint32 live_agents              # agents taking part at this step
uint32 positives                # detections reported by all sensors at this step
uint32 cells_sensed             # cells covered by all footprints at this step
uint32[] agent_ids              # per live agent, same order in the arrays below
float64[] x                     # agent positions [m]
float64[] y                     # [m]
int32[] heading_index           # headings as indices
