cmake_minimum_required(VERSION 3.10)
project(morphwing_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/UnitState.msg"
  "msg/WingDeploymentState.msg"
  "msg/WingSpan.msg"
  "msg/LockStatus.msg"
  "msg/VehicleState.msg"
  "msg/Airdata.msg"
  "msg/LinkPeer.msg"
  "msg/LinkStatus.msg"
  "msg/MavlinkFrame.msg"
  "msg/StatusText.msg"
  "msg/LoadFactor.msg"
  "msg/OverloadEvent.msg"
  "srv/SetRate.srv"
  "srv/Seek.srv"
  DEPENDENCIES builtin_interfaces std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
