"""
Open any rosbag2 and hand out the raw CDR messages of its topics, block by block, fast.

Supported: a bag directory (``metadata.yaml`` + storage files, split bags included), a
directory of storage files without ``metadata.yaml`` (a recording that was not closed), a
bare ``.mcap`` / ``.db3`` file (also ``.mcap.zstd`` / ``.db3.zstd``); mcap and sqlite3
storage; rosbag2 metadata versions 1-9 (Foxy/Humble bags store no message definitions,
Iron and later embed them); zstd compression per file or per message (rosbag2's
``--compression-mode file|message``) and mcap chunk compression (zstd, lz4).

The container formats are :mod:`.storage` (``metadata.yaml`` and the bag's files,
one reader per storage: mcap, sqlite3), read there rather than through rosbags' reader
because the evaluator's speed and memory depend on it. Here the storage files of one bag
become its topics, and :meth:`BagSource.blocks` yields their per-chunk blocks (an mcap
chunk, a batch of sqlite3 rows), so a caller decodes a topic while it is read and never
holds all its bytes (:mod:`.joint_series` does); :meth:`BagSource.ordered_batches` merges
topics into one receive-time order.

Message types are resolved by :class:`~flexarm_control.evaluation.message_types.
TypeResolver`. Everything wrong with a bag is raised as
:class:`~flexarm_control.evaluation.errors.BagError` with a one-line message.
"""

from dataclasses import dataclass
import os
from pathlib import Path
import shutil
import tempfile
from typing import Optional

import numpy as np

from flexarm_control.evaluation.closing import ClosedOnExit
from flexarm_control.evaluation.errors import BagError
from flexarm_control.evaluation.message_types import store_name, TypeResolver, user_types
from flexarm_control.evaluation.progress import no_progress
from flexarm_control.evaluation.storage import open_storage_file
from flexarm_control.evaluation.storage.metadata import (check_metadata, compression_mode,
                                                         locate_storage, STORAGE_SUFFIXES)
from flexarm_control.evaluation.storage.records import (corrupt, join_blocks, raw_block,
                                                        RawMessages, READ_ERRORS, zstd)
from flexarm_control.realtime import paused_gc

__all__ = ['BagError', 'BagSource', 'RawMessages', 'STORAGE_SUFFIXES', 'TopicInfo',
           'check_metadata', 'join_blocks', 'open_bag']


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


class BagSource(ClosedOnExit):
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
        except READ_ERRORS as exc:
            self.close()
            raise corrupt(self.path, exc) from None

    # opening

    def _open(self):
        path = self.path
        storage, files, metadata = locate_storage(path, self.notices)
        self.storage = storage
        self.files = files
        mode = compression_mode(path, metadata, files)
        self._message_compression = mode == 'message'
        self.version = metadata.get('version')
        self.ros_distro = metadata.get('ros_distro')
        counted = bool(metadata.get('topics_with_message_count'))
        for file in files:
            file = self._decompressed(file) if mode == 'file' else file
            storage_file = open_storage_file(storage, file, count_messages=not counted)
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

    def readable_topic(self, name, remedy='cannot evaluate it'):
        """
        Return the :class:`TopicInfo` of ``name`` if its messages can be read.

        Readable: recorded with one type, serialized as CDR. Otherwise a :class:`BagError`
        says why and ends in ``remedy`` (what the caller does about it, e.g. ``'exclude
        it'``); a missing topic is one that lists the topics present.
        """
        info = self.topic(name)
        if len(info.msgtypes) > 1:
            raise BagError(f'topic {name} was recorded with several types '
                           f'({", ".join(info.msgtypes)}); {remedy}')
        if info.serialization_format != 'cdr':
            raise BagError(f'topic {name} is serialized as {info.serialization_format!r} '
                           f'(only CDR is supported); {remedy}')
        return info

    def blocks(self, names, progress=None):
        """
        Read topics block by block (an mcap chunk, a batch of sqlite3 rows) in one pass.

        Parameters
        ----------
        names : sequence of str
            Topic names.
        progress : flexarm_control.progress.ProgressBar, optional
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
        infos = {name: self.readable_topic(name) for name in names}
        progress = progress or no_progress()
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
                    yield name, raw_block(name, infos[name].msgtype, times, rows)
        except BagError:
            raise
        except READ_ERRORS as exc:
            raise corrupt(self.path, exc) from None

    def read(self, name, progress=None):
        """
        Return all raw messages of topic ``name``, stable-sorted by receive time.

        Holds the topic's bytes at once; :meth:`blocks` streams them instead.

        Returns
        -------
        RawMessages

        """
        info = self.readable_topic(name)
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
        file has them. ``names`` and ``progress`` are those of :meth:`blocks`.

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
