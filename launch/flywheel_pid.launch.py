"""
Two-flywheel rig under cascaded PID: the flagship experiment as a launch file.

Usage (a real ROS 2 install, or the ros2 CLI of ``../shared/ros2-tools``)::

    ros2 launch flexarm_control flywheel_pid.launch.py trajectory:=circle coupled:=true

It is ``experiment.launch.py experiment:=flywheel-pid-<trajectory>-<coupled|uncoupled>``
(the plant starts where the reference starts, a bag is recorded into ``output``, the launch
ends with the run); every other argument of that file (``layout``, ``mode``, ``delay``,
``command_path``, ``record``, ``output``, ``overwrite``, ``stop_after``) passes through.
Without ``output`` each launch writes a fresh ``results/<experiment>-<time stamp>``.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription, OpaqueFunction
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration


def _include(context):
    trajectory = LaunchConfiguration('trajectory').perform(context)
    coupled = LaunchConfiguration('coupled').perform(context).lower() in ('1', 'true', 'yes')
    name = f'flywheel-pid-{trajectory.replace("_", "-")}-' + (
        'coupled' if coupled else 'uncoupled')
    path = os.path.join(get_package_share_directory('flexarm_control'), 'launch',
                        'experiment.launch.py')
    return [IncludeLaunchDescription(PythonLaunchDescriptionSource(path),
                                     launch_arguments={'experiment': name}.items())]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('trajectory', default_value='circle',
                              description='point_to_point, linear or circle'),
        DeclareLaunchArgument('coupled', default_value='true', description='spring attached'),
        OpaqueFunction(function=_include),
    ])
