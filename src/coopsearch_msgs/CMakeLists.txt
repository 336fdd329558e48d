cmake_minimum_required(VERSION 3.16)
project(coopsearch_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

set(msg_files
  "msg/AgentState.msg"
  "msg/SensorReading.msg"
  "msg/FoundTarget.msg"
  "msg/TeamShare.msg"
  "msg/TeamInbox.msg"
  "msg/BeliefMap.msg"
  "msg/AgentAction.msg"
  "msg/MissionStatus.msg"
  "msg/CoverageTick.msg"
  "msg/CoverageStatus.msg"
  "msg/CoverageMetrics.msg"
  "msg/HexObservation.msg"
  "msg/HexShare.msg"
  "msg/HexInbox.msg"
  "msg/HexAction.msg"
  "msg/HexStatus.msg"
  "msg/HexMetrics.msg"
  "msg/VorSearchStatus.msg"
  "msg/VorSearchMetrics.msg"
  "msg/VorSearchPrior.msg"
)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${msg_files}
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
