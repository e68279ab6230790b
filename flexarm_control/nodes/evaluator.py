"""
Evaluator node: evaluate one recorded bag and publish the metrics (latched).

Parameters (all read at start-up)::

    bag_path              string  rosbag2 directory to evaluate (required)
    output_dir            string  where to write metrics.csv/json/md and tracking.png ('' = none)
    chattering_cutoff_hz  double  high-pass cut-off of the chattering index, 0.1 .. 499 Hz
    kinematics            string  'scara' (joint and path errors) or 'none' (joints only)

On start the node evaluates the bag, logs the table and publishes one
``flexarm_msgs/msg/TrackingMetrics`` on ``~/metrics`` with transient-local durability, so a
subscriber that comes later still gets it; it then spins until shut down. A bad parameter
or an unreadable bag is logged as an error and ``main`` returns exit code 1.
"""

import sys

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from flexarm_control.evaluation.bag_evaluation import evaluate_bag, KINEMATICS
from flexarm_control.evaluation.bag_reader import BagError
from flexarm_control.evaluation.report import format_table
from flexarm_control.ros_interface.node_main import run_node
from flexarm_control.ros_interface.parameters import declare_checked, ParameterError
from flexarm_msgs.msg import TrackingMetrics

NODE_NAME = 'evaluator'
METRICS_TOPIC = '~/metrics'
CHATTERING_CUTOFF_RANGE_HZ = (0.1, 499.0)

# One result per run, latched: late subscribers (a dashboard, a test) still receive it.
METRICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


def metrics_message(result, source, stamp=None):
    """
    Convert an EvaluationResult into a TrackingMetrics message.

    Parameters
    ----------
    result : EvaluationResult
        Metrics of one run.
    source : str
        Where the data came from (bag path or ``'live'``).
    stamp : builtin_interfaces.msg.Time, optional
        ``header.stamp`` (time the metrics were computed); zero when omitted.

    Returns
    -------
    TrackingMetrics
        One array entry per signal, in ``result.signals`` order, and one chattering entry
        per joint.

    """
    msg = TrackingMetrics()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.source = str(source)
    signals = list(result.signals.items())
    msg.signal_names = [name for name, _ in signals]
    msg.units = [stats.unit for _, stats in signals]
    msg.max_abs = [float(stats.max) for _, stats in signals]
    msg.rms = [float(stats.rms) for _, stats in signals]
    msg.error_index = [float(stats.ei) for _, stats in signals]
    msg.mean = [float(stats.mean) for _, stats in signals]
    msg.std = [float(stats.std) for _, stats in signals]
    msg.samples = [int(stats.samples) for _, stats in signals]
    msg.chattering_joint_names = list(result.chattering)
    msg.chattering_index = [float(value) for value in result.chattering.values()]
    msg.chattering_unit = str(result.chattering_unit)
    msg.chattering_cutoff_hz = float(result.chattering_cutoff_hz)
    return msg


class Evaluator(Node):
    """
    Evaluate the bag named by ``bag_path`` once and publish the metrics, latched.

    Parameters
    ----------
    **kwargs
        Passed to :class:`rclpy.node.Node` (``parameter_overrides``, ``context``, ...).

    Raises
    ------
    ParameterError
        A parameter is missing or out of range (the message names it).
    BagError
        The bag cannot be read.
    ValueError
        The recording cannot be evaluated.

    Attributes
    ----------
    result : EvaluationResult
    recording : Recording
    metrics : TrackingMetrics
        The published message.

    """

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        try:
            self._declare_parameters()
            self._publisher = self.create_publisher(TrackingMetrics, METRICS_TOPIC,
                                                    METRICS_QOS)
            self._evaluate_and_publish()
        except BaseException:
            # A half-built node would otherwise stay in the graph until the context ends.
            self.destroy_node()
            raise

    def _declare_parameters(self):
        self.bag_path = declare_checked(
            self, 'bag_path', '', 'rosbag2 directory to evaluate', read_only=True)
        if not self.bag_path:
            raise ParameterError('parameter bag_path must name a bag directory')
        self.output_dir = declare_checked(
            self, 'output_dir', '', "directory for the report files ('' = none)",
            read_only=True)
        low, high = CHATTERING_CUTOFF_RANGE_HZ
        self.chattering_cutoff_hz = declare_checked(
            self, 'chattering_cutoff_hz', 20.0,
            f'high-pass cut-off of the chattering index [Hz], {low:g} .. {high:g}',
            minimum=low, maximum=high, read_only=True)
        self.kinematics = declare_checked(
            self, 'kinematics', 'scara',
            "'scara': joint and end-effector path errors; 'none': joint errors only",
            read_only=True, choices=KINEMATICS)

    def _evaluate_and_publish(self):
        self.result, self.recording = evaluate_bag(
            self.bag_path, output_dir=self.output_dir or None,
            chattering_cutoff_hz=self.chattering_cutoff_hz, kinematics=self.kinematics,
            title=self.bag_path)
        self.get_logger().info(
            '\n' + format_table(self.result, title=f'{self.bag_path} '
                                f'({self.recording.samples} samples)'))
        if self.output_dir:
            self.get_logger().info(f'reports written to {self.output_dir}')
        self.metrics = metrics_message(self.result, self.bag_path,
                                       stamp=self.get_clock().now().to_msg())
        self._publisher.publish(self.metrics)


def main(args=None):
    """Run the evaluator; return 1 on a bad parameter or an unreadable bag, else 0."""
    return run_node(Evaluator, NODE_NAME, args, errors=(BagError, ValueError), error_code=1)


if __name__ == '__main__':
    sys.exit(main())
