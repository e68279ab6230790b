"""
What a message type carries: which of its fields are joint names, stamps and values.

What the evaluator reads depends on a type's fields, not its name (see
:mod:`.joint_series` for the kinds ``state``, ``point``, ``trajectory``, ``array`` and
``scalar``): :func:`plan_topic` looks at the field definitions of a topic's type (and, for a
controller state with several trajectory points, at its first message) and returns a
:class:`Plan`, the dotted paths of the fields to decode. :func:`describe_type` says in
words what a type carries, for ``flexarm evaluate --list-topics``.
"""

from dataclasses import dataclass
from typing import Optional

from rosbags.interfaces import Nodetype

from flexarm_control.evaluation.cdr_decode import PRIMITIVE_SIZES
from flexarm_control.evaluation.errors import BagError

__all__ = ['HEADER_TYPE', 'Plan', 'ROLE_FIELDS', 'describe_type', 'plan_at', 'plan_topic',
           'point_fields']

#: Field tried, in order, when a message carries several trajectory points and no field was
#: named; the first one present whose first message is not empty wins.
ROLE_FIELDS = {
    'reference': ('reference', 'desired'),
    'measured': ('feedback', 'actual'),
    'effort': ('output', 'feedback', 'actual'),
}
HEADER_TYPE = 'std_msgs/msg/Header'
_QUANTITY_OF_FIELD = {'position': 'position', 'positions': 'position',
                      'velocity': 'velocity', 'velocities': 'velocity',
                      'accelerations': 'acceleration', 'effort': 'effort'}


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
class Plan:
    """The dotted paths of a topic's fields to decode (None: the type has no such field)."""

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
        return Plan('state', path, _join(parent, 'name'), _header_path(types, msgtype, parent),
                    path, effort=_join(parent, 'effort') if 'effort' in fields else None,
                    quantity=quantity)
    if _is_point_type(types, parent_type):
        return Plan('point', path, names, _header_path(types, msgtype, ''), path,
                    effort=_join(parent, 'effort') if 'effort' in fields else None,
                    quantity=quantity)
    return None


def plan_at(types, msgtype, path, label):
    desc = _resolve(types, msgtype, path)
    typename = _message_type(desc)
    top_fields = _fields(types, msgtype)
    names = 'joint_names' if 'joint_names' in top_fields and _is_string_sequence(
        top_fields['joint_names']) else None
    if typename is not None and _is_state_type(types, typename):
        fields = _fields(types, typename)
        return Plan('state', path, _join(path, 'name'), _header_path(types, msgtype, path),
                    _join(path, 'position'),
                    _join(path, 'velocity') if 'velocity' in fields else None,
                    _join(path, 'effort') if 'effort' in fields else None)
    if typename is not None and _is_trajectory_type(types, typename) and not path:
        return Plan('trajectory', '', 'joint_names', _header_path(types, msgtype, ''),
                    'positions', 'velocities', 'effort')
    if typename is not None and _is_point_type(types, typename):
        fields = _fields(types, typename)
        return Plan('point', path, names, _header_path(types, msgtype, ''),
                    _join(path, 'positions'),
                    _join(path, 'velocities') if 'velocities' in fields else None,
                    _join(path, 'effort') if 'effort' in fields else None)
    if path and typename is None and (_is_numeric_sequence(desc) or _is_numeric_scalar(desc)):
        signal = _signal_plan(types, msgtype, path, label)
        if signal is not None:
            return signal
    if typename is None and _is_numeric_sequence(desc):
        return Plan('array', path, names if path else None, _header_path(types, msgtype, ''),
                    path, quantity='value')
    if typename is None and _is_numeric_scalar(desc):
        return Plan('scalar', path, None, _header_path(types, msgtype, ''), path,
                    quantity='value')
    if typename is not None and 'data' in _fields(types, typename):
        data_desc = _fields(types, typename)['data']
        data = _join(path, 'data')
        if _is_numeric_sequence(data_desc):
            return Plan('array', data, None, _header_path(types, msgtype, ''), data,
                        quantity='value')
        if _is_numeric_scalar(data_desc):
            return Plan('scalar', data, None, _header_path(types, msgtype, ''), data,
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


def plan_topic(source, block, types, field_path, role):
    """Return the Plan of a block's topic: ``field_path`` if given, else by ``role``."""
    msgtype = block.msgtype
    label = block.topic
    if field_path:
        return plan_at(types, msgtype, field_path, label)
    candidates = point_fields(types, msgtype)
    if _is_state_type(types, msgtype) or _is_trajectory_type(types, msgtype) \
            or _is_point_type(types, msgtype) or not candidates:
        return plan_at(types, msgtype, '', label)
    ordered = [name for name in ROLE_FIELDS.get(role, ()) if name in candidates]
    if not ordered:
        raise BagError(f'{label} ({msgtype}) carries several trajectory points '
                       f'({", ".join(candidates)}); name one as {label}:FIELD')
    first = _first_message(source, block, label)
    which = 'effort' if role == 'effort' else 'positions'
    for name in ordered:
        if len(getattr(getattr(first, name), which)):
            return plan_at(types, msgtype, name, label)
    return plan_at(types, msgtype, ordered[0], label)


def describe_type(types, msgtype, name):
    """Return what ``msgtype`` carries, in words (a BagError: it carries no joint data)."""
    for carries, what in ((_is_state_type, 'joint states'),
                          (_is_trajectory_type, 'joint trajectories (reference)'),
                          (_is_point_type, 'trajectory points')):
        if carries(types, msgtype):
            return what
    if point_fields(types, msgtype):
        return 'trajectory points in fields ' + ', '.join(point_fields(types, msgtype))
    plan = plan_at(types, msgtype, '', name)
    return (f'numeric array ({plan.position})' if plan.kind == 'array'
            else f'one number ({plan.position})')
