"""
plant_simulator: a simulated mechanism behind standard ROS 2 interfaces.

Publishes ``/joint_states`` (what the sensors read: encoder, tacho, torque test point),
``/coupling_torque`` (flexarm_msgs/CouplingTorque, where the plant has strain gauges),
``~/true_state`` (ground truth) and, in lockstep, ``/clock``; subscribes to
``/joint_commands`` (flexarm_msgs/JointCommand). The plant model is chosen by the ``plant``
parameter from :data:`flexarm_plants.plant_interface.PLANTS`; its physical parameters are
the ``rig.*`` parameters.

Every command answers one measurement (its ``measurement_stamp``); which one each sample
applies is decided by :class:`flexarm_plants.command_input.CommandInput`, with the
computation delay ``command_delay_samples`` (0: the command answering sample k acts over
[k, k+1]; 1: over [k+1, k+2], as on a digital rig). ``schedule_file`` logs, per sample, the
measurement each joint's applied command answered and its effort: the plain loop replays
that log to reproduce a run exactly.

Modes (DESIGN section 4):

* ``lockstep``: sample k is published at sim time k*Ts; the simulator waits for one
  command stamped k*Ts from every live joint, then integrates one sample with the commands
  held (zero-order hold). A joint whose command does not come within ``command_timeout``
  (wall-clock seconds; ``startup_timeout`` for the first sample) gets zero effort for that
  sample, as a drive watchdog would, and is reported; after ``dead_after_missed`` misses in
  a row it is declared dead and not waited for (zero effort) until it answers again, so
  the other joints run at full speed.
* ``realtime``: a thread of its own steps the plant on absolute wall-clock deadlines
  (sample k at start + k*Ts on the monotonic clock, so the sample clock never drifts),
  each sample with the newest command that arrived before its deadline; late commands are
  counted, not queued; a joint whose newest command is more than ``realtime_timeout_samples``
  behind gets zero effort until commands return. Sensor and command topics are reliable
  keep-last (nothing blocks); the run ends after ``duration`` or on a signal. Latency
  (measurement published to command received), late and timed-out commands, late
  wake-ups and the real-time factor are logged at the end.
"""

import math
import sys
import threading
import time

import numpy as np

from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node

from flexarm_control.realtime import (
    configure_realtime, cpu_wait_seconds, LatencyHistogram, Pacer, steal_seconds)
from flexarm_control.ros_interface import qos
from flexarm_control.ros_interface.diagnostics import (
    Check, DiagnosticsPublisher, ERROR, OK, Report, WARN, worst)
from flexarm_control.ros_interface.node_main import run_node
from flexarm_control.ros_interface.parameters import (
    DataclassParameters, declare_checked, ParameterError, per_item, refuse_unknown)
from flexarm_control.ros_interface.publishing import GuardedPublisher
from flexarm_control.ros_interface.wire_format import (
    decode_float64, decode_float64_multi_array, decode_joint_command, decode_or_refuse,
    encode_clock, encode_named_values, JointStateEncoder)
from flexarm_control.timing import sample_stamp, sample_time_ns, stamp_to_ns
from flexarm_control.user_errors import describe_os_error
from flexarm_msgs.msg import CouplingTorque, JointCommand
from flexarm_plants.command_input import CommandInput, NONE
from flexarm_plants.plant_interface import get_plant, PLANTS, sample_accessors
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64, Float64MultiArray

COMMAND_INTERFACES = ('joint_command', 'float64_multi_array', 'float64')
# How long the finished simulator waits for its subscribers' acknowledgements. A dead
# subscriber never acknowledges, and DDS keeps it matched until its participant's lease
# runs out (Fast DDS: 20 s), so the wait is bounded by what can still be owed to the living:
ACK_WAIT_S = 60.0  # lockstep, no peer known dead: a lagging recorder gets its whole backlog
# lockstep with a joint declared dead (its controller does not acknowledge), and real time
# (keep-last 1: at most the newest sample is owed to anyone): the living have this long,
# and the wait ends sooner once the recorder has acknowledged every sample. On loopback a
# sample is delivered in well under a millisecond; this is the margin for a loaded machine,
# short enough that the run's processes end within a second of its end.
DEAD_PEER_ACK_WAIT_S = 0.25
LATENCY_RING = 4096  # samples whose publish time is kept for latency measurement
PROGRESS_DEFER_SAMPLES = 50  # real time: how long a progress line waits for its answers


class ScheduleLog:
    """
    The applied-command log: per sample, each joint's answered measurement and effort.

    CSV with the header ``sample,<joint>_answered,<joint>_effort,...`` (answered -1: zero
    effort for want of a command), written in blocks so memory stays bounded.
    """

    #: Rows held before a write. The real-time stepping thread writes them: a block of
    #: 1,000 made every 1,000th sample's answer miss its deadline (1 kHz, `shared`).
    BLOCK = 100

    def __init__(self, path, joint_names):
        self._file = open(path, 'w') if path else None
        self._rows = []
        if self._file is not None:
            cols = ['sample'] + [f'{j}_{c}' for j in joint_names for c in ('answered',
                                                                           'effort')]
            self._file.write(','.join(cols) + '\n')

    def add(self, k, answered, efforts):
        if self._file is None:
            return
        row = [str(k)]
        for m, u in zip(answered, efforts):
            row += [str(int(m)), repr(float(u))]
        self._rows.append(','.join(row))
        if len(self._rows) >= self.BLOCK:
            self.flush()

    def flush(self):
        if self._file is not None and self._rows:
            self._file.write('\n'.join(self._rows) + '\n')
            self._file.flush()
            self._rows = []

    def close(self):
        self.flush()
        if self._file is not None:
            self._file.close()
            self._file = None


def read_schedule(path):
    """
    Read a schedule log.

    Returns
    -------
    (joint_names, answered, efforts)
        ``answered`` int array (samples x joints), ``efforts`` float array (same shape).

    """
    with open(path) as f:
        header = f.readline().strip().split(',')
    names = [c[:-len('_answered')] for c in header[1::2]]
    data = np.loadtxt(path, delimiter=',', skiprows=1, ndmin=2)
    if data.size == 0:
        data = np.empty((0, len(header)))
    return names, data[:, 1::2].astype(np.int64), data[:, 2::2]


class DriveWatchdogLog:
    """
    Real time: a notice when the drive watchdog starts zeroing a joint, one when it stops.

    Each joint's notices come at most once per ``min_interval`` seconds. ROS-free:
    :meth:`update` takes what each sample applied and returns the lines to log. A change
    that comes within ``min_interval`` of the joint's last notice is held, and said (with
    the number of stretches in between) once the interval has passed, so the last
    notice always tells the joint's current state. A joint that never had a command is not
    reported (nothing started yet; the diagnostics say "waiting").
    """

    def __init__(self, joint_names, timeout_samples, min_interval=1.0, clock=time.monotonic):
        self.joint_names = list(joint_names)
        self.timeout_samples = int(timeout_samples)
        self.min_interval = float(min_interval)
        self._clock = clock
        n = len(self.joint_names)
        self.zeroed = [False] * n  # what the last sample applied
        self._reported = [False] * n  # what the last notice said
        self._last_notice = [-math.inf] * n
        self._changes = [0] * n  # state changes since the last notice
        self._zeroed_from = [0] * n  # first zeroed sample of the current stretch
        self._zeroed_samples = [0] * n  # samples zeroed since the last "return" notice

    def update(self, k, zeroed, commanded):
        """
        Take sample ``k``'s state; return the notices (str) to log now.

        Parameters
        ----------
        k : int
            The sample just applied.
        zeroed : sequence of bool
            Per joint, whether the watchdog applied zero effort for ``k``.
        commanded : sequence of bool
            Per joint, whether a command ever arrived.

        """
        notices = []
        now = None
        for j, (z, c) in enumerate(zip(zeroed, commanded)):
            z = bool(z) and bool(c)
            if z != self.zeroed[j]:
                self.zeroed[j] = z
                self._changes[j] += 1
                if z:
                    self._zeroed_from[j] = k
            if z:
                self._zeroed_samples[j] += 1
            if z == self._reported[j]:
                continue
            now = self._clock() if now is None else now
            if now - self._last_notice[j] < self.min_interval:
                continue
            notices.append(self._notice(j, k))
            self._reported[j] = z
            self._last_notice[j] = now
            self._changes[j] = 0
        return notices

    def _notice(self, j, k):
        joint = self.joint_names[j]
        between = (self._changes[j] - 1) // 2  # stretches begun and ended meanwhile
        also = f' (and {between} shorter stretch{"es" if between > 1 else ""} since the last ' \
            'notice)' if between > 0 else ''
        if self.zeroed[j]:
            return (f'{joint}: no command within {self.timeout_samples} samples at sample '
                    f'{self._zeroed_from[j]}: the drive watchdog applies zero effort until '
                    f'commands return{also}')
        zeroed, self._zeroed_samples[j] = self._zeroed_samples[j], 0
        return (f'{joint}: commands again at sample {k}; the drive watchdog had applied zero '
                f'effort for {zeroed} samples{also}')


class PlantSimulatorNode(Node):
    """Step a ROS-free plant model in lockstep with its joint controllers, or in real time."""

    def __init__(self, node_name='plant_simulator', **kwargs):
        super().__init__(node_name, **kwargs)
        plant = declare_checked(self, 'plant', 'flywheel_rig', 'plant model', read_only=True,
                                choices=list(PLANTS))
        self.sample_time = declare_checked(
            self, 'sample_time', 0.001, 'plant/controller sample time Ts [s]', minimum=1e-6,
            maximum=1.0, read_only=True)
        self.mode = declare_checked(self, 'mode', 'lockstep', 'stepping mode', read_only=True,
                                    choices=list(qos.PROFILES))
        self.duration = declare_checked(
            self, 'duration', 0.0, 'simulated seconds to run, then stop (0: forever) [s]',
            minimum=0.0, maximum=1e6, read_only=True)
        delay = declare_checked(
            self, 'command_delay_samples', 0, 'computation delay: the command answering '
            'sample k acts over [k+d, k+d+1] (0: ideal lockstep; 1: a digital rig)',
            minimum=0, maximum=1000, read_only=True)
        self.command_timeout = declare_checked(
            self, 'command_timeout', 0.5, 'lockstep: wall time to wait for a command [s]',
            minimum=1e-4, maximum=60.0)
        self.startup_timeout = declare_checked(
            self, 'startup_timeout', 30.0, 'lockstep: wall time to wait for the first '
            'commands (controllers waiting for their reference) [s]', minimum=0.01,
            maximum=600.0)
        dead_after = declare_checked(
            self, 'dead_after_missed', 3, 'lockstep: consecutive missed samples after which '
            'a joint is declared dead and no longer waited for (zero effort until it answers '
            'again; 0: always wait)', minimum=0, maximum=1000000, read_only=True)
        timeout_samples = declare_checked(
            self, 'realtime_timeout_samples', 5, 'real time: a joint whose newest command '
            'is more than this many samples old gets zero effort (the drive watchdog)',
            minimum=0, maximum=1000000, read_only=True)
        self.wait_for_subscribers = declare_checked(
            self, 'wait_for_subscribers', 0, 'start only when /joint_states has this many '
            'subscribers (controllers + recorder)', minimum=0, maximum=1000)
        self.wait_for_truth_subscribers = declare_checked(
            self, 'wait_for_truth_subscribers', 0, 'start only when ~/true_state (and '
            '/coupling_torque) have this many subscribers (the recorder)', minimum=0,
            maximum=1000)
        self.wait_for_command_publishers = declare_checked(
            self, 'wait_for_command_publishers', 0, 'start only when the command input has '
            'matched this many publishers in all (the controllers, or the mux): a command '
            'sent before its reader matched is lost', minimum=0, maximum=1000)
        self.start_delay = declare_checked(
            self, 'start_delay', 0.0, 'wall time to wait after the subscribers are there, '
            'so that every endpoint has matched [s]', minimum=0.0, maximum=60.0)
        start_after = declare_checked(
            self, 'start_after', '', 'start only once this std_msgs/Bool topic (latched) '
            'says true, e.g. /bag_recorder/ready: the recorder has matched every publisher '
            '(empty: do not wait)', read_only=True)
        self._start_allowed = not start_after
        if start_after:
            self.create_subscription(Bool, start_after, self._on_start_allowed,
                                     qos.REFERENCE)
        self.exit_when_done = declare_checked(
            self, 'exit_when_done', True, 'shut down after duration')
        schedule_file = declare_checked(
            self, 'schedule_file', '', 'CSV log of the command each sample applied (the '
            'plain loop replays it; empty: none)', read_only=True)
        self._rt = {
            'priority': declare_checked(
                self, 'realtime_priority', 0, 'real time: SCHED_FIFO priority of the '
                'stepping thread (0: default scheduler)', minimum=0, maximum=99,
                read_only=True),
            'cpus': declare_checked(
                self, 'cpu_affinity', [-1], 'real time: CPUs the process may run on '
                '([-1]: any)', read_only=True),
            'switch_interval': declare_checked(
                self, 'switch_interval', 0.0002, 'real time: Python thread switch interval '
                '(how long another thread may hold the GIL while the stepping thread '
                'waits; 0: Python default 5 ms) [s]', minimum=0.0, maximum=0.1,
                read_only=True),
            'gc_mode': declare_checked(
                self, 'gc_mode', 'freeze', 'real time: garbage collector (default, freeze: '
                'start-up objects never rescanned, disable)', read_only=True,
                choices=['default', 'freeze', 'disable']),
        }
        initial = declare_checked(self, 'initial_position', [0.0],
                                  'initial joint positions (one per joint; [0.0]: all zero) '
                                  '[rad or m]', read_only=True)
        joint_states_topic = declare_checked(self, 'joint_states_topic', 'joint_states',
                                             'sensor_msgs/JointState output', nonempty=True)
        command_interface = declare_checked(
            self, 'command_interface', 'joint_command', 'command input: joint_command '
            '(flexarm_msgs/JointCommand, stamped), float64_multi_array (std_msgs/'
            'Float64MultiArray, as a ros2_control forward/group effort controller takes it) '
            'or float64 (std_msgs/Float64 per joint); the unstamped ones answer the newest '
            'sample', read_only=True, choices=list(COMMAND_INTERFACES))
        command_topic = declare_checked(
            self, 'command_topic', 'joint_commands', 'command input topic; for '
            'float64_multi_array one group topic (joints in command_joints order) or a '
            'pattern with {joint} (one single-element array per joint); for float64 a '
            'pattern with {joint}', read_only=True, nonempty=True)
        command_joints = declare_checked(
            self, 'command_joints', [''], 'float64_multi_array group topic: the joints of '
            'its data, in order ([\'\']: the plant\'s joint order)', read_only=True)
        diagnostics_period = declare_checked(
            self, 'diagnostics_period', 1.0, '/diagnostics period (0: none) [s]',
            minimum=0.0, maximum=3600.0, read_only=True)
        coupling_topic = declare_checked(self, 'coupling_torque_topic', 'coupling_torque',
                                         'flexarm_msgs/CouplingTorque output (strain gauges)',
                                         nonempty=True)
        model_cls, params_cls = get_plant(plant)
        self._params = DataclassParameters(self, 'rig', params_cls, read_only=True)
        refuse_unknown(self, ['rig'])
        self._rt['cpus'] = [c for c in self._rt['cpus'] if c >= 0]
        try:
            self.ts_ns = sample_time_ns(self.sample_time)
            # The joints may come from the model (a MuJoCo file): ask an instance.
            probe = model_cls(self._params.value, self.sample_time)
            initial = per_item('initial_position', initial, len(probe.joint_names), 0.0)
            self.plant = model_cls(self._params.value, self.sample_time,
                                   initial_position=tuple(initial))
        except ParameterError:
            raise
        except ValueError as exc:
            raise ParameterError(f'parameter {exc}') from None
        self.joint_names = list(self.plant.joint_names)
        self._n = len(self.joint_names)
        self._index = {name: i for i, name in enumerate(self.joint_names)}
        self.total_samples = (int(round(self.duration / self.sample_time)) + 1
                              if self.duration > 0 else None)
        realtime = self.mode == 'realtime'
        self.input = CommandInput(self.joint_names, delay, exact=not realtime,
                                  timeout_samples=timeout_samples, dead_after=dead_after)
        self._watchdog_log = DriveWatchdogLog(self.joint_names, timeout_samples)
        try:
            self._schedule = ScheduleLog(schedule_file, self.joint_names)
        except OSError as exc:
            raise ParameterError(f'parameter schedule_file: '
                                 f'{describe_os_error(exc, schedule_file)}') from None

        self.k = 0
        self.published = 0
        self.rejected_commands = 0
        self.done = False
        self._started = False
        self._finished = False
        self._done_at = None
        self._ready_since = None
        self._wall_start = None
        self._cpu_start = 0.0
        # At the real-time start (s, None: not known): the hypervisor's steal, and how long
        # the stepping thread (native id) had waited for a CPU.
        self._steal_start = None
        self._stepper_id = None
        self._cpu_wait_start = None
        self._published_at = 0.0
        self._publish_ns = np.full(LATENCY_RING, -1, dtype=np.int64)
        self._publish_wall = np.zeros(LATENCY_RING, dtype=np.int64)
        self._latency = LatencyHistogram()  # whole run (bounded memory however long)
        self._latency_period = LatencyHistogram()  # since the last diagnostics report
        self._thread = None
        self._pacer = None
        self._input_lock = threading.Lock()
        # Real time: the sample whose progress line is due, logged once its answers are in.
        self._progress_due = None
        self._progress_lock = threading.Lock()

        data = qos.data(self.mode)
        lossless = not realtime
        self._js_pub = GuardedPublisher(
            self, self.create_publisher(JointState, joint_states_topic, data), lossless)
        self._true_pub = GuardedPublisher(
            self, self.create_publisher(JointState, '~/true_state', data), lossless)
        self._coupling_pub = None
        # The records without arrays: the per-sample path packs them straight into CDR.
        self._sense, self._true_values, truth_names = sample_accessors(self.plant)
        if self._sense()[3] is not None:
            self._coupling_pub = GuardedPublisher(
                self, self.create_publisher(CouplingTorque, coupling_topic, data), lossless)
        self._clock_pub = GuardedPublisher(
            self, self.create_publisher(ClockMsg, '/clock', qos.CLOCK))
        self._subscribe_commands(command_interface, command_topic, command_joints)
        # Everything before the arrays is encoded once.
        self._js_encoder = JointStateEncoder(self.joint_names)
        self._truth_encoder = JointStateEncoder(truth_names)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        period = 0.05 if realtime else min(0.01, self.command_timeout / 5.0)
        self._timer = self.create_timer(period, self._on_timer, clock=steady)
        self._reported = None
        self._period = (None, None)
        self._diagnostics = DiagnosticsPublisher(
            self, [Check('simulation', self._report_simulation)] + [
                Check(f'drive {j}', lambda i=i: self._report_drive(i))
                for i, j in enumerate(self.joint_names)],
            diagnostics_period, hardware_id=plant)
        self.get_logger().info(
            f'{plant} ({", ".join(self.joint_names)}), {self.mode}, Ts={self.sample_time} s, '
            f'{self.total_samples or "unlimited"} samples, command delay {delay} samples')

    # -- publishing ---------------------------------------------------------------------
    def _publish_sample(self):
        # Encoded straight to CDR bytes (wire_format): what rclpy would send, 3x faster.
        sec, nsec = sample_stamp(self.k, self.ts_ns)
        position, velocity, effort, coupling = self._sense()
        if self._clock_pub.get_subscription_count():
            self._clock_pub.publish(encode_clock(sec, nsec))
        if self._coupling_pub is not None:
            # Before /joint_states: a controller that needs both then rarely has to wait.
            self._coupling_pub.publish(encode_named_values(
                sec, nsec, self.joint_names, coupling))
        slot = self.k % LATENCY_RING
        self._publish_ns[slot] = self.k
        self._publish_wall[slot] = time.monotonic_ns()
        self._js_pub.publish(self._js_encoder.encode(
            sec, nsec, position, () if velocity is None else velocity,
            () if effort is None else effort))
        self._true_pub.publish(self._truth_encoder.encode(sec, nsec, *self._true_values()))
        self.published += 1
        self._published_at = time.monotonic()

    # -- inputs -------------------------------------------------------------------------
    def _subscribe_commands(self, interface, topic, group_joints):
        profile = qos.fan_in(self.mode)
        per_joint = '{joint}' in topic
        self._command_subscriptions = []  # _ready counts their publishers

        def subscribe_command(*args, **kwargs):
            self._command_subscriptions.append(self.create_subscription(*args, **kwargs))
        if interface == 'joint_command':
            subscribe_command(JointCommand, topic, self._on_command, profile, raw=True)
            return
        if interface == 'float64' and not per_joint:
            raise ParameterError('parameter command_topic must contain {joint} for '
                                 f'float64 commands (got {topic!r})')
        if per_joint:
            msg_type = Float64 if interface == 'float64' else Float64MultiArray
            decode = decode_float64 if interface == 'float64' else decode_float64_multi_array
            for i, joint in enumerate(self.joint_names):
                subscribe_command(
                    msg_type, topic.replace('{joint}', joint),
                    lambda data, i=i: self._on_unstamped(data, decode, [i]), profile,
                    raw=True)
            return
        names = [j for j in group_joints if j] or list(self.joint_names)
        unknown = [j for j in names if j not in self._index]
        if unknown or len(set(names)) != len(names):
            raise ParameterError(f'parameter command_joints must name plant joints, each '
                                 f'once (got {names}; the plant has {self.joint_names})')
        order = [self._index[j] for j in names]
        subscribe_command(
            Float64MultiArray, topic,
            lambda data: self._on_unstamped(data, decode_float64_multi_array, order),
            profile, raw=True)

    def _on_unstamped(self, data, decode, joints):
        """Take an unstamped command as the answer to the newest sample (latest-only)."""
        values = decode_or_refuse(decode, data, self._refuse_command, 'command')
        if values is None:
            return
        values = values if isinstance(values, tuple) else (values,)
        if len(values) != len(joints) or not all(math.isfinite(v) for v in values):
            self._refuse_command(f'a command with {len(values)} values for {len(joints)} '
                                 'joints, or a non-finite one')
            return
        now = time.monotonic_ns()
        for j, value in zip(joints, values):
            self._accept_command(j, self.k, value, now)

    def _refuse_command(self, why):
        self.rejected_commands += 1
        self.get_logger().warning(f'rejected {why}; {self.rejected_commands} so far',
                                  throttle_duration_sec=1.0)

    def _on_command(self, data):
        now = time.monotonic_ns()
        msg = decode_or_refuse(decode_joint_command, data, self._refuse_command, 'command')
        if msg is None:
            return
        i = self._index.get(msg.joint_name)
        stamp_ns = stamp_to_ns(msg.measurement_sec, msg.measurement_nanosec)
        m, rest = divmod(stamp_ns, self.ts_ns)
        if i is None or not math.isfinite(msg.effort) or rest or m < 0:
            self._refuse_command(f'a command for {msg.joint_name!r} (unknown joint, '
                                 'non-finite effort or a stamp that is no sample)')
            return
        self._accept_command(i, m, msg.effort, now)

    def _accept_command(self, i, m, effort, now):
        """Joint ``i``'s command answering measurement ``m``, received at ``now`` (ns)."""
        was_alive = self.input.alive[i]
        with self._input_lock:  # the real-time stepping thread selects concurrently
            new = self.input.receive(i, m, effort, current=self.k)
        if not new:
            return
        slot = m % LATENCY_RING
        if self._publish_ns[slot] == m:
            self._latency.add(now - self._publish_wall[slot])
            self._latency_period.add(now - self._publish_wall[slot])
        if not was_alive and self.input.alive[i]:
            self.get_logger().info(f'{self.joint_names[i]}: commands again at sample '
                                   f'{self.k}; waited for again')
        due = self._progress_due
        if due is not None and m >= due and all(
                n >= due for n, alive in zip(self.input.newest, self.input.alive) if alive):
            self._log_progress_due()
        if self.mode == 'lockstep' and self._started and not self.done:
            self._advance_while_answered()

    # -- stepping -----------------------------------------------------------------------
    def _advance_while_answered(self, limit=1):
        """Lockstep: integrate while every live joint has answered (``limit`` samples)."""
        for _ in range(limit):
            if self.done or self.input.waiting_for(self.k):
                return
            self._advance()

    def _advance(self):
        alive_before = list(self.input.alive)
        efforts, answered = self.input.select(self.k)
        self._schedule.add(self.k, answered, efforts)
        for i in range(self._n):
            if alive_before[i] and not self.input.alive[i]:
                self.get_logger().error(
                    f'{self.joint_names[i]}: {self.input.dead_after} samples in a row without '
                    f'a command: declared dead (zero effort, not waited for) at sample '
                    f'{self.k}')
            elif self.input.alive[i] and not self.input.has(i, self.k):
                self.get_logger().warning(
                    f'{self.joint_names[i]}: no command for sample {self.k} within the '
                    f'timeout; zero effort ({self.input.missed[i]} missed)',
                    throttle_duration_sec=1.0)
        self.plant.step(efforts)
        self.k += 1
        if self.k % 1000 == 0:
            self.get_logger().info(f'progress: sample {self.k}/{self.total_samples or "-"}')
        if self.total_samples is not None and self.k >= self.total_samples:
            self._finish()
            return
        self._publish_sample()

    def _on_start_allowed(self, msg):
        self._start_allowed = self._start_allowed or bool(msg.data)

    def _ready(self):
        if not self._start_allowed:
            return False
        if self._js_pub.get_subscription_count() < self.wait_for_subscribers:
            return False
        for pub in (self._true_pub, self._coupling_pub):
            if pub is not None and \
                    pub.get_subscription_count() < self.wait_for_truth_subscribers:
                return False
        if sum(sub.get_publisher_count() for sub in self._command_subscriptions) < \
                self.wait_for_command_publishers:
            return False
        now = time.monotonic()
        if self._ready_since is None:
            self._ready_since = now
        return now - self._ready_since >= self.start_delay

    def _on_timer(self):
        if self.done:
            return
        if not self._started:
            if not self._ready():
                return
            self._started = True
            self._wall_start = time.monotonic()
            self._cpu_start = time.process_time()
            self.get_logger().info('started')
            if self.mode == 'realtime':
                self._thread = threading.Thread(target=self._realtime_loop,
                                                name='plant_simulator_clock', daemon=True)
                self._thread.start()
            else:
                self._publish_sample()
            return
        if self.mode == 'realtime':
            return
        if not self.input.waiting_for(self.k):
            # Nobody to wait for (every joint dead): run free, a block per timer tick.
            self._advance_while_answered(limit=100)
            return
        timeout = self.startup_timeout if self.k == 0 else self.command_timeout
        if time.monotonic() - self._published_at > timeout:
            self._advance()

    def _realtime_loop(self):
        for notice in configure_realtime(**self._rt):
            self.get_logger().warning(notice)
        self._pacer = pacer = Pacer(self.ts_ns)
        self._steal_start = steal_seconds()
        self._stepper_id = threading.get_native_id()
        self._cpu_wait_start = cpu_wait_seconds(self._stepper_id)
        pacer.start()
        self._wall_start = time.monotonic()
        self._publish_sample()
        k = 0
        while not self.done and self.context.ok():
            pacer.wait(k + 1)
            with self._input_lock:
                efforts, answered = self.input.select(k)
            self._schedule.add(k, answered, efforts)
            self.plant.step(efforts)
            self._log_watchdog(k, answered)
            k += 1
            self.k = k
            if self.total_samples is not None and k >= self.total_samples:
                self._finish()
                return
            self._publish_sample()
            # After the publish (the controllers answer meanwhile): the next noise draws.
            self.plant.prefetch()
            # Not logged here: a log line holds this thread ~0.35 ms (console, file and
            # /rosout), which made every 1,000th sample's answer late. The command callback
            # logs it once that sample's answers are in, in the period's slack.
            if k % 1000 == 0:
                self._progress_due = k
            elif self._progress_due is not None and \
                    k - self._progress_due >= PROGRESS_DEFER_SAMPLES:
                self._log_progress_due()  # a joint that does not answer: log it anyway

    def _log_progress_due(self):
        with self._progress_lock:  # the command callback and this thread: once
            due, self._progress_due = self._progress_due, None
        if due is not None:
            self.get_logger().info(f'progress: sample {due}/{self.total_samples or "-"}')

    def _log_watchdog(self, k, answered):
        """Real time: WARN when the drive watchdog starts or stops zeroing a joint."""
        if k < self.input.delay:
            return  # nothing can answer these samples yet
        for notice in self._watchdog_log.update(
                k, answered == NONE, [n != NONE for n in self.input.newest]):
            self.get_logger().warning(notice)

    def _finish(self):
        self.done = True
        self._done_at = time.monotonic()
        self._schedule.flush()
        wall = self._done_at - self._wall_start
        cpu = time.process_time() - self._cpu_start
        missed = {j: int(v) for j, v in zip(self.joint_names, self.input.missed)}
        self.get_logger().info(
            f'done: {self.published} samples published in {wall:.2f} s wall '
            f'({self.published / max(wall, 1e-9):.0f} samples/s, process CPU {cpu:.2f} s); '
            f'missed commands '
            f'{missed}; rejected {self.rejected_commands}; dead '
            f'{[j for j, a in zip(self.joint_names, self.input.alive) if not a]}')
        lat = self._latency
        if lat.count:
            self.get_logger().info(
                f'latency measurement->command: median {lat.percentile(50) * 1e-6:.3f} ms, '
                f'p99 {lat.percentile(99) * 1e-6:.3f} ms, max {lat.max_ns * 1e-6:.3f} ms '
                f'({lat.count} commands)')
        if self.mode == 'realtime':
            simulated = (self.k - 1) * self.sample_time
            late = {j: int(v) for j, v in zip(self.joint_names, self.input.late)}
            timed_out = {j: int(v) for j, v in zip(self.joint_names, self.input.timed_out)}
            causes = self._lateness_causes(self._cpu_wait_ms(), self._steal_ms())
            self.get_logger().info(
                f'realtime: factor {simulated / max(wall, 1e-9):.4f} (simulated/wall), '
                f'late wake-ups {self._pacer.late}, max lateness '
                f'{self._pacer.max_lateness_ns * 1e-6:.3f} ms; late commands {late}; '
                f'zero effort by the watchdog {timed_out}'
                + ''.join(f'; {cause}' for cause in causes))

    def _steal_ms(self):
        """Return the hypervisor's steal since the real-time start, ms (None: not known)."""
        return self._ms_since(self._steal_start, steal_seconds)

    def _cpu_wait_ms(self):
        """Return how long the stepping thread has waited for a CPU since it started, ms."""
        return self._ms_since(self._cpu_wait_start,
                              lambda: cpu_wait_seconds(self._stepper_id))

    @staticmethod
    def _ms_since(start, read_seconds):
        # None before the real-time start (lockstep: no file is read) or where not known.
        if start is None:
            return None
        now = read_seconds()
        return None if now is None else (now - start) * 1e3

    @staticmethod
    def _lateness_causes(wait, steal):
        # Where late wake-ups' time went (ms, None: not known): ready but not running
        # (other threads on the CPU: a higher priority helps) or the host running another
        # guest (nothing helps).
        return ([] if wait is None else [f'stepping thread waited for a CPU {wait:.0f} ms']) \
            + ([] if steal is None else [f'hypervisor steal {steal:.0f} ms (all CPUs)'])

    # -- diagnostics --------------------------------------------------------------------
    def _counters(self):
        return {'k': self.k, 'wall': time.monotonic(), 'rejected': self.rejected_commands,
                'late_wakeups': self._pacer.late if self._pacer is not None else 0,
                'steal_ms': self._steal_ms(), 'cpu_wait_ms': self._cpu_wait_ms(),
                'missed': self.input.missed.copy(), 'late': self.input.late.copy(),
                'timed_out': self.input.timed_out.copy()}

    def _report_simulation(self):
        # Called first in every report: take the period's counters for every check.
        before, now = self._reported, self._counters()
        self._reported, self._period = now, (before, now)
        lat, self._latency_period = self._latency_period, LatencyHistogram()
        state = ('done' if self.done else 'running' if self._started else
                 'waiting for subscribers')
        values = {'mode': self.mode, 'state': state, 'sample': self.k,
                  'rejected commands': self.rejected_commands}
        if before is None or not self._started:
            return Report(OK, state, values)
        dt = max(now['wall'] - before['wall'], 1e-9)
        rate = (now['k'] - before['k']) / dt
        values['rate [samples/s]'] = rate
        values['real-time factor'] = rate * self.sample_time
        if lat.count:
            values.update({'latency median [ms]': lat.percentile(50) * 1e-6,
                           'latency p99 [ms]': lat.percentile(99) * 1e-6,
                           'latency max [ms]': lat.max_ns * 1e-6})
        levels, why = [OK], []
        if self.mode == 'realtime' and not self.done:
            values['late wake-ups'] = now['late_wakeups']
            steal, wait = (now[key] - before[key] if now[key] is not None and
                           before[key] is not None else None
                           for key in ('steal_ms', 'cpu_wait_ms'))
            if steal is not None:
                values['hypervisor steal [ms]'] = steal
            if wait is not None:
                values['stepping thread waited for a CPU [ms]'] = wait
            if rate * self.sample_time < 0.9:
                levels.append(ERROR)
                why.append(f'real time not held (factor {rate * self.sample_time:.2f})')
            elif now['late_wakeups'] > before['late_wakeups']:
                levels.append(WARN)
                causes = ', '.join(self._lateness_causes(wait, steal))
                why.append('late wake-ups' + (f' ({causes})' if causes else ''))
        if now['rejected'] > before['rejected']:
            levels.append(WARN)
            why.append(f'{now["rejected"] - before["rejected"]} commands rejected')
        return Report(worst(*levels), '; '.join(why) or state, values)

    def _report_drive(self, i):
        before, now = self._period
        values = {'alive': bool(self.input.alive[i]),
                  'missed commands': int(self.input.missed[i]),
                  'late commands': int(self.input.late[i]),
                  'watchdog zero effort': int(self.input.timed_out[i])}
        if not self.input.alive[i]:
            return Report(ERROR, 'no commands: declared dead, zero effort', values)
        if before is None or now is None:
            return Report(OK, 'commands arriving' if self._started else 'waiting', values)
        if now['timed_out'][i] > before['timed_out'][i]:
            return Report(ERROR, 'commands too old: watchdog applied zero effort', values)
        if now['missed'][i] > before['missed'][i]:
            return Report(WARN, 'missed commands (zero effort for those samples)', values)
        if now['late'][i] > before['late'][i]:
            return Report(WARN, 'late commands (an older one applied)', values)
        return Report(OK, 'commands arriving', values)

    @property
    def missed(self):
        """Return, per joint, the samples it went without its command (lockstep)."""
        return self.input.missed

    def ack_wait(self):
        """
        Return how long, once done, to wait for every subscriber's acknowledgements, and why.

        A dead subscriber never acknowledges (DDS keeps it matched until its participant's
        lease expires, 20 s), so the wait is what the living may still be owed: in lockstep
        with no peer known dead, every sample to a lagging recorder (:data:`ACK_WAIT_S`);
        with a joint declared dead (its controller is gone: the living have answered every
        sample), or in real time (keep-last: at most the newest sample is owed),
        :data:`DEAD_PEER_ACK_WAIT_S`, and less once the recorder has acknowledged every
        sample (:meth:`finished`). What was delivered but is not yet acknowledged is in
        the recorder's reader cache, which it writes out when it stops.
        """
        if self.mode == 'realtime':
            gone = [j for j, z in zip(self.joint_names, self._watchdog_log.zeroed) if z]
            why = 'real time keeps only the newest sample'
            if gone:
                why += f'; commands of {", ".join(gone)} stopped'
            return DEAD_PEER_ACK_WAIT_S, why
        dead = [j for j, a in zip(self.joint_names, self.input.alive) if not a]
        if dead:
            return DEAD_PEER_ACK_WAIT_S, f'controller of {", ".join(dead)} dead'
        return ACK_WAIT_S, 'every peer alive'

    def finished(self):
        """Return True once done and every subscriber has the samples (or :meth:`ack_wait`)."""
        if not (self.done and self.exit_when_done):
            return False
        if not self._finished:
            acked = all(pub.wait_for_all_acked(Duration(nanoseconds=0))
                        for pub in (self._js_pub, self._true_pub, self._coupling_pub)
                        if pub is not None)
            limit, why = self.ack_wait()
            # The bounded wait is the one where the living controllers have answered every
            # sample (lockstep) or want only the newest (real time): the recorder was owed
            # the rest; once it has it, the run is delivered.
            if not acked and limit == DEAD_PEER_ACK_WAIT_S and self._recorder_has_everything():
                self.get_logger().info(
                    f'delivered: the recorder acknowledged every sample '
                    f'{time.monotonic() - self._done_at:.2f} s after the end ({why})')
                self._finished = True
                return True
            if not acked and time.monotonic() - self._done_at < limit:
                return False
            if not acked:
                self.get_logger().warning(
                    f'not every sample was acknowledged within {limit:g} s of the end '
                    f'({why}); exiting')
            else:  # what a run waits for before stopping the other nodes
                self.get_logger().info(
                    f'delivered: every subscriber acknowledged every sample '
                    f'{time.monotonic() - self._done_at:.2f} s after the end')
            self._finished = True
        return True

    def _recorder_has_everything(self):
        """
        Return True if ``~/true_state``'s subscribers acknowledged every sample.

        Only a recorder subscribes to the true state, and it takes ``/joint_states`` and
        ``/coupling_torque``, published just before it each sample, with it: the truth
        acknowledged is the run's record delivered, whoever else is dead.
        """
        truth = self._true_pub
        return (self.wait_for_truth_subscribers > 0
                and truth.get_subscription_count() >= self.wait_for_truth_subscribers
                and truth.wait_for_all_acked(Duration(nanoseconds=0)))

    def close(self):
        """Stop the stepping thread and close the schedule log."""
        self.done = True
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._schedule.close()


def main(args=None):
    """Simulate until ``duration`` (or shutdown)."""
    return run_node(PlantSimulatorNode, 'plant_simulator', args)


if __name__ == '__main__':
    sys.exit(main())
