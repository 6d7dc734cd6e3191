"""Lab PC (system ROS 2 Jazzy): the simulated stage + pose_estimator + controller + trajectory.

    ros2 launch positioner_bringup sim_graph.launch.py preset:=y_sine controller:=asmc \
        clock_mode:=lockstep record:=true bag:=runs/manual-y_sine/bag

Uses the same params files (share/positioner_bringup/config/<node>.yaml) as the
``positioner`` runner. Never imported by anything CI runs (launch is not on PyPI).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

from positioner_bringup.graph import RECORDED_TOPICS

RECORDED = list(RECORDED_TOPICS)  # what the positioner runner records, defined once


def _config(name):
    return os.path.join(
        get_package_share_directory('positioner_bringup'), 'config', f'{name}.yaml'
    )


def generate_launch_description():
    preset = LaunchConfiguration('preset')
    controller = LaunchConfiguration('controller')
    clock_mode = LaunchConfiguration('clock_mode')
    sim_time = PythonExpression(["'", clock_mode, "' == 'lockstep'"])
    # a string even when it looks like a number ('3') or is empty
    cpus = {'cpu_affinity': ParameterValue(LaunchConfiguration('cpus'), value_type=str)}
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                'preset',
                default_value='z_ramp',
                description='paper experiment: z_ramp | y_sine | spiral',
            ),
            DeclareLaunchArgument(
                'controller', default_value='asmc', description='asmc | smc | pid'
            ),
            DeclareLaunchArgument(
                'clock_mode',
                default_value='lockstep',
                description='lockstep (sim time, /clock) | realtime',
            ),
            DeclareLaunchArgument(
                'duration_s',
                default_value='0.0',
                description='sim stops after this sim time [s]; 0 = never',
            ),
            DeclareLaunchArgument('seed', default_value='0', description='sim seed'),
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
                    {
                        'output': LaunchConfiguration('bag'),
                        'topics': RECORDED,
                        'use_sim_time': False,
                    },
                ],
            ),
            Node(
                package='positioner_sim',
                executable='sim',
                name='sim',
                output='screen',
                parameters=[
                    _config('sim'),
                    {
                        'clock_mode': clock_mode,
                        'duration_s': LaunchConfiguration('duration_s'),
                        'seed': LaunchConfiguration('seed'),
                    },
                    cpus,
                ],
            ),
            Node(
                package='positioner_control',
                executable='trajectory',
                name='trajectory',
                parameters=[_config('trajectory'), {'preset': preset, 'use_sim_time': sim_time}],
            ),
            Node(
                package='positioner_control',
                executable='controller',
                name='controller',
                parameters=[
                    _config('controller'),
                    {'controller': controller, 'use_sim_time': sim_time},
                    cpus,
                ],
            ),
            Node(
                package='positioner_control',
                executable='pose_estimator',
                name='pose_estimator',
                parameters=[_config('pose_estimator'), {'use_sim_time': sim_time}, cpus],
            ),
        ]
    )
