# What a mission needs to be replayed and re-analysed, for the standalone recorder:
#   recorder_node --ros-args -p output:=bags/run1 -p config:=<this file>
# (readings, shares, actions and states every step; maps at the agents' snapshot rate)
topics:
  - /mission/status
  - /mission/targets
  - /clock
  - {name: /agent_1/state, type: coopsearch_msgs/msg/AgentState}
  - /agent_1/sim/reading
  - /agent_1/action
  - /agent_1/belief
  - /agent_1/plan
