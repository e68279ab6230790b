"""
trajectory_publisher: publish a reference as a latched trajectory_msgs/JointTrajectory.

The reference is one of the flywheel study's named trajectories (``trajectory``) or any
trajectory CSV file (``trajectory_file``, see
:mod:`flexarm_control.trajectories.trajectory_file`), which takes precedence.
"""

import sys

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from flexarm_control.ros_interface import qos
from flexarm_control.ros_interface.conversions import trajectory_to_msg
from flexarm_control.ros_interface.node_main import run_node
from flexarm_control.ros_interface.parameters import declare_checked, ParameterError
from flexarm_control.timing import seconds_to_stamp
from flexarm_control.trajectories.flywheel_experiments import (
    flywheel_trajectory, TRAJECTORIES)
from flexarm_control.trajectories.trajectory_file import read_trajectory_csv
from trajectory_msgs.msg import JointTrajectory


class TrajectoryPublisherNode(Node):
    """Publish one reference trajectory (transient local: late subscribers get it)."""

    def __init__(self, node_name='trajectory_publisher', **kwargs):
        super().__init__(node_name, **kwargs)
        name = declare_checked(self, 'trajectory', 'circle', 'reference trajectory',
                               read_only=True, choices=list(TRAJECTORIES))
        duration = declare_checked(
            self, 'duration', 0.0, 'duration override (0: the paper\'s) [s]', minimum=0.0,
            maximum=3600.0, read_only=True)
        sample_time = declare_checked(
            self, 'sample_time', 0.001, 'spacing of the trajectory points [s]', minimum=1e-6,
            maximum=1.0, read_only=True)
        start_time = declare_checked(
            self, 'start_time', 0.0, 'header stamp: start time of the trajectory (0: start '
            'at the first measurement after receipt) [s]', minimum=0.0, maximum=1e9,
            read_only=True)
        topic = declare_checked(self, 'reference_topic', 'reference_trajectory',
                                'trajectory_msgs/JointTrajectory output (latched)',
                                read_only=True, nonempty=True)
        path = declare_checked(self, 'trajectory_file', '', 'trajectory CSV to publish '
                               'instead of the named trajectory (empty: none)', read_only=True)
        delay = declare_checked(
            self, 'publish_delay', 0.0, 'wall time between start-up and publishing, as a '
            'planner that sends its goal late (0: at once) [s]', minimum=0.0, maximum=3600.0,
            read_only=True)
        if path:
            try:
                traj = read_trajectory_csv(path)
            except (OSError, ValueError) as exc:
                raise ParameterError(f'parameter trajectory_file: {exc}') from None
            name = path
        else:
            try:
                traj = flywheel_trajectory(name, sample_time,
                                           duration if duration > 0 else None)
            except ValueError as exc:
                raise ParameterError(f'parameter duration/sample_time: {exc}') from None
        # The publisher exists (and matches) at once; the message may come later.
        self._pub = self.create_publisher(JointTrajectory, topic, qos.REFERENCE)
        self._message = trajectory_to_msg(traj, seconds_to_stamp(start_time))
        self._text = f'published {name}: {len(traj.times)} points, ' \
            f'{traj.duration:.3f} s on {topic}'
        if delay > 0:
            self._timer = self.create_timer(
                delay, self._publish, clock=Clock(clock_type=ClockType.STEADY_TIME))
        else:
            self._timer = None
            self._publish()

    def _publish(self):
        if self._timer is not None:
            self._timer.cancel()
        self._pub.publish(self._message)
        self.get_logger().info(self._text)


def main(args=None):
    """Publish the reference and keep it latched until shutdown."""
    return run_node(TrajectoryPublisherNode, 'trajectory_publisher', args)


if __name__ == '__main__':
    sys.exit(main())
