"""
``/diagnostics`` (diagnostic_msgs/DiagnosticArray) from any flexarm node, about once a second.

A robot's diagnostic aggregator (``diagnostic_aggregator``, rqt_robot_monitor) groups the
statuses by name: each node publishes one status per concern, named ``<node>: <concern>``
(``joint1_controller: control``), with an OK/WARN/ERROR level, a one-line message and the
figures behind it as key/value pairs. The figures come from the node's own counters; the
level rules are the node's (:class:`Check` returns them), so this module only does the
publishing. The publisher is keep-last (never blocks the control path) and runs on the
steady clock, so it reports on a node whose sim time has stopped too.
"""

from dataclasses import dataclass, field
from typing import Callable, Dict

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.qos import QoSProfile

from flexarm_control.ros_interface.wire_format import encode_diagnostic_array

# Levels as integers (ordered: worst() is max); the message field is a byte.
OK, WARN, ERROR, STALE = (ord(DiagnosticStatus.OK), ord(DiagnosticStatus.WARN),
                          ord(DiagnosticStatus.ERROR), ord(DiagnosticStatus.STALE))
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR', STALE: 'STALE'}


@dataclass
class Report:
    """One concern's state: level, message and the figures behind it."""

    level: int
    message: str
    values: Dict[str, object] = field(default_factory=dict)


@dataclass
class Check:
    """A named concern and the function that reports on it (called once per period)."""

    name: str
    report: Callable[[], Report]


class DiagnosticsPublisher:
    """
    Publish the node's checks on ``/diagnostics`` every ``period`` seconds.

    Parameters
    ----------
    node : rclpy.node.Node
        The owner; statuses are named ``<node name>: <check name>``.
    checks : sequence of Check
        What to report.
    period : float
        Seconds between arrays (0: never publish).
    hardware_id : str
        ``hardware_id`` of every status (e.g. the joint name).

    """

    def __init__(self, node, checks, period=1.0, hardware_id=''):
        self._node = node
        self.checks = list(checks)
        self.hardware_id = hardware_id
        self.last = {}
        self._pub = node.create_publisher(DiagnosticArray, '/diagnostics',
                                          QoSProfile(depth=10))
        self._timer = None
        if period > 0:
            self._timer = node.create_timer(period, self.publish,
                                            clock=Clock(clock_type=ClockType.STEADY_TIME))

    def statuses(self):
        """
        Run every check; return ``(level, name, message, hardware_id, values)`` per check.

        ``values`` are ``(key, text)`` pairs: the fields of a DiagnosticStatus, as
        :func:`~flexarm_control.ros_interface.wire_format.encode_diagnostic_array` takes
        them. A check that raises is an ERROR status saying so.
        """
        out = []
        for check in self.checks:
            try:
                report = check.report()
            except Exception as exc:  # a failing check is itself an error to report
                report = Report(ERROR, f'check failed: {exc}')
            self.last[check.name] = report
            out.append((report.level, f'{self._node.get_name()}: {check.name}',
                        report.message, self.hardware_id,
                        [(str(k), _text(v)) for k, v in report.values.items()]))
        return out

    def publish(self):
        """Publish one DiagnosticArray now."""
        # As CDR bytes: rclpy's conversion of the message object took 0.2-0.8 ms, in the
        # executor that runs the control loop (a late real-time sample once a second).
        sec, nanosec = self._node.get_clock().now().seconds_nanoseconds()
        data = encode_diagnostic_array(sec, nanosec, self.statuses())
        try:
            self._pub.publish(data)
        except Exception:  # shutting down, or refused: diagnostics are best effort
            pass


def _text(value):
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)


def worst(*levels):
    """Return the most severe of ``levels``."""
    return max(levels, default=OK)
