# The simulator's ground-truth record of one chapter 5 step (one row of steps.csv), on
# /metrics/hex: the world at the start of `step`, counters over everything before it, and the
# agents' declared finds scored against the true targets (O5-12).

std_msgs/Header header          # stamp: simulated time of `step`
uint32 step                     # step k (after the actions of step k-1 were applied)
uint32 found_true               # true target cells declared found on agent 1's map (O5-12)
uint32 found_false              # declared cells without a target on agent 1's map
uint32 found_true_union         # true target cells declared on any agent's map
uint32 found_false_union        # wrong cells declared on any agent's map
float64 uncertainty             # U(t): the reference uncertainty (5-1, true positions) over free cells
float64 uncertainty_all         # the same over every cell
float64 min_fuel                # smallest fuel over the team
uint32 fuel_outs                # actions refused for lack of fuel so far
uint32 off_grid                 # moves refused: off the grid
uint32 obstacle                 # moves refused: into an obstacle
uint32 collision                # moves refused: a shared cell or a swap
uint32 refused                  # every refused action so far, the three above included
uint32 refuel_entries           # REFUEL episodes begun so far
uint32 refuels                  # refuels completed so far
bool connected                  # the team's communication graph is connected at `step`
uint32 range_violations         # teammate pairs beyond hex.comm_range at `step`
uint32 shares_sent              # shares offered to the channel so far (per receiver)
uint32 shares_lost              # of them dropped or out of range
uint32 shares_refused           # shares of a wrong sender or step, never sent
uint32[] agent_ids              # 1-based, ascending; the arrays below in the same order
uint32[] cells                  # flat hex cells (row * width + col)
uint8[] headings                # 0..5
float64[] fuel                  # each agent's fuel (the simulator's, authoritative)
uint32[] refuel_left            # steps still to wait at the base (0: not refuelling)
