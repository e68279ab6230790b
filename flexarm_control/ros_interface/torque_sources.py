"""
Where a joint law that needs its joint's torque (the GPI's strain gauge) gets it from.

``torque_source`` of the joint controller:

* ``coupling_torque``: flexarm_msgs/CouplingTorque (joint names and torques, stamped), the
  simulated strain gauges' topic;
* ``joint_state_effort``: the ``effort`` field of the joint in the same JointState (a
  joint torque sensor reported by the robot driver; no pairing needed);
* ``wrench``: one axis of a geometry_msgs/WrenchStamped (a force/torque sensor):
  ``torque_axis`` (``torque.z``, ``force.x``, ...);
* ``float64``: std_msgs/Float64 (a bare value, unstamped: always the latest one).

Every reading is multiplied by ``torque_sign`` (+1 or -1) and ``torque_scale`` (to N m).

A stamped source is paired with the JointState of the same stamp (``exact``: the
measurement waits for its torque, deterministic in lockstep) or the latest torque is used
(``latest``, for a sensor on its own clock). :class:`StampPairing` is that bookkeeping,
without ROS; :class:`TorqueSource` subscribes the topic.
"""

import math
import struct

from flexarm_control.ros_interface.wire_format import (
    decode_float64, decode_named_values, decode_or_refuse, WireFormatError)
from flexarm_control.timing import stamp_to_ns

TORQUE_SOURCES = ('coupling_torque', 'joint_state_effort', 'wrench', 'float64')
WRENCH_AXES = ('force.x', 'force.y', 'force.z', 'torque.x', 'torque.y', 'torque.z')
PAIRINGS = ('exact', 'latest')
RECENT = 100  # torque samples and waiting measurements kept for pairing by stamp


class StampPairing:
    """
    Pair measurements with torque samples of the same stamp, or take the latest torque.

    Parameters
    ----------
    mode : {'exact', 'latest'}
        ``exact``: :meth:`torque_for` returns None (wait) until the torque of that stamp
        has come, and the waiting measurement is handed back by :meth:`add`;
        ``latest``: the newest torque (NaN before any).

    """

    def __init__(self, mode='exact'):
        if mode not in PAIRINGS:
            raise ValueError(f'pairing must be one of {", ".join(PAIRINGS)} (got {mode!r})')
        self.mode = mode
        self.latest = math.nan
        self._torques = {}  # stamp ns -> torque (recent)
        self._waiting = {}  # stamp ns -> measurement waiting for its torque

    @staticmethod
    def _put(table, key, value):
        table[key] = value
        while len(table) > RECENT:
            table.pop(next(iter(table)))

    def add(self, stamp_ns, torque):
        """Store a torque sample; return the measurement that waited for it, or None."""
        self.latest = torque
        if self.mode == 'latest':
            return None
        self._put(self._torques, stamp_ns, torque)
        return self._waiting.pop(stamp_ns, None)

    def torque_for(self, stamp_ns, measurement):
        """Return the torque for this measurement, or None (it waits: see :meth:`add`)."""
        if self.mode == 'latest':
            return self.latest
        value = self._torques.get(stamp_ns)
        if value is None:
            self._put(self._waiting, stamp_ns, measurement)
        return value


def _decode_wrench(data, axis):
    """Return (sec, nanosec, value) of one axis of a geometry_msgs/WrenchStamped."""
    try:
        e = {b'\x00\x01': '<', b'\x00\x00': '>'}[bytes(data[:2])]
        sec, nanosec, flen = struct.unpack_from(e + 'iII', data, 4)
        p = 16 + flen
        p += -(p - 4) % 8
        values = struct.unpack_from(e + '6d', data, p)  # force xyz, torque xyz
    except (KeyError, struct.error):
        raise WireFormatError(f'not a WrenchStamped ({len(data)} bytes)') from None
    return sec, nanosec, values[WRENCH_AXES.index(axis)]


class TorqueSource:
    """
    Subscribe the configured torque topic and pair it with the joint's measurements.

    ``on_ready(measurement)`` is called with a measurement that waited for its torque when
    that torque arrives; ``on_reject(why)`` with each refused torque message.
    """

    def __init__(self, node, source, topic, joint_name, pairing, qos_profile, on_ready,
                 on_reject, axis='torque.z', sign=1.0, scale=1.0):
        if source not in TORQUE_SOURCES:
            raise ValueError(f'torque_source must be one of {", ".join(TORQUE_SOURCES)} '
                             f'(got {source!r})')
        if source == 'wrench' and axis not in WRENCH_AXES:
            raise ValueError(f'torque_axis must be one of {", ".join(WRENCH_AXES)} '
                             f'(got {axis!r})')
        self.source = source
        self.joint_name = joint_name
        self.factor = float(sign) * float(scale)
        self.axis = axis
        self._on_ready = on_ready
        self._on_reject = on_reject
        # An unstamped value cannot be paired by stamp.
        self.pairing = StampPairing('latest' if source == 'float64' else pairing)
        self.subscription = None
        if source == 'coupling_torque':
            from flexarm_msgs.msg import CouplingTorque
            self.subscription = node.create_subscription(
                CouplingTorque, topic, self._on_coupling, qos_profile, raw=True)
        elif source == 'wrench':
            from geometry_msgs.msg import WrenchStamped
            self.subscription = node.create_subscription(
                WrenchStamped, topic, self._on_wrench, qos_profile, raw=True)
        elif source == 'float64':
            from std_msgs.msg import Float64
            self.subscription = node.create_subscription(
                Float64, topic, self._on_float64, qos_profile, raw=True)

    def torque_for(self, stamp_ns, measurement, joint_state_effort):
        """
        Return this measurement's torque (NaN: none yet), or None if it must wait.

        ``joint_state_effort`` is the effort the JointState itself carried for the joint.
        """
        if self.source == 'joint_state_effort':
            return joint_state_effort * self.factor
        return self.pairing.torque_for(stamp_ns, measurement)

    def _store(self, stamp_ns, value):
        # A non-finite torque is kept: the law refuses the measurement it is paired with
        # (counted once, there), never commands it.
        waiting = self.pairing.add(stamp_ns, value)
        if waiting is not None:
            self._on_ready(waiting)

    def _on_coupling(self, data):
        msg = decode_or_refuse(decode_named_values, data, self._on_reject, 'torque message')
        if msg is None:
            return
        if self.joint_name not in msg.names or len(msg.values) != len(msg.names):
            self._on_reject(f'torque message without {self.joint_name} or with ragged '
                            'arrays')
            return
        if len(set(msg.names)) != len(msg.names):
            self._on_reject('torque message naming a joint more than once')
            return
        value = msg.values[msg.names.index(self.joint_name)] * self.factor
        self._store(stamp_to_ns(msg.sec, msg.nanosec), value)

    def _on_wrench(self, data):
        wrench = decode_or_refuse(lambda d: _decode_wrench(d, self.axis), data,
                                  self._on_reject, 'wrench')
        if wrench is not None:
            sec, nanosec, value = wrench
            self._store(stamp_to_ns(sec, nanosec), value * self.factor)

    def _on_float64(self, data):
        value = decode_or_refuse(decode_float64, data, self._on_reject, 'torque value')
        if value is not None:
            self._store(0, value * self.factor)
