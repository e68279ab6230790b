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
from rosbags.interfaces import Nodetype

from flexarm_control.evaluation.bag_source import paused_gc
from flexarm_control.evaluation.cdr_decode import decode_fixed, LayoutVaries, PRIMITIVE_SIZES
from flexarm_control.evaluation.errors import BagError, one_line
from flexarm_control.evaluation.progress import ProgressBar

__all__ = ['JointSeries', 'Goals', 'parse_topic_spec', 'read_joint_series', 'read_series',
           'joint_topics', 'DECODERS', 'ROLE_FIELDS', 'QUANTITY_UNITS']

#: Decoder choices: ``auto`` tries the numpy fast path first.
DECODERS = ('auto', 'numpy', 'deserialize')
#: Field tried, in order, when a message carries several trajectory points and no field was
#: named; the first one present whose first message is not empty wins.
ROLE_FIELDS = {
    'reference': ('reference', 'desired'),
    'measured': ('feedback', 'actual'),
    'effort': ('output', 'feedback', 'actual'),
}
#: Default unit of each quantity (``--unit`` overrides it).
QUANTITY_UNITS = {'position': 'rad', 'velocity': 'rad/s', 'acceleration': 'rad/s²',
                  'effort': 'N·m', 'value': 'rad'}
HEADER_TYPE = 'std_msgs/msg/Header'
_QUANTITY_OF_FIELD = {'position': 'position', 'positions': 'position',
                      'velocity': 'velocity', 'velocities': 'velocity',
                      'accelerations': 'acceleration', 'effort': 'effort'}
SIGNALS = ('position', 'velocity', 'effort')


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


# --- what a type carries ----------------------------------------------------------------------

def _fields(types, typename):
    return dict(types[typename][1])


def _is_numeric_sequence(desc):
    node, spec = desc
    return (node in (Nodetype.SEQUENCE, Nodetype.ARRAY) and spec[0][0] == Nodetype.BASE
            and spec[0][1][0] in PRIMITIVE_SIZES)


def _is_numeric_scalar(desc):
    node, spec = desc
    return node == Nodetype.BASE and spec[0] in PRIMITIVE_SIZES


def _is_string_sequence(desc):
    node, spec = desc
    return (node in (Nodetype.SEQUENCE, Nodetype.ARRAY) and spec[0][0] == Nodetype.BASE
            and spec[0][1][0] == 'string')


def _message_type(desc):
    return desc[1] if desc[0] == Nodetype.NAME else None


def _is_point_type(types, typename):
    fields = _fields(types, typename)
    return 'positions' in fields and _is_numeric_sequence(fields['positions'])


def _is_state_type(types, typename):
    fields = _fields(types, typename)
    return ('name' in fields and _is_string_sequence(fields['name']) and 'position' in fields
            and _is_numeric_sequence(fields['position']))


def _is_trajectory_type(types, typename):
    fields = _fields(types, typename)
    if not ('joint_names' in fields and 'points' in fields
            and _is_string_sequence(fields['joint_names'])):
        return False
    node, spec = fields['points']
    return (node == Nodetype.SEQUENCE and spec[0][0] == Nodetype.NAME
            and _is_point_type(types, spec[0][1]))


def _resolve(types, msgtype, path):
    """Return the field description at dotted ``path`` ('' = the message itself)."""
    desc = (Nodetype.NAME, msgtype)
    for part in [p for p in path.split('.') if p]:
        typename = _message_type(desc)
        if typename is None or part not in _fields(types, typename):
            where = typename or 'a non-message field'
            known = ', '.join(_fields(types, typename)) if typename else ''
            raise BagError(f'{msgtype} has no field {path!r} ({where} has fields: {known})')
        desc = _fields(types, typename)[part]
    return desc


@dataclass
class _Plan:
    kind: str
    field: str
    names: Optional[str]
    stamp: Optional[str]
    position: str
    velocity: Optional[str] = None
    effort: Optional[str] = None
    quantity: str = 'position'


def _join(prefix, name):
    return f'{prefix}.{name}' if prefix else name


def _header_path(types, msgtype, prefix):
    for candidate in ([_join(prefix, 'header')] if prefix else []) + ['header']:
        try:
            if _message_type(_resolve(types, msgtype, candidate)) == HEADER_TYPE:
                return _join(candidate, 'stamp')
        except BagError:
            continue
    return None


def _signal_plan(types, msgtype, path, label):
    """Plan a numeric field of a state or point (``/js:velocity``, ``/s:feedback.effort``)."""
    parent, _, leaf = path.rpartition('.')
    quantity = _QUANTITY_OF_FIELD.get(leaf)
    if quantity is None:
        return None
    parent_type = _message_type(_resolve(types, msgtype, parent))
    if parent_type is None:
        return None
    top_fields = _fields(types, msgtype)
    names = 'joint_names' if 'joint_names' in top_fields and _is_string_sequence(
        top_fields['joint_names']) else None
    fields = _fields(types, parent_type)
    if _is_state_type(types, parent_type):
        return _Plan('state', path, _join(parent, 'name'), _header_path(types, msgtype, parent),
                     path, effort=_join(parent, 'effort') if 'effort' in fields else None,
                     quantity=quantity)
    if _is_point_type(types, parent_type):
        return _Plan('point', path, names, _header_path(types, msgtype, ''), path,
                     effort=_join(parent, 'effort') if 'effort' in fields else None,
                     quantity=quantity)
    return None


def _plan_at(types, msgtype, path, label):
    desc = _resolve(types, msgtype, path)
    typename = _message_type(desc)
    top_fields = _fields(types, msgtype)
    names = 'joint_names' if 'joint_names' in top_fields and _is_string_sequence(
        top_fields['joint_names']) else None
    if typename is not None and _is_state_type(types, typename):
        fields = _fields(types, typename)
        return _Plan('state', path, _join(path, 'name'), _header_path(types, msgtype, path),
                     _join(path, 'position'),
                     _join(path, 'velocity') if 'velocity' in fields else None,
                     _join(path, 'effort') if 'effort' in fields else None)
    if typename is not None and _is_trajectory_type(types, typename) and not path:
        return _Plan('trajectory', '', 'joint_names', _header_path(types, msgtype, ''),
                     'positions', 'velocities', 'effort')
    if typename is not None and _is_point_type(types, typename):
        fields = _fields(types, typename)
        return _Plan('point', path, names, _header_path(types, msgtype, ''),
                     _join(path, 'positions'),
                     _join(path, 'velocities') if 'velocities' in fields else None,
                     _join(path, 'effort') if 'effort' in fields else None)
    if path and typename is None and (_is_numeric_sequence(desc) or _is_numeric_scalar(desc)):
        signal = _signal_plan(types, msgtype, path, label)
        if signal is not None:
            return signal
    if typename is None and _is_numeric_sequence(desc):
        return _Plan('array', path, names if path else None, _header_path(types, msgtype, ''),
                     path, quantity='value')
    if typename is None and _is_numeric_scalar(desc):
        return _Plan('scalar', path, None, _header_path(types, msgtype, ''), path,
                     quantity='value')
    if typename is not None and 'data' in _fields(types, typename):
        data_desc = _fields(types, typename)['data']
        data = _join(path, 'data')
        if _is_numeric_sequence(data_desc):
            return _Plan('array', data, None, _header_path(types, msgtype, ''), data,
                         quantity='value')
        if _is_numeric_scalar(data_desc):
            return _Plan('scalar', data, None, _header_path(types, msgtype, ''), data,
                         quantity='value')
    raise BagError(f'{label} ({msgtype}) carries no joint data at {path or "its top level"}: '
                   'expected JointState-like name/position, a JointTrajectory, a '
                   'JointTrajectoryPoint field (give it as TOPIC:FIELD), a numeric array or '
                   'a number (std_msgs Float64, Int32, ...)')


def point_fields(types, msgtype):
    """Return the fields of ``msgtype`` that are trajectory points."""
    return [name for name, desc in _fields(types, msgtype).items()
            if _message_type(desc) and _is_point_type(types, _message_type(desc))]


def _first_message(source, block, label):
    try:
        return source.deserializer(block.msgtype)(block.payload(0))
    except BagError:
        raise
    except Exception as exc:  # rosbags raises several kinds on bad bytes
        raise BagError(f'{label}: its first message cannot be decoded as {block.msgtype} '
                       f'(truncated or corrupt?): {type(exc).__name__}') from None


def _plan(source, block, types, field_path, role):
    msgtype = block.msgtype
    label = block.topic
    if field_path:
        return _plan_at(types, msgtype, field_path, label)
    candidates = point_fields(types, msgtype)
    if _is_state_type(types, msgtype) or _is_trajectory_type(types, msgtype) \
            or _is_point_type(types, msgtype) or not candidates:
        return _plan_at(types, msgtype, '', label)
    ordered = [name for name in ROLE_FIELDS.get(role, ()) if name in candidates]
    if not ordered:
        raise BagError(f'{label} ({msgtype}) carries several trajectory points '
                       f'({", ".join(candidates)}); name one as {label}:FIELD')
    first = _first_message(source, block, label)
    which = 'effort' if role == 'effort' else 'positions'
    for name in ordered:
        if len(getattr(getattr(first, name), which)):
            return _plan_at(types, msgtype, name, label)
    return _plan_at(types, msgtype, ordered[0], label)


# --- decoding ---------------------------------------------------------------------------------

def _stamp_ns(sec, nanosec):
    return sec.astype(np.int64) * 1_000_000_000 + nanosec.astype(np.int64)


def _vector(value):
    return np.asarray(value, dtype=np.float64).ravel()


@dataclass
class _Part:
    """The decoded rows of one block."""

    receive: np.ndarray
    stamp: Optional[np.ndarray]
    names: object            # tuple (all rows) or list of tuples (one per row)
    values: dict             # signal -> (k, w) matrix, list of vectors, or None


class _Preallocated:
    """Fast blocks written into arrays sized by the topic's message count (no copies)."""

    def __init__(self, count, part):
        self.count, self.filled, self.names = count, 0, part.names
        self.receive = np.empty(count, dtype=np.int64)
        self.stamp = None if part.stamp is None else np.empty(count, dtype=np.int64)
        self.values = {key: None if block is None else np.empty((count, block.shape[1]))
                       for key, block in part.values.items()}

    def fits(self, part):
        if not isinstance(part.names, tuple) or part.names != self.names:
            return False
        if self.filled + part.receive.size > self.count or (
                (part.stamp is None) != (self.stamp is None)):
            return False
        return all((block is None) == (self.values[key] is None) and (
            block is None or block.shape[1] == self.values[key].shape[1])
            for key, block in part.values.items())

    def add(self, part):
        rows = slice(self.filled, self.filled + part.receive.size)
        self.receive[rows] = part.receive
        if self.stamp is not None:
            self.stamp[rows] = part.stamp
        for key, block in part.values.items():
            if block is not None:
                self.values[key][rows] = block
        self.filled = rows.stop

    def as_part(self):
        rows = slice(0, self.filled)
        return _Part(self.receive[rows], None if self.stamp is None else self.stamp[rows],
                     self.names, {key: None if block is None else block[rows]
                                  for key, block in self.values.items()})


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
            self.plan = _plan(self.source, block, self.types, self.field_path, self.role)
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
            self.preallocated = pre = _Preallocated(self.expected, part)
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
        return _Part(block.log_time, stamp, tuple(names), values)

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
        return _Part(block.log_time, stamp, names, values)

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
        parts, repeated = _without_repeated_names(self.parts)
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
        names, values = _merge_parts(self.topic, parts)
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
            _reorder(series, order)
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
        part = _Part(np.array([g[0] for g in goals], dtype=np.int64), None, names_per_point,
                     vectors)
        names, values = _merge_parts(self.topic, [part])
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


def _repeats(names):
    return len(set(names)) != len(names)


def _without_repeated_names(parts):
    """
    Return the parts without the rows whose message names a joint more than once.

    Returns
    -------
    (list of _Part, int)
        The kept parts and the number of rows left out.

    """
    kept, left_out = [], 0
    for part in parts:
        if isinstance(part.names, tuple):  # one name list for every row of the part
            if _repeats(part.names):
                left_out += part.receive.size
            else:
                kept.append(part)
            continue
        rows = [i for i, names in enumerate(part.names) if not _repeats(names)]
        if len(rows) == len(part.names):
            kept.append(part)
            continue
        left_out += len(part.names) - len(rows)
        if not rows:
            continue
        index = np.array(rows, dtype=np.int64)
        kept.append(_Part(
            part.receive[index], None if part.stamp is None else part.stamp[index],
            [part.names[i] for i in rows],
            {key: None if value is None else [value[i] for i in rows]
             if isinstance(value, list) else value[index]
             for key, value in part.values.items()}))
    return kept, left_out


def _reorder(series, order):
    for name in ('receive_ns', 'stamp_ns', 'position', 'velocity', 'effort'):
        value = getattr(series, name)
        if value is not None:
            setattr(series, name, value[order])


def _merge_parts(topic, parts):
    """Put the blocks' rows into (n, nj) matrices over the union of the joint names."""
    fixed = [p for p in parts if isinstance(p.names, tuple)]
    if len(fixed) == len(parts) and len({p.names for p in parts}) == 1:
        names = parts[0].names
        if len(set(names)) != len(names):
            raise BagError(f'{topic}: a message names a joint twice ({list(names)})')
        values = {}
        for key in SIGNALS:
            blocks = [p.values[key] for p in parts]
            if any(b is None for b in blocks):
                values[key] = None
                continue
            widths = {b.shape[1] for b in blocks}
            if len(widths) == 1:
                width = widths.pop()
                if width and names and width != len(names):
                    raise BagError(f'{topic}: {width} {key} values for {len(names)} joint '
                                   'names')
                values[key] = (None if width == 0 else blocks[0] if len(blocks) == 1
                               else np.concatenate(blocks))
                continue
            values[key] = None  # widths differ between blocks: merged row by row below
            break
        else:
            return names, values
    return _merge_rows(topic, parts)


def _merge_rows(topic, parts):
    """Merge the general case: names and widths that vary from message to message."""
    names_per_row = []
    for part in parts:
        count = part.receive.size
        names_per_row.extend([part.names] * count if isinstance(part.names, tuple)
                             else part.names)
    distinct = set(names_per_row)
    if len(distinct) > 1 and () in distinct:
        raise BagError(f'{topic}: some messages name their joints and others do not')
    order = {}
    for names in distinct if len(distinct) == 1 else dict.fromkeys(names_per_row):
        if len(set(names)) != len(names):
            raise BagError(f'{topic}: a message names a joint twice ({list(names)})')
        for name in names:
            order.setdefault(name, len(order))
    names_all = tuple(order)
    count = len(names_per_row)
    values = {}
    for key in SIGNALS:
        rows = []
        for part in parts:
            block = part.values[key]
            if block is None:
                rows = None
                break
            rows.extend(list(block) if isinstance(block, np.ndarray) else block)
        sizes = None if rows is None else np.fromiter(map(len, rows), dtype=np.int64,
                                                      count=count)
        if sizes is None or not np.any(sizes):
            values[key] = None
            continue
        width = len(names_all) if names_all else int(sizes.max())
        matrix = np.full((count, width), np.nan)
        columns_of = {}
        for index, row in enumerate(rows):
            if row.size == 0:
                continue
            if names_all:
                names = names_per_row[index]
                if row.size != len(names):
                    raise BagError(f'{topic} message {index}: {row.size} {key} values for '
                                   f'{len(names)} joint names')
                columns = columns_of.get(names)
                if columns is None:
                    columns = columns_of[names] = np.array([order[n] for n in names])
                matrix[index, columns] = row
            else:
                matrix[index, :row.size] = row
        values[key] = matrix
    return names_all, values


def _no_progress(total, label):
    return ProgressBar(total, label, enabled=False)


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
    progress_factory = progress_factory or _no_progress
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
            types = source.message_types(info.msgtype)
            msgtype = info.msgtype
            if _is_state_type(types, msgtype):
                what = 'joint states'
            elif _is_trajectory_type(types, msgtype):
                what = 'joint trajectories (reference)'
            elif _is_point_type(types, msgtype):
                what = 'trajectory points'
            elif point_fields(types, msgtype):
                what = 'trajectory points in fields ' + ', '.join(point_fields(types, msgtype))
            else:
                plan = _plan_at(types, msgtype, '', name)
                what = (f'numeric array ({plan.position})' if plan.kind == 'array'
                        else f'one number ({plan.position})')
        except BagError as exc:
            what = 'not usable: ' + one_line(exc)
        rows.append((name, info.msgtype, info.count, what))
    return rows
