"""Lab PC (system ROS 2 Jazzy): the real stage through the driver + estimator + controller.

    ros2 launch positioner_bringup driver_graph.launch.py backend:=nidaqmx \
        calibration_file:=/etc/positioner/calibration.yaml preset:=z_ramp bag:=runs/lab-z/bag \
        cpus:=3

Wall clock only (the driver's DAQ sample clock paces the loop). Uses the same params files
(share/positioner_bringup/config/<node>.yaml) as the ``positioner`` runner. Never imported
by anything CI runs (launch is not on PyPI).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

from positioner_bringup.graph import RECORDED_TOPICS

RECORDED = list(RECORDED_TOPICS)  # what the positioner runner records, defined once


def _config(name):
    return os.path.join(
        get_package_share_directory('positioner_bringup'), 'config', f'{name}.yaml'
    )


def generate_launch_description():
    # a string even when it looks like a number ('3') or is empty
    cpus = {'cpu_affinity': ParameterValue(LaunchConfiguration('cpus'), value_type=str)}
    return LaunchDescription(
        [
            DeclareLaunchArgument('backend', default_value='sim', description='sim | nidaqmx'),
            DeclareLaunchArgument(
                'calibration_file',
                default_value='',
                description="calibration YAML; '' = shipped sim calibration",
            ),
            DeclareLaunchArgument(
                'preset',
                default_value='z_ramp',
                description='paper experiment: z_ramp | y_sine | spiral',
            ),
            DeclareLaunchArgument(
                'controller', default_value='asmc', description='asmc | smc | pid'
            ),
            DeclareLaunchArgument(
                'cpus',
                default_value='',
                description="CPU list for the loop's processes (cpu_affinity), e.g. '3'; '' = any",
            ),
            DeclareLaunchArgument('record', default_value='true', description='run the recorder'),
            DeclareLaunchArgument('bag', default_value='bag', description='bag directory (new)'),
            Node(
                package='positioner_bringup',
                executable='recorder',
                name='recorder',
                condition=IfCondition(LaunchConfiguration('record')),
                parameters=[
                    _config('recorder'),
                    {'output': LaunchConfiguration('bag'), 'topics': RECORDED},
                ],
            ),
            Node(
                package='positioner_control',
                executable='controller',
                name='controller',
                parameters=[
                    _config('controller'),
                    {'controller': LaunchConfiguration('controller')},
                    cpus,
                ],
            ),
            Node(
                package='positioner_control',
                executable='pose_estimator',
                name='pose_estimator',
                parameters=[_config('pose_estimator'), cpus],
            ),
            Node(
                package='positioner_control',
                executable='trajectory',
                name='trajectory',
                parameters=[_config('trajectory'), {'preset': LaunchConfiguration('preset')}],
            ),
            Node(
                package='positioner_driver',
                executable='driver',
                name='driver',
                output='screen',
                parameters=[
                    _config('driver'),
                    {
                        'backend': LaunchConfiguration('backend'),
                        'calibration_file': LaunchConfiguration('calibration_file'),
                    },
                    cpus,
                ],
            ),
        ]
    )
