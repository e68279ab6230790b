"""
bag_recorder: write raw subscriptions to a standard rosbag2 (mcap or sqlite3).

``ros2 bag`` is not installable from PyPI, so the project records with this node: each
configured topic is subscribed *raw* (the CDR bytes as they came off the wire) and written
through ``rosbags`` with the message definitions embedded, so ``ros2 bag info``, rosbags and
mcap tools read the result. The bag is closed cleanly on SIGINT/SIGTERM; per-topic counts
are logged then, after what had arrived but was not yet written (the reader caches, e.g.
a backlog under load) is taken and written too: stopped by a signal the moment the run is
over, the recorder still keeps every message that reached it. What was recorded is made
durable every ``flush_period`` (mcap chunks
closed and written, sqlite3 committed), so a recorder killed outright (SIGKILL, a crash)
leaves a bag whose messages up to the last flush are readable: the evaluator scans an mcap
without its summary, and reads a .db3 without metadata.yaml, with a notice.

Recording :data:`~flexarm_control.ros_interface.node_parameters.PARAMETERS_TOPIC` stores
the resolved parameters of every node that publishes them (the joint controllers: law,
gains, limits, friction model), in mcap and sqlite3 alike, so ``flexarm replay`` finds the
law and gains that made a run.
"""

import importlib
import os
import sys
import time

from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node
from rosbags.rosbag2 import StoragePlugin

from flexarm_control.evaluation.storage.mcap_writer import BagWriter
from flexarm_control.evaluation.typestore import flexarm_typestore
from flexarm_control.ros_interface import qos
from flexarm_control.ros_interface.conversions import stamp_clock
from flexarm_control.ros_interface.node_main import run_node
from flexarm_control.ros_interface.node_parameters import (
    PARAMETERS_QOS_DEPTH, PARAMETERS_TOPIC)
from flexarm_control.ros_interface.parameters import (
    declare_checked, ParameterError, per_item)
from flexarm_control.timing import stamp_to_ns
from flexarm_control.user_errors import describe_os_error
from std_msgs.msg import Bool

STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}


def message_class(type_name):
    """Import a message class from 'pkg/msg/Type'."""
    try:
        pkg, kind, name = type_name.split('/')
        return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
    except (ValueError, ImportError, AttributeError):
        raise ParameterError(f'parameter types: cannot import message type {type_name!r}') \
            from None


class BagRecorderNode(Node):
    """Record topics, raw, into a rosbag2."""

    def __init__(self, node_name='bag_recorder', **kwargs):
        super().__init__(node_name, **kwargs)
        path = declare_checked(self, 'bag_path', '', 'output bag directory (must not exist)',
                               read_only=True)
        storage = declare_checked(self, 'storage', 'mcap', 'storage plugin', read_only=True,
                                  choices=list(STORAGES))
        topics = declare_checked(self, 'topics', ['/joint_states'], 'topics to record',
                                 read_only=True)
        types = declare_checked(self, 'types', ['sensor_msgs/msg/JointState'],
                                'message type of each topic, same order', read_only=True)
        latched = declare_checked(
            self, 'latched_topics', ['/reference_trajectory'],
            'topics subscribed transient-local (latched publishers)', read_only=True)
        expected = declare_checked(
            self, 'expected_publishers', [0], 'publishers each topic must have matched '
            'before the recorder logs "ready:" (same order as topics; [0]: no wait); of a '
            'latched topic it must also hold one message per expected publisher',
            read_only=True)
        expected_counts = declare_checked(
            self, 'expected_messages', [0], 'messages each topic is expected to carry: the '
            'recorder logs "complete:" once it has written them all (same order as topics; '
            '[0]: no expectation)', read_only=True)
        self.qos_profile = declare_checked(
            self, 'qos_profile', 'lockstep', 'QoS of the recorded sample/command topics: '
            'lockstep (every sample kept until acknowledged: lossless, slows the publishers '
            'when the recorder lags) or realtime (a deep keep-last buffer: never slows them; '
            'what it kept is logged at the end)', read_only=True, choices=list(qos.PROFILES))
        flush_period = declare_checked(
            self, 'flush_period', 0.5, 'interval at which what was recorded is made durable '
            '(mcap: the open chunk is closed and written; sqlite3: committed), so a crash '
            'loses at most this much [s]', minimum=0.05, maximum=60.0, read_only=True)
        chunk_messages = declare_checked(
            self, 'chunk_messages', 500, 'mcap: close the open chunk once it holds this many '
            'messages, besides every flush_period: a close indexes its messages in the '
            'recorder\'s executor (about 0.5 us each), so this bounds the pause it makes to '
            'the callbacks beside it (a 1 kHz run in one process: 2,500 messages, 1.3 ms)',
            minimum=10, maximum=10_000_000, read_only=True)
        self.idle_timeout = declare_checked(
            self, 'idle_timeout', 0.0, 'finish (close the bag and exit) once no message has '
            'come for this long after the first one; a real-time run ends so (0: record '
            'until SIGINT/SIGTERM or every expected message; latched topics do not '
            'count) [s]', minimum=0.0,
            maximum=3600.0, read_only=True)
        if not path:
            raise ParameterError('parameter bag_path must be set')
        if os.path.exists(path):
            raise ParameterError(f'parameter bag_path: {path} exists already')
        if len(topics) != len(types):
            raise ParameterError(f'parameters topics and types differ in length '
                                 f'({len(topics)} vs {len(types)})')
        clock = stamp_clock(self)
        self._now_ns = lambda: stamp_to_ns(*clock())  # receive time: system or /clock
        store = flexarm_typestore()
        classes = [message_class(t) for t in types]
        self.bag_path = path
        self._chunk_limit = chunk_messages if storage == 'mcap' else 0
        self._in_chunk = 0
        # rosbags' Writer, its mcap records packed in fewer calls (the same bytes).
        self._writer = BagWriter(path, version=9, storage_plugin=STORAGES[storage])
        try:
            self._writer.open()
        except OSError as exc:  # the bag's folder cannot be created there
            self._writer = None
            raise ParameterError(f'parameter bag_path: cannot create the bag '
                                 f'{describe_os_error(exc, path)}') from None
        expected = per_item('expected_publishers', expected, len(topics), 0)
        expected_counts = per_item('expected_messages', expected_counts, len(topics), 0)
        self._expected_counts = dict(zip(topics, expected_counts))
        self._expects_messages = any(expected_counts)
        self._complete = not self._expects_messages
        self.counts = {}
        self._recorded = []
        self._latched = set(latched) | {PARAMETERS_TOPIC}
        self._last_message = None
        for topic, type_name, cls, want in zip(topics, types, classes, expected):
            conn = self._writer.add_connection(topic, type_name, typestore=store)
            self.counts[topic] = 0
            profile = qos.REFERENCE if topic in latched else qos.fan_in(self.qos_profile)
            if topic == PARAMETERS_TOPIC:  # one latched message from every node
                profile = qos.latched_fan_in(PARAMETERS_QOS_DEPTH)
            callback = self._writer_callback(
                topic, conn, setup=topic in latched or topic == PARAMETERS_TOPIC)
            sub = self.create_subscription(cls, topic, callback, profile, raw=True)
            self._recorded.append((topic, sub, want))
        self.get_logger().info(f'recording {len(topics)} topics to {path} ({storage})')
        # A run starts only when every expected publisher has matched (a handshake: no
        # sample can be lost to late discovery) and every latched message it expects is
        # held: a reference recorded after the first sample would start the goal late in
        # the bag (its receive stamp is when the goal starts), whatever the controllers did.
        # Steady clock: with use_sim_time there is no /clock before the run starts.
        # Latched: a simulator started with start_after:=<this node>/ready begins once the
        # recorder holds every publisher (nothing published before is lost).
        self._ready_pub = self.create_publisher(Bool, '~/ready', qos.REFERENCE)
        self._ready_pub.publish(Bool(data=False))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._ready_timer = self.create_timer(0.05, self._check_ready, clock=steady)
        self._flush_timer = self.create_timer(flush_period, self.flush, clock=steady)

    def flush(self):
        """
        Make everything recorded so far durable (the bag survives a SIGKILL up to here).

        mcap: the pending chunk (rosbags keeps up to 1 MiB in memory) is closed, written
        with its message indexes and flushed, so a reader scanning the file without its
        summary finds every message up to here; sqlite3: the transaction is committed.
        """
        storage = getattr(self._writer, 'storage', None)
        if storage is None:
            return
        if hasattr(storage, 'close_chunk'):  # rosbags' McapWriter
            self._close_chunk()
            storage.bio.flush()
        elif hasattr(storage, 'conn'):  # rosbags' Sqlite3Writer
            storage.conn.commit()

    def _close_chunk(self):
        """mcap: close the open chunk (written to the file's buffer) if it holds messages."""
        storage = self._writer.storage
        if storage.chunk.msgs:
            storage.close_chunk()
        self._in_chunk = 0

    def _check_ready(self):
        missing = [f'{topic} ({sub.get_publisher_count()}/{want})'
                   for topic, sub, want in self._recorded
                   if sub.get_publisher_count() < want]
        unheld = [f'{topic} ({self.counts[topic]}/{want} messages)'
                  for topic, _, want in self._recorded
                  if topic in self._latched and self.counts[topic] < want]
        if not missing and not unheld:
            self.get_logger().info('ready: every expected publisher matched and every '
                                   'latched message held')
            self._ready_pub.publish(Bool(data=True))
            self._ready_timer.cancel()

    def _writer_callback(self, topic, conn, setup=False):
        # Latched topics (reference, node parameters) arrive once, before a run starts:
        # they do not start the idle clock, the run's data does.
        def callback(data):
            if not setup:
                self._last_message = time.monotonic()
            self._writer.write(conn, self._now_ns(), data)
            self.counts[topic] += 1
            if self._chunk_limit:
                self._in_chunk += 1
                if self._in_chunk >= self._chunk_limit:
                    self._close_chunk()
            if not self._complete and self.counts[topic] >= self._expected_counts[topic]:
                self._check_complete()
        return callback

    def _check_complete(self):
        if all(self.counts[t] >= n for t, n in self._expected_counts.items()):
            self._complete = True
            self.get_logger().info(f'complete: every expected message recorded {self.counts}')

    def finished(self):
        """Return True once every expected message is recorded, or idle (``idle_timeout``)."""
        if self._expects_messages and self._complete:
            return True
        if self.idle_timeout > 0 and self._last_message is not None and \
                time.monotonic() - self._last_message > self.idle_timeout:
            self.get_logger().info(f'idle for {self.idle_timeout:.1f} s: finishing')
            return True
        return False

    def drain(self):
        """
        Write what has arrived but no callback has taken yet; return how many messages.

        Called on the way out (:meth:`close`): the executor has stopped, so the messages
        still held by the subscriptions' reader caches (a backlog when the recorder lagged
        behind, the last ones of a run stopped by a signal as it ended) are taken here and
        written as their callbacks would have.
        """
        if self._writer is None:
            return 0
        taken = 0
        for topic, sub, _ in self._recorded:
            try:
                with sub.handle:
                    while True:
                        got = sub.handle.take_message(sub.msg_type, sub.raw)
                        if got is None:
                            break
                        sub.callback(got[0])
                        taken += 1
            except InvalidHandle:  # already destroyed: nothing left to take
                continue
        return taken

    def close(self):
        """Write what is still held (:meth:`drain`), close the bag (idempotent), log it."""
        if self._writer is not None:
            drained = self.drain()
            self._writer.close()
            self._writer = None
            text = f'closed {self.bag_path}: {self.counts}'
            if drained:
                text += f' ({drained} written on the way out)'
            if self.context.ok():
                self.get_logger().info(text)
            else:  # after SIGINT/SIGTERM /rosout is gone; say it on stderr instead
                print(f'[bag_recorder] {text}', file=sys.stderr, flush=True)


def main(args=None):
    """Record until SIGINT/SIGTERM, then close the bag."""
    return run_node(BagRecorderNode, 'bag_recorder', args)


if __name__ == '__main__':
    sys.exit(main())
