"""The hot messages' CDR codec against rclpy's own (de)serialization, and malformed bytes."""

import random

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.serialization import deserialize_message, serialize_message

from flexarm_control.ros_interface import wire_format as wf
from flexarm_msgs.msg import ControllerState, CouplingTorque, JointCommand
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

RNG = random.Random(7)


def _name():
    return ''.join(RNG.choice('abcxyz_é1') for _ in range(RNG.randint(0, 9)))


def _joint_state():
    n = RNG.randint(0, 5)
    msg = JointState(name=[_name() for _ in range(n)],
                     position=[RNG.uniform(-1e3, 1e3) for _ in range(n)],
                     velocity=[RNG.uniform(-1, 1) for _ in range(RNG.choice([0, n]))],
                     effort=[RNG.uniform(-1, 1) for _ in range(RNG.choice([0, n]))])
    msg.header.stamp.sec = RNG.randint(-5, 10 ** 6)
    msg.header.stamp.nanosec = RNG.randint(0, 10 ** 9 - 1)
    msg.header.frame_id = _name()
    return msg


def _controller_state():
    msg = ControllerState(joint_name=_name(), controller_type=_name())
    msg.header.stamp.sec = RNG.randint(-5, 10 ** 6)
    msg.header.stamp.nanosec = RNG.randint(0, 10 ** 9 - 1)
    msg.header.frame_id = _name()
    msg.measurement_stamp.sec = RNG.randint(0, 10 ** 6)
    msg.measurement_stamp.nanosec = RNG.randint(0, 10 ** 9 - 1)
    for field in ('reference', 'reference_velocity', 'reference_acceleration', 'measured',
                  'measured_velocity', 'error', 'effort', 'effort_unsaturated'):
        setattr(msg, field, RNG.choice([RNG.uniform(-1e3, 1e3), 0.0, float('inf')]))
    msg.saturated = RNG.random() < 0.5
    n = RNG.randint(0, 4)
    msg.internal_names = [_name() for _ in range(n)]
    msg.internal_values = [RNG.uniform(-1, 1) for _ in range(n)]
    msg.rejected_measurements = RNG.choice([0, 3, 2 ** 64 - 1])
    return msg


@pytest.mark.parametrize('trial', range(60))
def test_controller_state_encodes_what_rclpy_decodes(trial):
    msg = _controller_state()
    encoder = wf.ControllerStateEncoder(msg.joint_name, msg.controller_type,
                                        msg.header.frame_id)
    values = (msg.reference, msg.reference_velocity, msg.reference_acceleration,
              msg.measured, msg.measured_velocity, msg.error, msg.effort,
              msg.effort_unsaturated)
    for _ in range(2):  # the second one reuses the packed internal names
        ours = encoder.encode(msg.header.stamp.sec, msg.header.stamp.nanosec,
                              msg.measurement_stamp.sec, msg.measurement_stamp.nanosec,
                              values, msg.saturated, tuple(msg.internal_names),
                              msg.internal_values, msg.rejected_measurements)
        # rclpy leaves its padding bytes unset (seen: 0x7b), so the bytes are compared by
        # what they decode to and by their length.
        assert deserialize_message(ours, ControllerState) == msg
        assert len(ours) == len(serialize_message(msg))
    other = _controller_state()  # other internals through the same encoder
    ours = encoder.encode(0, 1, 2, 3, values, False, tuple(other.internal_names),
                          other.internal_values, 5)
    back = deserialize_message(ours, ControllerState)
    assert back.internal_names == other.internal_names
    assert list(back.internal_values) == list(other.internal_values)
    assert (back.joint_name, back.rejected_measurements) == (msg.joint_name, 5)


@pytest.mark.parametrize('trial', range(100))
def test_joint_state_round_trips_through_rclpy(trial):
    msg = _joint_state()
    stamp = msg.header.stamp
    ours = wf.encode_joint_state(stamp.sec, stamp.nanosec, msg.name, msg.position,
                                 msg.velocity, msg.effort, msg.header.frame_id)
    assert deserialize_message(ours, JointState) == msg
    fixed = wf.JointStateEncoder(msg.name, msg.header.frame_id)
    assert fixed.encode(stamp.sec, stamp.nanosec, msg.position, msg.velocity,
                        msg.effort) == ours
    theirs = serialize_message(msg)
    decoder = wf.JointStateDecoder()
    for data in (theirs, ours, ours):  # the third one takes the fast path
        got = decoder.decode(data)
        assert (got.sec, got.nanosec, got.frame_id) == (stamp.sec, stamp.nanosec,
                                                        msg.header.frame_id)
        assert got.names == tuple(msg.name)
        assert list(got.position) == list(msg.position)
        assert list(got.velocity) == list(msg.velocity)
        assert list(got.effort) == list(msg.effort)


def test_fast_path_checks_the_array_counts():
    decoder = wf.JointStateDecoder()
    a = wf.encode_joint_state(0, 1, ['x', 'y'], [1.0, 2.0], [3.0, 4.0], [])
    decoder.decode(a)
    # Same size and prefix but another velocity count: the cached layout must not be
    # trusted; the result is what the full decoder makes of these bytes.
    positions_count = a.index(b'\x02\x00\x00\x00', a.index(b'y\x00') + 2)
    count_at = a.index(b'\x02\x00\x00\x00', positions_count + 4)  # velocity's count
    b = bytearray(a)
    b[count_at:count_at + 4] = b'\x01\x00\x00\x00'
    b = bytes(b)
    try:
        expected = wf.decode_joint_state(b)
    except wf.WireFormatError:
        with pytest.raises(wf.WireFormatError):
            decoder.decode(b)
    else:
        assert decoder.decode(b) == expected and expected.velocity == (3.0,)


@pytest.mark.parametrize('trial', range(50))
def test_command_and_torque_round_trip_through_rclpy(trial):
    cmd = JointCommand(joint_name=_name(), effort=RNG.uniform(-5, 5))
    cmd.header.stamp.sec = RNG.randint(0, 100)
    cmd.header.frame_id = _name()
    cmd.measurement_stamp.sec = RNG.randint(0, 100)
    cmd.measurement_stamp.nanosec = RNG.randint(0, 10 ** 9 - 1)
    ours = wf.encode_joint_command(cmd.header.stamp.sec, 0, cmd.joint_name, cmd.effort,
                                   cmd.measurement_stamp.sec, cmd.measurement_stamp.nanosec,
                                   cmd.header.frame_id)
    assert deserialize_message(ours, JointCommand) == cmd
    got = wf.decode_joint_command(serialize_message(cmd))
    assert (got.joint_name, got.effort, got.measurement_sec, got.measurement_nanosec) == (
        cmd.joint_name, cmd.effort, cmd.measurement_stamp.sec, cmd.measurement_stamp.nanosec)
    torque = CouplingTorque(joint_names=[_name(), _name()], torque=[1.5, -2.5])
    torque.header.stamp.nanosec = 42
    ours = wf.encode_named_values(0, 42, torque.joint_names, torque.torque)
    assert deserialize_message(ours, CouplingTorque) == torque
    got = wf.decode_named_values(serialize_message(torque))
    assert got.names == tuple(torque.joint_names) and got.values == (1.5, -2.5)


@pytest.mark.parametrize('trial', range(40))
def test_diagnostic_array_encodes_what_rclpy_decodes(trial):
    statuses = [(RNG.randint(0, 3), _name(), _name() * RNG.randint(0, 3), _name(),
                 [(_name(), _name()) for _ in range(RNG.randint(0, 6))])
                for _ in range(RNG.randint(0, 4))]
    msg = DiagnosticArray(status=[
        DiagnosticStatus(level=bytes([level]), name=name, message=message,
                         hardware_id=hardware_id,
                         values=[KeyValue(key=k, value=v) for k, v in values])
        for level, name, message, hardware_id, values in statuses])
    msg.header.stamp.sec = RNG.randint(-5, 10 ** 6)
    msg.header.stamp.nanosec = RNG.randint(0, 10 ** 9 - 1)
    msg.header.frame_id = _name()
    ours = wf.encode_diagnostic_array(msg.header.stamp.sec, msg.header.stamp.nanosec,
                                      statuses, msg.header.frame_id)
    # Compared by what they decode to and by length: rclpy leaves its padding unset.
    assert deserialize_message(ours, DiagnosticArray) == msg
    assert len(ours) == len(serialize_message(msg))


def test_clock():
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = 12, 345
    assert deserialize_message(wf.encode_clock(12, 345), Clock) == msg


def test_big_endian_is_decoded():
    import struct
    # A JointState written big endian by hand: stamp, empty frame, one name, one position.
    body = struct.pack('>iI', 3, 4) + struct.pack('>I', 1) + b'\x00' + b'\x00' * 3
    body += struct.pack('>I', 1) + struct.pack('>I', 2) + b'a\x00' + b'\x00' * 2
    body += struct.pack('>I', 1) + struct.pack('>d', 0.5)  # at byte 32: 8-aligned
    body += struct.pack('>I', 0) + struct.pack('>I', 0)
    got = wf.decode_joint_state(b'\x00\x00\x00\x00' + body)
    assert (got.sec, got.nanosec, got.names, got.position) == (3, 4, ('a',), (0.5,))


@pytest.mark.parametrize('decode', [wf.decode_joint_state, wf.JointStateDecoder().decode,
                                    wf.decode_joint_command, wf.decode_named_values])
def test_malformed_bytes_raise_only_wire_format_errors(decode):
    rng = random.Random(3)
    good = [wf.encode_joint_state(1, 2, ['joint1', 'joint2'], [0.1, 0.2], [0.3, 0.4], []),
            wf.encode_joint_command(1, 2, 'joint1', 0.5, 1, 2),
            wf.encode_named_values(1, 2, ['a'], [1.0])]
    for _ in range(3000):
        data = bytearray(rng.choice(good))
        kind = rng.randrange(3)
        if kind == 0:
            data = data[:rng.randrange(len(data))]
        elif kind == 1:
            for _ in range(rng.randint(1, 4)):
                data[rng.randrange(len(data))] = rng.randrange(256)
        else:
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(64)))
        try:
            decode(bytes(data))
        except wf.WireFormatError:
            pass
