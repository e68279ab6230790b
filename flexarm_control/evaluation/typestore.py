"""
rosbags type store with the ROS 2 Jazzy types plus flexarm_msgs (no ROS needed).

Also control_msgs/msg/JointTrajectoryControllerState in its Jazzy layout (control_msgs
5.3+, as trajectory_action publishes it), so the recorder can record it with its
definition embedded.
"""

import functools
import os

from rosbags.typesys import get_types_from_msg, get_typestore, Stores

FLEXARM_MESSAGES = ('JointCommand', 'CouplingTorque', 'ControllerState', 'TrackingMetrics')
JTC_STATE = 'control_msgs/msg/JointTrajectoryControllerState'
#: Its Jazzy layout (control_msgs 5.3+; message_types bundles the same text, tested).
JTC_STATE_JAZZY = '\n'.join([
    'std_msgs/Header header', 'string[] joint_names',
    'trajectory_msgs/JointTrajectoryPoint reference',
    'trajectory_msgs/JointTrajectoryPoint feedback',
    'trajectory_msgs/JointTrajectoryPoint error',
    'trajectory_msgs/JointTrajectoryPoint output',
    'string[] multi_dof_joint_names',
    'trajectory_msgs/MultiDOFJointTrajectoryPoint multi_dof_reference',
    'trajectory_msgs/MultiDOFJointTrajectoryPoint multi_dof_feedback',
    'trajectory_msgs/MultiDOFJointTrajectoryPoint multi_dof_error',
    'trajectory_msgs/MultiDOFJointTrajectoryPoint multi_dof_output',
    'float64 speed_scaling_factor']) + '\n'


def _msg_dir():
    here = os.path.dirname(os.path.abspath(__file__))
    source = os.path.normpath(os.path.join(here, '..', '..', 'flexarm_msgs', 'msg'))
    if os.path.isdir(source):
        return source
    from ament_index_python.packages import get_package_share_directory
    return os.path.join(get_package_share_directory('flexarm_msgs'), 'msg')


@functools.lru_cache(maxsize=1)
def flexarm_typestore():
    """Return a Jazzy type store that also knows flexarm_msgs (from the .msg files)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for name in FLEXARM_MESSAGES:
        with open(os.path.join(_msg_dir(), name + '.msg')) as f:
            types.update(get_types_from_msg(f.read(), f'flexarm_msgs/msg/{name}'))
    types.update(get_types_from_msg(JTC_STATE_JAZZY, JTC_STATE))
    store.register(types)
    return store
