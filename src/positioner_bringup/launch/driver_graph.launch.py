"""Lab PC (system ROS 2 Jazzy): the real stage through the driver + estimator + controller.

    ros2 launch positioner_bringup driver_graph.launch.py backend:=nidaqmx \
        calibration_file:=/etc/positioner/calibration.yaml preset:=z_ramp bag:=runs/lab-z/bag \
        cpus:=3

The graph of ``positioner run PRESET --stage driver --clock realtime``, planned by the runner's
own code (``positioner_bringup.launch_plan``): the same nodes, params files, overrides, rate and
start order. The driver arms only once the controller's commands are steady, the trajectory
starts once the driver applies them; with a real backend (nidaqmx) the driver waits for the
operator (``ros2 lifecycle set /driver configure``, then ``activate``). ``ros2 launch ...
--show-args`` lists the arguments. Never imported by anything CI runs (launch is not on PyPI).
"""

from positioner_bringup.launch_description import graph_launch_description


def generate_launch_description():
    return graph_launch_description('driver')
