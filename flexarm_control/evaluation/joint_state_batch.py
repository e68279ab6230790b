"""
Decode a batch of ``sensor_msgs/JointState`` CDR payloads at once, with numpy.

The live evaluator takes its measurements as raw bytes (``raw=True`` subscriptions) and
decodes them a batch at a time: one Python step per message costs more than the
statistics of it. Consecutive messages of one publisher normally share their layout (the
same frame, names and array lengths give the same size and the same bytes from the end
of the stamp to the first array), so after one full decode
(:func:`~flexarm_control.ros_interface.wire_format.decode_joint_state`) a run of such
messages is one ``(n, size)`` byte matrix whose stamp and array columns are read with a
``view``; the matrix is checked row by row (size, encapsulation, the bytes up to the
arrays, the three counts) before a row is trusted. A row that differs is decoded on its
own; a malformed one becomes a :class:`~.wire_format.WireFormatError` in its place. The
numbers are the same bytes either way, so both paths give identical values.
"""

from typing import NamedTuple, Tuple

import numpy as np

from flexarm_control.ros_interface.wire_format import (
    decode_joint_state, joint_state_arrays_start, WireFormatError)

__all__ = ['JointStateRun', 'decode_joint_states']


class JointStateRun(NamedTuple):
    """
    Consecutive JointStates sharing names and array lengths.

    Attributes
    ----------
    names : tuple of str
    stamps_ns : numpy.ndarray of int64, shape (n,)
    position, velocity, effort : numpy.ndarray of float64, shape (n, k)
        ``k`` is the array's length in these messages (0 for an empty array).

    """

    names: Tuple[str, ...]
    stamps_ns: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray

    def __len__(self):
        """Return the number of messages."""
        return int(self.stamps_ns.size)


def _single(sample):
    def row(values):
        return np.array(values, dtype=float).reshape(1, len(values))
    return JointStateRun(tuple(sample.names),
                         np.array([sample.sec * 1_000_000_000 + sample.nanosec],
                                  dtype=np.int64),
                         row(sample.position), row(sample.velocity), row(sample.effort))


def _layout(data, sample):
    """Return ``(endian, first array offset, [(count offset, value offset, n)] * 3)``."""
    e, first = joint_state_arrays_start(data)
    pos = first
    arrays = []
    for values in (sample.position, sample.velocity, sample.effort):
        pos += -(pos - 4) % 4
        count_at = pos
        pos += 4
        n = len(values)
        if n:
            pos += -(pos - 4) % 8
        arrays.append((count_at, pos, n))
        pos += 8 * n
    if pos != len(data):
        return None  # trailing bytes (a writer's padding): decoded one by one
    return e, first, arrays


def _column(matrix, start, stop, dtype):
    return np.ascontiguousarray(matrix[:, start:stop]).view(dtype)


def _fixed_run(matrix, layout, sample):
    e, _, arrays = layout
    sec = _column(matrix, 4, 8, e + 'i4').ravel().astype(np.int64)
    nanosec = _column(matrix, 8, 12, e + 'u4').ravel().astype(np.int64)
    values = []
    for _, at, n in arrays:
        if n:
            values.append(_column(matrix, at, at + 8 * n, e + 'f8').astype(np.float64))
        else:
            values.append(np.empty((matrix.shape[0], 0)))
    return JointStateRun(tuple(sample.names), sec * 1_000_000_000 + nanosec, *values)


def _matching_rows(matrix, layout):
    e, first, arrays = layout
    reference = matrix[0]
    # The stamp (bytes 4-12) may differ: compare the header and what follows the stamp.
    good = np.all(matrix[:, :4] == reference[:4], axis=1) & np.all(
        matrix[:, 12:first] == reference[12:first], axis=1)
    for count_at, _, n in arrays:
        good &= _column(matrix, count_at, count_at + 4, e + 'u4').ravel() == n
    return good


def _decode_group(payloads, out):
    """Decode payloads of one size (in order) into ``out``."""
    i, n = 0, len(payloads)
    while i < n:
        data = payloads[i]
        try:
            sample = decode_joint_state(data)
        except WireFormatError as exc:
            out.append(exc)
            i += 1
            continue
        layout = _layout(data, sample) if n - i > 1 else None
        if layout is None:
            out.append(_single(sample))
            i += 1
            continue
        rest = payloads[i:]
        matrix = np.frombuffer(b''.join(rest), dtype=np.uint8).reshape(len(rest), -1)
        good = _matching_rows(matrix, layout)
        # The run: from row 0 up to the first row of another layout.
        end = len(rest) if good.all() else int(np.argmin(good))
        out.append(_fixed_run(matrix[:end], layout, sample))
        i += end


def decode_joint_states(payloads):
    """
    Decode JointState payloads in order.

    Parameters
    ----------
    payloads : sequence of bytes
        CDR payloads, as a raw subscription hands them over.

    Returns
    -------
    list of JointStateRun or WireFormatError
        In arrival order: runs of messages sharing names and array lengths (together
        as many messages as were given), and in place of each malformed message the
        error naming what is wrong.

    """
    out = []
    start, n = 0, len(payloads)
    sizes = [len(p) for p in payloads]
    while start < n:
        stop = start + 1
        size = sizes[start]
        while stop < n and sizes[stop] == size:
            stop += 1
        _decode_group([bytes(p) for p in payloads[start:stop]], out)
        start = stop
    return out
