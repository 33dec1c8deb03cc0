cmake_minimum_required(VERSION 3.16)
project(rf_msgs)

include(${CMAKE_CURRENT_SOURCE_DIR}/cmake/pypi_ros.cmake)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
pypi_ros_fix_python_includes(builtin_interfaces std_msgs geometry_msgs service_msgs)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Wifi.msg"
  "msg/Bearing.msg"
  "msg/Station.msg"
  "msg/AccessPoints.msg"
  "msg/AccessPointEstimate.msg"
  "msg/AccessPointMap.msg"
  "msg/BearingQuality.msg"
  "msg/UwbCir.msg"
  "msg/UwbRange.msg"
  "msg/Wall.msg"
  "msg/WallMap.msg"
  DEPENDENCIES std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
