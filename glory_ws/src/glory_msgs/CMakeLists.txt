cmake_minimum_required(VERSION 3.19)
project(glory_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(nav_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/MotorCommand.msg"
  "msg/WeightState.msg"
  "msg/PlannerStatus.msg"
  "msg/TrackerStatus.msg"
  "msg/StopSequence.msg"
  "msg/Reservation.msg"
  "action/NavigateToPose.action"
  "action/FollowWaypoints.action"
  "action/FollowPath.action"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs nav_msgs action_msgs
)

# Wheels of ROS 2 from PyPI carry the wheel builder's include paths in their exported
# Python targets. This rewrites only paths that do not exist here; on a normal ROS
# install nothing matches and it does nothing.
include(cmake/fix_pypi_wheel_includes.cmake)
glory_fix_pypi_wheel_includes()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
