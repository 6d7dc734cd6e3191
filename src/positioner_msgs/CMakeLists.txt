cmake_minimum_required(VERSION 3.19)
project(positioner_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  msg/SensorReadings.msg
  msg/PlatenState.msg
  msg/Setpoint.msg
  msg/CoilCurrents.msg
  msg/ControllerStatus.msg
  msg/DriverStatus.msg
  srv/SaveAdaptation.srv
  srv/LoadAdaptation.srv
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
