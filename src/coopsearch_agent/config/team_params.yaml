# Parameters shared by every agent of a team (the /** wildcard matches every namespace):
#   ros2 run coopsearch_agent agent_node --ros-args -r __ns:=/agent_2 -p agent_id:=2 \
#       --params-file install/coopsearch_agent/share/coopsearch_agent/config/team_params.yaml
/**:
  ros__parameters:
    mission_file: missions/demo.yaml   # the mission the whole team runs (same file as the simulator)
    extra_subscribers: 0               # set to 1 when a recorder must see the first step
    exit_on_done: true                 # leave when the mission is over
