<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>positioner_runtime</name>
  <version>0.1.0</version>
  <description>Shared runtime plumbing of the positioner nodes: the parameter schema (ParameterSpec) and its rclpy descriptors, QoS profiles from the topic table, the one executor and spin-until-shutdown loop, realtime scheduling, CPU affinity, numba JIT.</description>
  <maintainer email="positioner@example.com">positioner team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>positioner_description</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
