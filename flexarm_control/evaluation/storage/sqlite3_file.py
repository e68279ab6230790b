"""
One rosbag2 sqlite3 database (any schema version), read with one query in blocks of rows.

A database with a write-ahead log or a hot journal beside it (the writer died with a
transaction open) is read through a copy that sqlite recovers; the bag stays untouched.
"""

import itertools
from pathlib import Path
import shutil
import sqlite3
import tempfile
import urllib.parse

import numpy as np

from flexarm_control.evaluation.errors import BagError
from flexarm_control.evaluation.storage.metadata import load_yaml
from flexarm_control.evaluation.storage.records import Connection
from flexarm_control.realtime import paused_gc

__all__ = ['Sqlite3File']

#: Rows fetched at a time: one block of messages.
_SQLITE_BLOCK = 16384


class Sqlite3File:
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
                info = load_yaml(row[0], self.path)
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
            Connection(topic_id, name, msgtype, fmt or 'cdr',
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
