"""
Declare, validate and update ROS parameters from the cores' dataclasses.

Every field of a core dataclass (controller gains, plant parameters) becomes one ROS
parameter ``<prefix>.<field>`` with a :class:`ParameterDescriptor` carrying the field's
description, unit and range (from the field metadata where present). rclpy itself refuses
values outside the declared range; the dataclass constructor then validates the whole set
(cross-field rules too). Both at start-up and on ``set_parameters`` a bad value is refused
with a message naming the parameter, and ``SetParametersResult.successful`` is False.
"""

from dataclasses import fields, MISSING, replace
import math

from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType,
    SetParametersResult)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.parameter import Parameter


class ParameterError(ValueError):
    """A parameter value refused at start-up, with the parameter's name in the message."""


_WANTED = {ParameterType.PARAMETER_BOOL: 'true or false',
           ParameterType.PARAMETER_INTEGER: 'an integer',
           ParameterType.PARAMETER_DOUBLE: 'a number',
           ParameterType.PARAMETER_STRING: 'a string',
           ParameterType.PARAMETER_BYTE_ARRAY: 'a list of bytes',
           ParameterType.PARAMETER_BOOL_ARRAY: 'a list of true/false',
           ParameterType.PARAMETER_INTEGER_ARRAY: 'a list of integers',
           ParameterType.PARAMETER_DOUBLE_ARRAY: 'a list of numbers',
           ParameterType.PARAMETER_STRING_ARRAY: 'a list of strings'}
_GOT = {ParameterType.PARAMETER_BOOL: 'a bool', ParameterType.PARAMETER_INTEGER: 'an integer',
        ParameterType.PARAMETER_DOUBLE: 'a number', ParameterType.PARAMETER_STRING: 'a string',
        ParameterType.PARAMETER_BYTE_ARRAY: 'bytes',
        ParameterType.PARAMETER_BOOL_ARRAY: 'a list',
        ParameterType.PARAMETER_INTEGER_ARRAY: 'a list',
        ParameterType.PARAMETER_DOUBLE_ARRAY: 'a list',
        ParameterType.PARAMETER_STRING_ARRAY: 'a list'}


def _range_text(desc):
    for ranges in (desc.floating_point_range, desc.integer_range):
        if ranges:
            return f'within [{ranges[0].from_value}, {ranges[0].to_value}]'
    return 'valid'


def refusal(node, name, default, desc, exc):
    """
    Return rclpy's refusal of a start-up value as a :class:`ParameterError` a user reads.

    rclpy says "Trying to set parameter 'x' to '[1.0, 2.0]' of type 'DOUBLE_ARRAY',
    expecting type 'DOUBLE': x" or "Invalid parameter value (-1.0) for parameter. Reason:
    ..."; this says "parameter x must be a number (got a list: [1.0, 2.0])".
    """
    override = node._parameter_overrides.get(name)
    value = override.value if override is not None else default
    if isinstance(exc, InvalidParameterTypeException):
        wanted = _WANTED.get(_type_value(Parameter.Type.from_parameter_value(default)),
                             'another type')
        got = _GOT.get(_type_value(override.type_), 'another type') if override else ''
        return ParameterError(f'parameter {name} must be {wanted} (got {got}: {value!r})')
    if isinstance(exc, InvalidParameterValueException):
        return ParameterError(f'parameter {name} must be {_range_text(desc)} '
                              f'(got {value!r})')
    return ParameterError(f'parameter {name}: {exc}')


_AS_DOUBLE = {ParameterType.PARAMETER_INTEGER: ParameterType.PARAMETER_DOUBLE,
              ParameterType.PARAMETER_INTEGER_ARRAY: ParameterType.PARAMETER_DOUBLE_ARRAY}


def _type_value(t):
    """Return a parameter type as its rcl_interfaces integer (rclpy's enum or the integer)."""
    return int(getattr(t, 'value', t))


def _as_double(param, declared_type):
    """Return ``param`` as a double (array) if it is an integer (array) declared double."""
    declared_type = _type_value(declared_type)
    if _AS_DOUBLE.get(_type_value(param.type_)) != declared_type:
        return param
    value = param.value
    value = float(value) if declared_type == ParameterType.PARAMETER_DOUBLE else \
        [float(v) for v in value]
    return Parameter(param.name, Parameter.Type(declared_type), value)


def accept_integers_for_doubles(node):
    """
    Let a double parameter be given as an integer (``kp:=20``), as ROS users write it.

    rclpy refuses an integer for a parameter declared with a float default ("Wrong
    parameter type"); here the start-up overrides are converted before each declaration
    (:func:`coerce_override`) and a pre-set callback converts values given at run time
    (``ros2 param set /node gains.kp 20``). Installed once per node.
    """
    if getattr(node, '_flexarm_accepts_integers', False):
        return
    node._flexarm_accepts_integers = True

    def pre_set(params):
        out = []
        for p in params:
            desc = node._descriptors.get(p.name) if node.has_parameter(p.name) else None
            out.append(p if desc is None else _as_double(p, desc.type))
        return out
    node.add_pre_set_parameters_callback(pre_set)


def coerce_override(node, name, default):
    """Convert an integer start-up override of a float (array) parameter to a float."""
    accept_integers_for_doubles(node)
    override = node._parameter_overrides.get(name)
    if override is None or isinstance(default, bool):
        return
    if isinstance(default, float):
        declared = ParameterType.PARAMETER_DOUBLE
    elif isinstance(default, (list, tuple)) and default and all(
            isinstance(v, float) for v in default):
        declared = ParameterType.PARAMETER_DOUBLE_ARRAY
    else:
        return
    node._parameter_overrides[name] = _as_double(override, declared)


def refuse_unknown(node, prefixes):
    """
    Refuse start-up overrides under ``prefixes`` that no parameter was declared for.

    rclpy silently ignores an override nobody declares, so ``gains.fooo:=1`` (a misspelt
    gain) would otherwise run the default gains without a word.

    Raises
    ------
    ParameterError
        Naming the unknown parameter and the known ones under its prefix.

    """
    for name in sorted(node._parameter_overrides):
        for prefix in prefixes:
            if name.startswith(prefix + '.') and not node.has_parameter(name):
                known = sorted(n for n in node._parameters if n.startswith(prefix + '.'))
                raise ParameterError(f'parameter {name} is not a parameter of this node '
                                     f'(known under {prefix}.: {", ".join(known)})')


def check_overrides(node):
    """
    Refuse a start-up override whose shape does not fit what ``node`` declared.

    rclpy silently ignores an override nobody declared; two of those are a user's mistake
    for sure, whatever the node: a value for a group of parameters (``gains: 5.0`` in a
    params file where ``gains.*`` are declared: the node would run on its default gains)
    and a map where one value belongs (``sample_time: {x: 1}``). Other undeclared
    overrides stay allowed (a ``/**`` section shared by several nodes). The node executables
    run it once a node is built (:func:`~flexarm_control.ros_interface.node_main.run_nodes`);
    a node that acts at construction (an autostarting controller) runs it first itself.

    Raises
    ------
    ParameterError
        Naming the parameter and what is wrong with it.

    """
    declared = list(node._parameters)
    for name in sorted(node._parameter_overrides):
        if name in node._parameters:
            continue
        members = [d for d in declared if d.startswith(name + '.')]
        if members:
            shown = ', '.join(m[len(name) + 1:] for m in members[:5])
            more = ', ...' if len(members) > 5 else ''
            value = node._parameter_overrides[name].value
            raise ParameterError(
                f'parameter {name} is a group ({shown}{more}): give it as a map of those, '
                f'not {value!r}')
        owner = next((d for d in declared if name.startswith(d + '.')), None)
        if owner is not None:
            raise ParameterError(f'parameter {owner} is one value, not a map (got {name})')


def _default(f):
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:
        return f.default_factory()
    raise ParameterError(f'field {f.name} has no default')


def _to_ros(value):
    if isinstance(value, tuple):
        return [float(v) if not isinstance(v, bool) else v for v in value]
    return value


def _set_range(desc, default, minimum, maximum, integer=False):
    """Put [minimum, maximum] on a descriptor as an integer or floating-point range."""
    if isinstance(default, bool):
        return
    if integer or isinstance(default, int):
        hi = maximum if math.isfinite(maximum) else 2 ** 31 - 1
        desc.integer_range = [IntegerRange(from_value=int(minimum), to_value=int(hi), step=1)]
    else:
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(minimum), to_value=float(maximum), step=0.0)]
    desc.additional_constraints = f'{minimum} <= value <= {maximum}'


def descriptor_for(f, description=None, read_only=False):
    """Build the ParameterDescriptor of one dataclass field."""
    meta = f.metadata
    text = description or meta.get('description', f.name.replace('_', ' '))
    if meta.get('unit'):
        text = f"{text} [{meta['unit']}]"
    desc = ParameterDescriptor(name=f.name, description=text, read_only=read_only)
    if 'min' in meta:
        _set_range(desc, _default(f), meta['min'], meta['max'], meta.get('integer', False))
    return desc


def _from_ros(f, value):
    default = _default(f)
    if isinstance(default, tuple):
        return tuple(value)
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


class DataclassParameters:
    """
    One core dataclass exposed as validated ROS parameters under a prefix.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that owns the parameters.
    prefix : str
        Parameter name prefix, e.g. ``'gains'`` gives ``gains.position_kp``.
    cls : type
        A frozen dataclass whose constructor validates (raises ValueError naming the field).
    on_change : callable, optional
        Called with the new dataclass instance after a successful runtime update.
    read_only : bool
        Declare the parameters read-only (plant structure, sample times).

    """

    def __init__(self, node, prefix, cls, on_change=None, read_only=False):
        self._node = node
        self._prefix = prefix
        self._cls = cls
        self._on_change = on_change
        self._fields = {f.name: f for f in fields(cls)}
        values = {}
        for name, f in self._fields.items():
            full = f'{prefix}.{name}'
            coerce_override(node, full, _to_ros(_default(f)))
            desc = descriptor_for(f, read_only=read_only)
            try:
                param = node.declare_parameter(full, _to_ros(_default(f)), desc)
            except Exception as exc:  # rclpy's own range/type refusal
                raise refusal(node, full, _to_ros(_default(f)), desc, exc) from None
            values[name] = _from_ros(f, param.value)
        try:
            self.value = cls(**values)
        except (TypeError, ValueError) as exc:
            raise ParameterError(f'parameter {prefix}.{exc}') from None
        node.add_on_set_parameters_callback(self._on_set)

    def _on_set(self, params):
        changes = {}
        for p in params:
            if not p.name.startswith(self._prefix + '.'):
                continue
            name = p.name[len(self._prefix) + 1:]
            if name in self._fields:
                if p.type_ == ParameterType.PARAMETER_NOT_SET:
                    return SetParametersResult(successful=False,
                                               reason=f'{p.name} cannot be undeclared')
                changes[name] = _from_ros(self._fields[name], p.value)
        if not changes:
            return SetParametersResult(successful=True)
        try:
            new = replace(self.value, **changes)
            # The consumer may refuse too (e.g. a condition that depends on the sample
            # time); only a change both accept is committed.
            if self._on_change is not None:
                self._on_change(new)
        except (TypeError, ValueError) as exc:
            return SetParametersResult(successful=False,
                                       reason=f'parameter {self._prefix}.{exc}')
        self.value = new
        return SetParametersResult(successful=True)


def declare_checked(node, name, default, description, minimum=None, maximum=None,
                    read_only=False, choices=None, nonempty=False):
    """
    Declare one parameter with a range (or choices) and return its value.

    An integer is accepted for a float parameter (:func:`accept_integers_for_doubles`).
    ``nonempty`` refuses an empty string (a joint or topic name).

    Raises
    ------
    ParameterError
        If the value given at start-up is out of range, not one of ``choices`` or empty.

    """
    coerce_override(node, name, default)
    desc = ParameterDescriptor(name=name, description=description, read_only=read_only)
    if minimum is not None:
        _set_range(desc, default, minimum, maximum if maximum is not None else math.inf)
    if choices:
        desc.additional_constraints = 'one of: ' + ', '.join(choices)
    try:
        value = node.declare_parameter(name, default, desc).value
    except Exception as exc:
        raise refusal(node, name, default, desc, exc) from None
    if choices and value not in choices:
        raise ParameterError(f"parameter {name} must be one of {', '.join(choices)} "
                             f'(got {value!r})')
    if nonempty and not str(value).strip():
        raise ParameterError(f'parameter {name} must not be empty')
    if nonempty:
        node.add_on_set_parameters_callback(_refuse_empty(name))
    return value


def _refuse_empty(name):
    def callback(params):
        for p in params:
            if p.name == name and not str(p.value).strip():
                return SetParametersResult(successful=False,
                                           reason=f'parameter {name} must not be empty')
        return SetParametersResult(successful=True)
    return callback


def per_item(name, values, count, default):
    """
    Return a list parameter's ``count`` values; the one-element ``[default]`` means all.

    Raises
    ------
    ParameterError
        If the list has another length than ``count``.

    """
    values = list(values)
    if values == [default]:
        return [default] * count
    if len(values) != count:
        raise ParameterError(f'parameter {name} must have {count} values '
                             f'(got {len(values)})')
    return values


def refuse_changes(names):
    """Return an on-set callback refusing runtime changes of structural parameters."""
    names = set(names)

    def callback(params):
        for p in params:
            if p.name in names:
                return SetParametersResult(
                    successful=False, reason=f'{p.name} cannot change while running')
        return SetParametersResult(successful=True)
    return callback
