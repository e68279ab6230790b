"""
The 6-joint arm behind a FollowJointTrajectory action, as a MoveIt user meets a robot.

Usage (a real ROS 2 install, or the ros2 CLI of ``../shared/ros2-tools``)::

    ros2 launch flexarm_control arm6_trajectory.launch.py [law:=pid|tarokh|dic|ddic]

Starts the PUMA 560 (``mujoco`` plant, ``config/arm6_plant.yaml``) in real time on the wall
clock at Ts = 10 ms (``docs/integration.md`` says why) at the nominal pose, publishing
``/joint_states`` (joint1..joint6) and ``/clock``; one flexarm controller per joint with
the law's gains designed for 10 ms (``config/arm6_<law>_10ms.yaml``), holding the measured
position until a goal comes; and ``trajectory_action`` named ``arm_controller``, serving
``/arm_controller/follow_joint_trajectory`` for joint1..joint6 (``~/controller_state``,
``~/joint_trajectory``, ``~/query_state`` beside it). Every node follows the simulator's
``/clock``. Send a goal with ``ros2 action send_goal`` (``docs/integration.md``).

Arguments: ``law`` (default pid), ``layout`` (``controllers``, default: the six controllers
in one process as a controller_manager hosts them; ``isolated``: one process each),
``mode`` (``realtime``, default; ``lockstep``: the simulator waits for every command, the
tests' deterministic mode), ``log_level``.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from flexarm_control.trajectories.arm6 import NOMINAL_POSE

SAMPLE_TIME = 0.01
JOINTS = ['joint1', 'joint2', 'joint3', 'joint4', 'joint5', 'joint6']
LAWS = ('pid', 'tarokh', 'dic', 'ddic')
LAYOUTS = ('controllers', 'isolated')
MODES = ('realtime', 'lockstep')


def _config(name):
    return os.path.join(get_package_share_directory('flexarm_control'), 'config', name)


def _choice(context, name, choices):
    value = LaunchConfiguration(name).perform(context)
    if value not in choices:
        raise RuntimeError(f'{name}:={value}: must be one of {", ".join(choices)}')
    return value


def _actions(context):
    law = _choice(context, 'law', LAWS)
    layout = _choice(context, 'layout', LAYOUTS)
    mode = _choice(context, 'mode', MODES)
    log_level = LaunchConfiguration('log_level').perform(context)
    common = dict(package='flexarm_control', output='screen',
                  ros_arguments=['--log-level', log_level])
    profile = 'realtime' if mode == 'realtime' else 'lockstep'
    controllers = _config(f'arm6_{law}_{SAMPLE_TIME * 1e3:g}ms.yaml')
    controller_overrides = {'use_sim_time': True, 'qos_profile': profile,
                            'hold_without_reference': True, 'diagnostics_period': 1.0}
    simulator = Node(
        executable='plant_simulator', name='plant_simulator',
        parameters=[_config('arm6_plant.yaml'), {
            'sample_time': SAMPLE_TIME, 'mode': mode, 'duration': 0.0,
            'initial_position': list(NOMINAL_POSE), 'wait_for_subscribers': len(JOINTS),
            'exit_when_done': False}], **common)
    names = [f'{j}_controller' for j in JOINTS]
    if layout == 'controllers':
        # No node name: a node-name remap would rename every node in the container.
        control = [Node(executable='node_container',
                        arguments=[f'{n}=joint_controller' for n in names],
                        parameters=[controllers, controller_overrides], **common)]
    else:
        control = [Node(executable='joint_controller', name=n,
                        parameters=[controllers, controller_overrides], **common)
                   for n in names]
    action = Node(
        executable='trajectory_action', name='arm_controller',
        parameters=[{'use_sim_time': True, 'joints': JOINTS, 'qos_profile': profile,
                     'constraints.goal_time': 1.0}], **common)
    return [simulator] + control + [action]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('law', default_value='pid', description='pid, tarokh, dic or '
                              'ddic (config/arm6_<law>_10ms.yaml)'),
        DeclareLaunchArgument('layout', default_value='controllers',
                              description='controllers (the six in one process) or isolated'),
        DeclareLaunchArgument('mode', default_value='realtime',
                              description='realtime (wall clock) or lockstep'),
        DeclareLaunchArgument('log_level', default_value='info'),
        OpaqueFunction(function=_actions),
    ])
