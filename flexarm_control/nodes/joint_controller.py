"""
joint_controller: one decentralized joint controller as a managed ROS 2 node.

Subscribes to ``joint_states`` (sensor_msgs/JointState; its own joint only) and to a
reference ``trajectory_msgs/JointTrajectory`` (transient local; goals followed as
joint_trajectory_controller follows them: :mod:`flexarm_control.trajectories.goal`);
publishes one command per measurement on its ``command_interface`` (flexarm_msgs/
JointCommand stamped with the measurement it answers, or std_msgs/Float64MultiArray /
Float64 for a ros2_control forward or group effort controller:
:mod:`flexarm_control.ros_interface.command_outputs`), ``~/controller_state``
(flexarm_msgs/ControllerState) and ``/diagnostics``. The law is a ROS-free class of
:mod:`flexarm_control.controllers` (``controller_type``); its gains are the ``gains.*``
parameters, its input plausibility and state bounds the ``limits.*`` ones, all changeable
at run time and validated (stability conditions re-checked). A law that needs its joint's
torque takes it from the ``torque_source`` (:mod:`flexarm_control.ros_interface.torque_sources`).

Managed lifecycle (``ros2 lifecycle set``): configure creates the subscriptions and
publishers, activate starts answering, deactivate publishes zero effort once and stops,
cleanup removes the interfaces, shutdown stops (zero effort once if active). With
``autostart`` (default) the node configures and activates itself, as ``ros2 run`` and the
studies expect.

Never a bad command: invalid input (NaN, implausible values, a message without this joint,
ragged arrays, stale stamps, malformed bytes) is rejected and counted; a law whose state
goes non-finite or out of bounds trips (zero effort, state reset, reported once); with the
``realtime`` QoS profile, no measurement for ``measurement_timeout`` publishes zero effort
once and the law restarts afresh when measurements return.
"""

import math
import sys
import time

import numpy as np

from rclpy.clock import Clock, ClockType
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from flexarm_control.controllers import (
    build_law, CONTROLLER_TYPES, InvalidMeasurement, JointMeasurement, LawLimits,
    ReferenceSample)
from flexarm_control.ros_interface import qos
from flexarm_control.ros_interface.command_outputs import COMMAND_INTERFACES, CommandOutput
from flexarm_control.ros_interface.conversions import stamp_clock
from flexarm_control.ros_interface.diagnostics import (
    Check, DiagnosticsPublisher, ERROR, OK, Report, WARN)
from flexarm_control.ros_interface.node_main import run_node
from flexarm_control.ros_interface.node_parameters import publish_parameters
from flexarm_control.ros_interface.parameters import (
    check_overrides, DataclassParameters, declare_checked, ParameterError, refuse_changes,
    refuse_unknown)
from flexarm_control.ros_interface.publishing import GuardedPublisher
from flexarm_control.ros_interface.torque_sources import (
    PAIRINGS, TORQUE_SOURCES, TorqueSource, WRENCH_AXES)
from flexarm_control.ros_interface.wire_format import (
    ControllerStateEncoder, decode_or_refuse, JointStateDecoder)
from flexarm_control.timing import stamp_to_ns, stamp_to_seconds
from flexarm_control.trajectories.goal import GOAL_STARTS, GoalFollower, repeated_names
from flexarm_control.user_errors import describe_os_error
from flexarm_msgs.msg import ControllerState
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

_SUCCESS = TransitionCallbackReturn.SUCCESS
_FAILURE = TransitionCallbackReturn.FAILURE


class JointControllerNode(LifecycleNode):
    """Run one joint's control law on its own measurements (a managed node)."""

    def __init__(self, node_name='joint_controller', **kwargs):
        super().__init__(node_name, **kwargs)
        self._declare_parameters()
        try:
            self.law = build_law(self.controller_type, self._gains.value, self.sample_time,
                                 self._friction_file, self._limits.value)
        except ValueError as exc:
            raise ParameterError(f'parameter {exc}') from None
        except OSError as exc:
            raise ParameterError(f'parameter friction_compensation_file: '
                                 f'{describe_os_error(exc, self._friction_file)}') from None
        self.uses_torque = bool(getattr(self.law, 'uses_coupling_torque', False))
        self.rejected = 0
        self._logged_once = set()  # kinds of refused input logged once, then only counted
        self.answered = 0
        self.saturated = 0
        self.faults_reported = 0
        self.active = False
        self._interfaces = []  # what configure created and cleanup destroys
        self._output = None
        self._reset_run_state()
        if not self._parameter_overrides:
            self.get_logger().warning(
                f'no parameters given for {self.get_fully_qualified_name()}: running the '
                'defaults; a parameter file keyed by node name needs -r __node:=<name>')
        self.get_logger().info(
            f'{self.controller_type} on {self.joint_name}, Ts={self.sample_time} s, '
            f'gains {self._gains.value}'
            + (f', friction compensation from {self._friction_file}'
               if self._friction_file else '')
            + (f', torque from {self._torque["source"]} ({self._torque_pairing()})'
               if self.uses_torque else ''))
        for line in getattr(self.law, 'stability_report', lambda: [])():
            self.get_logger().info(f'stability: {line}')
        # Latched: a recorder stores the law and gains, so a replay finds what recorded.
        publish_parameters(self)
        if self.autostart:
            if self.trigger_configure() != _SUCCESS:
                raise ParameterError(f'configure failed: {self._configure_error}')
            self.trigger_activate()

    # -- parameters ---------------------------------------------------------------------
    def _declare_parameters(self):
        self.joint_name = declare_checked(
            self, 'joint_name', 'joint1', 'name of the joint in the JointState',
            read_only=True, nonempty=True)
        self.controller_type = declare_checked(
            self, 'controller_type', 'cascaded_pid', 'control law', read_only=True,
            choices=list(CONTROLLER_TYPES))
        self.sample_time = declare_checked(
            self, 'sample_time', 0.001, 'controller sample time Ts [s]', minimum=1e-6,
            maximum=1.0, read_only=True)
        self.autostart = declare_checked(
            self, 'autostart', True, 'configure and activate at start-up (false: wait for '
            'ros2 lifecycle set ... configure / activate)', read_only=True)
        self.hold_without_reference = declare_checked(
            self, 'hold_without_reference', False,
            'true: hold the first measured position until a reference arrives; false: '
            'answer no measurement before the reference (lockstep runs wait for it)')
        self.goal_start = declare_checked(
            self, 'goal_start', 'measured', 'a new goal is followed from the measured '
            'position (measured) or the previous reference (reference, as '
            'joint_trajectory_controller\'s interpolate_from_desired_state)',
            read_only=True, choices=list(GOAL_STARTS))
        self.publish_state = declare_checked(
            self, 'publish_controller_state', True, 'publish ~/controller_state')
        self.qos_profile = declare_checked(
            self, 'qos_profile', 'lockstep', 'QoS of measurements and commands: lockstep '
            '(reliable, every sample kept until acknowledged: lossless) or realtime '
            '(reliable, newest sample only: nothing blocks, nothing queues)',
            read_only=True, choices=list(qos.PROFILES))
        self.measurement_timeout = declare_checked(
            self, 'measurement_timeout', 0.1, 'realtime profile: no measurement for this '
            'long publishes zero effort once; the law restarts when measurements return '
            '(lockstep: measurements come when the simulator steps; not used) [s]',
            minimum=0.0, maximum=60.0)
        self._topics = {
            'joint_states': declare_checked(
                self, 'joint_states_topic', 'joint_states', 'sensor_msgs/JointState input',
                read_only=True, nonempty=True),
            'reference': declare_checked(
                self, 'reference_topic', 'reference_trajectory',
                'trajectory_msgs/JointTrajectory reference (transient local)',
                read_only=True, nonempty=True),
            'command': declare_checked(
                self, 'command_topic', '', 'command output topic, {joint} = joint name '
                '(empty: joint_commands for joint_command, {joint}_effort_controller/'
                'commands for float64_multi_array, {joint}/effort_command for float64)',
                read_only=True),
        }
        self.command_interface = declare_checked(
            self, 'command_interface', 'joint_command', 'joint_command (flexarm_msgs/'
            'JointCommand, stamped), float64_multi_array or float64 (a ros2_control '
            'forward/group effort controller; latest-only, see docs/integration.md)',
            read_only=True, choices=list(COMMAND_INTERFACES))
        self.wait_for_subscribers = declare_checked(
            self, 'wait_for_subscribers', 0, 'hold commands until the command topic has '
            'matched this many subscriptions (the simulator or mux, the recorder): a '
            'command sent before its writer knows a reader never reaches it; lockstep '
            'holds every one, realtime the newest (0: never hold)', minimum=0,
            maximum=1000, read_only=True)
        self.wait_for_state_subscribers = declare_checked(
            self, 'wait_for_state_subscribers', 0, 'the same for ~/controller_state (a '
            'recorder that expects every state)', minimum=0, maximum=1000, read_only=True)
        self._torque = {
            'source': declare_checked(
                self, 'torque_source', 'coupling_torque', 'where a law that needs the '
                'joint torque gets it: coupling_torque (flexarm_msgs/CouplingTorque), '
                'joint_state_effort (the JointState effort), wrench (geometry_msgs/'
                'WrenchStamped axis), float64 (std_msgs/Float64)', read_only=True,
                choices=list(TORQUE_SOURCES)),
            'topic': declare_checked(
                self, 'torque_topic', 'coupling_torque', 'topic of the torque source '
                '(coupling_torque, wrench, float64)', read_only=True, nonempty=True),
            'axis': declare_checked(
                self, 'torque_axis', 'torque.z', 'wrench: the axis that is the joint '
                'torque', read_only=True, choices=list(WRENCH_AXES)),
            'sign': declare_checked(
                self, 'torque_sign', 1.0, 'sign of the torque reading (+1 or -1)',
                minimum=-1.0, maximum=1.0, read_only=True),
            'scale': declare_checked(
                self, 'torque_scale', 1.0, 'factor from the reading to N m', minimum=1e-12,
                maximum=1e12, read_only=True),
            'sync': declare_checked(
                self, 'coupling_torque_sync', 'exact', 'pair the torque with the JointState '
                'of the same stamp (exact) or use the latest one (latest)', read_only=True,
                choices=list(PAIRINGS)),
        }
        if self._torque['sign'] not in (-1.0, 1.0):
            raise ParameterError(f'parameter torque_sign must be +1 or -1 '
                                 f'(got {self._torque["sign"]})')
        self._friction_file = declare_checked(
            self, 'friction_compensation_file', '', 'YAML friction model whose predicted '
            'torque (from the measured velocity) is added to the command (empty: none)',
            read_only=True)
        self._diagnostics_period = declare_checked(
            self, 'diagnostics_period', 1.0, '/diagnostics period (0: none) [s]',
            minimum=0.0, maximum=60.0, read_only=True)
        _, gains_cls = CONTROLLER_TYPES[self.controller_type]
        self._gains = DataclassParameters(self, 'gains', gains_cls, on_change=self._set_gains)
        self._limits = DataclassParameters(self, 'limits', LawLimits,
                                           on_change=self._set_limits)
        refuse_unknown(self, ['gains', 'limits'])
        check_overrides(self)  # before the autostart configures and activates
        self.add_on_set_parameters_callback(refuse_changes(
            ['joint_name', 'controller_type', 'sample_time']))

    def _torque_pairing(self):
        source = self._torque['source']
        if source == 'joint_state_effort':
            return 'in the same JointState'
        return 'latest, unstamped' if source == 'float64' else self._torque['sync']

    def _set_gains(self, gains):
        # The law re-checks its stability conditions and refuses what violates them.
        self.law.set_gains(gains)
        self.get_logger().info(f'gains changed: {gains}')
        for line in getattr(self.law, 'stability_report', lambda: [])():
            self.get_logger().info(f'stability: {line}')

    def _set_limits(self, limits):
        self.law.set_limits(limits)
        self.get_logger().info(f'limits changed: {limits}')

    # -- lifecycle ----------------------------------------------------------------------
    def on_configure(self, state):
        """Create the subscriptions and publishers."""
        try:
            self._create_interfaces()
        except ValueError as exc:
            self._configure_error = str(exc)
            self.get_logger().error(f'configure failed: {exc}')
            self._destroy_interfaces()
            return _FAILURE
        self.get_logger().info('configured')
        return _SUCCESS

    def on_activate(self, state):
        """Start answering measurements (the law and the reference start afresh)."""
        self.law.reset()
        self._reset_run_state(keep_goals=True)
        self.active = True
        self.get_logger().info('active')
        return _SUCCESS

    def on_deactivate(self, state):
        """Publish zero effort once and stop answering."""
        self._stop('deactivated')
        return _SUCCESS

    def on_cleanup(self, state):
        """Remove the interfaces."""
        self._destroy_interfaces()
        self._reset_run_state()
        return _SUCCESS

    def on_shutdown(self, state):
        """Stop (zero effort once if active) and remove the interfaces."""
        if self.active:
            self._stop('shutting down')
        self._destroy_interfaces()
        return _SUCCESS

    def close(self):
        """Process exit (SIGINT/SIGTERM): stop the joint before the node goes."""
        if self.active:
            self._stop('stopping')

    def _stop(self, why):
        self.active = False
        if self._output is not None and self._last_measurement_stamp is not None:
            self._output.publish(0.0, self._now(), self._last_measurement_stamp)
            self.get_logger().info(f'{why}: zero effort sent once, no further commands')
        else:
            self.get_logger().info(f'{why}: no command was sent yet')

    def _create_interfaces(self):
        profile = qos.data(self.qos_profile)
        lossless = self.qos_profile == 'lockstep'
        self._output = CommandOutput(self, self.command_interface, self._topics['command'],
                                     self.joint_name, profile, lossless,
                                     self.wait_for_subscribers)
        self._state_pub = GuardedPublisher(
            self, self.create_publisher(ControllerState, '~/controller_state', profile),
            lossless, self.wait_for_state_subscribers if self.publish_state else 0)
        self._state_encoder = ControllerStateEncoder(self.joint_name, self.controller_type)
        self._js_decoder = JointStateDecoder()
        self._now = stamp_clock(self)
        subs = [self.create_subscription(JointState, self._topics['joint_states'],
                                         self._on_joint_state_bytes, profile, raw=True),
                self.create_subscription(JointTrajectory, self._topics['reference'],
                                         self._on_reference, qos.REFERENCE)]
        self._torque_source = None
        if self.uses_torque:
            t = self._torque
            self._torque_source = TorqueSource(
                self, t['source'], t['topic'], self.joint_name, t['sync'], profile,
                on_ready=self._on_joint_state, on_reject=self._reject,
                axis=t['axis'], sign=t['sign'], scale=t['scale'])
            if self._torque_source.subscription is not None:
                subs.append(self._torque_source.subscription)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        timers = []
        if self.qos_profile == 'realtime' and self.measurement_timeout > 0:
            timers.append(self.create_timer(self.measurement_timeout / 4.0,
                                            self._check_measurements, clock=steady))
        self._reported_at = time.monotonic()
        self._diagnostics = DiagnosticsPublisher(
            self, [Check('control', self._report)], self._diagnostics_period,
            hardware_id=self.joint_name)
        self._interfaces = [('publisher', self._output.publisher.publisher),
                            ('publisher', self._state_pub.publisher),
                            ('publisher', self._diagnostics._pub)] + [
            ('subscription', s) for s in subs] + [('timer', tm) for tm in timers] + (
            [('timer', self._diagnostics._timer)] if self._diagnostics._timer else [])

    def _destroy_interfaces(self):
        if self._output is not None:
            self._output.publisher.destroy_gate()
            self._state_pub.destroy_gate()
        for kind, entity in self._interfaces:
            getattr(self, f'destroy_{kind}')(entity)
        self._interfaces = []
        self._output = None

    def _reset_run_state(self, keep_goals=False):
        if not keep_goals:
            self.goals = GoalFollower(self.joint_name, self.goal_start)
            self._pending = None
        self._output = getattr(self, '_output', None)
        self._hold_position = None
        self._last_ns = -1
        self._last_measurement_stamp = None
        self._last_measurement_wall = None
        self._last_received_stamp = None
        self._stalled = False
        self._index_cache = (None, None)
        self._configure_error = ''

    # -- inputs -------------------------------------------------------------------------
    def _reject(self, why, once=None):
        """Count refused input; log it (throttled), or only the first time ``once`` comes."""
        self.rejected += 1
        if once is None:
            self.get_logger().warning(f'rejected input ({why}); {self.rejected} so far',
                                      throttle_duration_sec=1.0)
            return
        if once in self._logged_once or len(self._logged_once) >= 100:
            return
        self._logged_once.add(once)
        self.get_logger().warning(f'rejected input ({why}); {self.rejected} so far; such '
                                  'input is counted from now on, not logged again')

    def _on_reference(self, msg):
        try:
            traj_names, times, pos, vel, acc = _goal_arrays(msg)
            self.law.limits.check_reference(pos, vel, acc)
            self.goals.receive(traj_names, times, pos, vel, acc,
                               stamp_ns=stamp_to_ns(msg.header.stamp.sec,
                                                    msg.header.stamp.nanosec))
        except ValueError as exc:
            self.rejected += 1
            names = tuple(msg.joint_names)
            if repeated_names(names):  # logged once per name list, then counted
                if names in self._logged_once or len(self._logged_once) >= 100:
                    return
                self._logged_once.add(names)
            self.get_logger().error(f'reference ignored: {exc}', throttle_duration_sec=1.0)
            return
        self.get_logger().info(f'reference: {len(msg.points)} points, {times[-1]:.3f} s',
                               throttle_duration_sec=1.0)
        if self._pending is not None:
            pending, self._pending = self._pending, None
            self._on_joint_state(pending)

    def _on_joint_state_bytes(self, data):
        if not self.active:
            return
        msg = decode_or_refuse(self._js_decoder.decode, data, self._reject, 'JointState')
        if msg is not None:
            self._on_joint_state(msg)

    def _joint_index(self, names):
        """Return this joint's index in ``names``, None if absent, -1 if named twice."""
        if self._index_cache[0] != names:
            index = names.index(self.joint_name) if self.joint_name in names else None
            if repeated_names(names):
                index = -1
            self._index_cache = (names, index)
        return self._index_cache[1]

    def _on_joint_state(self, msg):
        if not self.active:
            return
        idx = self._joint_index(msg.names)
        if idx is None:
            self._reject(f'{self.joint_name} not in the JointState')
            return
        if idx < 0:
            self._reject(f'the JointState names {", ".join(repeated_names(msg.names))} more '
                         'than once', once=('joint_state', tuple(msg.names)))
            return
        n = len(msg.names)
        if len(msg.position) != n or len(msg.velocity) not in (0, n) or \
                len(msg.effort) not in (0, n):
            self._reject('JointState array lengths differ from its name list')
            return
        stamp_ns = stamp_to_ns(msg.sec, msg.nanosec)
        if stamp_ns == self._last_ns and self._output.last is not None:
            self._output.resend()  # the same sample again: the law already ran on it
            return
        if stamp_ns <= self._last_ns:
            self._reject('stamp older than the last answered sample')
            return
        effort = msg.effort[idx] if msg.effort else math.nan
        torque = math.nan
        if self.uses_torque:
            torque = self._torque_source.torque_for(stamp_ns, msg, effort)
            if torque is None:
                return  # answered when the torque of this stamp arrives
        measurement = JointMeasurement(
            position=msg.position[idx],
            velocity=msg.velocity[idx] if msg.velocity else math.nan,
            effort=effort, coupling_torque=torque)
        # What the safe command answers if measurements stop now (even if this one is
        # refused below, or waits for its reference).
        self._last_received_stamp = (msg.sec, msg.nanosec)
        reference = self.goals.reference(stamp_ns, measurement.position)
        if reference is None:
            if not self.hold_without_reference:
                self._pending = msg
                return
            if self._hold_position is None:
                self._hold_position = measurement.position
            reference = ReferenceSample(self._hold_position)
        else:
            reference = ReferenceSample(*reference)
        if self.goals.last_refusal is not None:
            self.get_logger().error(f'reference refused: {self.goals.last_refusal}')
            self.goals.last_refusal = None
        if self._stalled:
            self.law.reset()
        try:
            out = self.law.update(reference, measurement)
        except InvalidMeasurement as exc:
            self._reject(str(exc))
            return
        # The watchdog counts usable measurements only: a stream of refused ones (a sensor
        # sending NaN) stops the joint like silence does.
        self._last_measurement_wall = time.monotonic()
        if self._stalled:
            self._stalled = False
            self.get_logger().info('measurements again: the law restarts afresh')
        fault = self.law.take_fault_report()
        if fault is not None:
            self.faults_reported += 1
            self.get_logger().error(fault)
        now = self._now()
        measured = (msg.sec, msg.nanosec)
        self._output.publish(out.effort, now, measured)
        self._last_ns = stamp_ns
        self._last_measurement_stamp = measured
        self.answered += 1
        self.saturated += bool(out.saturated)
        if self.publish_state:
            self._publish_state(now, measured, reference, measurement, out)

    def _check_measurements(self):
        """Real time: no measurement for measurement_timeout -> zero effort once."""
        if not self.active or self._stalled or self._last_measurement_wall is None:
            return
        if time.monotonic() - self._last_measurement_wall > self.measurement_timeout:
            self._stalled = True
            self._output.publish(0.0, self._now(), self._last_received_stamp)
            self.get_logger().error(
                f'no measurement for {self.measurement_timeout * 1e3:.0f} ms: zero effort '
                'sent once; waiting for measurements')

    def _publish_state(self, stamp, measurement_stamp, reference, measurement, out):
        # As CDR bytes (ControllerStateEncoder says why).
        internals = out.internals
        self._state_pub.publish(self._state_encoder.encode(
            stamp[0], stamp[1], measurement_stamp[0], measurement_stamp[1],
            (reference.position, reference.velocity, reference.acceleration,
             measurement.position, measurement.velocity,
             reference.position - measurement.position, out.effort, out.effort_unsaturated),
            out.saturated, tuple(internals), [float(v) for v in internals.values()],
            self.rejected))

    # -- diagnostics --------------------------------------------------------------------
    def _report(self):
        now = (self.answered, self.rejected, self.saturated, self.law.fault_count)
        before = getattr(self, '_reported', (0, 0, 0, 0))
        self._reported = now
        answered = now[0] - before[0]
        wall, self._reported_at = self._reported_at, time.monotonic()
        values = {'state': 'active' if self.active else 'inactive',
                  'rate [commands/s]': answered / max(self._reported_at - wall, 1e-9),
                  'commands': self.answered, 'rejected inputs': self.rejected,
                  'law faults': self.law.fault_count,
                  'saturated (last period)': f'{(now[2] - before[2]) / max(answered, 1):.0%}',
                  'command interface': self.command_interface}
        if self._stalled:
            return Report(ERROR, 'no measurements: zero effort sent', values)
        if now[3] > before[3]:
            return Report(ERROR, f'law tripped: {self.law.last_fault}', values)
        if not self.active:
            return Report(OK, 'inactive', values)
        if now[1] > before[1]:
            return Report(WARN, 'inputs rejected', values)
        if answered and (now[2] - before[2]) > 0.5 * answered:
            return Report(WARN, 'command saturated most of the time', values)
        return Report(OK, 'answering' if answered else 'waiting for measurements', values)


def _goal_arrays(msg):
    """
    Return (joint names, times, positions, velocities, accelerations) of a goal.

    Velocities/accelerations are None where no point gives them (the interpolation degree
    follows, as in joint_trajectory_controller).
    """
    names = list(msg.joint_names)
    if not names or not msg.points:
        raise ValueError('trajectory has no joints or no points')
    nj = len(names)
    times = np.array([stamp_to_seconds(p.time_from_start.sec, p.time_from_start.nanosec)
                      for p in msg.points])
    out = []
    for field in ('positions', 'velocities', 'accelerations'):
        rows = [list(getattr(p, field)) for p in msg.points]
        if field != 'positions' and not any(rows):
            out.append(None)
            continue
        if any(len(r) != nj for r in rows):
            raise ValueError(f'a point has {field} of another length than joint_names')
        out.append(np.array(rows, dtype=float))
    return names, times, *out


def main(args=None):
    """Run one joint controller until shutdown."""
    return run_node(JointControllerNode, 'joint_controller', args)


if __name__ == '__main__':
    sys.exit(main())
