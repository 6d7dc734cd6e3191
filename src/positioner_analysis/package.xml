<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>positioner_analysis</name>
  <version>0.1.0</version>
  <description>Analysis of recorded runs without rclpy: loading a bag into arrays, the metrics of the paper experiments, plots, reports, exports.</description>
  <maintainer email="positioner@example.com">positioner team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>positioner_description</exec_depend>
  <exec_depend>positioner_bag</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
