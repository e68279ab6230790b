"""
Evaluator node: evaluate one bag, or topics live, and publish the metrics (latched).

``mode: bag`` (default) evaluates ``bag_path`` once; ``mode: live`` subscribes to the
reference and measured topics and evaluates them as they arrive, in bounded memory
(:mod:`flexarm_control.nodes.live_evaluation`: its own parameters ``metrics_rate``,
``idle_timeout``, ``end_on_clock``, ``exit_when_done``, ``batch_size`` and the ``~/finish``
service).

It takes the options of ``flexarm evaluate`` as parameters, with the same names as the
Python keywords (:mod:`flexarm_control.evaluation.options`; all read at start-up)::

    bag_path                   string  bag to evaluate (required)
    reference, measured, topic string  TOPIC[:FIELD]; none of them: a bag flexarm recorded
    joints, reference_names, measured_names   string  'a,b'
    msg_path                   string  folders of .msg files
    interp, time_source, goal_from, effort, unit, effort_unit, kinematics, decoder  string
    cutoff_hz                  double  chattering high-pass cut-off, Hz
    output_dir, json, csv, markdown, save_results, label   string  outputs ('' = none)

On start the node evaluates the bag, logs the notices and the report, writes the outputs
asked for and publishes one ``flexarm_msgs/msg/TrackingMetrics`` on ``~/metrics`` with
transient-local durability, so a subscriber that comes later still gets it; it then spins
until shut down. A bad parameter or an unreadable bag is logged as an error and ``main``
returns exit code 1.
"""

import os
import sys

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from flexarm_control.evaluation.errors import BagError
from flexarm_control.evaluation.options import (
    check_options, check_output_paths, CUTOFF_RANGE_HZ, from_parameters, node_parameters)
from flexarm_control.evaluation.pipeline import evaluate_bag
from flexarm_control.evaluation.report import format_report, write_outputs, write_tables
from flexarm_control.evaluation.results import save_results
from flexarm_control.ros_interface.node_main import run_node
from flexarm_control.ros_interface.parameters import declare_checked, ParameterError
from flexarm_msgs.msg import TrackingMetrics

NODE_NAME = 'evaluator'
METRICS_TOPIC = '~/metrics'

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
        A parameter is missing, out of range or does not go with the others (the message
        names it).
    BagError
        The bag cannot be read.
    ValueError
        The bag cannot be evaluated with these options.

    Attributes
    ----------
    evaluation : Evaluation
    result : EvaluationResult
    metrics : TrackingMetrics
        The published message.

    """

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.live = None
        try:
            self.mode = declare_checked(self, 'mode', 'bag', 'bag: evaluate bag_path once; '
                                        'live: evaluate the topics as they arrive',
                                        read_only=True, choices=['bag', 'live'])
            self._declare_parameters()
            self._publisher = self.create_publisher(TrackingMetrics, METRICS_TOPIC,
                                                    METRICS_QOS)
            if self.mode == 'live':
                from flexarm_control.nodes.live_evaluation import LiveSession
                self.live = LiveSession(self, self.options, self.outputs, self._publish)
            else:
                self._evaluate_and_publish()
        except BaseException:
            # A half-built node would otherwise stay in the graph until the context ends.
            self.destroy_node()
            raise

    def _declare_parameters(self):
        self.bag_path = declare_checked(
            self, 'bag_path', '', 'bag to evaluate (directory or .mcap/.db3 file)',
            read_only=True)
        if not self.bag_path and self.mode == 'bag':
            raise ParameterError('parameter bag_path must name a bag')
        if self.bag_path and self.mode == 'live':
            raise ParameterError('parameter bag_path: not used in live mode (play the bag '
                                 'with bag_player)')
        values = {}
        for name, default, description, choices in node_parameters():
            low, high = CUTOFF_RANGE_HZ
            bounds = {'minimum': low, 'maximum': high} if name == 'cutoff_hz' else {}
            values[name] = declare_checked(self, name, default, description, read_only=True,
                                           choices=choices, **bounds)
        self.options, self.outputs = from_parameters(values)
        for name, value in self.options.items():
            try:
                check_options({name: value, **_partner(name, value)})
            except ValueError as exc:
                raise ParameterError(f'parameter {name}: {exc}') from None
        try:
            check_options(self.options)
            check_output_paths(self.outputs)
        except ValueError as exc:
            raise ParameterError(f'parameters: {exc}') from None

    def _evaluate_and_publish(self):
        self.evaluation = evaluate_bag(self.bag_path, **self.options)
        self.result = self.evaluation.result
        logger = self.get_logger()
        for notice in self.evaluation.notices:
            logger.info(f'note: {notice}')
        logger.info('\n' + format_report(self.evaluation, title=self.bag_path))
        label = self.outputs['label'] or os.path.basename(os.path.normpath(self.bag_path))
        outputs = self.outputs
        written = write_tables(self.result, outputs['json'], outputs['csv'],
                               outputs['markdown'], title=label)
        if outputs['output_dir']:
            write_outputs(self.evaluation, outputs['output_dir'], label, title=label)
            written.append(outputs['output_dir'])
        if outputs['save_results']:
            save_results(outputs['save_results'], self.result, label,
                         self.evaluation.settings, self.evaluation.notices)
            written.append(outputs['save_results'])
        if written:
            logger.info(f'reports written to {", ".join(written)}')
        self._publish(self.result, self.bag_path)

    def _publish(self, result, source):
        self.metrics = metrics_message(result, source, stamp=self.get_clock().now().to_msg())
        self._publisher.publish(self.metrics)

    def finished(self):
        """Live mode: True once the final result is out (bag mode: spin until shutdown)."""
        return self.live is not None and self.live.finished()


def _partner(name, value):
    """Return what an option needs to be checked alone (``reference`` comes with ``measured``)."""
    return {'reference': {'measured': value}, 'measured': {'reference': value}}.get(name, {})


def main(args=None):
    """Run the evaluator; return 1 on a bad parameter or an unreadable bag, else 0."""
    return run_node(Evaluator, NODE_NAME, args, errors=(BagError, ValueError, OSError),
                    error_code=1)


if __name__ == '__main__':
    sys.exit(main())
