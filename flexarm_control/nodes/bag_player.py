"""
bag_player: publish a bag's topics into the graph with their recorded timing.

``ros2 bag play`` is not installable from PyPI; this node plays any bag the evaluator
reads (mcap or sqlite3, Humble-era to Jazzy, split, compressed, left open by a crash)
through the project's reader (:mod:`flexarm_control.evaluation.playback`) and publishes
each message's serialized bytes as they are in the bag (no deserialization; rclpy's
``Publisher.publish`` takes bytes). Parameters (all read at start-up)::

    bag_path            string    bag to play (required)
    topics              string[]  topics to play (default: all)
    exclude_topics      string[]  topics not to play
    remap               string[]  FROM:=TO, a bag topic published under another name
    rate                double    rate factor (1: as recorded; 0: as fast as possible)
    start_offset        double    seconds of the bag skipped at the start
    loop                bool      start over at the end
    publish_clock       bool      publish /clock (rosgraph_msgs/Clock) from the bag time
    clock_period        double    /clock period while waiting between messages (wall s;
                                  0: only before each message)
    latched_topics      string[]  played transient-local where the bag records no QoS
    start_delay         double    wall s before the first message (discovery)
    start_after         string    a latched std_msgs/Bool topic (e.g.
                                  /bag_recorder/ready): start once it is true
    wait_for_subscribers int      start once wait_topic has this many subscribers
    wait_topic          string    default: lockstep_topic, else every played topic
    lockstep_topic      string    publish message k of this topic only after
                                  lockstep_replies answers to message k-1 came on
                                  reply_topic (flexarm_msgs/JointCommand matched by
                                  measurement_stamp); '' = play on the clock
    reply_topic         string    where the answers come (default /joint_commands)
    lockstep_replies    int       answers per message (one per joint controller)
    reply_timeout       double    wall s to wait for the answers of a message
    ack_timeout         double    wall s to wait at the end until reliable subscribers
                                  acknowledged every message
    linger              double    wall s to stay after the end (latched data stays)

The QoS of a topic is the one its recorded publishers offered (``offered_qos_profiles``
in the bag), combined as ``ros2 bag play`` combines it; where the bag does not say,
reliable + keep-all (lossless) and transient local for ``latched_topics``. The bag time
is the receive (log) time of each message; with ``publish_clock`` a node with
``use_sim_time`` runs on it. At the end the node logs how many messages it published and
how far each publish was from its due time (its timing error), then exits. A keep-all
topic whose subscriber lags is retried until taken (a slow reader slows the player, no
message is lost); other topics drop a refused message (counted).
"""

import struct
import sys
import threading
import time

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from flexarm_control.evaluation.errors import BagError
from flexarm_control.evaluation.playback import due_seconds, open_playback, parse_remaps
from flexarm_control.nodes.bag_recorder import message_class
from flexarm_control.ros_interface import qos
from flexarm_control.ros_interface.node_main import run_node, stop_requested
from flexarm_control.ros_interface.parameters import declare_checked, ParameterError
from flexarm_control.ros_interface.publishing import GuardedPublisher, PUBLISH_ERRORS
from flexarm_control.timing import stamp_to_ns
from flexarm_msgs.msg import JointCommand
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Bool

NODE_NAME = 'bag_player'
CLOCK_TOPIC = '/clock'


def qos_profile(recorded):
    """Return the rclpy QoSProfile of a :class:`~.playback.RecordedQos`."""
    history = HistoryPolicy.KEEP_ALL if recorded.depth == 0 else HistoryPolicy.KEEP_LAST
    return QoSProfile(
        history=history, depth=max(recorded.depth, 1),
        reliability=(ReliabilityPolicy.RELIABLE if recorded.reliable
                     else ReliabilityPolicy.BEST_EFFORT),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if recorded.transient_local
                    else DurabilityPolicy.VOLATILE))


def header_stamp_ns(payload):
    """
    Return the header stamp of a CDR message that starts with a ``std_msgs/Header``.

    Little- or big-endian CDR (the encapsulation says which); None when too short.
    """
    if len(payload) < 12:
        return None
    fmt = '<iI' if payload[1] & 1 else '>iI'
    sec, nanosec = struct.unpack_from(fmt, payload, 4)
    return stamp_to_ns(sec, nanosec)


class TimingStats:
    """Running statistics of publish time minus due time (bounded memory)."""

    def __init__(self):
        self.count = 0
        self.total = 0.0
        self.max_late = 0.0
        self.max_early = 0.0
        self.sum_abs = 0.0

    def add(self, error_s):
        """Add one publish's error (s; positive: late)."""
        self.count += 1
        self.total += error_s
        self.sum_abs += abs(error_s)
        self.max_late = max(self.max_late, error_s)
        self.max_early = min(self.max_early, error_s)

    def summary(self):
        """Return the statistics as a dict (s)."""
        n = max(self.count, 1)
        return {'messages': self.count, 'mean_error_s': self.total / n,
                'mean_abs_error_s': self.sum_abs / n, 'max_late_s': self.max_late,
                'max_early_s': self.max_early}


class BagPlayerNode(Node):
    """Play a bag into the graph (see the module description)."""

    def __init__(self, node_name=NODE_NAME, **kwargs):
        super().__init__(node_name, **kwargs)
        self.playback = None
        self._done = threading.Event()
        self._stop = threading.Event()
        self._thread = None
        try:
            self._declare_parameters()
            self._open()
        except BaseException:
            if self.playback is not None:
                self.playback.close()
            self.destroy_node()
            raise
        self.published = 0
        self.loops = 0
        self.timing = TimingStats()
        self.finished_at = None
        self._thread = threading.Thread(target=self._play_safely, daemon=True)
        self._thread.start()

    # -- parameters ---------------------------------------------------------------------
    def _declare_parameters(self):
        def names(value):
            return [str(v).strip() for v in value if str(v).strip()]

        self.bag_path = declare_checked(self, 'bag_path', '', 'bag to play (directory or '
                                        '.mcap/.db3 file)', read_only=True)
        self.topics = names(declare_checked(
            self, 'topics', [''], 'topics to play (empty: every topic)', read_only=True))
        self.exclude = names(declare_checked(
            self, 'exclude_topics', [''], 'topics not to play', read_only=True))
        remaps = names(declare_checked(
            self, 'remap', [''], 'FROM:=TO: publish bag topic FROM as TO', read_only=True))
        self.rate = declare_checked(
            self, 'rate', 1.0, 'rate factor (1: as recorded, 2: twice as fast, 0: as fast '
            'as possible)', minimum=0.0, maximum=1e6, read_only=True)
        self.start_offset = declare_checked(
            self, 'start_offset', 0.0, 'bag time skipped at the start [s]', minimum=0.0,
            maximum=1e9, read_only=True)
        self.loop = declare_checked(self, 'loop', False, 'start over at the end',
                                    read_only=True)
        self.publish_clock = declare_checked(
            self, 'publish_clock', False, 'publish /clock from the bag time (for nodes '
            'with use_sim_time)', read_only=True)
        self.clock_period = declare_checked(
            self, 'clock_period', 0.01, '/clock period while waiting between messages '
            '(0: only before each message) [wall s]', minimum=0.0, maximum=10.0,
            read_only=True)
        self.latched = names(declare_checked(
            self, 'latched_topics', ['/reference_trajectory'], 'topics played '
            'transient-local where the bag records no QoS', read_only=True))
        self.start_delay = declare_checked(
            self, 'start_delay', 0.5, 'wait before the first message (discovery) [wall s]',
            minimum=0.0, maximum=3600.0, read_only=True)
        self.start_after = declare_checked(
            self, 'start_after', '', 'latched std_msgs/Bool topic: start once it is true '
            '(empty: no wait)', read_only=True)
        self.wait_for_subscribers = declare_checked(
            self, 'wait_for_subscribers', 0, 'start once wait_topic has this many '
            'subscribers', minimum=0, maximum=1000, read_only=True)
        self.wait_topic = declare_checked(
            self, 'wait_topic', '', 'topic whose subscribers wait_for_subscribers counts '
            '(empty: lockstep_topic, else every played topic)', read_only=True)
        self.lockstep_topic = declare_checked(
            self, 'lockstep_topic', '', 'publish message k of this topic only after the '
            'answers to message k-1 (empty: play on the clock)', read_only=True)
        self.reply_topic = declare_checked(
            self, 'reply_topic', '/joint_commands', 'flexarm_msgs/JointCommand answers '
            '(lockstep)', read_only=True, nonempty=True)
        self.lockstep_replies = declare_checked(
            self, 'lockstep_replies', 1, 'answers per lockstep message (one per joint '
            'controller)', minimum=1, maximum=1000, read_only=True)
        self.reply_timeout = declare_checked(
            self, 'reply_timeout', 10.0, 'wait for the answers of one message [wall s]',
            minimum=0.001, maximum=3600.0, read_only=True)
        self.ack_timeout = declare_checked(
            self, 'ack_timeout', 60.0, 'at the end, wait this long for reliable subscribers '
            'to acknowledge every message [wall s]', minimum=0.0, maximum=3600.0,
            read_only=True)
        self.linger = declare_checked(
            self, 'linger', 0.5, 'stay this long after the end [wall s]', minimum=0.0,
            maximum=3600.0, read_only=True)
        if not self.bag_path:
            raise ParameterError('parameter bag_path must name a bag')
        try:
            self.remaps = parse_remaps(remaps)
        except ValueError as exc:
            raise ParameterError(f'parameter {exc}') from None

    def _open(self):
        exclude = list(self.exclude)
        self.playback = open_playback(self.bag_path, self.topics or None, exclude,
                                      self.remaps, self.start_offset, self.latched)
        logger = self.get_logger()
        for notice in self.playback.notices:
            logger.info(f'note: {notice}')
        if self.publish_clock and any(t.output == CLOCK_TOPIC for t in self.playback.topics):
            raise ParameterError(f'publish_clock: the bag has its own {CLOCK_TOPIC}; play '
                                 f'it (publish_clock false) or exclude it')
        self._topic_publishers = []
        for topic in self.playback.topics:
            try:
                cls = message_class(topic.msgtype)
            except ParameterError:
                raise BagError(f'topic {topic.name}: message type {topic.msgtype} is not '
                               'installed here; exclude it (exclude_topics) or install its '
                               'package') from None
            # Keep-all (lossless) topics: a subscriber that lags slows the player down
            # (the refused sample is retried) instead of losing messages.
            self._topic_publishers.append(GuardedPublisher(
                self, self.create_publisher(cls, topic.output, qos_profile(topic.qos)),
                lossless=topic.qos.depth == 0))
            logger.info(f'{topic.name} -> {topic.output} ({topic.msgtype}, '
                        f'{topic.count} messages, QoS {topic.qos.source}: '
                        f'{"reliable" if topic.qos.reliable else "best effort"}, '
                        f'{"transient local" if topic.qos.transient_local else "volatile"}, '
                        f'{"keep all" if topic.qos.depth == 0 else f"depth {topic.qos.depth}"})')
        self._clock_pub = (self.create_publisher(ClockMsg, CLOCK_TOPIC, qos.CLOCK)
                           if self.publish_clock else None)
        self._lockstep_index = None
        if self.lockstep_topic:
            outputs = [t.output for t in self.playback.topics]
            if self.lockstep_topic not in outputs:
                raise ParameterError(f'parameter lockstep_topic: {self.lockstep_topic} is '
                                     f'not played (played: {", ".join(outputs)})')
            self._lockstep_index = outputs.index(self.lockstep_topic)
        if self.wait_topic and self.wait_topic not in [t.output for t in self.playback.topics]:
            raise ParameterError(f'parameter wait_topic: {self.wait_topic} is not played')
        if self.lockstep_topic:
            self._replies = {}
            self._reply_lock = threading.Condition()
            self.create_subscription(JointCommand, self.reply_topic, self._on_reply,
                                     qos.fan_in('lockstep'))
        self._ready = not self.start_after
        if self.start_after:
            self.create_subscription(Bool, self.start_after, self._on_start_after,
                                     qos.REFERENCE)

    # -- callbacks (executor thread) ----------------------------------------------------
    def _on_start_after(self, msg):
        self._ready = self._ready or bool(msg.data)

    def _on_reply(self, msg):
        key = stamp_to_ns(msg.measurement_stamp.sec, msg.measurement_stamp.nanosec)
        with self._reply_lock:
            self._replies[key] = self._replies.get(key, 0) + 1
            self._reply_lock.notify_all()

    # -- playing (its own thread) -------------------------------------------------------
    def _play_safely(self):
        try:
            self._play()
        except Exception as exc:  # noqa: B902 - reported once, the node then finishes
            self.error = f'{type(exc).__name__}: {exc}'
            self.get_logger().error(f'playing stopped: {self.error}')
        finally:
            self.finished_at = time.monotonic()
            self._done.set()

    def _sleep(self, seconds):
        """Sleep unless asked to stop; returns False on a stop request."""
        return not self._stop.wait(seconds) and not stop_requested()

    def _wait_to_start(self):
        steady = time.monotonic()
        while not self._ready or not self._subscribed():
            if not self._sleep(0.01):
                return False
            if time.monotonic() - steady > 60.0 and int(time.monotonic() - steady) % 30 == 0:
                self.get_logger().info('waiting to start (start_after / '
                                       'wait_for_subscribers)', throttle_duration_sec=30.0)
        return self._sleep(self.start_delay)

    def _subscribed(self):
        if not self.wait_for_subscribers:
            return True
        outputs = [t.output for t in self.playback.topics]
        wanted = self.wait_topic or self.lockstep_topic
        pubs = ([self._topic_publishers[outputs.index(wanted)]] if wanted in outputs
                else self._topic_publishers)
        return all(p.get_subscription_count() >= self.wait_for_subscribers for p in pubs)

    def _publish_clock(self, bag_ns):
        msg = ClockMsg()
        msg.clock.sec, msg.clock.nanosec = divmod(int(bag_ns), 1_000_000_000)
        self._clock_pub.publish(msg)

    def _wait_until(self, wall_due, bag_from, bag_to):
        """Sleep until ``wall_due``, publishing /clock between the bag times on the way."""
        while True:
            left = wall_due - time.monotonic()
            if left <= 0:
                return True
            step = left if not self._clock_pub or self.clock_period <= 0 else min(
                left, self.clock_period)
            if not self._sleep(step):
                return False
            if self._clock_pub is not None and self.clock_period > 0:
                fraction = 1.0 - max(wall_due - time.monotonic(), 0.0) / max(
                    wall_due - self._wait_started, 1e-9)
                self._publish_clock(bag_from + int((bag_to - bag_from) * min(fraction, 1.0)))

    def _wait_for_replies(self, stamp_ns):
        deadline = time.monotonic() + self.reply_timeout
        with self._reply_lock:
            while self._replies.get(stamp_ns, 0) < self.lockstep_replies:
                left = deadline - time.monotonic()
                if left <= 0 or self._stop.is_set() or stop_requested():
                    self.missing_replies += 1
                    self.get_logger().warning(
                        f'lockstep: {self._replies.get(stamp_ns, 0)} of '
                        f'{self.lockstep_replies} answers to {stamp_ns} ns within '
                        f'{self.reply_timeout} s; going on', throttle_duration_sec=1.0)
                    break
                self._reply_lock.wait(min(left, 0.1))
            self._replies.pop(stamp_ns, None)

    def _play(self):
        self.error = None
        self.missing_replies = 0
        if not self._wait_to_start():
            return
        logger = self.get_logger()
        publishers = [p.publish for p in self._topic_publishers]
        lockstep = self._lockstep_index
        rate = self.rate
        self.play_started = time.monotonic()
        unlimited = rate <= 0 and lockstep is None and self._clock_pub is None
        while True:
            wall0, bag0 = None, None
            bag_previous = None
            pending_stamp = None
            if unlimited:
                played = self._play_unlimited()
                if played is None:
                    return
                self.loops += 1
                if not played:
                    logger.warning('nothing to play after the start offset')
                    break
                if not self.loop:
                    break
                continue
            for log_ns, index, payload in self.playback.messages():
                if self._stop.is_set() or stop_requested():
                    return
                if wall0 is None:
                    wall0, bag0, bag_previous = time.monotonic(), log_ns, log_ns
                due = wall0 + due_seconds(log_ns, bag0, rate)
                if rate > 0:
                    self._wait_started = time.monotonic()
                    if not self._wait_until(due, bag_previous, log_ns):
                        return
                if index == lockstep and pending_stamp is not None:
                    self._wait_for_replies(pending_stamp)
                if self._clock_pub is not None and (log_ns != bag_previous or
                                                    self.published == 0):
                    self._publish_clock(log_ns)
                publishers[index](payload)
                if rate > 0:
                    self.timing.add(time.monotonic() - due)
                self.published += 1
                bag_previous = log_ns
                if index == lockstep:
                    pending_stamp = header_stamp_ns(payload)
            if pending_stamp is not None:
                self._wait_for_replies(pending_stamp)
            self.loops += 1
            if wall0 is None:
                logger.warning('nothing to play after the start offset')
                break
            if not self.loop:
                break
        self.play_seconds = time.monotonic() - self.play_started
        self._wait_for_acknowledgements()
        # Published and held by every reliable subscriber: what a lossless rate counts.
        self.acknowledged_seconds = time.monotonic() - self.play_started
        stats = self.timing.summary()
        text = (f'played {self.published} messages of {self.bag_path}'
                + (f' ({self.loops} loops)' if self.loop else '')
                + (f'; timing error mean {stats["mean_error_s"] * 1e3:.3f} ms, max late '
                   f'{stats["max_late_s"] * 1e3:.3f} ms' if rate > 0 else ' (unlimited rate)')
                + (f'; {self.missing_replies} lockstep messages without every answer'
                   if lockstep is not None else ''))
        logger.info(text)
        self._sleep(self.linger)

    def _play_unlimited(self):
        """
        Play one pass at rate 0 without lockstep or /clock; return the count (None: stop).

        Nothing is waited for, so the loop only publishes: the stop request is looked at
        every 256 messages, and a sample the middleware refuses (a keep-all history full
        of samples a slow subscriber has not taken) goes to the guarded publisher, which
        counts it and retries until it is taken.
        """
        guarded = self._topic_publishers
        publish = [p.publisher.publish for p in guarded]
        stop = self._stop.is_set
        count = 0
        try:
            for _, index, payload in self.playback.messages():
                try:
                    publish[index](payload)
                except PUBLISH_ERRORS:
                    guarded[index].failures += 1
                    if not guarded[index].publish(payload):
                        return None
                count += 1
                if not count & 255 and (stop() or stop_requested()):
                    return None
        finally:
            self.published += count
        return count

    def _wait_for_acknowledgements(self):
        """Wait until reliable subscribers hold every message (a writer's queue dies with it)."""
        from rclpy.duration import Duration
        for topic, publisher in zip(self.playback.topics, self._topic_publishers):
            if topic.qos.reliable and not publisher.wait_for_all_acked(
                    Duration(seconds=self.ack_timeout)):
                self.get_logger().warning(f'{topic.output}: not every message acknowledged '
                                          f'within {self.ack_timeout:g} s')

    # -- end ----------------------------------------------------------------------------
    def finished(self):
        """Return True once the bag has been played (and the linger time is over)."""
        return self._done.is_set()

    def wait(self, timeout=None):
        """Block until playing is over (tests); returns True if it is."""
        return self._done.wait(timeout)

    def close(self):
        """Stop playing and close the bag."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        if self.playback is not None:
            self.playback.close()
            self.playback = None


def main(args=None):
    """Play a bag; exit code 1 on a bad parameter or an unreadable bag."""
    return run_node(BagPlayerNode, NODE_NAME, args, errors=(BagError, ValueError, OSError),
                    error_code=1)


if __name__ == '__main__':
    sys.exit(main())
