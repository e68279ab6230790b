"""
What every storage reader hands out: its connections, and blocks of raw messages.

A reader (:mod:`.mcap_file`, :mod:`.sqlite3_file`) lists its :class:`Connection` s (one
per topic and type it stores) and yields, per topic, the receive times and payloads of a
block of messages (an mcap chunk, a batch of sqlite3 rows); :func:`raw_block` makes them a
:class:`RawMessages`, :func:`join_blocks` joins the blocks of a topic. What a read may
raise on a truncated or corrupt file is :data:`READ_ERRORS`.
"""

from dataclasses import dataclass
import sqlite3
import struct
from typing import Optional

import numpy as np

from flexarm_control.evaluation.errors import BagError, one_line

try:  # Python >= 3.14
    from compression import zstd
except ImportError:  # the backport rosbags depends on
    from backports import zstd

__all__ = ['Connection', 'RawMessages', 'READ_ERRORS', 'as_matrix', 'raw_block', 'corrupt',
           'join_blocks', 'zstd']

#: What reading a truncated or corrupt storage file raises (turned into a BagError).
READ_ERRORS = (OSError, ValueError, KeyError, struct.error, sqlite3.Error, zstd.ZstdError,
               IndexError, RuntimeError, TypeError, UnicodeDecodeError)


class RawMessages:
    """
    Serialized messages of one topic (a whole topic, or one block of it).

    Attributes
    ----------
    topic, msgtype : str
    log_time : numpy.ndarray of int64, shape (n,)
        Receive (log) time of every message, ns since the epoch (or the recorder's clock).
    matrix : numpy.ndarray of uint8, shape (n, size), or None
        All payloads when every message has the same ``size`` in bytes; None otherwise.

    """

    def __init__(self, topic, msgtype, log_time, matrix=None, payloads=None):
        self.topic = topic
        self.msgtype = msgtype
        self.log_time = log_time
        self.matrix = matrix
        self._payloads = payloads

    def __len__(self):
        """Return the number of messages."""
        return int(self.log_time.size)

    @property
    def fixed_size(self):
        """Return the common payload size in bytes, or None when sizes differ."""
        return None if self.matrix is None else int(self.matrix.shape[1])

    @property
    def nbytes(self):
        """Return the payload bytes held."""
        if self.matrix is not None:
            return int(self.matrix.nbytes)
        return sum(map(len, self._payloads))

    def payload(self, index):
        """Return message ``index`` as bytes."""
        if self.matrix is not None:
            return self.matrix[index].tobytes()
        return self._payloads[index]

    def payloads(self):
        """Iterate over all payloads as bytes."""
        if self.matrix is not None:
            return (row.tobytes() for row in self.matrix)
        return iter(self._payloads)


def as_matrix(payloads):
    """Return ``(n, size)`` uint8 when all payloads have one size, else None."""
    lengths = set(map(len, payloads))
    if len(lengths) != 1 or not payloads:
        return None
    size = lengths.pop()
    if size == 0:
        return None
    return np.frombuffer(b''.join(payloads), dtype=np.uint8).reshape(len(payloads), size)


def raw_block(topic, msgtype, times, rows):
    """Make a RawMessages block of ``rows`` (a byte matrix or a list of bytes)."""
    times = np.asarray(times, dtype=np.int64)
    if isinstance(rows, np.ndarray):
        return RawMessages(topic, msgtype, times, rows)
    matrix = as_matrix(rows)
    return RawMessages(topic, msgtype, times, matrix, None if matrix is not None else rows)


def join_blocks(topic, msgtype, blocks):
    """Join blocks of one topic into one RawMessages, stable-sorted by receive time."""
    blocks = [b for b in blocks if len(b)]
    if not blocks:
        return RawMessages(topic, msgtype, np.zeros(0, dtype=np.int64),
                           np.zeros((0, 0), dtype=np.uint8))
    times = np.concatenate([b.log_time for b in blocks])
    sizes = {b.fixed_size for b in blocks}
    if len(sizes) == 1 and None not in sizes:
        matrix, payloads = np.concatenate([b.matrix for b in blocks]), None
    else:
        payloads = [p for b in blocks for p in b.payloads()]
        matrix = as_matrix(payloads)
        payloads = None if matrix is not None else payloads
    if times.size > 1 and np.any(np.diff(times) < 0):
        # Chunks and split files may overlap in time; a stable sort keeps the file order of
        # messages received at the same instant.
        order = np.argsort(times, kind='stable')
        times = times[order]
        if matrix is not None:
            matrix = matrix[order]
        else:
            payloads = [payloads[k] for k in order]
    return RawMessages(topic, msgtype, times, matrix, payloads)


def corrupt(path, exc):
    """Return the BagError of a storage file that could not be read (``exc``)."""
    return BagError(f'cannot read bag {str(path)!r}: a storage file is truncated or corrupt '
                    f'({one_line(exc, 200)})')


@dataclass(frozen=True)
class Connection:
    """One topic with one type in one storage file, as the reader lists it."""

    key: int
    topic: str
    msgtype: str
    serialization_format: str
    definition: str
    definition_format: str
    count: Optional[int]
    offered_qos_profiles: object = None
