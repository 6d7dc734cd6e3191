<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>positioner_campaign</name>
  <version>0.1.0</version>
  <description>Monte-Carlo campaigns and gain tuning on the batch closed loop (simulator, pose estimator, controller cores) without rclpy, run by Dask.</description>
  <maintainer email="positioner@example.com">positioner team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>positioner_description</exec_depend>
  <exec_depend>positioner_sim</exec_depend>
  <exec_depend>positioner_control</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pandas</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- dask, distributed, pyarrow, optuna: ros2_ws/requirements-python.txt (PyPI) -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
