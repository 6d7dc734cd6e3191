<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>positioner_bringup</name>
  <version>0.1.0</version>
  <description>Bring-up of the positioner graph: the positioner CLI, configs, launch files, process harness, bags.</description>
  <maintainer email="positioner@example.com">positioner team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>positioner_msgs</exec_depend>
  <exec_depend>positioner_description</exec_depend>
  <exec_depend>positioner_analysis</exec_depend>
  <exec_depend>positioner_bag</exec_depend>
  <exec_depend>positioner_runtime</exec_depend>
  <exec_depend>positioner_sim</exec_depend>
  <exec_depend>positioner_control</exec_depend>
  <exec_depend>positioner_driver</exec_depend>
  <exec_depend>positioner_campaign</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
