"""
Per-joint time series out of any joint-carrying topic of a bag, decoded while it is read.

A topic is named ``TOPIC`` or ``TOPIC:FIELD`` (``:`` cannot occur in a ROS topic name). What
is read depends on the message's fields, not its type name, so custom types with the same
structure work too:

``state``
    ``name`` + ``position`` [+ ``velocity``, ``effort``] (``sensor_msgs/msg/JointState``):
    one sample per message. ``TOPIC:velocity`` / ``TOPIC:effort`` compare that field
    instead, still by joint name.
``point``
    A ``positions`` [+ ``velocities``, ``effort``] field (``trajectory_msgs/msg/
    JointTrajectoryPoint``), either the message itself or a field of it, named by
    ``TOPIC:FIELD`` (``TOPIC:FIELD.velocities`` for its velocities).
    ``control_msgs/msg/JointTrajectoryControllerState`` carries several: without a field, a
    reference is ``reference`` (Jazzy) or ``desired`` (Humble), a measurement ``feedback``
    or ``actual``, an effort ``output``/``feedback``/``actual``; the joint names are the
    message's ``joint_names``.
``trajectory``
    ``joint_names`` + ``points`` (``trajectory_msgs/msg/JointTrajectory``): one sample per
    point, at the goal's start time plus ``time_from_start`` (see :mod:`.alignment`).
``array``
    A numeric sequence, ``data`` by default (``std_msgs/msg/Float64MultiArray`` and the
    other ``*MultiArray``): one sample per message, columns without names.
``scalar``
    One number, ``data`` by default (``std_msgs/msg/Float64``, ``Int32``, ...): a one-joint
    signal without a name.

Every block the reader hands out (an mcap chunk, a batch of sqlite3 rows) is decoded at once
and only the needed numeric columns are kept, so memory follows the decoded samples, not
the bag's bytes. A block whose messages share one layout goes through the numpy fast path
(:mod:`.cdr_decode`); any other block is deserialized message by message; the numbers are
identical either way.
"""

from dataclasses import dataclass, field
from operator import attrgetter
from typing import Optional

import numpy as np

from flexarm_control.evaluation.cdr_decode import decode_fixed, LayoutVaries
from flexarm_control.evaluation.errors import BagError, one_line
from flexarm_control.evaluation.field_plans import describe_type, plan_topic, ROLE_FIELDS
from flexarm_control.evaluation.progress import no_progress
from flexarm_control.evaluation.series_parts import (merge_parts, Part, Preallocated, reorder,
                                                     SIGNALS, without_repeated_names)
from flexarm_control.realtime import paused_gc

__all__ = ['JointSeries', 'Goals', 'parse_topic_spec', 'read_joint_series', 'read_series',
           'joint_topics', 'DECODERS', 'ROLE_FIELDS', 'QUANTITY_UNITS']

#: Decoder choices: ``auto`` tries the numpy fast path first.
DECODERS = ('auto', 'numpy', 'deserialize')
#: Default unit of each quantity (``--unit`` overrides it).
QUANTITY_UNITS = {'position': 'rad', 'velocity': 'rad/s', 'acceleration': 'rad/s²',
                  'effort': 'N·m', 'value': 'rad'}


@dataclass
class Goals:
    """
    The messages of a trajectory topic, one entry per goal (message).

    Attributes
    ----------
    stamp_ns : numpy.ndarray of int64, shape (G,), or None
        Header stamp of each goal (0: "start on receipt").
    receive_ns : numpy.ndarray of int64, shape (G,)
    first_point : numpy.ndarray of int, shape (G,)
        Index of each goal's first point in the point arrays; goals are contiguous.
    point_count : numpy.ndarray of int, shape (G,)
    messages : list of tuple
        Per goal ``(receive ns, stamp ns, joint names, points)``, each point
        ``(time_from_start ns, positions, velocities, effort, accelerations)`` as sent.

    """

    stamp_ns: Optional[np.ndarray]
    receive_ns: np.ndarray
    first_point: np.ndarray
    point_count: np.ndarray
    messages: list = field(default_factory=list, repr=False)

    def __len__(self):
        """Return the number of goals."""
        return int(self.receive_ns.size)


@dataclass
class JointSeries:
    """
    Samples of the joints one topic carries.

    Attributes
    ----------
    topic, msgtype : str
    field : str
        The message field read (``''`` for the whole message).
    kind : {'state', 'point', 'trajectory', 'array', 'scalar'}
    names : tuple of str
        Column names; empty when the topic names no joints (columns are then matched to
        the other topic by index).
    receive_ns : numpy.ndarray of int64, shape (n,)
        Bag receive time of the message each row came from, ns.
    stamp_ns : numpy.ndarray of int64, shape (n,), or None
        Header stamp of that message, ns; None when the type has no header.
    position : numpy.ndarray, shape (n, nj)
        The compared values (positions; for ``TOPIC:velocity`` the velocities, for arrays
        and scalars their numbers), NaN where a row does not carry a joint.
    velocity, effort : numpy.ndarray, shape (n, nj), or None
        None when no message of the topic carries the field (or it was not asked for).
    quantity : {'position', 'velocity', 'acceleration', 'effort', 'value'}
        What ``position`` holds.
    offset_ns : numpy.ndarray of int64, shape (n,), or None
        Trajectories only: ``time_from_start`` of each point, ns.
    message_index : numpy.ndarray of int, shape (n,), or None
        Trajectories only: which message (goal) each point came from.
    goals : Goals or None
        Trajectories only.
    decoder : str
        ``numpy``, ``deserialize``, or ``numpy+deserialize`` when some blocks needed it.
    notices : list of str
    nbytes : int
        Bytes of the messages read.

    """

    topic: str
    msgtype: str
    field: str
    kind: str
    names: tuple
    receive_ns: np.ndarray
    stamp_ns: Optional[np.ndarray]
    position: np.ndarray
    velocity: Optional[np.ndarray] = None
    effort: Optional[np.ndarray] = None
    quantity: str = 'position'
    offset_ns: Optional[np.ndarray] = None
    message_index: Optional[np.ndarray] = None
    goals: Optional[Goals] = None
    decoder: str = 'deserialize'
    notices: list = field(default_factory=list)
    nbytes: int = 0

    @property
    def samples(self):
        """Return the number of rows."""
        return int(self.receive_ns.size)

    @property
    def label(self):
        """Return ``topic`` or ``topic:field``."""
        return f'{self.topic}:{self.field}' if self.field else self.topic

    @property
    def unit(self):
        """Return the default unit of the compared values."""
        return QUANTITY_UNITS[self.quantity]

    def signal(self, which):
        """Return the ``position``/``velocity``/``effort`` matrix (arrays: their values)."""
        if self.kind in ('array', 'scalar'):
            return self.position
        return getattr(self, which)


def parse_topic_spec(spec):
    """
    Split ``TOPIC[:FIELD]``.

    Returns
    -------
    topic : str
    field : str
        ``''`` when no field was given.

    """
    topic, _, field_path = str(spec).partition(':')
    topic = topic.strip()
    if not topic:
        raise BagError(f'topic missing in {spec!r} (expected TOPIC or TOPIC:FIELD)')
    return topic, field_path.strip()


# --- decoding ---------------------------------------------------------------------------------

def _stamp_ns(sec, nanosec):
    return sec.astype(np.int64) * 1_000_000_000 + nanosec.astype(np.int64)


def _vector(value):
    return np.asarray(value, dtype=np.float64).ravel()


class _SeriesBuilder:
    """Collects one topic's samples block by block (one per requested spec and role)."""

    def __init__(self, source, spec, role, decoder, signals):
        self.source = source
        self.topic, self.field_path = parse_topic_spec(spec)
        self.role = role
        self.decoder = decoder
        self.signals = signals
        self.plan = None
        self.types = None
        self.layout = None
        self.parts = []
        self.goal_rows = []
        self.repeated_goals = 0
        self.fast_blocks = 0
        self.slow_blocks = 0
        self.slow_reason = None
        self.nbytes = 0
        info = source.topic(self.topic)
        self.msgtype = info.msgtype
        self.expected = info.count
        self.preallocated = None

    def feed(self, block):
        if not len(block):
            return
        self.nbytes += block.nbytes
        if self.plan is None:
            self.types = self.source.message_types(block.msgtype)
            self.plan = plan_topic(self.source, block, self.types, self.field_path, self.role)
            if self.plan.kind == 'trajectory' and self.decoder == 'numpy':
                raise BagError(f'{self.topic}: trajectories are always deserialized '
                               '(--decoder numpy)')
        if self.plan.kind == 'trajectory':
            self._feed_goals(block)
            return
        if self.decoder in ('auto', 'numpy'):
            try:
                self._store(self._fast(block))
                self.fast_blocks += 1
                return
            except LayoutVaries as exc:
                if self.decoder == 'numpy':
                    raise BagError(f'{self.topic}: the numpy fast path does not apply '
                                   f'({exc})') from None
                self.slow_reason = self.slow_reason or str(exc)
        self._store(self._slow(block), fast=False)
        self.slow_blocks += 1

    def _store(self, part, fast=True):
        """Keep a block's rows: in the preallocated arrays while blocks fit them."""
        pre = self.preallocated
        if fast and pre is None and not self.parts and self.expected:
            self.preallocated = pre = Preallocated(self.expected, part)
        if fast and pre is not None and pre.fits(part):
            pre.add(part)
            return
        if pre is not None:  # names or layout changed: the rest is merged at the end
            self.parts.append(pre.as_part())
            self.preallocated = None
        self.parts.append(part)

    def _wanted(self, key):
        path = getattr(self.plan, key)
        if path is None:
            return None
        if key == 'position' or key in self.signals:
            return path
        return None

    def _fast(self, block):
        try:
            columns = decode_fixed(block, self.types, self.layout)
            self.layout = columns.layout
            plan = self.plan
            names = columns.strings(plan.names) if plan.names else ()
            stamp = None
            if plan.stamp:
                stamp = _stamp_ns(columns.numeric(plan.stamp + '.sec'),
                                  columns.numeric(plan.stamp + '.nanosec'))
            values = {}
            for key in SIGNALS:
                path = self._wanted(key)
                if path is None:
                    values[key] = None
                    continue
                matrix = columns.numeric(path).astype(np.float64, copy=False)
                values[key] = matrix[:, None] if matrix.ndim == 1 else matrix
        except KeyError as exc:  # a planned field the layout does not have as a plain column
            raise LayoutVaries(f'field {exc} is not a plain numeric column') from None
        return Part(block.log_time, stamp, tuple(names), values)

    def _messages(self, block):
        decode = self.source.deserializer(block.msgtype)
        messages = []
        try:
            with paused_gc():
                for payload in block.payloads():
                    messages.append(decode(payload))
        except Exception as exc:  # rosbags raises SerdeError, struct.error, IndexError, ...
            raise BagError(f'{block.topic}: a message cannot be decoded as {block.msgtype}: '
                           f'it is truncated or corrupt ({one_line(exc, 160)})') from None
        return messages

    def _slow(self, block):
        plan = self.plan
        messages = self._messages(block)
        with paused_gc():
            names = ([tuple(str(n) for n in attrgetter(plan.names)(m)) for m in messages]
                     if plan.names else [()] * len(messages))
            stamp = None
            if plan.stamp:
                sec = attrgetter(plan.stamp + '.sec')
                nanosec = attrgetter(plan.stamp + '.nanosec')
                stamp = np.array([int(sec(m)) * 1_000_000_000 + int(nanosec(m))
                                  for m in messages], dtype=np.int64)
            values = {}
            for key in SIGNALS:
                path = self._wanted(key)
                values[key] = None if path is None else [
                    _vector(attrgetter(path)(m)) for m in messages]
        return Part(block.log_time, stamp, names, values)

    def _feed_goals(self, block):
        plan = self.plan
        for receive, message in zip(block.log_time.tolist(), self._messages(block)):
            names = tuple(str(n) for n in message.joint_names)
            if len(set(names)) != len(names):
                self.repeated_goals += 1  # refused, as joint_trajectory_controller does
                continue
            stamp = message.header.stamp if plan.stamp else None
            stamp_ns = 0 if stamp is None else int(stamp.sec) * 1_000_000_000 + int(
                stamp.nanosec)
            points = [(int(p.time_from_start.sec) * 1_000_000_000
                       + int(p.time_from_start.nanosec), _vector(p.positions),
                       _vector(p.velocities), _vector(p.effort), _vector(p.accelerations))
                      for p in message.points]
            self.goal_rows.append((int(receive), stamp_ns, names, points))

    # finishing

    def finish(self):
        if self.plan is None:
            raise BagError(f'topic {self.topic} has no messages')
        if self.plan.kind == 'trajectory':
            return self._finish_goals()
        plan = self.plan
        if self.preallocated is not None:
            self.parts = [self.preallocated.as_part()]
            self.preallocated = None
        parts, repeated = without_repeated_names(self.parts)
        self.parts = []
        if not parts:
            raise BagError(f'{self.topic}: every message ({repeated}) names a joint more than '
                           'once')
        receive = parts[0].receive if len(parts) == 1 else np.concatenate(
            [p.receive for p in parts])
        stamp = None
        if plan.stamp:
            stamp = parts[0].stamp if len(parts) == 1 else np.concatenate(
                [p.stamp for p in parts])
        names, values = merge_parts(self.topic, parts)
        del parts
        position = values['position']
        if position is None and self.role == 'effort' and values['effort'] is not None:
            position = np.full(values['effort'].shape, np.nan)  # an effort source needs none
        if position is None:
            raise BagError(f'{self.topic}: no message carries {plan.position} values')
        notices = []
        if repeated:
            notices.append(f'{self.topic}: {repeated} message{"s" if repeated > 1 else ""} '
                           'naming a joint more than once skipped (as '
                           'joint_trajectory_controller refuses them)')
        if self.slow_blocks:
            share = ('' if not self.fast_blocks else
                     f'{self.slow_blocks} of {self.slow_blocks + self.fast_blocks} blocks ')
            reason = self.slow_reason or 'deserialization requested'
            if self.slow_reason:
                notices.append(f'{self.topic}: {share}decoded message by message ({reason})')
        decoder = ('numpy' if not self.slow_blocks else 'deserialize' if not self.fast_blocks
                   else 'numpy+deserialize')
        order = None
        if receive.size > 1 and np.any(np.diff(receive) < 0):
            order = np.argsort(receive, kind='stable')  # blocks may overlap in time
        series = JointSeries(self.topic, self.msgtype, plan.field, plan.kind, names, receive,
                             stamp, position, values['velocity'], values['effort'],
                             quantity=plan.quantity, decoder=decoder, notices=notices,
                             nbytes=self.nbytes)
        if order is not None:
            reorder(series, order)
        return series

    def _finish_goals(self):
        goals = sorted(self.goal_rows, key=lambda row: row[0])  # receive order, stable
        names_per_point, vectors = [], {'position': [], 'velocity': [], 'effort': []}
        offsets, message_index, first, counts = [], [], [], []
        for index, (_, _, names, points) in enumerate(goals):
            first.append(len(offsets))
            counts.append(len(points))
            for offset, position, velocity, effort, _ in points:
                names_per_point.append(names)
                offsets.append(offset)
                message_index.append(index)
                vectors['position'].append(position)
                vectors['velocity'].append(velocity)
                vectors['effort'].append(effort)
        if not offsets:
            repeated = (f' ({self.repeated_goals} more name a joint more than once)'
                        if self.repeated_goals else '')
            raise BagError(f'{self.topic}: its {len(goals)} trajectories have no '
                           f'points{repeated}')
        part = Part(np.array([g[0] for g in goals], dtype=np.int64), None, names_per_point,
                    vectors)
        names, values = merge_parts(self.topic, [part])
        if values['position'] is None:
            raise BagError(f'{self.topic}: no trajectory point carries positions')
        message_index = np.array(message_index, dtype=np.int64)
        receive = np.array([g[0] for g in goals], dtype=np.int64)
        stamps = np.array([g[1] for g in goals], dtype=np.int64) if self.plan.stamp else None
        series = JointSeries(
            self.topic, self.msgtype, '', 'trajectory', names, receive[message_index],
            None if stamps is None else stamps[message_index], values['position'],
            values['velocity'], values['effort'], quantity='position',
            offset_ns=np.array(offsets, dtype=np.int64), message_index=message_index,
            goals=Goals(stamps, receive, np.array(first, dtype=np.int64),
                        np.array(counts, dtype=np.int64), goals),
            decoder='deserialize', nbytes=self.nbytes)
        if self.repeated_goals:
            series.notices.append(
                f'{self.topic}: {self.repeated_goals} trajector'
                f'{"ies" if self.repeated_goals > 1 else "y"} naming a joint more than once '
                'skipped (as joint_trajectory_controller refuses them)')
        return series


def read_series(source, requests, decoder='auto', progress_factory=None):
    """
    Read several topics (or fields of one topic) in one pass over the storage.

    Parameters
    ----------
    source : BagSource
        The open bag.
    requests : sequence of (spec, role, signals)
        ``spec`` ``TOPIC[:FIELD]``; ``role`` ``reference``/``measured``/``effort`` (picks
        the field of a controller state); ``signals`` the columns to keep besides the
        compared values (``('velocity', 'effort')`` or a subset). A request may also be an
        object with ``topic``, ``feed(block)`` and ``finish()``, fed in the same pass.
    decoder : {'auto', 'numpy', 'deserialize'}
        ``auto`` uses the numpy fast path block by block where the layout allows and
        deserializes otherwise; ``numpy`` insists on it; ``deserialize`` always deserializes.
    progress_factory : callable, optional
        ``(total, label) -> ProgressBar``.

    Returns
    -------
    list of JointSeries
        In the order of ``requests``.

    Raises
    ------
    BagError
        Missing topic, unknown type, no joint data at the field, no messages, inconsistent
        messages, or (``decoder='numpy'``) a layout the fast path cannot take.

    """
    if decoder not in DECODERS:
        raise ValueError(f'decoder must be one of {", ".join(DECODERS)}, got {decoder!r}')
    progress_factory = progress_factory or no_progress
    builders = [_SeriesBuilder(source, request[0], request[1], decoder, tuple(request[2]))
                if isinstance(request, tuple) else request for request in requests]
    topics = list(dict.fromkeys(b.topic for b in builders))
    total = sum(source.topic(name).count or 0 for name in topics)
    bar = progress_factory(total, 'reading ' + ', '.join(topics))
    by_topic = {}
    for builder in builders:
        by_topic.setdefault(builder.topic, []).append(builder)
    try:
        for name, block in source.blocks(topics, progress=bar):
            for builder in by_topic[name]:
                builder.feed(block)
            del block
    finally:
        bar.close()
    return [builder.finish() for builder in builders]


def read_joint_series(source, spec, role='measured', decoder='auto', progress_factory=None,
                      signals=('velocity', 'effort')):
    """
    Read the joint samples of one topic (see :func:`read_series`).

    Returns
    -------
    JointSeries

    """
    return read_series(source, [(spec, role, signals)], decoder, progress_factory)[0]


def joint_topics(source):
    """
    List the topics of a bag with what the evaluator can read from them.

    Returns
    -------
    list of tuple
        ``(topic, msgtype, count, description)``; the description is the kind of joint data
        (with the point fields of controller-state types) or why the topic is not usable.

    """
    rows = []
    for name, info in sorted(source.topics.items()):
        try:
            what = describe_type(source.message_types(info.msgtype), info.msgtype, name)
        except BagError as exc:
            what = 'not usable: ' + one_line(exc)
        rows.append((name, info.msgtype, info.count, what))
    return rows
