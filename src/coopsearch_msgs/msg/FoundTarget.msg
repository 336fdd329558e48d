# A target an agent declares found: its map passed the detection threshold.

uint32 target_id    # 1-based index of the target map (the virtual target is never declared)
uint32 cell         # flat row-major cell index of the arg-max of the target's map
float64 probability # posterior probability at that cell when declared, in [0, 1]
uint32 step         # decision step at which it was declared
uint32 agent_id     # the agent that declared it
