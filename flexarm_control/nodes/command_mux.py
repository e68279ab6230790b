"""
command_mux: the joint controllers' commands gathered into one group command for a robot.

A ros2_control ``effort_controllers/JointGroupEffortController`` (a
forward_command_controller) takes one ``std_msgs/Float64MultiArray`` with the efforts of
all its joints, in its configured order, on ``/<controller>/commands``, and holds the last
one forever. This node subscribes to the flexarm controllers' stamped
``flexarm_msgs/JointCommand`` and publishes, for each measurement stamp, one array in the
group's joint order (``joints``) as soon as every joint has answered that stamp. It is the
safe path to such a controller:

* a joint whose command for a stamp has not come ``timeout`` seconds after the first
  command of that stamp (or once a newer stamp is complete) gets zero effort in that
  array, and is counted and reported (a dead law stops its joint, the others go on);
* no command at all for ``timeout``: one array of zeros is published (every joint
  stops) and the watchdog is reported; it resumes when commands return;
* late commands (for a stamp already published) are dropped and counted, never sent.

Its cost on the path is measured in ``benchmarks/mux_latency.py``. Diagnostics on
``/diagnostics``.
"""

import math
import sys
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from flexarm_control.ros_interface import qos
from flexarm_control.ros_interface.diagnostics import (
    Check, DiagnosticsPublisher, ERROR, OK, Report, WARN)
from flexarm_control.ros_interface.node_main import run_node
from flexarm_control.ros_interface.parameters import declare_checked, ParameterError
from flexarm_control.ros_interface.publishing import GuardedPublisher
from flexarm_control.ros_interface.wire_format import (
    decode_joint_command, decode_or_refuse, encode_float64_multi_array)
from flexarm_control.timing import stamp_to_ns
from flexarm_msgs.msg import JointCommand
from std_msgs.msg import Float64MultiArray

PENDING_LIMIT = 64  # stamps being gathered at once; older ones are published as they are


class CommandMuxNode(Node):
    """Gather stamped per-joint commands into one Float64MultiArray per stamp."""

    def __init__(self, node_name='command_mux', **kwargs):
        super().__init__(node_name, **kwargs)
        joints = declare_checked(self, 'joints', [''], 'joints of the group command, in the '
                                 'order the robot\'s group controller expects', read_only=True)
        input_topic = declare_checked(self, 'input_topic', 'joint_commands',
                                      'flexarm_msgs/JointCommand input (the controllers\')',
                                      read_only=True, nonempty=True)
        output_topic = declare_checked(self, 'output_topic', 'effort_controller/commands',
                                       'std_msgs/Float64MultiArray output (the group '
                                       'controller\'s commands topic)', read_only=True,
                                       nonempty=True)
        self.timeout = declare_checked(
            self, 'timeout', 0.005, 'wall time a stamp waits for its last joint, and after '
            'which silence stops every joint [s]', minimum=1e-4, maximum=60.0)
        profile = declare_checked(self, 'qos_profile', 'realtime', 'QoS of input and output '
                                  '(realtime: keep-last, never blocks; lockstep: lossless)',
                                  read_only=True, choices=list(qos.PROFILES))
        wait = declare_checked(
            self, 'wait_for_subscribers', 0, 'hold group commands until the output has '
            'matched this many subscriptions (the simulator or robot, a recorder): an '
            'array sent before the writer knows a reader never reaches it; lockstep holds '
            'every one, realtime the newest (0: never hold)', minimum=0, maximum=1000,
            read_only=True)
        period = declare_checked(self, 'diagnostics_period', 1.0, '/diagnostics period '
                                 '(0: none) [s]', minimum=0.0, maximum=60.0, read_only=True)
        self.joints = [j for j in joints if j]
        if not self.joints or len(set(self.joints)) != len(self.joints):
            raise ParameterError('parameter joints must name the group\'s joints, each once '
                                 f'(got {list(joints)})')
        self._index = {j: i for i, j in enumerate(self.joints)}
        self._n = len(self.joints)
        self._pending = {}  # stamp ns -> [efforts (nan: missing), first arrival (monotonic)]
        self._published_ns = -1
        self._last_arrival = None
        self.stopped = False  # the watchdog's zero array is out
        self.published = 0
        self.missing = [0] * self._n
        self.late = 0
        self.rejected = 0
        self.watchdog_trips = 0
        self._reported = ([0] * self._n, 0)
        self._pub = GuardedPublisher(self, self.create_publisher(
            Float64MultiArray, output_topic, qos.data(profile)), profile == 'lockstep', wait)
        self.create_subscription(JointCommand, input_topic, self._on_command,
                                 qos.fan_in(profile), raw=True)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.timeout / 2.0, self._on_timer, clock=steady)
        self._diagnostics = DiagnosticsPublisher(self, [Check('group command', self._report)],
                                                 period)
        self.get_logger().info(f'{input_topic} -> {output_topic} ({", ".join(self.joints)}), '
                               f'timeout {self.timeout * 1e3:.1f} ms')

    def _on_command(self, data):
        msg = decode_or_refuse(decode_joint_command, data, self._refuse, 'command')
        if msg is None:
            return
        j = self._index.get(msg.joint_name)
        if j is None or not math.isfinite(msg.effort):
            self._refuse(f'command for {msg.joint_name!r} (not in the group, or non-finite)')
            return
        stamp = stamp_to_ns(msg.measurement_sec, msg.measurement_nanosec)
        now = time.monotonic()
        self._last_arrival = now
        if stamp <= self._published_ns:
            self.late += 1
            return
        entry = self._pending.get(stamp)
        if entry is None:
            entry = self._pending[stamp] = [[math.nan] * self._n, now]
        if math.isnan(entry[0][j]):
            entry[0][j] = msg.effort
        if all(not math.isnan(e) for e in entry[0]):
            self._publish_through(stamp)
        elif len(self._pending) > PENDING_LIMIT:
            self._publish_through(min(self._pending))

    def _publish_through(self, stamp):
        """Publish every pending stamp up to ``stamp``, missing joints at zero effort."""
        for s in sorted(k for k in self._pending if k <= stamp):
            efforts, _ = self._pending.pop(s)
            for j, e in enumerate(efforts):
                if math.isnan(e):
                    self.missing[j] += 1
                    efforts[j] = 0.0
                    self.get_logger().warning(
                        f'{self.joints[j]}: no command for stamp {s} within '
                        f'{self.timeout * 1e3:.1f} ms; zero effort ({self.missing[j]} so far)',
                        throttle_duration_sec=1.0)
            self._pub.publish(encode_float64_multi_array(efforts))
            self.published += 1
            self._published_ns = s
        if self.stopped:
            self.stopped = False
            self.get_logger().info('commands again: group command resumed')

    def _on_timer(self):
        now = time.monotonic()
        expired = [s for s, (_, first) in self._pending.items() if now - first > self.timeout]
        if expired:
            self._publish_through(max(expired))
        if (self._last_arrival is not None and not self.stopped and not self._pending
                and now - self._last_arrival > self.timeout):
            self._pub.publish(encode_float64_multi_array([0.0] * self._n))
            self.stopped = True
            self.watchdog_trips += 1
            self.get_logger().warning(f'no command for {self.timeout * 1e3:.1f} ms: zero '
                                      'effort to every joint until commands return')

    def _refuse(self, why):
        self.rejected += 1
        self.get_logger().warning(f'rejected {why}; {self.rejected} so far',
                                  throttle_duration_sec=1.0)

    def _report(self):
        values = {'published': self.published, 'late commands dropped': self.late,
                  'rejected': self.rejected, 'watchdog trips': self.watchdog_trips}
        values.update({f'{j} missing': m for j, m in zip(self.joints, self.missing)})
        # Levels from what happened since the last report, totals in the values.
        now = (list(self.missing), self.rejected)
        before, self._reported = self._reported, now
        if self.stopped:
            return Report(ERROR, 'no commands: every joint at zero effort', values)
        gone = [j for j, a, b in zip(self.joints, now[0], before[0]) if a > b]
        if gone:
            return Report(WARN, f'zero effort for want of a command: {", ".join(gone)}',
                          values)
        if now[1] > before[1]:
            return Report(WARN, 'malformed or foreign commands rejected', values)
        return Report(OK, 'every joint answering', values)


def main(args=None):
    """Run the mux until shutdown."""
    return run_node(CommandMuxNode, 'command_mux', args)


if __name__ == '__main__':
    sys.exit(main())
