"""Lab PC (system ROS 2 Jazzy): the simulated stage + pose_estimator + controller + trajectory.

    ros2 launch positioner_bringup sim_graph.launch.py preset:=y_sine controller:=asmc \
        clock_mode:=lockstep bag:=runs/manual-y_sine/bag

The graph of ``positioner run PRESET --stage sim``, planned by the runner's own code
(``positioner_bringup.launch_plan``): the same nodes, params files, overrides and start order;
the launch ends when the sim has run the duration. ``ros2 launch ... --show-args`` lists the
arguments. Never imported by anything CI runs (launch is not on PyPI).
"""

from positioner_bringup.launch_description import graph_launch_description


def generate_launch_description():
    return graph_launch_description('sim')
