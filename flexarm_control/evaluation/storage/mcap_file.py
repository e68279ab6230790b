"""
One mcap storage file, read chunk by chunk through its message indexes.

Each chunk is read with one ``pread``, decompressed once for all topics (zstd, lz4 or
none), and the messages of a topic are gathered with numpy into a ``(k, size)`` byte
matrix when they have one size (no Python work per message).

An mcap without footer (the recorder was killed) is read by scanning its records: every
complete chunk is used (through the message indexes written after it, or by walking it),
the cut end is left out, and a notice says so. Top-level message records of an unchunked
file are read in spans, like chunks.
"""

from dataclasses import dataclass, field
import os
from pathlib import Path
import struct
from typing import Optional
import zlib

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from flexarm_control.evaluation.errors import BagError
from flexarm_control.evaluation.storage.metadata import load_yaml
from flexarm_control.evaluation.storage.records import Connection, zstd
from flexarm_control.realtime import paused_gc

__all__ = ['MCAP_MAGIC', 'McapFile']

MCAP_MAGIC = b'\x89MCAP0\r\n'

_U16 = struct.Struct('<H')
_U32 = struct.Struct('<I')
_U64 = struct.Struct('<Q')
_RECORD_HEAD = struct.Struct('<BQ')        # opcode, length
_MESSAGE_HEAD = struct.Struct('<HIQQ')     # channel id, sequence, log time, publish time
_MESSAGE_DATA = 1 + 8 + _MESSAGE_HEAD.size  # opcode + length + head: offset of the payload
#: Top-level message records of an unchunked mcap are read in spans of about this size.
_PLAIN_SPAN = 4 << 20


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


class McapFile:
    """One mcap storage file, read through its summary and message indexes when present."""

    def __init__(self, path, count_messages=True):
        # count_messages is the readers' common signature: an mcap's counts come with its
        # summary or its scan at no extra cost.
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
            conns.append(Connection(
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
        info = load_yaml(self.rosbag2_metadata, self.path)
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
