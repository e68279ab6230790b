"""
The control loop's messages encoded and decoded straight from their CDR bytes.

rclpy turns every message into a Python object on the way in and back into C on the way
out; for a 2-joint ``sensor_msgs/JointState`` that costs about 33 us to deserialize and
12 us to serialize here, more than the DDS transport itself (``docs/performance.md``:
an in-process ping-pong runs at 7,300 round trips/s with message objects and 21,000 with
bytes). The hot topics (JointState, JointCommand, CouplingTorque, /clock) are therefore
subscribed ``raw`` and published as bytes, encoded and decoded here with ``struct``; on
the wire they are exactly what rclpy writes (the tests compare the bytes), so every other
ROS node, ``ros2 topic echo`` and the recorder see ordinary messages.

The format is CDR (XCDR1): a 4-byte encapsulation header (``00 01``: little endian,
``00 00``: big endian, both decoded), then the fields, each primitive aligned to its size
counted from the end of the header, a string as ``uint32`` length (with its NUL) and bytes,
a sequence as ``uint32`` count and elements. Anything that does not parse raises
:class:`WireFormatError` (a ``ValueError``) naming what is wrong; nodes count it as a
rejected message.
"""

import struct
from typing import NamedTuple, Tuple

_LE_HEADER = b'\x00\x01\x00\x00'
_ENDIAN = {b'\x00\x01': '<', b'\x00\x00': '>'}
_MAX_COUNT = 1 << 20  # a sequence or string longer than this is malformed, not data


class WireFormatError(ValueError):
    """Bytes that are not a well-formed message of the expected type."""


def decode_or_refuse(decode, data, refuse, what):
    """
    Return ``decode(data)``, or None after calling ``refuse(why)`` if the bytes are malformed.

    A node's receive callback counts and logs a malformed message instead of raising;
    ``why`` reads ``malformed <what>: <what is wrong>``.
    """
    try:
        return decode(data)
    except WireFormatError as exc:
        refuse(f'malformed {what}: {exc}')
        return None


class JointStateSample(NamedTuple):
    """A decoded sensor_msgs/JointState: stamp, names and the three arrays."""

    sec: int
    nanosec: int
    frame_id: str
    names: Tuple[str, ...]
    position: Tuple[float, ...]
    velocity: Tuple[float, ...]
    effort: Tuple[float, ...]


class JointCommandSample(NamedTuple):
    """A decoded flexarm_msgs/JointCommand."""

    sec: int
    nanosec: int
    joint_name: str
    effort: float
    measurement_sec: int
    measurement_nanosec: int


class NamedValuesSample(NamedTuple):
    """A decoded stamped names + float64 values message (flexarm_msgs/CouplingTorque)."""

    sec: int
    nanosec: int
    names: Tuple[str, ...]
    values: Tuple[float, ...]


# -- encoding ----------------------------------------------------------------------------
class _Writer:
    """Append CDR fields (little endian) with the alignment rules of XCDR1."""

    __slots__ = ('buf',)

    def __init__(self, start=_LE_HEADER):
        self.buf = bytearray(start)  # the CDR header, or bytes already encoded after it

    def _align(self, n):
        pad = -(len(self.buf) - 4) % n
        if pad:
            self.buf += b'\x00' * pad

    def time(self, sec, nanosec):
        self._align(4)
        self.buf += struct.pack('<iI', sec, nanosec)

    def string(self, text):
        data = text.encode() if isinstance(text, str) else text
        self._align(4)
        self.buf += struct.pack('<I', len(data) + 1) + data + b'\x00'

    def count(self, n):
        """Write a sequence's element count."""
        self._align(4)
        self.buf += struct.pack('<I', n)

    def strings(self, texts):
        self.count(len(texts))
        for text in texts:
            self.string(text)

    def float64(self, value):
        self._align(8)
        self.buf += struct.pack('<d', value)

    def float64s(self, values):
        n = len(values)
        self.count(n)
        if n:
            self._align(8)
            self.buf += struct.pack(f'<{n}d', *values)


def encode_joint_state(sec, nanosec, names, position, velocity=(), effort=(), frame_id=''):
    """Return the CDR bytes of a sensor_msgs/JointState."""
    w = _Writer()
    w.time(sec, nanosec)
    w.string(frame_id)
    w.strings(names)
    w.float64s(position)
    w.float64s(velocity)
    w.float64s(effort)
    return bytes(w.buf)


def encode_joint_command(sec, nanosec, joint_name, effort, measurement_sec,
                         measurement_nanosec, frame_id=''):
    """Return the CDR bytes of a flexarm_msgs/JointCommand."""
    w = _Writer()
    w.time(sec, nanosec)
    w.string(frame_id)
    w.string(joint_name)
    w.float64(effort)
    w.time(measurement_sec, measurement_nanosec)
    return bytes(w.buf)


def encode_named_values(sec, nanosec, names, values, frame_id=''):
    """Return the CDR bytes of a flexarm_msgs/CouplingTorque (header, names, values)."""
    w = _Writer()
    w.time(sec, nanosec)
    w.string(frame_id)
    w.strings(names)
    w.float64s(values)
    return bytes(w.buf)


def encode_diagnostic_array(sec, nanosec, statuses, frame_id=''):
    """
    Return the CDR bytes of a diagnostic_msgs/DiagnosticArray.

    ``statuses``: ``(level, name, message, hardware_id, values)`` per status, ``level`` an
    int 0-255 (``DiagnosticStatus.OK`` is 0) and ``values`` ``(key, value)`` string pairs.
    rclpy converts a DiagnosticArray of four statuses with eight values each in 0.19 ms;
    the node's diagnostics timer shares the real-time executor with the control loop.
    """
    w = _Writer()
    w.time(sec, nanosec)
    w.string(frame_id)
    w.count(len(statuses))
    for level, name, message, hardware_id, values in statuses:
        w.buf.append(level)  # byte: no alignment
        w.string(name)
        w.string(message)
        w.string(hardware_id)
        w.count(len(values))
        for key, value in values:
            w.string(key)
            w.string(value)
    return bytes(w.buf)


def encode_float64_multi_array(values):
    """Return the CDR bytes of a std_msgs/Float64MultiArray with an empty layout."""
    w = _Writer()
    w.buf += struct.pack('<II', 0, 0)  # layout: no dimensions, data_offset 0
    w.float64s(values)
    return bytes(w.buf)


def encode_float64(value):
    """Return the CDR bytes of a std_msgs/Float64."""
    return _LE_HEADER + struct.pack('<d', value)


def encode_clock(sec, nanosec):
    """Return the CDR bytes of a rosgraph_msgs/Clock."""
    return _LE_HEADER + struct.pack('<iI', sec, nanosec)


def joint_state_arrays_start(data):
    """
    Return ``(byte-order prefix, offset of the position count)`` of a JointState's CDR.

    What precedes the arrays (stamp, frame id, names) has a length of its own in every
    message; the fast decoders read it once per layout.
    """
    e = _ENDIAN[bytes(data[:2])]
    r = _Reader(data)
    r.time()
    r.string()
    r.strings()
    r._align(4)
    return e, r.pos


class JointStateEncoder:
    """
    Encode JointStates of fixed names fast: everything up to the arrays is built once.

    With the names fixed, every field before ``position`` has the same bytes in every
    sample but the stamp, so only the stamp and the three arrays are packed per sample.
    """

    def __init__(self, names, frame_id=''):
        self.names = tuple(names)
        w = _Writer()
        w.time(0, 0)
        w.string(frame_id)
        w.strings(self.names)
        self._prefix = bytes(w.buf)
        self._n = len(self.names)

    def encode(self, sec, nanosec, position, velocity=(), effort=()):
        """Return the CDR bytes of one sample (each array empty or one value per name)."""
        buf = bytearray(self._prefix)
        struct.pack_into('<iI', buf, 4, sec, nanosec)
        for values in (position, velocity, effort):
            pad = -(len(buf) - 4) % 4
            if pad:
                buf += b'\x00' * pad
            n = len(values)
            buf += struct.pack('<I', n)
            if n:
                pad = -(len(buf) - 4) % 8
                if pad:
                    buf += b'\x00' * pad
                buf += struct.pack(f'<{n}d', *values)
        return bytes(buf)


class ControllerStateEncoder:
    """
    Encode one controller's flexarm_msgs/ControllerState fast, as bytes for a raw publish.

    The frame id, joint name and law name are the same in every sample of a controller, so
    the bytes up to the measurement stamp are built once; the internals' names are packed
    once per set of names (a law reports the same ones every sample). Building the message
    as an rclpy object and converting it cost a lockstep step 11 % of its CPU.
    """

    def __init__(self, joint_name, controller_type, frame_id=''):
        w = _Writer()
        w.time(0, 0)
        w.string(frame_id)
        w.string(joint_name)
        w.string(controller_type)
        self._prefix = bytes(w.buf)
        self._names = (None, b'')

    def _packed_names(self, names):
        # Every field of a string sequence is 4-aligned, as the sequence starts: its bytes
        # do not depend on where it starts.
        if self._names[0] != names:
            w = _Writer()
            w.strings(list(names))
            self._names = (names, bytes(w.buf[4:]))
        return self._names[1]

    def encode(self, sec, nanosec, measurement_sec, measurement_nanosec, values, saturated,
               internal_names, internal_values, rejected_measurements):
        """
        Return the CDR bytes of one sample.

        ``values``: the eight float64 fields from ``reference`` to ``effort_unsaturated``, in
        the message's order; ``internal_names`` a tuple of str, ``internal_values`` floats.
        """
        w = _Writer(self._prefix)
        struct.pack_into('<iI', w.buf, 4, sec, nanosec)
        w.time(measurement_sec, measurement_nanosec)
        w._align(8)
        w.buf += struct.pack('<8d?', *values, bool(saturated))
        w._align(4)
        w.buf += self._packed_names(tuple(internal_names))
        w.float64s(internal_values)
        w._align(8)
        w.buf += struct.pack('<Q', rejected_measurements)
        return bytes(w.buf)


# -- decoding ----------------------------------------------------------------------------
class _Reader:
    """Read CDR fields with bounds checks; every failure is a WireFormatError."""

    __slots__ = ('data', 'pos', 'end', 'e')

    def __init__(self, data):
        if len(data) < 4:
            raise WireFormatError(f'{len(data)} bytes: shorter than the CDR header')
        e = _ENDIAN.get(bytes(data[:2]))
        if e is None:
            raise WireFormatError(f'unsupported CDR encapsulation {bytes(data[:2]).hex()}')
        self.data = data
        self.pos = 4
        self.end = len(data)
        self.e = e

    def _align(self, n):
        self.pos += -(self.pos - 4) % n

    def _take(self, fmt, size):
        if self.pos + size > self.end:
            raise WireFormatError(f'truncated at byte {self.pos} of {self.end}')
        value = struct.unpack_from(self.e + fmt, self.data, self.pos)
        self.pos += size
        return value

    def time(self):
        self._align(4)
        return self._take('iI', 8)

    def count(self):
        self._align(4)
        (n,) = self._take('I', 4)
        if n > _MAX_COUNT:
            raise WireFormatError(f'implausible length {n} at byte {self.pos - 4}')
        return n

    def string(self):
        n = self.count()
        if n == 0:
            return ''  # some writers send an empty string without its NUL
        if self.pos + n > self.end:
            raise WireFormatError(f'string runs past the end (byte {self.pos}, length {n})')
        raw = bytes(self.data[self.pos:self.pos + n - 1])
        self.pos += n
        try:
            return raw.decode()
        except UnicodeDecodeError:
            raise WireFormatError('string is not UTF-8') from None

    def strings(self):
        return tuple(self.string() for _ in range(self.count()))

    def float64(self):
        self._align(8)
        return self._take('d', 8)[0]

    def float64s(self):
        n = self.count()
        if n == 0:
            return ()
        self._align(8)
        return self._take(f'{n}d', 8 * n)


def decode_joint_state(data):
    """Decode the CDR bytes of a sensor_msgs/JointState."""
    r = _Reader(data)
    sec, nanosec = r.time()
    frame_id = r.string()
    names = r.strings()
    return JointStateSample(sec, nanosec, frame_id, names, r.float64s(), r.float64s(),
                            r.float64s())


class JointStateDecoder:
    """
    Decode JointStates fast when consecutive messages share their layout.

    A publisher's samples normally differ only in the stamp and the numbers: the same
    frame, names and array lengths give the same bytes before the arrays and the same
    size. After one full decode, a message of the same size and the same bytes from the
    end of the stamp to the first array is decoded with a single ``struct`` call.
    """

    def __init__(self):
        self._key = None

    def decode(self, data):
        """Decode ``data`` (raises WireFormatError if it is malformed)."""
        key = self._key
        if key is not None and len(data) == key[0] and data[:4] == key[1] \
                and data[12:key[2]] == key[3]:
            sec, nanosec = struct.unpack_from(key[5], data, 4)
            v = struct.unpack_from(key[4], data, key[2])
            n0, n1, n2 = key[6]
            if v[0] == n0 and v[1 + n0] == n1 and v[2 + n0 + n1] == n2:
                return JointStateSample(sec, nanosec, key[7], key[8], v[1:1 + n0],
                                        v[2 + n0:2 + n0 + n1],
                                        v[3 + n0 + n1:3 + n0 + n1 + n2])
        sample = decode_joint_state(data)
        self._learn(data, sample)
        return sample

    def _learn(self, data, sample):
        e, first = joint_state_arrays_start(data)
        fmt = e
        pos = first
        counts = []
        for values in (sample.position, sample.velocity, sample.effort):
            pad = -(pos - 4) % 4
            fmt += f'{pad}x' if pad else ''
            pos += pad
            fmt += 'I'
            pos += 4
            n = len(values)
            counts.append(n)
            if n:
                pad = -(pos - 4) % 8
                fmt += f'{pad}x' if pad else ''
                pos += pad
                fmt += f'{n}d'
                pos += 8 * n
        if pos != len(data):
            self._key = None  # trailing bytes (a writer's padding): no fast path
            return
        # The unpacked tuple holds each count before its values.
        self._key = (len(data), bytes(data[:4]), first, bytes(data[12:first]), fmt,
                     e + 'iI', tuple(counts), sample.frame_id, sample.names)


def decode_joint_command(data):
    """Decode the CDR bytes of a flexarm_msgs/JointCommand."""
    try:
        e = _ENDIAN[bytes(data[:2])]
        sec, nanosec, flen = struct.unpack_from(e + 'iII', data, 4)
        p = 16 + flen
        p += -(p - 4) % 4
        (nlen,) = struct.unpack_from(e + 'I', data, p)
        p += 4
        if nlen > _MAX_COUNT or p + nlen > len(data):
            raise WireFormatError('joint_name runs past the end')
        joint_name = bytes(data[p:p + nlen - 1]).decode() if nlen else ''
        p += nlen
        p += -(p - 4) % 8
        effort, m_sec, m_nanosec = struct.unpack_from(e + 'diI', data, p)
    except KeyError:
        raise WireFormatError(f'unsupported CDR encapsulation {bytes(data[:2]).hex()}') \
            from None
    except struct.error:
        raise WireFormatError(f'truncated JointCommand ({len(data)} bytes)') from None
    except UnicodeDecodeError:
        raise WireFormatError('joint_name is not UTF-8') from None
    return JointCommandSample(sec, nanosec, joint_name, effort, m_sec, m_nanosec)


def decode_named_values(data):
    """Decode the CDR bytes of a flexarm_msgs/CouplingTorque (header, names, values)."""
    r = _Reader(data)
    sec, nanosec = r.time()
    r.string()
    return NamedValuesSample(sec, nanosec, r.strings(), r.float64s())


def decode_float64_multi_array(data):
    """Decode a std_msgs/Float64MultiArray; return its ``data`` (the layout is skipped)."""
    r = _Reader(data)
    for _ in range(r.count()):  # dimensions: label, size, stride
        r.string()
        r._align(4)
        r._take('II', 8)
    r._align(4)
    r._take('I', 4)  # data_offset
    return r.float64s()


def decode_float64(data):
    """Decode a std_msgs/Float64."""
    r = _Reader(data)
    return r.float64()
