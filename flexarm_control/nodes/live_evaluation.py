"""
The evaluator node's live mode: score topics as they arrive (``mode: live``).

The node subscribes to the reference and measured topics named by the options of
``flexarm evaluate`` (``reference``, ``measured``: ``TOPIC[:FIELD]``; none: a flexarm
graph's ``/reference_trajectory`` and ``/joint_states``) and feeds every message to a
:class:`~flexarm_control.evaluation.streaming_metrics.StreamingEvaluator` (bounded
memory). It publishes the metrics so far on ``~/metrics`` every ``1/metrics_rate`` s and,
when the stream ends, the final result (latched), writes the reports the offline path
writes (``json``, ``csv``, ``markdown``, ``output_dir``, ``save_results``) and exits
(``exit_when_done``). The stream ends after ``idle_timeout`` s without a measurement (once
one came), when ``/clock`` has stopped advancing for ``idle_timeout`` s
(``end_on_clock``), or on a call of the ``~/finish`` service (std_srvs/Trigger).

Supported live: a reference that is a ``JointTrajectory`` (goals) or a ``JointState``
(set-points), a measurement that is a ``JointState`` (position, or ``:velocity`` /
``:effort``), the chattering index of the measured effort (``effort``: auto, measured or
none), on the stamp clock (``time_source: receive`` is the arrival time at this node).
Lost measurements are estimated from gaps in the measured stamps (a step longer than 1.5
sample times) and reported.

The measurements are taken as raw bytes and only buffered in the subscription callback;
every ``batch_size`` messages, on the end-of-stream timer (every 0.05 s), before a
reference message and before any result, the buffer is decoded at once
(:func:`~flexarm_control.evaluation.joint_state_batch.decode_joint_states`) and folded
into the statistics in numpy (:meth:`.StreamingEvaluator.add_measurements`): one Python
step per message is what limits the rate a node takes, so the callback does no more.
"""

import os
import time

import numpy as np
from rclpy.clock import Clock, ClockType

from flexarm_control.evaluation.errors import BagError
from flexarm_control.evaluation.joint_state_batch import decode_joint_states
from flexarm_control.evaluation.pipeline import PROJECT_DEFAULTS
from flexarm_control.evaluation.report import format_table, write_reports, write_tables
from flexarm_control.evaluation.results import save_results
from flexarm_control.evaluation.streaming_metrics import StampGaps, StreamingEvaluator
from flexarm_control.ros_interface import qos
from flexarm_control.ros_interface.parameters import declare_checked, ParameterError
from flexarm_control.ros_interface.wire_format import decode_joint_state, WireFormatError
from flexarm_control.timing import stamp_to_ns

__all__ = ['LiveSession', 'LIVE_UNSUPPORTED']

#: Evaluation options the live mode does not take (it says so at start-up).
LIVE_UNSUPPORTED = ('topic', 'reference_names', 'measured_names', 'msg_path', 'decoder',
                    'kinematics')
_FIELDS = ('position', 'velocity', 'effort')


def _split(spec, what):
    topic, _, field = str(spec).partition(':')
    field = field or 'position'
    if field not in _FIELDS:
        raise ParameterError(f'parameter {what}: live mode reads JointState position, '
                             f'velocity or effort (got field {field!r})')
    return topic, field


class LiveSession:
    """
    The live evaluation of one evaluator node (see the module description).

    Parameters
    ----------
    node : rclpy.node.Node
        The evaluator node (its parameters are declared here).
    options : dict
        Evaluation options (:func:`~flexarm_control.evaluation.options.from_parameters`).
    outputs : dict
        Output options.
    publish : callable(EvaluationResult, str)
        Publishes a TrackingMetrics message.

    """

    def __init__(self, node, options, outputs, publish):
        self.node = node
        self.options = options
        self.outputs = outputs
        self._publish = publish
        for name in LIVE_UNSUPPORTED:
            if options.get(name):
                raise ParameterError(f'parameter {name}: not supported in live mode')
        self.metrics_rate = declare_checked(
            node, 'metrics_rate', 1.0, 'live: ~/metrics publications per second (0: only '
            'the final result) [Hz]', minimum=0.0, maximum=1000.0, read_only=True)
        self.idle_timeout = declare_checked(
            node, 'idle_timeout', 2.0, 'live: the stream has ended after this long without '
            'a measurement (0: never) [wall s]', minimum=0.0, maximum=86400.0,
            read_only=True)
        self.end_on_clock = declare_checked(
            node, 'end_on_clock', False, 'live: the stream has ended when /clock has not '
            'advanced for idle_timeout', read_only=True)
        self.exit_when_done = declare_checked(
            node, 'exit_when_done', True, 'live: exit once the final result is out',
            read_only=True)
        self.batch_size = declare_checked(
            node, 'batch_size', 500, 'live: measurements buffered before they are decoded '
            'and scored together (also every 0.05 s)', minimum=1, maximum=100000,
            read_only=True)
        reference = options.get('reference') or PROJECT_DEFAULTS['reference']
        measured = options.get('measured') or PROJECT_DEFAULTS['measured']
        self.reference_topic, self.reference_field = _split(reference, 'reference')
        self.measured_topic, self.measured_field = _split(measured, 'measured')
        effort = options.get('effort', 'auto')
        if effort not in ('auto', 'measured', 'none'):
            raise ParameterError(f'parameter effort: live mode takes auto, measured or none '
                                 f'(got {effort!r})')
        self.use_effort = effort != 'none'
        self.receive_clock = options.get('time_source') == 'receive'
        units = {'position': 'rad', 'velocity': 'rad/s', 'effort': 'N·m'}
        self.stream = StreamingEvaluator(
            joints=options.get('joints'), interp=options.get('interp'),
            goal_from=options.get('goal_from', 'measured'),
            cutoff_hz=float(options.get('cutoff_hz', 20.0)),
            unit=options.get('unit') or units[self.measured_field],
            effort_unit=options.get('effort_unit', 'N·m'))
        self.result = None
        self.done = False
        self.rejected = 0
        self.gaps = StampGaps()
        self._last_measurement = None
        self.first_arrival = None
        self._last_clock = None
        self._clock_changed = None
        self._pending = []          # raw measurements not yet scored
        self._arrivals = []         # their arrival (monotonic s)
        self._received_ns = []      # their arrival on the node clock (time_source receive)
        self._create_interfaces()

    def _create_interfaces(self):
        from sensor_msgs.msg import JointState
        from std_srvs.srv import Trigger
        from trajectory_msgs.msg import JointTrajectory
        node = self.node
        self._trajectory_class = JointTrajectory
        node.create_subscription(JointState, self.measured_topic, self._on_measured,
                                 qos.LOCKSTEP_DATA, raw=True)
        # A trajectory (latched, as the project's) or a set-point stream: subscribe as the
        # type the graph carries, found on the first discovery; default a trajectory.
        self._reference_sub = None
        self._reference_timer = node.create_timer(
            0.05, self._subscribe_reference, clock=Clock(clock_type=ClockType.STEADY_TIME))
        node.create_service(Trigger, '~/finish', self._on_finish)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.metrics_rate > 0:
            node.create_timer(1.0 / self.metrics_rate, self._publish_progress, clock=steady)
        node.create_timer(0.05, self._check_end, clock=steady)
        if self.end_on_clock:
            from rosgraph_msgs.msg import Clock as ClockMsg
            node.create_subscription(ClockMsg, '/clock', self._on_clock, qos.CLOCK)
        node.get_logger().info(
            f'live: {self.reference_topic} vs {self.measured_topic}:{self.measured_field}; '
            f'metrics every {1.0 / self.metrics_rate:.2f} s' if self.metrics_rate else
            f'live: {self.reference_topic} vs {self.measured_topic}:{self.measured_field}')

    def _subscribe_reference(self):
        types = dict(self.node.get_topic_names_and_types())
        kinds = types.get(self.reference_topic, [])
        if not kinds:
            return
        self._reference_timer.cancel()
        if 'trajectory_msgs/msg/JointTrajectory' in kinds:
            self._reference_sub = self.node.create_subscription(
                self._trajectory_class, self.reference_topic, self._on_trajectory,
                qos.REFERENCE)
        elif 'sensor_msgs/msg/JointState' in kinds:
            from sensor_msgs.msg import JointState
            self._reference_sub = self.node.create_subscription(
                JointState, self.reference_topic, self._on_setpoint, qos.LOCKSTEP_DATA,
                raw=True)
        else:
            self.node.get_logger().error(
                f'live: {self.reference_topic} carries {", ".join(kinds)}; live mode takes '
                'a JointTrajectory or a JointState reference')

    # -- messages -----------------------------------------------------------------------
    def _now_ns(self):
        return self.node.get_clock().now().nanoseconds

    def _on_trajectory(self, msg):
        self._flush()  # the measurements before this goal are scored without it
        if len(set(msg.joint_names)) != len(msg.joint_names):
            self.rejected += 1  # names a joint twice: refused as the offline evaluator does
            return
        points = [(int(p.time_from_start.sec) * 1_000_000_000 + int(p.time_from_start.nanosec),
                   p.positions, p.velocities, p.effort, p.accelerations) for p in msg.points]
        stamp = stamp_to_ns(msg.header.stamp.sec, msg.header.stamp.nanosec)
        self.stream.add_goal(self._now_ns() if self.receive_clock and stamp else stamp,
                             list(msg.joint_names), points)

    def _on_setpoint(self, data):
        self._flush()
        try:
            sample = decode_joint_state(data)
        except WireFormatError:
            self.rejected += 1
            return
        if len(set(sample.names)) != len(sample.names):
            self.rejected += 1
            return
        values = getattr(sample, self.reference_field)
        time_ns = (self._now_ns() if self.receive_clock
                   else stamp_to_ns(sample.sec, sample.nanosec))
        try:
            self.stream.add_setpoint(time_ns, sample.names, values)
        except BagError as exc:
            self._fail(exc)

    def _on_measured(self, data):
        self._pending.append(data)
        self._arrivals.append(time.monotonic())
        if self.receive_clock:
            self._received_ns.append(self._now_ns())
        if len(self._pending) >= self.batch_size:
            self._flush()

    def _flush(self):
        """Decode and score the buffered measurements, in arrival order."""
        if not self._pending:
            return
        payloads, arrivals, received = self._pending, self._arrivals, self._received_ns
        self._pending, self._arrivals, self._received_ns = [], [], []
        if self.done:
            return  # the result is out: nothing more is scored
        k = 0
        for run in decode_joint_states(payloads):
            if isinstance(run, WireFormatError):
                self.rejected += 1
                k += 1
                continue
            m = len(run)
            if self.first_arrival is None:
                self.first_arrival = arrivals[k]
            self._last_measurement = arrivals[k + m - 1]
            self.gaps.add(run.stamps_ns)
            values = getattr(run, self.measured_field)
            names = run.names
            if values.shape[1] != len(names) or len(set(names)) != len(names):
                self.rejected += m
                k += m
                continue
            effort = run.effort if self.use_effort and run.effort.shape[1] else None
            times = (np.array(received[k:k + m], dtype=np.int64) if self.receive_clock
                     else run.stamps_ns)
            k += m
            try:
                self.stream.add_measurements(times, names, values, effort)
            except BagError as exc:
                self._fail(exc)
                return

    def _on_clock(self, msg):
        value = stamp_to_ns(msg.clock.sec, msg.clock.nanosec)
        if value != self._last_clock:
            self._last_clock = value
            self._clock_changed = time.monotonic()

    def _on_finish(self, request, response):
        self._flush()
        self._finish('finish requested (~/finish)')
        response.success = self.result is not None
        response.message = (self._summary() if self.result is not None
                            else 'nothing to evaluate')
        return response

    # -- progress and end ---------------------------------------------------------------
    def _publish_progress(self):
        if self.done:
            return
        self._flush()
        try:
            self._publish(self.stream.result(), 'live (running)')
        except BagError:
            pass  # nothing evaluable yet

    def _check_end(self):
        self._flush()
        if self.done or self.idle_timeout <= 0:
            return
        now = time.monotonic()
        if self._last_measurement is not None and \
                now - self._last_measurement > self.idle_timeout:
            self._finish(f'no measurement for {self.idle_timeout:g} s')
        elif self.end_on_clock and self._clock_changed is not None and \
                now - self._clock_changed > self.idle_timeout:
            self._finish(f'/clock stopped for {self.idle_timeout:g} s')

    def _fail(self, exc):
        if not self.done:
            self.done = True
            self.error = str(exc)
            self.node.get_logger().error(f'live evaluation stopped: {exc}')

    def _summary(self):
        stream = self.stream
        return (f'{stream.measurements} measurements, {stream.goals + stream.setpoints} '
                f'reference messages, {stream.left_out} left out before the reference, '
                f'{self.lost_estimate} lost (stamp gaps), {self.rejected} malformed or naming '
                'a joint twice')

    def _finish(self, why):
        if self.done:
            return
        self._flush()
        logger = self.node.get_logger()
        try:
            self.result = self.stream.finish()
        except BagError as exc:
            logger.error(f'live: {why}; {exc}')
            self.done = True
            return
        self.done = True
        logger.info(f'live: {why}: {self._summary()}')
        if self.stream.forced:
            logger.warning(f'live: {self.stream.forced} measurements scored before the '
                           'reference sample after them arrived (buffer full)')
        label = self.outputs.get('label') or 'live'
        logger.info('\n' + format_table(self.result, title=f'live: {self.measured_topic}'))
        written = write_tables(self.result, self.outputs.get('json'), self.outputs.get('csv'),
                               self.outputs.get('markdown'), title=label)
        settings = {'source': 'live', 'reference': self.reference_topic,
                    'measured': f'{self.measured_topic}:{self.measured_field}',
                    'measurements': self.stream.measurements,
                    'lost_estimate': self.lost_estimate,
                    'arrival_seconds': (self._last_measurement - self.first_arrival
                                        if self.first_arrival is not None else 0.0),
                    'chattering_filter': 'causal Butterworth (sosfilt), not zero-phase'}
        notices = [self._summary()]
        if self.outputs.get('output_dir'):
            write_reports(self.result, self.outputs['output_dir'], title=label)
            save_results(os.path.join(self.outputs['output_dir'], 'results.json'),
                         self.result, label, settings, notices)
            written.append(self.outputs['output_dir'])
        if self.outputs.get('save_results'):
            save_results(self.outputs['save_results'], self.result, label, settings, notices)
            written.append(self.outputs['save_results'])
        if written:
            logger.info(f'reports written to {", ".join(written)}')
        self._publish(self.result, 'live')

    @property
    def lost_estimate(self):
        """Return the measurements the stamp gaps say were lost."""
        return self.gaps.lost

    def finished(self):
        """Return True once the final result is out and the node may exit."""
        return self.done and self.exit_when_done
