"""
Open any rosbag2 and hand out the raw CDR messages of its topics, block by block, fast.

Supported: a bag directory (``metadata.yaml`` + storage files, split bags included), a
directory of storage files without ``metadata.yaml`` (a recording that was not closed), a
bare ``.mcap`` / ``.db3`` file (also ``.mcap.zstd`` / ``.db3.zstd``); mcap and sqlite3
storage; rosbag2 metadata versions 1-9 (Foxy/Humble bags store no message definitions,
Iron and later embed them); zstd compression per file or per message (rosbag2's
``--compression-mode file|message``) and mcap chunk compression (zstd, lz4).

The storage files are read here, not through rosbags' reader, because the evaluator's speed
and memory depend on it. An mcap is read chunk by chunk through its message indexes: each
chunk is read with one ``pread``, decompressed once for all topics, and the messages of a
topic are gathered with numpy into a ``(k, size)`` byte matrix when they have one size (no
Python work per message). A sqlite3 topic is read with one query, in blocks of rows.
:meth:`BagSource.blocks` yields those per-chunk blocks, so a caller decodes a topic while
it is read and never holds all its bytes (:mod:`.joint_series` does).

An mcap without footer (the recorder was killed) is read by scanning its records: every
complete chunk is used (through the message indexes written after it, or by walking it),
the cut end is left out, and a notice says so. A sqlite3 database with a write-ahead log
or a hot journal beside it (the writer died with a transaction open) is read through a
copy that sqlite recovers.

Message types are resolved by :class:`~flexarm_control.evaluation.message_types.
TypeResolver`. Everything wrong with a bag is raised as
:class:`~flexarm_control.evaluation.errors.BagError` with a one-line message.
"""

import contextlib
from dataclasses import dataclass, field
import gc
import itertools
import os
from pathlib import Path, PurePath
import re
import shutil
import sqlite3
import struct
import tempfile
from typing import Optional
import urllib.parse
import zlib

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from flexarm_control.evaluation.errors import BagError, one_line
from flexarm_control.evaluation.message_types import store_name, TypeResolver, user_types
from flexarm_control.evaluation.progress import ProgressBar

try:  # Python >= 3.14
    from compression import zstd
except ImportError:  # the backport rosbags depends on
    from backports import zstd

__all__ = ['BagError', 'BagSource', 'RawMessages', 'TopicInfo', 'open_bag', 'paused_gc']

MCAP_MAGIC = b'\x89MCAP0\r\n'
STORAGE_SUFFIXES = {'.mcap': 'mcap', '.db3': 'sqlite3'}

_U16 = struct.Struct('<H')
_U32 = struct.Struct('<I')
_U64 = struct.Struct('<Q')
_RECORD_HEAD = struct.Struct('<BQ')        # opcode, length
_MESSAGE_HEAD = struct.Struct('<HIQQ')     # channel id, sequence, log time, publish time
_MESSAGE_DATA = 1 + 8 + _MESSAGE_HEAD.size  # opcode + length + head: offset of the payload
#: Top-level message records of an unchunked mcap are read in spans of about this size.
_PLAIN_SPAN = 4 << 20
_SQLITE_BLOCK = 16384
_READ_ERRORS = (OSError, ValueError, KeyError, struct.error, sqlite3.Error, zstd.ZstdError,
                IndexError, RuntimeError, TypeError, UnicodeDecodeError)


@contextlib.contextmanager
def paused_gc():
    """
    Pause Python's cyclic garbage collector while many small objects are made.

    Reading 60k rows creates 60k tuples; every few thousand allocations the collector walks
    all live objects (rosbags, numpy and yaml hold >100k), which more than doubles the time
    of a sqlite3 read or a deserialization loop. Rows and messages form no cycles, so nothing
    is lost by collecting afterwards.
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


@dataclass(frozen=True)
class TopicInfo:
    """
    One topic of a bag.

    Attributes
    ----------
    name : str
    msgtype : str
        ``pkg/msg/Type``; when a topic was recorded with several types, the first of
        ``msgtypes``.
    msgtypes : tuple of str
    count : int or None
        Messages in the bag (None where the storage does not say without reading).
    has_definition : bool
        The bag embeds the message definition of ``msgtype``.
    serialization_format : str
    offered_qos_profiles : tuple
        The QoS the recorded publishers offered, as the bag stores it (the YAML text or
        list of ``offered_qos_profiles``; empty where the bag does not say): parse with
        :func:`rosbags.rosbag2.metadata.parse_qos`.

    """

    name: str
    msgtype: str
    msgtypes: tuple
    count: Optional[int]
    has_definition: bool
    serialization_format: str
    offered_qos_profiles: tuple = ()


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


def _as_matrix(payloads):
    """Return ``(n, size)`` uint8 when all payloads have one size, else None."""
    lengths = set(map(len, payloads))
    if len(lengths) != 1 or not payloads:
        return None
    size = lengths.pop()
    if size == 0:
        return None
    return np.frombuffer(b''.join(payloads), dtype=np.uint8).reshape(len(payloads), size)


def _block(topic, msgtype, times, rows):
    """Make a RawMessages block of ``rows`` (a byte matrix or a list of bytes)."""
    times = np.asarray(times, dtype=np.int64)
    if isinstance(rows, np.ndarray):
        return RawMessages(topic, msgtype, times, rows)
    matrix = _as_matrix(rows)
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
        matrix = _as_matrix(payloads)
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


@dataclass(frozen=True)
class _Connection:
    key: int
    topic: str
    msgtype: str
    serialization_format: str
    definition: str
    definition_format: str
    count: Optional[int]
    offered_qos_profiles: object = None


# --- mcap -------------------------------------------------------------------------------------

def _read_string(buf, pos):
    (length,) = _U32.unpack_from(buf, pos)
    end = pos + 4 + length
    if end > len(buf):
        raise ValueError('string runs past its record')
    return bytes(buf[pos + 4:end]).decode('utf-8'), end


def _read_bytes(buf, pos):
    (length,) = _U32.unpack_from(buf, pos)
    end = pos + 4 + length
    if end > len(buf):
        raise ValueError('byte array runs past its record')
    return bytes(buf[pos + 4:end]), end


def _read_string_map(buf, pos):
    (length,) = _U32.unpack_from(buf, pos)
    end = pos + 4 + length
    pos += 4
    mapping = {}
    while pos < end:
        key, pos = _read_string(buf, pos)
        value, pos = _read_string(buf, pos)
        mapping[key] = value
    return mapping, end


@dataclass
class _Chunk:
    """
    Where the messages of one chunk (or of a span of top-level message records) are.

    ``index_offsets`` are the file offsets of the chunk's message index records (channel ->
    offset) when the writer left them; otherwise ``built`` holds, per channel, the log times
    and record offsets found by walking the chunk. ``plain`` spans are top-level records of
    an unchunked file: their offsets count from ``start``.
    """

    start: int
    length: int
    compression: str = ''
    index_offsets: dict = field(default_factory=dict)
    index_length: int = 0
    built: Optional[dict] = None
    plain: bool = False

    def channels(self):
        """Return the channel ids with messages in this chunk."""
        return set(self.built) if self.built is not None else set(self.index_offsets)


def _decompress(data, compression, size):
    if compression == '':
        return data
    if compression == 'zstd':
        raw = zstd.decompress(bytes(data))
    elif compression == 'lz4':
        from lz4.frame import decompress as lz4_decompress
        raw = lz4_decompress(bytes(data))
    else:
        raise BagError(f'mcap chunk compression {compression!r} is not supported '
                       '(zstd, lz4 or none)')
    if len(raw) != size:
        raise ValueError(f'chunk decompressed to {len(raw)} bytes, expected {size}')
    return raw


class _Window:
    """Sequential reads of small pieces of a file through a buffer (the record scanner's)."""

    def __init__(self, fd, size, span=1 << 20):
        self.fd, self.size, self.span = fd, size, span
        self.start, self.data = 0, b''

    def get(self, pos, length):
        end = pos + length
        if end > self.size:
            raise EOFError
        if pos < self.start or end > self.start + len(self.data):
            self.start = pos
            self.data = os.pread(self.fd, max(self.span, length), pos)
        offset = pos - self.start
        return self.data[offset:offset + length]


class _McapFile:
    """One mcap storage file, read through its summary and message indexes when present."""

    def __init__(self, path):
        self.path = Path(path)
        self.schemas = {}      # id -> (name, encoding, data)
        self.channels = {}     # id -> (topic, message_encoding, schema id)
        self.channel_metadata = {}  # id -> the channel's metadata map
        self.chunks = []       # _Chunk, in file order
        self.counts = None     # channel id -> count
        self.rosbag2_metadata = None
        self.notices = []
        self.unclosed_and_empty = False
        self.size = self.path.stat().st_size
        if self.size == 0:
            raise BagError(f'{self.path} is empty (0 bytes)')
        self._fd = os.open(self.path, os.O_RDONLY)
        try:
            self._open()
        except BaseException:
            self.close()
            raise

    def close(self):
        if getattr(self, '_fd', None) is not None:
            os.close(self._fd)
            self._fd = None

    def _pread(self, offset, length):
        data = os.pread(self._fd, length, offset)
        if len(data) != length:
            raise ValueError(f'record at byte {offset} runs past the end of the file')
        return data

    def _open(self):
        size = self.size
        head = os.pread(self._fd, 64, 0)
        if not MCAP_MAGIC.startswith(head[:len(MCAP_MAGIC)]):
            raise BagError(f'{self.path} is not an mcap file (bad magic bytes)')
        if size <= len(MCAP_MAGIC):
            raise BagError(f'{self.path} holds no mcap records (only {size} bytes of its magic; '
                           'the recorder stopped before writing anything)')
        if size < 8 + 9 or head[8] != 0x01:
            raise BagError(f'{self.path} is truncated (no complete mcap header)')
        header_end = 17 + _U64.unpack_from(head, 9)[0]
        if header_end > size:
            raise BagError(f'{self.path} is truncated (no complete mcap header)')
        footer = size - 8 - 29
        tail = os.pread(self._fd, 37, footer) if footer >= header_end else b''
        closed = len(tail) == 37 and tail[29:] == MCAP_MAGIC and tail[0] == 0x02
        self._data_start = header_end
        if not closed:
            self._scan(header_end, size, closed=False)
            return
        summary_start = _U64.unpack_from(tail, 9)[0]
        data_end = footer
        if summary_start:
            if not header_end <= summary_start <= footer:
                raise ValueError(f'summary offset {summary_start} outside the file')
            data_end = summary_start
            self._read_summary(self._pread(summary_start, footer - summary_start))
        indexed = self.channels and (self.chunks or self.counts is not None
                                     and sum(self.counts.values()) == 0)
        if not indexed:
            self._scan(header_end, data_end, closed=True)

    def _read_summary(self, buf):
        pos, end = 0, len(buf)
        metadata_offsets = []
        while pos < end:
            op, length = _RECORD_HEAD.unpack_from(buf, pos)
            body, pos = pos + 9, pos + 9 + length
            if pos > end:
                raise ValueError('summary record runs past the footer')
            if op == 0x03:
                self._add_schema(buf, body)
            elif op == 0x04:
                self._add_channel(buf, body)
            elif op == 0x08:
                start_offset, chunk_length = struct.unpack_from('<QQ', buf, body + 16)
                (map_length,) = _U32.unpack_from(buf, body + 32)
                pairs = bytes(buf[body + 36:body + 36 + map_length])
                offsets = dict(struct.iter_unpack('<HQ', pairs))
                p = body + 36 + map_length
                (index_length,) = _U64.unpack_from(buf, p)
                compression, _ = _read_string(buf, p + 8)
                self.chunks.append(_Chunk(start_offset, chunk_length, compression, offsets,
                                          index_length))
            elif op == 0x0B:
                (map_length,) = _U32.unpack_from(buf, body + 42)
                pairs = bytes(buf[body + 46:body + 46 + map_length])
                self.counts = dict(struct.iter_unpack('<HQ', pairs))
            elif op == 0x0D:
                offset, length = struct.unpack_from('<QQ', buf, body)
                name, _ = _read_string(buf, body + 16)
                if name == 'rosbag2':
                    metadata_offsets.append((offset, length))
        for offset, length in metadata_offsets:
            record = self._pread(offset, length)
            self._read_metadata_record(record, 9)
        self.chunks.sort(key=lambda chunk: chunk.start)

    def _add_schema(self, buf, body):
        (schema_id,) = _U16.unpack_from(buf, body)
        name, p = _read_string(buf, body + 2)
        encoding, p = _read_string(buf, p)
        data, _ = _read_bytes(buf, p)
        self.schemas[schema_id] = (name, encoding, data.decode('utf-8', errors='replace'))

    def _add_channel(self, buf, body):
        channel_id, schema_id = struct.unpack_from('<HH', buf, body)
        topic, p = _read_string(buf, body + 4)
        encoding, p = _read_string(buf, p)
        self.channels[channel_id] = (topic, encoding, schema_id)
        try:
            self.channel_metadata[channel_id], _ = _read_string_map(buf, p)
        except (ValueError, struct.error, UnicodeDecodeError):
            self.channel_metadata[channel_id] = {}  # the player only loses the recorded QoS

    def _read_metadata_record(self, buf, body):
        name, p = _read_string(buf, body)
        mapping, _ = _read_string_map(buf, p)
        if name == 'rosbag2' and 'serialized_metadata' in mapping:
            self.rosbag2_metadata = mapping['serialized_metadata']

    # scanning: files without summary, chunk index or footer

    def _scan(self, start, end, closed):
        """Walk the top-level records of the data section and index every message."""
        window = _Window(self._fd, self.size)
        self.chunks = []      # a summary without chunk index told nothing about them
        plain = {}            # channel -> ([log times], [record offsets]) of top-level messages
        pos, cut = start, None
        with paused_gc():
            while pos < end:
                try:
                    op, length = _RECORD_HEAD.unpack(window.get(pos, 9))
                except EOFError:
                    cut = pos
                    break
                nxt = pos + 9 + length
                if nxt > end:
                    cut = pos
                    break
                if op == 0x05:
                    channel, _, log_time, _ = _MESSAGE_HEAD.unpack(
                        window.get(pos + 9, _MESSAGE_HEAD.size))
                    times, offsets = plain.setdefault(channel, ([], []))
                    times.append(log_time)
                    offsets.append(pos)
                elif op == 0x06:
                    head = window.get(pos + 9, min(length, 4096))
                    compression, _ = _read_string(head, 28)
                    self.chunks.append(_Chunk(pos, 9 + length, compression))
                elif op == 0x07 and self.chunks:
                    (channel,) = _U16.unpack(window.get(pos + 9, 2))
                    chunk = self.chunks[-1]
                    chunk.index_offsets[channel] = pos
                    chunk.index_length = nxt - min(chunk.index_offsets.values())
                elif op in (0x03, 0x04, 0x0C):
                    body = window.get(pos + 9, length)
                    if op == 0x03:
                        self._add_schema(body, 0)
                    elif op == 0x04:
                        self._add_channel(body, 0)
                    else:
                        self._read_metadata_record(body, 0)
                elif op in (0x0F, 0x02) or 0x08 <= op <= 0x0E:
                    break  # data end, footer or summary: the data section is over
                pos = nxt
        uncertain = None if closed else (self.chunks[-1] if self.chunks else None)
        for chunk in self.chunks:
            # A chunk whose index records may be incomplete (the last one of an unclosed
            # file), that has none, or that defines channels is walked.
            if (chunk is uncertain or not chunk.index_offsets
                    or not set(chunk.index_offsets) <= set(self.channels)):
                self._walk_chunk(chunk)
        self._plain_spans(plain)
        self.chunks.sort(key=lambda chunk: chunk.start)
        self.counts = {}
        for chunk in self.chunks:
            for channel, count in self._chunk_counts(chunk).items():
                self.counts[channel] = self.counts.get(channel, 0) + count
        if not closed:
            messages = sum(self.counts.values())
            complete = sum(1 for chunk in self.chunks if not chunk.plain)
            where = f'{complete} complete chunk(s)' if complete else 'its records'
            lost = self.size - (cut if cut is not None else self.size)
            self.unclosed_and_empty = messages == 0
            self.notices.append(
                f'{self.path.name} is truncated or was not closed (no mcap footer; the recorder '
                f'was killed?): '
                f'read by scanning, {messages} messages recovered from {where}'
                + (f', the last {lost} bytes (an incomplete record) left out' if lost else ''))

    def _plain_spans(self, plain):
        if not plain:
            return
        channels = np.concatenate([np.full(len(t), c, dtype=np.int64)
                                   for c, (t, _) in plain.items()])
        times = np.concatenate([np.asarray(t, dtype=np.int64) for t, _ in plain.values()])
        offsets = np.concatenate([np.asarray(o, dtype=np.int64) for _, o in plain.values()])
        order = np.argsort(offsets, kind='stable')
        channels, times, offsets = channels[order], times[order], offsets[order]
        span_of = (offsets - offsets[0]) // _PLAIN_SPAN
        bounds = np.concatenate([[0], np.flatnonzero(np.diff(span_of)) + 1, [offsets.size]])
        for lo, hi in zip(bounds[:-1].tolist(), bounds[1:].tolist()):
            first, last = int(offsets[lo]), int(offsets[hi - 1])
            (length,) = _U64.unpack(self._pread(last + 1, 8))
            chunk = _Chunk(first, last + 9 + int(length) - first, plain=True, built={})
            span_channels = channels[lo:hi]
            for channel in np.unique(span_channels).tolist():
                pick = np.flatnonzero(span_channels == channel) + lo
                chunk.built[int(channel)] = (times[pick], offsets[pick] - first)
            self.chunks.append(chunk)

    def _walk_chunk(self, chunk):
        records = self._chunk_records(chunk)
        built = {}
        pos, end = 0, len(records)
        while pos < end:
            op, length = _RECORD_HEAD.unpack_from(records, pos)
            body, nxt = pos + 9, pos + 9 + length
            if nxt > end:
                raise ValueError(f'record in chunk at byte {chunk.start} is cut')
            if op == 0x05:
                channel, _, log_time, _ = _MESSAGE_HEAD.unpack_from(records, body)
                times, offsets = built.setdefault(channel, ([], []))
                times.append(log_time)
                offsets.append(pos)
            elif op == 0x03:
                self._add_schema(records, body)
            elif op == 0x04:
                self._add_channel(records, body)
            pos = nxt
        chunk.built = {channel: (np.array(t, dtype=np.int64), np.array(o, dtype=np.int64))
                       for channel, (t, o) in built.items()}

    def _chunk_counts(self, chunk):
        if chunk.built is not None:
            return {channel: int(t.size) for channel, (t, _) in chunk.built.items()}
        return {channel: int(t.size) for channel, (t, _) in self._index_of(chunk).items()}

    def _index_of(self, chunk, channels=None):
        """Return ``{channel: (log times, record offsets)}`` of a chunk's message indexes."""
        if chunk.built is not None:
            return {c: v for c, v in chunk.built.items() if channels is None or c in channels}
        wanted = [c for c in chunk.index_offsets if channels is None or c in channels]
        if not wanted:
            return {}
        first = min(chunk.index_offsets.values())
        span = self._pread(first, chunk.index_length)
        index = {}
        for channel in wanted:
            at = chunk.index_offsets[channel] - first
            if span[at] != 0x07:
                raise ValueError(f'no message index record at byte {first + at}')
            (records_length,) = _U32.unpack_from(span, at + 11)
            if at + 15 + records_length > len(span):
                raise ValueError(f'message index at byte {first + at} runs past its end')
            pairs = np.frombuffer(span, dtype='<u8', count=records_length // 8,
                                  offset=at + 15).reshape(-1, 2).astype(np.int64)
            index[channel] = (pairs[:, 0], pairs[:, 1])
        return index

    def _chunk_records(self, chunk):
        """Return the uncompressed records of a chunk (the bytes of a plain span)."""
        data = self._pread(chunk.start, chunk.length)
        if chunk.plain:
            return data
        if data[0] != 0x06:
            raise ValueError(f'no chunk record at byte {chunk.start}')
        uncompressed_size, crc = struct.unpack_from('<QI', data, 9 + 16)
        compression, p = _read_string(data, 9 + 28)
        (records_length,) = _U64.unpack_from(data, p)
        start = p + 8
        if start + records_length > len(data):
            raise ValueError(f'chunk at byte {chunk.start} runs past its record')
        records = memoryview(data)[start:start + records_length]
        if compression != '':
            records = _decompress(records, compression, uncompressed_size)
        if crc and zlib.crc32(records) != crc:
            raise ValueError(f'chunk at byte {chunk.start} fails its CRC check')
        return records

    def connections(self):
        conns = []
        for channel_id, (topic, encoding, schema_id) in sorted(self.channels.items()):
            name, schema_encoding, data = self.schemas.get(schema_id, ('', '', ''))
            has_definition = bool(data.strip()) and schema_encoding in ('ros2msg', 'ros2idl')
            conns.append(_Connection(
                channel_id, topic, name, encoding, data if has_definition else '',
                schema_encoding if has_definition else '',
                None if self.counts is None else int(self.counts.get(channel_id, 0)),
                self.channel_metadata.get(channel_id, {}).get('offered_qos_profiles')))
        return conns

    def blocks(self, groups):
        """
        Read several topics in one pass over the chunks.

        Parameters
        ----------
        groups : dict
            Topic name to the channel ids that carry it.

        Yields
        ------
        name : str
        log_times : numpy.ndarray of int64
        rows : numpy.ndarray (k, size) of uint8, or list of bytes
            The messages of that topic in one chunk, in receive-time order.

        """
        topic_of = {channel: name for name, channels in groups.items() for channel in channels}
        for chunk in self.chunks:
            if chunk.built is None and not chunk.index_offsets:
                self._walk_chunk(chunk)  # the writer left out the message indexes
            present = chunk.channels() & set(topic_of)
            if not present:
                continue
            index = self._index_of(chunk, present)
            by_topic = {}
            for channel, (times, offsets) in index.items():
                by_topic.setdefault(topic_of[channel], []).append((channel, times, offsets))
            by_topic = {name: parts for name, parts in by_topic.items()
                        if sum(t.size for _, t, _ in parts)}
            if not by_topic:
                continue
            data = np.frombuffer(self._chunk_records(chunk), dtype=np.uint8)
            for name, parts in by_topic.items():
                times = np.concatenate([t for _, t, _ in parts])
                offsets = np.concatenate([o for _, _, o in parts])
                if times.size > 1 and (len(parts) > 1 or np.any(np.diff(times) < 0)):
                    order = np.lexsort((offsets, times))
                    times, offsets = times[order], offsets[order]
                rows = _gather_messages(data, offsets, {c for c, _, _ in parts})
                yield name, times, rows
            del data

    def rosbag2_info(self):
        """Return (version, ros_distro) from the embedded rosbag2 metadata, if any."""
        if not self.rosbag2_metadata:
            return None, None
        info = _load_yaml(self.rosbag2_metadata, self.path)
        info = info.get('rosbag2_bagfile_information', info) if isinstance(info, dict) else {}
        return info.get('version'), info.get('ros_distro')


def _gather_messages(data, offsets, channels):
    """Cut the message records at ``offsets`` out of a chunk: a byte matrix or a list."""
    if np.any(offsets < 0) or np.any(offsets + _MESSAGE_DATA > data.size):
        raise ValueError('message index points outside its chunk')
    if np.any(data[offsets] != 0x05):
        raise ValueError('message index does not point at message records')
    # Rows of a sliding window are views: one index per message gathers its length and
    # channel words (unaligned reads, no per-byte index arrays).
    lengths = sliding_window_view(data, 8)[offsets + 1].view('<u8')[:, 0].astype(np.int64)
    channel_ids = sliding_window_view(data, 2)[offsets + 9].view('<u2')[:, 0]
    if len(channels) == 1:
        (only,) = channels
        wrong = np.any(channel_ids != only)
    else:
        wrong = not np.all(np.isin(channel_ids, list(channels)))
    if wrong:
        raise ValueError('message index and message records disagree on the channel')
    sizes = lengths - _MESSAGE_HEAD.size
    starts = offsets + _MESSAGE_DATA
    if np.any(sizes < 0) or np.any(starts + sizes > data.size):
        raise ValueError('message record runs past its chunk')
    size = int(sizes[0])
    if np.all(sizes == size) and size > 0:
        # One copy of all rows: a sliding window over the chunk is a view, indexing it by the
        # start offsets gathers the (k, size) matrix without a per-message Python step.
        return sliding_window_view(data, size)[starts]
    return [data[s:s + n].tobytes() for s, n in zip(starts.tolist(), sizes.tolist())]


# --- sqlite3 ----------------------------------------------------------------------------------

class _Sqlite3File:
    """One rosbag2 sqlite3 database (any schema version)."""

    def __init__(self, path, count_messages=True):
        self.path = Path(path)
        self.notices = []
        self._tmpdir = None
        self._db = None
        self._count_messages = count_messages
        if self.path.stat().st_size == 0:
            raise BagError(f'{self.path} is empty (0 bytes)')
        try:
            self._db = self._connect()
            self._open()
        except BaseException:
            self.close()
            raise

    def _connect(self):
        sidecars = [self.path.with_name(self.path.name + suffix)
                    for suffix in ('-wal', '-journal')]
        sidecars = [p for p in sidecars if p.exists() and p.stat().st_size > 0]
        if not sidecars:
            uri = 'file:' + urllib.parse.quote(str(self.path.resolve())) + '?immutable=1'
            return sqlite3.connect(uri, uri=True, check_same_thread=False)
        # The writer died with a transaction open: let sqlite recover a copy (the bag itself
        # stays untouched), so the committed rows of the log or the journal's rollback count.
        self._tmpdir = tempfile.TemporaryDirectory(prefix='flexarm-db3-')
        copy = Path(self._tmpdir.name) / self.path.name
        shutil.copyfile(self.path, copy)
        for sidecar in sidecars:
            shutil.copyfile(sidecar, copy.with_name(sidecar.name))
        kinds = ' and '.join('write-ahead log' if p.name.endswith('-wal') else 'hot journal'
                             for p in sidecars)
        self.notices.append(f'{self.path.name} has a {kinds} beside it (the writer did not '
                            'close the database): read after sqlite recovered a copy')
        return sqlite3.connect(str(copy), check_same_thread=False)

    def close(self):
        if self._db is not None:
            self._db.close()
            self._db = None
        if self._tmpdir is not None:
            self._tmpdir.cleanup()
            self._tmpdir = None

    def _tables(self):
        return {row[0] for row in self._db.execute(
            "SELECT name FROM sqlite_master WHERE type='table'")}

    def _open(self):
        tables = self._tables()
        if not {'messages', 'topics'} <= tables:
            raise BagError(f'{self.path} is not a rosbag2 database (no messages/topics tables)')
        self.definitions = {}
        if 'message_definitions' in tables:
            for msgtype, encoding, text in self._db.execute(
                    'SELECT topic_type, encoding, encoded_message_definition '
                    'FROM message_definitions'):
                if text and text.strip() and encoding in ('ros2msg', 'ros2idl'):
                    self.definitions[msgtype] = (text, encoding)
        self.ros_distro, self.version = None, None
        if 'schema' in tables:
            columns = [row[1] for row in self._db.execute('PRAGMA table_info(schema)')]
            if 'ros_distro' in columns:
                row = self._db.execute('SELECT ros_distro FROM schema').fetchone()
                self.ros_distro = row[0] if row else None
        if 'metadata' in tables:
            row = self._db.execute(
                'SELECT metadata FROM metadata ORDER BY id DESC LIMIT 1').fetchone()
            if row and row[0]:
                info = _load_yaml(row[0], self.path)
                if isinstance(info, dict):
                    info = info.get('rosbag2_bagfile_information', info)
                    self.version = info.get('version')
                    self.ros_distro = info.get('ros_distro') or self.ros_distro
        # Counting scans the whole table; a bag's metadata.yaml has the counts already.
        counts = dict(self._db.execute(
            'SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id').fetchall()
        ) if self._count_messages else None
        topic_columns = [row[1] for row in self._db.execute('PRAGMA table_info(topics)')]
        qos_column = ('offered_qos_profiles' if 'offered_qos_profiles' in topic_columns
                      else "''")
        self._connections = [
            _Connection(topic_id, name, msgtype, fmt or 'cdr',
                        *self.definitions.get(msgtype, ('', '')),
                        None if counts is None else int(counts.get(topic_id, 0)),
                        qos or None)
            for topic_id, name, msgtype, fmt, qos in self._db.execute(
                f'SELECT id, name, type, serialization_format, {qos_column} FROM topics '
                'ORDER BY id')]

    def connections(self):
        return list(self._connections)

    def rosbag2_info(self):
        return self.version, self.ros_distro

    def blocks(self, groups):
        """Read several topics with one query, in blocks; same interface as the mcap one."""
        topic_of = {key: name for name, keys in groups.items() for key in keys}
        ids = sorted(topic_of)
        marks = ','.join('?' * len(ids))
        cursor = self._db.execute(
            'SELECT topic_id, timestamp, data FROM messages '
            f'WHERE topic_id IN ({marks}) ORDER BY id', ids)
        while True:
            with paused_gc():
                rows = cursor.fetchmany(_SQLITE_BLOCK)
                if not rows:
                    return
                found = {}
                if len(groups) == 1:
                    (name,) = groups
                    found[name] = ([row[1] for row in rows], [row[2] for row in rows])
                else:
                    topic_ids = np.array([row[0] for row in rows])
                    for name, keys in groups.items():
                        chosen = list(itertools.compress(rows, np.isin(topic_ids, keys)))
                        if chosen:
                            found[name] = ([row[1] for row in chosen],
                                           [row[2] for row in chosen])
                del rows
            for name, (times, payloads) in found.items():
                yield name, np.array(times, dtype=np.int64), payloads
            del found


# --- the bag ----------------------------------------------------------------------------------

def _load_yaml(text, where):
    import yaml
    loader = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
    try:
        return yaml.load(text, Loader=loader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        at = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        raise BagError(f'{where}: metadata is not valid YAML{at} '
                       f'({one_line(exc.problem or exc.context, 120)})') from None
    except (yaml.YAMLError, ValueError, RecursionError) as exc:
        raise BagError(f'{where}: metadata is not valid YAML ({one_line(exc, 120)})') from None


def _natural_key(path):
    return [int(part) if part.isdigit() else part for part in re.split(r'(\d+)', path.name)]


def _storage_of(path):
    name = path.name[:-len('.zstd')] if path.name.endswith('.zstd') else path.name
    return STORAGE_SUFFIXES.get(PurePath(name).suffix)


def _corrupt(path, exc):
    return BagError(f'cannot read bag {str(path)!r}: a storage file is truncated or corrupt '
                    f'({one_line(exc, 200)})')


# metadata.yaml fields this reader uses, and what rosbag2 writes in them
_METADATA_FIELDS = (
    ('version', int, 'an integer'),
    ('storage_identifier', str, 'a string'),
    ('relative_file_paths', list, 'a list of file names'),
    ('ros_distro', str, 'a string'),
    ('compression_format', str, 'a string'),
    ('compression_mode', str, 'a string'),
    ('message_count', int, 'an integer'),
    ('topics_with_message_count', list, 'a list of topics'),
)


def check_metadata(metadata, where):
    """
    Raise :class:`BagError` saying which field of a bag's metadata has the wrong type.

    rosbag2 refuses such a bag too (yaml-cpp's conversion fails); here the field, what it
    should hold and what it holds are named instead of the exception the first use of it
    would raise. Absent and null fields are left to the reader's defaults.
    """
    if not isinstance(metadata, dict):
        raise BagError(f'{where}: rosbag2_bagfile_information must be a map of fields (got '
                       f'{one_line(repr(metadata), 60)}); the bag\'s metadata is damaged')
    for name, kind, what in _METADATA_FIELDS:
        value = metadata.get(name)
        if value is None:
            continue
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            raise BagError(f'{where}: {name} must be {what} (got {one_line(repr(value), 60)}); '
                           'the bag\'s metadata is damaged')
    for path in metadata.get('relative_file_paths') or []:
        if not isinstance(path, str):
            raise BagError(f'{where}: relative_file_paths must be a list of file names (got '
                           f'{one_line(repr(path), 60)} in it); the bag\'s metadata is damaged')


class BagSource:
    """
    An open rosbag2: its topics, raw messages and message types.

    Parameters
    ----------
    path : str or os.PathLike
        Bag directory, or one ``.mcap``/``.db3`` file (optionally ``.zstd``-compressed).
    msg_path : str or sequence of str, optional
        Folders of ``.msg`` files for types the bag does not define (``--msg-path``).

    Attributes
    ----------
    path : pathlib.Path
    storage : {'mcap', 'sqlite3'}
    files : list of pathlib.Path
        The storage files as named by the bag.
    version : int or None
        rosbag2 metadata version (5 = Humble, 8/9 = Jazzy and later).
    ros_distro : str or None
    compression : str
        ``'none'``, ``'zstd per file'``, ``'zstd per message'`` or ``'mcap chunks: …'``.
    topics : dict of str to TopicInfo
    notices : list of str
        Things the user should know about how the bag was read.

    Raises
    ------
    BagError
        Missing or unreadable bag, with a one-line reason.

    """

    def __init__(self, path, msg_path=None):
        self.path = Path(path)
        self.notices = []
        self._storages = []
        self._tmpdir = None
        self._types = None
        try:
            self._open()
            store = store_name(self.ros_distro, self.version)
            self._types = TypeResolver(self._definitions, store, user_types(msg_path))
        except BagError:
            self.close()
            raise
        except _READ_ERRORS as exc:
            self.close()
            raise _corrupt(self.path, exc) from None

    # opening

    def _open(self):
        path = self.path
        if not path.exists():
            raise BagError(f'bag {str(path)!r} does not exist')
        metadata = {}
        if path.is_dir():
            meta_path = path / 'metadata.yaml'
            if meta_path.exists():
                metadata = self._read_metadata(meta_path)
                files = [path / PurePath(name).name
                         for name in metadata.get('relative_file_paths') or []]
                missing = [f.name for f in files if not f.exists()]
                if missing:
                    raise BagError(f'bag {str(path)!r} lists files that are missing: '
                                   f'{", ".join(missing)}')
                storage = metadata.get('storage_identifier')
                if storage not in ('mcap', 'sqlite3'):
                    raise BagError(f'bag {str(path)!r} uses storage {storage!r}; '
                                   'supported: mcap, sqlite3')
                if not files:
                    raise BagError(f'bag {str(path)!r}: metadata.yaml lists no storage files')
            else:
                files = sorted((f for f in path.iterdir() if _storage_of(f)), key=_natural_key)
                if not files:
                    raise BagError(f'{str(path)!r} is not a rosbag2 directory (no metadata.yaml '
                                   'and no .mcap/.db3 files)')
                storage = _storage_of(files[0])
                files = [f for f in files if _storage_of(f) == storage]
                self.notices.append(f'{path.name} has no metadata.yaml (recording not closed?): '
                                    f'reading its {len(files)} {storage} file(s) directly')
        else:
            storage = _storage_of(path)
            if storage is None:
                raise BagError(f'{str(path)!r} is not a rosbag2 (expected a bag directory, '
                               'a .mcap or a .db3 file)')
            files = [path]
        self.storage = storage
        self.files = files
        mode = str(metadata.get('compression_mode') or '').strip().lower()
        compression_format = str(metadata.get('compression_format') or '').strip().lower()
        if mode in ('', 'none'):
            mode = 'file' if any(f.name.endswith('.zstd') for f in files) else ''
            compression_format = compression_format or ('zstd' if mode else '')
        if mode and compression_format != 'zstd':
            raise BagError(f'bag {str(path)!r} uses {compression_format!r} compression; '
                           'only zstd is supported')
        if mode not in ('', 'file', 'message'):
            raise BagError(f'bag {str(path)!r}: unknown compression mode {mode!r}')
        self._message_compression = mode == 'message'
        self.version = metadata.get('version')
        self.ros_distro = metadata.get('ros_distro')
        counted = bool(metadata.get('topics_with_message_count'))
        for file in files:
            file = self._decompressed(file) if mode == 'file' else file
            storage_file = (_McapFile(file) if storage == 'mcap'
                            else _Sqlite3File(file, count_messages=not counted))
            self._storages.append(storage_file)
            self.notices += storage_file.notices
        if all(getattr(f, 'unclosed_and_empty', False) for f in self._storages):
            raise BagError(f'{self._storages[0].notices[-1]}; nothing to evaluate (the '
                           'recorder was stopped before it wrote a complete chunk)')
        for storage_file in self._storages:
            version, distro = storage_file.rosbag2_info()
            self.version = self.version if self.version is not None else version
            self.ros_distro = self.ros_distro or distro
        self.compression = self._describe_compression(mode)
        self._build_topics(metadata)

    def _read_metadata(self, meta_path):
        try:
            text = meta_path.read_bytes().decode('utf-8')
        except UnicodeDecodeError as exc:
            raise BagError(f'{meta_path} is not a text file (byte {exc.start} is not UTF-8): '
                           'the bag\'s metadata is damaged') from None
        info = _load_yaml(text, meta_path)
        if not isinstance(info, dict) or 'rosbag2_bagfile_information' not in info:
            raise BagError(f'{meta_path} is not rosbag2 metadata '
                           '(no rosbag2_bagfile_information)')
        metadata = info['rosbag2_bagfile_information']
        check_metadata(metadata, meta_path)
        version = metadata.get('version')
        if isinstance(version, int) and version > 9:
            self.notices.append(f'rosbag2 metadata version {version} is newer than this '
                                'reader knows (9); reading it as version 9')
        return metadata

    def _decompressed(self, file):
        if not file.name.endswith('.zstd'):
            return file
        if self._tmpdir is None:
            self._tmpdir = tempfile.TemporaryDirectory(prefix='flexarm-bag-')
        target = Path(self._tmpdir.name) / file.name[:-len('.zstd')]
        with open(file, 'rb') as source, zstd.open(source, 'rb') as stream, \
                open(target, 'wb') as out:
            shutil.copyfileobj(stream, out, 1 << 20)
        return target

    def _describe_compression(self, mode):
        if mode:
            return f'zstd per {mode}'
        chunk_kinds = sorted({chunk.compression or 'none' for s in self._storages
                              for chunk in getattr(s, 'chunks', []) if not chunk.plain})
        if chunk_kinds and chunk_kinds != ['none']:
            return 'mcap chunks: ' + ', '.join(chunk_kinds)
        return 'none'

    def _build_topics(self, metadata):
        self._connections = {}
        definitions = {}
        for storage_file in self._storages:
            for conn in storage_file.connections():
                self._connections.setdefault(conn.topic, []).append((storage_file, conn))
                if conn.definition:
                    definitions.setdefault(conn.msgtype, (conn.definition, conn.definition_format))
        self._definitions = definitions
        meta_counts, meta_qos = {}, {}
        for entry in metadata.get('topics_with_message_count') or []:
            try:
                name = entry['topic_metadata']['name']
                if entry['topic_metadata'].get('offered_qos_profiles'):
                    meta_qos[name] = entry['topic_metadata']['offered_qos_profiles']
                meta_counts[name] = int(entry['message_count'])
            except (KeyError, TypeError, ValueError, AttributeError):
                continue
        self.topics = {}
        for name, conns in self._connections.items():
            msgtypes = tuple(dict.fromkeys(conn.msgtype for _, conn in conns))
            counts = [conn.count for _, conn in conns]
            count = None if any(c is None for c in counts) else sum(counts)
            if count is None:
                count = meta_counts.get(name)
            qos = tuple(conn.offered_qos_profiles for _, conn in conns
                        if conn.offered_qos_profiles)
            if not qos and name in meta_qos:
                qos = (meta_qos[name],)
            self.topics[name] = TopicInfo(
                name, msgtypes[0], msgtypes, count, msgtypes[0] in definitions,
                conns[0][1].serialization_format, qos)

    # reading

    def topic(self, name):
        """
        Return the :class:`TopicInfo` of ``name``.

        Raises
        ------
        BagError
            The bag has no such topic; the message lists the topics present with their types.

        """
        info = self.topics.get(name)
        if info is None:
            present = ', '.join(f'{t} ({self.topics[t].msgtype})' for t in sorted(self.topics))
            raise BagError(f'bag {str(self.path)!r} has no topic {name}; topics present: '
                           f'{present or "none"}')
        return info

    def _check_readable(self, name):
        info = self.topic(name)
        if len(info.msgtypes) > 1:
            raise BagError(f'topic {name} was recorded with several types '
                           f'({", ".join(info.msgtypes)}); cannot evaluate it')
        if info.serialization_format != 'cdr':
            raise BagError(f'topic {name} is serialized as {info.serialization_format!r}; '
                           'only CDR is supported')
        return info

    def blocks(self, names, progress=None):
        """
        Read topics block by block (an mcap chunk, a batch of sqlite3 rows) in one pass.

        Parameters
        ----------
        names : sequence of str
            Topic names.
        progress : ProgressBar, optional
            Advanced by the number of messages read.

        Yields
        ------
        name : str
        block : RawMessages
            Messages of topic ``name`` in receive-time order within the block; blocks come
            in storage order (split files and overlapping chunks may interleave in time).

        Raises
        ------
        BagError
            Missing topic, several types on the topic, a serialization other than CDR, or a
            truncated/corrupt storage file.

        """
        names = list(dict.fromkeys(names))
        infos = {name: self._check_readable(name) for name in names}
        progress = progress or ProgressBar(0, enabled=False)
        try:
            for storage_file in self._storages:
                groups = {name: [conn.key for owner, conn in self._connections[name]
                                 if owner is storage_file] for name in names}
                groups = {name: keys for name, keys in groups.items() if keys}
                if not groups:
                    continue
                for name, times, rows in storage_file.blocks(groups):
                    if self._message_compression:
                        with paused_gc():
                            rows = [zstd.decompress(_as_bytes(p)) for p in _rows(rows)]
                    progress.update(len(times))
                    yield name, _block(name, infos[name].msgtype, times, rows)
        except BagError:
            raise
        except _READ_ERRORS as exc:
            raise _corrupt(self.path, exc) from None

    def read(self, name, progress=None):
        """
        Return all raw messages of topic ``name``, stable-sorted by receive time.

        Holds the topic's bytes at once; :meth:`blocks` streams them instead.

        Returns
        -------
        RawMessages

        """
        info = self._check_readable(name)
        return join_blocks(name, info.msgtype,
                           [block for _, block in self.blocks([name], progress)])

    def ordered_batches(self, names, progress=None):
        """
        Read topics merged into one receive-time order, a storage chunk at a time.

        Blocks (:meth:`blocks`) come per topic and per chunk; here the blocks of one chunk
        (or one batch of sqlite3 rows) are merged with what is left of the previous one and
        everything before the start of the current chunk is handed out, so memory holds
        about two chunks. A bag whose chunks overlap by more than one chunk (never the case
        for rosbag2's writers, which write in arrival order) gives its stragglers where the
        file has them.

        Parameters
        ----------
        names : sequence of str
            Topic names.
        progress : ProgressBar, optional
            Advanced by the number of messages read.

        Yields
        ------
        log_time : numpy.ndarray of int64, shape (k,)
            Receive times, ascending.
        topic : numpy.ndarray of int, shape (k,)
            Index into ``names`` of each message's topic.
        payloads : list of bytes
            The serialized messages.

        """
        names = list(dict.fromkeys(names))
        index_of = {name: i for i, name in enumerate(names)}
        held = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), [])
        batch, seen = [], set()

        def merged(parts, upto):
            times = np.concatenate([held[0]] + [p[0] for p in parts])
            topics = np.concatenate([held[1]] + [p[1] for p in parts])
            payloads = held[2] + [x for p in parts for x in p[2]]
            order = np.argsort(times, kind='stable')
            times, topics = times[order], topics[order]
            payloads = [payloads[k] for k in order.tolist()]
            cut = times.size if upto is None else int(np.searchsorted(times, upto, 'left'))
            return ((times[:cut], topics[:cut], payloads[:cut]),
                    (times[cut:], topics[cut:], payloads[cut:]))

        def part(name, block):
            return (block.log_time, np.full(len(block), index_of[name], dtype=np.int64),
                    list(block.payloads()))

        for name, block in self.blocks(names, progress):
            if not len(block):
                continue
            if name in seen:  # a topic repeats: the previous chunk is complete
                start = min(int(p[0][0]) for p in batch)
                out, held = merged(batch, start)
                if out[0].size:
                    yield out
                batch, seen = [], set()
            batch.append(part(name, block))
            seen.add(name)
        if batch or held[0].size:
            out, _ = merged(batch, None)
            if out[0].size:
                yield out

    def first_payloads(self, name, count=3):
        """Return up to ``count`` payloads of topic ``name`` (first, middle, last of a block)."""
        stream = self.blocks([name])
        try:
            for _, block in stream:
                if len(block):
                    picks = sorted({0, len(block) // 2, len(block) - 1})[:count]
                    return [block.payload(k) for k in picks]
        finally:
            stream.close()
        return []

    # types

    def _users(self, msgtype):
        return [t for t, info in self.topics.items() if msgtype in info.msgtypes]

    def message_types(self, msgtype):
        """
        Return the field definitions of ``msgtype`` and every type it uses.

        See :class:`~flexarm_control.evaluation.message_types.TypeResolver` for the order of
        the sources; a type known only from a bundled layout is matched against the first
        messages of a topic that has it.

        Returns
        -------
        dict
            rosbags ``fielddefs`` entries, ``{type name: (constants, fields)}``.

        Raises
        ------
        BagError
            The type (or one it uses) is defined nowhere.

        """
        users = self._users(msgtype)
        where = f'topic {users[0]}' if users else 'the bag'
        samples = ()
        if users and self._types.needs_samples(msgtype):
            samples = self.first_payloads(users[0])
        types, notice = self._types.types(msgtype, samples, where)
        if notice and notice not in self.notices:
            self.notices.append(notice)
        return types

    def deserializer(self, msgtype):
        """Return ``f(payload bytes) -> message`` for ``msgtype``."""
        self.message_types(msgtype)
        return self._types.deserializer(msgtype)

    def describe(self):
        """Return one line: storage, files, version, distribution, compression."""
        version = '?' if self.version is None else self.version
        distro = self.ros_distro or 'unknown distro'
        definitions = sum(info.has_definition for info in self.topics.values())
        return (f'{self.storage}, {len(self.files)} file(s), rosbag2 v{version} ({distro}), '
                f'compression {self.compression}, definitions embedded for {definitions} of '
                f'{len(self.topics)} topics')

    def close(self):
        """Close the storage files and remove decompressed copies."""
        for storage_file in self._storages:
            storage_file.close()
        self._storages = []
        if self._tmpdir is not None:
            self._tmpdir.cleanup()
            self._tmpdir = None

    def __enter__(self):
        """Return the open bag."""
        return self

    def __exit__(self, *exc_info):
        """Close the bag."""
        self.close()
        return False


def _rows(rows):
    return rows if not isinstance(rows, np.ndarray) else [row.tobytes() for row in rows]


def _as_bytes(payload):
    return payload if isinstance(payload, bytes) else bytes(payload)


def open_bag(path, msg_path=None):
    """
    Open a bag for reading; use it as a context manager.

    Parameters
    ----------
    path : str or os.PathLike
        Bag directory or a bare ``.mcap``/``.db3`` file.
    msg_path : str or sequence of str, optional
        Folders of ``.msg`` files (``--msg-path``).

    Returns
    -------
    BagSource

    """
    return BagSource(os.fspath(path), msg_path)
