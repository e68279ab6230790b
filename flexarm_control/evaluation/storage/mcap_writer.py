"""
rosbags' mcap writer, with the work it does per message packed by ``struct``: the same bytes.

The recorder writes every message of a run through rosbags' ``Writer``. Its mcap storage
(rosbags 0.11.9) builds each message record one field at a time (a ``BytesIO`` and five
``int.to_bytes`` writes), and each chunk's message index again two integers per message
when the chunk closes. Alone that is 2.1 us a message and 0.19 ms to close a chunk of 500
messages. In a 1 kHz real-time run in the ``shared`` layout, where the recorder's callbacks
share one executor with the controllers', a chunk close took 0.73 ms (median) and caused a
quarter of the missed deadlines (``docs/performance.md``).

:class:`FastMcapWriter` writes a message record with one ``struct`` call and a chunk's
index for a channel with another; everything else is rosbags' own code. The file is byte
for byte the one rosbags writes (``test/test_mcap_writer.py`` compares them), so any mcap
or rosbag2 tool reads it. :class:`BagWriter` is rosbags' ``Writer`` with it as the mcap
storage.
"""

from collections import defaultdict
from io import BytesIO
import struct

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import McapWriter, PendingChunk

__all__ = ['BagWriter', 'FastMcapWriter']

#: A Message record's opcode, record length, then its fields before the data: channel id,
#: sequence (0, as rosbags writes it), log time and publish time (both the timestamp).
_MESSAGE = struct.Struct('<BQHIQQ')
_MESSAGE_FIELDS = _MESSAGE.size - 9  # the record's length counts its fields, not its header
#: A MessageIndex entry: a message's log time and its offset in the chunk.
_INDEX_ENTRY = struct.Struct('<QQ')
#: A MessageIndex record's opcode, record length, channel id and entries' length.
_INDEX_HEADER = struct.Struct('<BQHI')
_OP_MESSAGE = 0x05
_OP_CHUNK = 0x06
_OP_MESSAGE_INDEX = 0x07
#: rosbags closes a chunk once its data passes this many bytes (its own limit).
_CHUNK_LIMIT = 2**20


class FastMcapWriter(McapWriter):
    """
    rosbags' ``McapWriter``: a message record packed at once, its index entry as it is written.

    The pending chunk's ``msgs`` holds, per channel, the packed MessageIndex entries
    (``bytearray``) instead of rosbags' ``(log time, offset)`` tuples, so closing a chunk
    does no work per message: it writes the chunk and one record per channel.
    """

    def __init__(self, path, compression):
        super().__init__(path, compression)
        self.chunk = self._new_chunk()

    @staticmethod
    def _new_chunk():
        return PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(bytearray))

    def write(self, connection, timestamp, data):
        """Write one message (serialized ``data``) at ``timestamp`` (ns) on ``connection``."""
        cid = connection.id
        chunk = self.chunk
        # min/max as rosbags takes them (ties keep the old value; ints, so no NaN).
        if timestamp < self.message_start_time:
            self.message_start_time = timestamp
        if timestamp > self.message_end_time:
            self.message_end_time = timestamp
        self.channel_stats[cid] += 1
        if timestamp < chunk.message_start_time:
            chunk.message_start_time = timestamp
        if timestamp > chunk.message_end_time:
            chunk.message_end_time = timestamp
        bio = chunk.bio
        chunk.msgs[cid] += _INDEX_ENTRY.pack(timestamp, bio.tell())
        size = data.nbytes if isinstance(data, memoryview) else len(data)
        bio.write(_MESSAGE.pack(_OP_MESSAGE, _MESSAGE_FIELDS + size, cid, 0, timestamp,
                                timestamp))
        bio.write(data)
        if bio.tell() > _CHUNK_LIMIT:
            self.close_chunk()

    def close_chunk(self):
        """Close the pending chunk: its record, its message indexes, its summary entry."""
        chunk, out = self.chunk, self.bio
        uncompressed = chunk.bio.tell()
        compressed = self.compressor(chunk.bio.getvalue())
        encoding = self.compression.encode()
        # Chunk: start and end time, uncompressed size, CRC (0: none), compression, data.
        fields = struct.pack(f'<QQQII{len(encoding)}sQ', chunk.message_start_time,
                             chunk.message_end_time, uncompressed, 0, len(encoding),
                             encoding, len(compressed))
        chunk_start = out.tell()
        out.write(struct.pack('<BQ', _OP_CHUNK, len(fields) + len(compressed)) + fields)
        out.write(compressed)
        chunk_end = out.tell()

        offsets = []
        for cid, entries in chunk.msgs.items():
            offsets.append((cid, out.tell()))
            out.write(_INDEX_HEADER.pack(_OP_MESSAGE_INDEX, 6 + len(entries), cid,
                                         len(entries)))
            out.write(entries)

        # The chunk's entry in the summary (ChunkIndex, written by close()): a BytesIO
        # positioned at its end, as rosbags keeps it.
        rec = BytesIO()
        rec.write(struct.pack('<QQQQI', chunk.message_start_time, chunk.message_end_time,
                              chunk_start, chunk_end - chunk_start, len(offsets) * 10))
        for cid, offset in offsets:
            rec.write(struct.pack('<HQ', cid, offset))
        rec.write(struct.pack(f'<QI{len(encoding)}sQQ', out.tell() - chunk_end,
                              len(encoding), encoding, len(compressed), uncompressed))
        self.chunks.append(rec)

        self.chunk = self._new_chunk()


class BagWriter(Writer):
    """rosbags' ``Writer`` whose mcap storage is :class:`FastMcapWriter`."""

    STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: FastMcapWriter}
