"""Two-flywheel rig under cascaded PID: simulator, one controller node per joint, reference.

Usage (real ROS 2 install): ``ros2 launch flexarm_control flywheel_pid.launch.py
trajectory:=circle coupled:=true``. Record with ``ros2 bag record`` or the project's
``bag_recorder``; evaluate with ``ros2 run flexarm_control flexarm evaluate BAG``.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    config = os.path.join(get_package_share_directory('flexarm_control'), 'config')
    trajectory = LaunchConfiguration('trajectory')
    coupled = LaunchConfiguration('coupled')
    mode = LaunchConfiguration('mode')
    controllers = [
        Node(package='flexarm_control', executable='joint_controller', name=name,
             parameters=[os.path.join(config, 'flywheel_pid.yaml')], output='screen')
        for name in ('joint1_controller', 'joint2_controller')]
    return LaunchDescription([
        DeclareLaunchArgument('trajectory', default_value='circle',
                              description='point_to_point, linear or circle'),
        DeclareLaunchArgument('coupled', default_value='true',
                              description='spring attached'),
        DeclareLaunchArgument('mode', default_value='lockstep',
                              description='lockstep or realtime'),
        Node(package='flexarm_control', executable='plant_simulator', name='plant_simulator',
             parameters=[os.path.join(config, 'flywheel_rig.yaml'),
                         {'rig.coupled': coupled, 'mode': mode,
                          'wait_for_subscribers': 2, 'start_delay': 0.5,
                          'exit_when_done': False}],
             output='screen'),
        *controllers,
        Node(package='flexarm_control', executable='trajectory_publisher',
             name='trajectory_publisher', parameters=[{'trajectory': trajectory}],
             output='screen'),
    ])
