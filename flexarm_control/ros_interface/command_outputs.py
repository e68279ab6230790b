"""
The command interfaces a joint controller can drive (``command_interface``).

* ``joint_command``: flexarm_msgs/JointCommand, stamped with the measurement it answers
  (the studies' interface; what the simulator's lockstep and the ``command_mux`` match);
* ``float64_multi_array``: std_msgs/Float64MultiArray with the joint's one effort, what a
  ros2_control forward_command_controller / ``effort_controllers/JointGroupEffortController``
  with this one joint takes on ``/<controller>/commands``;
* ``float64``: std_msgs/Float64 with the effort.

The unstamped two are latest-only: the receiver applies whatever came last. A
forward_command_controller holds its last command forever, so a law that dies leaves its
joint at its last effort; the ``command_mux`` in front of a group controller (with its
watchdog) is the safe default on ros2_control paths, and a direct per-joint path relies on
the controller's own stop commands (deactivate, measurement timeout, shutdown) alone.
"""

from flexarm_control.ros_interface.publishing import GuardedPublisher
from flexarm_control.ros_interface.wire_format import (
    encode_float64, encode_float64_multi_array, encode_joint_command)

COMMAND_INTERFACES = ('joint_command', 'float64_multi_array', 'float64')

# Default command topic of each interface; {joint} is the joint's name.
DEFAULT_TOPICS = {'joint_command': 'joint_commands',
                  'float64_multi_array': '{joint}_effort_controller/commands',
                  'float64': '{joint}/effort_command'}


class CommandOutput:
    """
    Publish one joint's commands on the chosen interface, as bytes (wire_format).

    Parameters
    ----------
    node : rclpy.node.Node
        The controller.
    interface : str
        One of :data:`COMMAND_INTERFACES`.
    topic : str
        Output topic (``{joint}`` replaced by the joint name; empty: the default).
    joint_name : str
        The joint.
    qos_profile : rclpy.qos.QoSProfile
        Of the publisher.
    lossless : bool
        Retry a refused sample (lockstep) instead of dropping it.
    wait_for_subscribers : int
        Hold commands until the topic has matched this many subscriptions (see
        :class:`~flexarm_control.ros_interface.publishing.GuardedPublisher`).

    """

    def __init__(self, node, interface, topic, joint_name, qos_profile, lossless,
                 wait_for_subscribers=0):
        if interface not in COMMAND_INTERFACES:
            raise ValueError(f'command_interface must be one of '
                             f'{", ".join(COMMAND_INTERFACES)} (got {interface!r})')
        self.interface = interface
        self.joint_name = joint_name
        self.topic = (topic or DEFAULT_TOPICS[interface]).replace('{joint}', joint_name)
        if interface == 'joint_command':
            from flexarm_msgs.msg import JointCommand as msg_type
        elif interface == 'float64_multi_array':
            from std_msgs.msg import Float64MultiArray as msg_type
        else:
            from std_msgs.msg import Float64 as msg_type
        self.publisher = GuardedPublisher(
            node, node.create_publisher(msg_type, self.topic, qos_profile), lossless,
            wait_for_subscribers)
        self.last = None  # the last bytes sent (a re-sent sample is answered with them)

    def encode(self, effort, stamp, measurement_stamp):
        """Return the bytes of one command (stamps as (sec, nanosec))."""
        if self.interface == 'joint_command':
            return encode_joint_command(stamp[0], stamp[1], self.joint_name, effort,
                                        measurement_stamp[0], measurement_stamp[1])
        if self.interface == 'float64_multi_array':
            return encode_float64_multi_array((effort,))
        return encode_float64(effort)

    def publish(self, effort, stamp, measurement_stamp):
        """Send one command; return whether the middleware took it."""
        self.last = self.encode(effort, stamp, measurement_stamp)
        return self.publisher.publish(self.last)

    def resend(self):
        """Send the last command again (the same sample was measured twice)."""
        return self.last is not None and self.publisher.publish(self.last)
