"""
What every simulated plant offers the simulator node and the plain-Python loop (no ROS).

A plant model is a class built as ``Plant(params, sample_time, initial_position=...)``
where ``params`` is a frozen dataclass with defaults whose constructor validates (raises
``ValueError`` starting with the field name); :class:`PlantParams` is the base that does
the validation and the dict round-trip from the fields' declared types and ranges
(:func:`param`). The model then offers:

* ``joint_names``: tuple of the commanded joints, in the order of ``step(command)``;
* ``effort_unit``: unit of the command, ``'N m'`` or ``'V'``;
* ``measure()`` -> :class:`SensorReading`: what the sensors read now (a pure function of
  the state);
* ``truth()`` -> :class:`TrueState`: ground truth, which may name other coordinates than
  the joints (e.g. the flexible arm's ``tip``);
* ``step(command)``: integrate one sample with the command held (zero-order hold).

:class:`Plant` is the base class that gives all of that from a few physics hooks, so a
new plant writes only its physics (see its docstring for the contract).

:data:`PLANTS` maps the simulator's ``plant`` parameter to the model; modules are imported
on first use, so one plant's dependencies never load another's.
"""

from dataclasses import asdict, dataclass, field, fields
import importlib
import math
from typing import Optional, Tuple

import numpy as np


@dataclass(frozen=True)
class SensorReading:
    """
    One sample of a plant's sensors, one entry per commanded joint.

    ``velocity`` / ``effort`` are None where the plant has no such sensor (the JointState
    arrays are then left empty); ``coupling_torque`` is None unless the plant has strain
    gauges, in which case the simulator publishes it on ``/coupling_torque``.
    """

    position: np.ndarray
    velocity: Optional[np.ndarray] = None
    effort: Optional[np.ndarray] = None
    coupling_torque: Optional[np.ndarray] = None


@dataclass(frozen=True)
class TrueState:
    """Ground truth of a plant: named coordinates with position, velocity and effort."""

    names: Tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


def is_real_number(value):
    """Whether ``value`` is an int or float (numpy's included) and not a bool."""
    # bool is an int subclass; a True where a number is expected is a config error.
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_))


def copied_array(attribute, doc):
    """
    Return a read-only property whose value is a copy of the array ``self.<attribute>``.

    A caller may keep or change what it read without touching the plant's state.

    Parameters
    ----------
    attribute : str
        The name of the array attribute, e.g. ``'_q'``.
    doc : str
        The property's docstring.

    """
    return property(lambda plant: getattr(plant, attribute).copy(), doc=doc)


def _number_text(value):
    return f'{value:g}'


def param(default, *, gt=None, ge=None, le=None, length=None, choices=None, note='',
          description=None, unit='', custom=False):
    """
    Declare a field of a :class:`PlantParams` dataclass with its allowed values.

    Parameters
    ----------
    default
        The default value; its annotation (``bool``, ``int``, ``float``, ``str`` or
        ``tuple`` of floats) is the type the base checks and converts to.
    gt, ge, le : float, optional
        Allowed range: ``> gt``, ``>= ge``, ``<= le`` (every element of a tuple).
    length : int, optional
        Number of elements of a tuple field (None: one or more).
    choices : tuple, optional
        The allowed values of a ``str`` field.
    note : str
        Words added to a tuple field's message, e.g. ``'(joint1, joint2)'``.
    description, unit : str, optional
        Text of the ROS parameter descriptor (default: the field name).
    custom : bool
        The field is checked by the class's own :meth:`PlantParams._validate` only.

    Returns
    -------
    dataclasses.Field

    """
    # No 'min'/'max' keys: those would put an rclpy range on the simulator's rig.*
    # descriptors, whose refusal would replace the message naming the field.
    metadata = {'plant_param': {'gt': gt, 'ge': ge, 'le': le, 'length': length,
                                'choices': choices, 'note': note, 'custom': custom}}
    if description is not None:
        metadata['description'] = description
        metadata['unit'] = unit
    return field(default=default, metadata=metadata)


def _allowed(spec):
    """Return the words of a range, e.g. ``'> 0'`` or ``'in [1, 100000]'`` ('' if none)."""
    low = spec['gt'] if spec['gt'] is not None else spec['ge']
    if low is not None and spec['le'] is not None:
        bracket = '(' if spec['gt'] is not None else '['
        return f'in {bracket}{_number_text(low)}, {_number_text(spec["le"])}]'
    if spec['gt'] is not None:
        return f'> {_number_text(spec["gt"])}'
    if spec['ge'] is not None:
        return f'>= {_number_text(spec["ge"])}'
    if spec['le'] is not None:
        return f'<= {_number_text(spec["le"])}'
    return ''


def _within(value, spec):
    return ((spec['gt'] is None or value > spec['gt'])
            and (spec['ge'] is None or value >= spec['ge'])
            and (spec['le'] is None or value <= spec['le']))


_NO_SPEC = {'gt': None, 'ge': None, 'le': None, 'length': None, 'choices': None,
            'note': '', 'custom': False}


@dataclass(frozen=True)
class PlantParams:
    """
    Base of every plant's parameter dataclass: field checks and the dict round-trip.

    A subclass is a frozen dataclass that declares its fields with their type annotation
    and, through :func:`param`, their allowed values; the base's ``__post_init__`` then

    * checks each ``bool`` field is a bool, each ``int`` an int (not a bool), each ``str``
      a string (one of ``choices`` if given), each ``float`` a finite number, each
      ``tuple`` ``length`` finite numbers (one or more if no length), and converts them
      (numpy scalars, ints for floats, lists for tuples) to the declared type;
    * checks the range (``gt``, ``ge``, ``le``; every element of a tuple);
    * calls :meth:`_validate` for what one field alone cannot say (a bound that depends
      on another field, a field declared ``custom``).

    Every refusal is a ``ValueError`` starting with the field name:
    ``'<name> must be <allowed> (got <value>)'``.
    """

    def __post_init__(self):
        for f in fields(self):
            spec = f.metadata.get('plant_param', _NO_SPEC)
            if not spec['custom']:
                object.__setattr__(self, f.name, self._checked(f.name, f.type, spec))
        self._validate()

    def _checked(self, name, kind, spec):
        """Return the value of field ``name`` converted to ``kind``, or raise ValueError."""
        value = getattr(self, name)
        allowed = _allowed(spec)
        if kind is bool:
            if not isinstance(value, (bool, np.bool_)):
                raise ValueError(f'{name} must be a bool (got {value!r})')
            return bool(value)
        if kind is str:
            if not isinstance(value, str):
                raise ValueError(f'{name} must be a string (got {value!r})')
            if spec['choices'] is not None and value not in spec['choices']:
                raise ValueError(f'{name} must be one of {", ".join(spec["choices"])} '
                                 f'(got {value!r})')
            return value
        if kind is tuple:
            count = 'one or more' if spec['length'] is None else str(spec['length'])
            words = ' '.join(w for w in (allowed, spec['note']) if w)
            ok = (not isinstance(value, (str, bytes)) and hasattr(value, '__len__')
                  and len(value) > 0 and spec['length'] in (None, len(value))
                  and all(is_real_number(v) and math.isfinite(float(v)) for v in value))
            ok = ok and all(_within(float(v), spec) for v in value)
            if not ok:
                raise ValueError(f'{name} must be {count} finite numbers'
                                 f'{" " + words if words else ""} (got {value!r})')
            return tuple(float(v) for v in value)
        if kind is int:
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
                raise ValueError(f'{name} must be an int (got {value!r})')
            value = int(value)
        else:
            if not is_real_number(value) or not math.isfinite(float(value)):
                raise ValueError(f'{name} must be a finite number (got {value!r})')
            value = float(value)
        if not _within(value, spec):
            raise ValueError(f'{name} must be {allowed} (got {value!r})')
        return value

    def _validate(self):
        """Check what depends on more than one field (none by default)."""

    def _require(self, name, ok, allowed):
        """Raise ``ValueError('<name> must be <allowed> (got <value>)')`` unless ``ok``."""
        if not ok:
            raise ValueError(f'{name} must be {allowed} (got {getattr(self, name)!r})')

    @classmethod
    def from_dict(cls, d):
        """
        Build parameters from a mapping of field names to values (YAML/ROS).

        Parameters
        ----------
        d : dict
            Field names to values; lists are accepted for tuple fields and missing fields
            take the default.

        Returns
        -------
        PlantParams
            The validated parameters (of the class it is called on).

        Raises
        ------
        ValueError
            On unknown keys or invalid values.

        """
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f'unknown {cls.__name__} keys: {unknown}')
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()})

    def to_dict(self):
        """
        Return the parameters as a plain dict (tuples as lists, YAML/ROS friendly).

        Returns
        -------
        dict
            Field names to values; ``from_dict(p.to_dict()) == p``.

        """
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


class Plant:
    """
    Base of every simulated plant: the construction, sample bookkeeping and sensor records.

    A subclass writes only its physics. It sets the class attributes

    * ``params_type``: its parameter dataclass (the constructor refuses anything else);
    * ``joint_names``: the commanded joints (an instance may set its own in ``_setup``);
    * ``effort_unit``: ``'N m'`` or ``'V'``;
    * ``truth_names``: the ground-truth coordinates (default None: the joints);

    and defines

    * ``_setup()``: derive constants from ``self.params`` and ``self.sample_time`` (called
      once by the constructor, before the first reset);
    * ``_reset(initial_position, **initial_state)``: put the state at sample 0;
      ``initial_position`` is a tuple of one finite float per joint (checked here);
      noise generators are re-seeded here;
    * ``_step(command)``: advance one sample, the command (a tuple of one finite float
      per joint, checked here) held over it (ZOH), and draw the next sample's noise;
    * ``sense()`` -> ``(position, velocity, effort, coupling_torque)``: what the sensors
      read now, each a sequence of floats (one per joint) or None where the plant has no
      such sensor; a pure function of the state;
    * ``true_values()`` -> ``(position, velocity, effort)``: ground truth, sequences of
      floats ordered as ``truth_names``.

    The base then gives the interface the simulator node and the plain loop use:
    ``Plant(params, sample_time, initial_position=None, **initial_state)`` (default
    position: all zeros), ``params``, ``sample_time``, ``sample_index`` (samples since the
    last reset), ``time`` (``sample_index * sample_time``), ``reset(initial_position=None,
    **initial_state)``, ``step(command)`` (``ValueError`` unless one finite number per
    joint), ``measure()`` -> :class:`SensorReading` and ``truth()`` -> :class:`TrueState`
    (numpy copies of ``sense()`` / ``true_values()``). The plain loop reads ``sense()``
    and ``true_values()`` directly (the same values, without the arrays).
    """

    params_type = None
    joint_names = ()
    effort_unit = ''
    truth_names = None

    def __init__(self, params, sample_time, initial_position=None, **initial_state):
        if self.params_type is not None and not isinstance(params, self.params_type):
            raise ValueError(f'params must be a {self.params_type.__name__} '
                             f'(got {type(params).__name__})')
        if not is_real_number(sample_time) or not math.isfinite(sample_time) \
                or sample_time <= 0.0:
            raise ValueError(f'sample_time must be > 0 (got {sample_time!r})')
        self._params = params
        self._sample_time = float(sample_time)
        self._setup()
        self.reset(initial_position, **initial_state)

    # ------------------------------------------------------------ bookkeeping
    @property
    def params(self):
        """Return the plant's parameter dataclass."""
        return self._params

    @property
    def sample_time(self):
        """float: control sample time, s."""
        return self._sample_time

    @property
    def sample_index(self):
        """int: samples stepped since the last reset."""
        return self._k_sample

    @property
    def time(self):
        """float: simulated time ``sample_index * sample_time``, s."""
        return self._k_sample * self._sample_time

    def reset(self, initial_position=None, **initial_state):
        """
        Put the plant at sample 0 at ``initial_position`` (one value per joint).

        ``initial_state``: the plant's other initial conditions (see its ``_reset``).
        """
        if initial_position is None:
            initial_position = (0.0,) * len(self.joint_names)
        position = self.finite_values(initial_position, 'initial_position')
        self._reset(position, **initial_state)
        self._k_sample = 0
        self._noise_streams = [v for v in vars(self).values() if isinstance(v, NoiseStream)]

    def prefetch(self):
        """
        Draw now what the next samples' noise needs, where the caller has time to spare.

        The same values in the same order as without it (:meth:`NoiseStream.prefetch`). A
        real-time caller calls it after publishing a sample, so no sample waits for a
        block's draw (numpy's draw lets go of the GIL, and taking it back from a busy
        thread can cost a 1 kHz sample its deadline).
        """
        for stream in self._noise_streams:
            stream.prefetch(PREFETCH_MARGIN)

    def finite_values(self, value, name):
        """Return ``value`` as a tuple of one finite float per joint, or raise ValueError."""
        n = len(self.joint_names)
        try:
            if isinstance(value, (list, tuple)):
                values = tuple(map(float, value))
            else:
                values = tuple(np.asarray(value, dtype=float).reshape(-1).tolist())
        except (TypeError, ValueError):
            values = None
        if values is None or len(values) != n or not all(map(math.isfinite, values)):
            raise ValueError(f'{name} must be {n} finite number{"s" if n > 1 else ""} '
                             f'(got {value!r})')
        return values

    # ----------------------------------------------------------------- stepping
    def step(self, command):
        """
        Advance one sample with ``command`` (one finite number per joint) held.

        Raises
        ------
        ValueError
            If ``command`` is not one finite number per joint.

        """
        self._step(self.finite_values(command, 'command'))
        self._k_sample += 1

    # ------------------------------------------------------------------ records
    def measure(self):
        """Return what the sensors read now (:class:`SensorReading`, a pure function)."""
        position, velocity, effort, coupling = self.sense()
        return SensorReading(
            position=np.array(position, dtype=float),
            velocity=None if velocity is None else np.array(velocity, dtype=float),
            effort=None if effort is None else np.array(effort, dtype=float),
            coupling_torque=None if coupling is None else np.array(coupling, dtype=float))

    def truth(self):
        """Return the ground truth: a :class:`TrueState` named by ``truth_names``."""
        position, velocity, effort = self.true_values()
        return TrueState(tuple(self.truth_names or self.joint_names),
                         np.array(position, dtype=float), np.array(velocity, dtype=float),
                         np.array(effort, dtype=float))

    # -------------------------------------------------------------------- hooks
    def _setup(self):
        """Derive constants from the parameters (none by default)."""

    def _reset(self, initial_position, **initial_state):
        raise NotImplementedError

    def _step(self, command):
        raise NotImplementedError

    def sense(self):
        """Return ``(position, velocity, effort, coupling_torque)`` (see the class)."""
        raise NotImplementedError

    def true_values(self):
        """Return ``(position, velocity, effort)`` of the ground truth (see the class)."""
        raise NotImplementedError


def sample_accessors(plant):
    """
    Return ``(sense, true_values, truth_names)`` of a plant: its records without arrays.

    A :class:`Plant` gives its values directly (tuples or arrays, whatever its ``sense``
    returns); any other plant offering ``measure()`` and ``truth()`` is read through them.
    """
    if isinstance(plant, Plant):
        return (plant.sense, plant.true_values,
                tuple(plant.truth_names or plant.joint_names))

    def sense():
        m = plant.measure()
        return m.position, m.velocity, m.effort, m.coupling_torque

    def true_values():
        t = plant.truth()
        return t.position, t.velocity, t.effort

    return sense, true_values, tuple(plant.truth().names)


#: Draws a stream keeps in hand after :meth:`Plant.prefetch` (more than a sample takes).
PREFETCH_MARGIN = 16


class NoiseStream:
    """
    Standard normal draws taken ``width`` at a time, drawn from the generator in blocks.

    ``next()`` returns the same values, in the same order, as ``width``-sized calls of
    ``generator.standard_normal`` would (numpy's Generator fills an array sequentially),
    without a numpy call per sample.
    """

    #: Draws per refill, each refill one numpy call: 4,096 took 0.4 ms in the real-time
    #: stepping thread (a sample late every 4,096); 256 take 24 us, at the same cost a draw.
    BLOCK = 256

    def __init__(self, generator, width):
        self._rng = generator
        self._width = width
        self._block = []
        self._index = 0

    def _draw(self):
        shape = (self.BLOCK,) if self._width == 0 else (self.BLOCK, self._width)
        return self._rng.standard_normal(shape).tolist()

    def prefetch(self, margin):
        """Draw the next block now if fewer than ``margin`` draws are left (same values)."""
        if len(self._block) - self._index < margin:
            self._block = self._block[self._index:] + self._draw()
            self._index = 0

    def next(self):
        """Return the next ``width`` draws as a tuple (a float when ``width`` is 0)."""
        if self._index >= len(self._block):
            self._block = self._draw()
            self._index = 0
        value = self._block[self._index]
        self._index += 1
        return value if self._width == 0 else tuple(value)


# plant parameter value -> (module, model class, parameter dataclass)
PLANTS = {
    'flywheel_rig': ('flexarm_plants.flywheel_rig', 'FlywheelRig', 'FlywheelRigParams'),
    'flexible_arm': ('flexarm_plants.flexible_arm', 'FlexibleArm', 'FlexibleArmParams'),
    'cmm': ('flexarm_plants.cmm_axis', 'CmmAxes', 'CmmAxesParams'),
    'mujoco': ('flexarm_plants.mujoco_plant', 'MujocoPlant', 'MujocoPlantParams'),
}


def get_plant(name):
    """Return ``(model class, parameter dataclass)`` of a registered plant."""
    try:
        module, model, params = PLANTS[name]
    except KeyError:
        raise ValueError(f'plant must be one of {", ".join(PLANTS)} (got {name!r})') from None
    mod = importlib.import_module(module)
    return getattr(mod, model), getattr(mod, params)


def params_from_dict(params_cls, values):
    """Build a parameter dataclass from a YAML/ROS mapping (lists become tuples)."""
    if hasattr(params_cls, 'from_dict'):
        return params_cls.from_dict(values)
    return params_cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})
