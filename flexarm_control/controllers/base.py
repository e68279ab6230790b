"""
Interfaces shared by every joint control law (no ROS).

A control law is a discrete-time object stepped once per sample with the joint's own
reference and measurement; it never sees another joint's signals (decentralized control).
The per-sample records (:class:`ReferenceSample`, :class:`JointMeasurement`,
:class:`ControlOutput`) are named tuples: immutable, built by keyword or position, and
cheap enough to make several per sample.

Safety, written once here for every law (:class:`ControlLaw`): before a law runs, each
input it uses must be finite and within the plausibility bounds of its :class:`LawLimits`
(otherwise :class:`InvalidMeasurement`, the state untouched); after it ran, its output and
internal state must be finite and within ``LawLimits.max_state``, otherwise the law *trips*:
it returns the safe command (zero effort, ``ControlOutput.fault`` set), resets its state
(the next good sample starts it afresh, as at start-up), counts the fault and keeps a
one-time report for the node to log (:meth:`ControlLaw.take_fault_report`).
"""

from dataclasses import dataclass, field, fields, replace
import math
from types import MappingProxyType
from typing import Mapping, NamedTuple, Optional

import numpy as np

try:  # the checks' common case in C (optional, setup.py); the Python loops decide the rest
    from flexarm_control.controllers._bounds import all_within, inputs_within
except ImportError:  # no compiler at build time: the Python loops alone
    all_within = inputs_within = None


class InvalidMeasurement(ValueError):
    """A measurement or reference that must not become a command (NaN, inf, implausible)."""


class ReferenceSample(NamedTuple):
    """Set-point of one joint at one sample: position, velocity, acceleration (SI)."""

    position: float
    velocity: float = 0.0
    acceleration: float = 0.0


class JointMeasurement(NamedTuple):
    """
    What the joint's own sensors report at one sample.

    ``velocity`` is NaN where the joint has no velocity sensor; ``effort`` is the drive's
    torque read-back (NaN if absent); ``coupling_torque`` is the joint's strain-gauge
    torque from ``/coupling_torque`` (NaN unless the law sets ``uses_coupling_torque``).
    """

    position: float
    velocity: float = math.nan
    effort: float = math.nan
    coupling_torque: float = math.nan


class ControlOutput(NamedTuple):
    """
    Result of one control step.

    ``fault`` is True on the sample a law tripped (its state had gone non-finite or beyond
    ``LawLimits.max_state``): the effort is then the safe command, 0. A law builds its own
    with :func:`control_output`.
    """

    effort: float
    effort_unsaturated: float
    saturated: bool
    internals: Mapping[str, float] = MappingProxyType({})
    fault: bool = False


_new_tuple = tuple.__new__


def control_output(effort, effort_unsaturated, saturated, internals):
    """
    Return ``ControlOutput(effort, effort_unsaturated, saturated, internals)`` (no fault).

    The laws' constructor, once per sample each: through the tuple's own constructor it
    takes 0.20 us, the NamedTuple's keyword ``__new__`` 0.60 us (2026-12-22).
    """
    return _new_tuple(ControlOutput, (effort, effort_unsaturated, saturated, internals, False))


def clip(value, low, high):
    """
    Return ``min(max(value, low), high)``: the same choice on ties, NaN and signed zeros.

    Two comparisons instead of two builtin calls (0.12 against 0.26 us), for the laws'
    per-sample saturations.
    """
    if low > value:
        value = low
    if high < value:
        value = high
    return value


def gain_field(default, description, unit, minimum=0.0, maximum=math.inf, integer=False,
               allow_infinite=None):
    """
    Declare a gain with the metadata the ROS node turns into a parameter descriptor.

    ``allow_infinite``: whether ``inf`` is accepted (a limit where inf means "none");
    by default only for a field whose default is inf. Every other gain must be finite.
    """
    if allow_infinite is None:
        allow_infinite = isinstance(default, float) and math.isinf(default)
    return field(default=default, metadata={
        'description': description, 'unit': unit, 'min': minimum, 'max': maximum,
        'integer': integer, 'allow_infinite': bool(allow_infinite)})


def validate_ranges(gains):
    """Raise ValueError naming the first field of a gains dataclass outside its range."""
    for f in fields(gains):
        meta = f.metadata
        if 'min' not in meta:
            continue
        value = getattr(gains, f.name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f'{f.name} must be a number (got {value!r})')
        if math.isnan(value) or not meta['min'] <= value <= meta['max']:
            raise ValueError(
                f"{f.name} must be in [{meta['min']}, {meta['max']}] {meta['unit']} "
                f'(got {value})')
        if math.isinf(value) and not meta.get('allow_infinite', False):
            raise ValueError(f"{f.name} must be finite {meta['unit']} (got {value})")


def flag_field(default, description):
    """
    Declare a boolean option (no range: ``validate_ranges`` only checks numbers).

    The ROS node declares it as a bool parameter; :func:`check_gains` validates it.
    """
    return field(default=default, metadata={'description': description, 'unit': ''})


def check_gains(gains, positive=(), limits=(), flags=()):
    """
    Validate a gains dataclass: the checks every law's gains share, in one place.

    Parameters
    ----------
    gains : dataclass
        Gains declared with :func:`gain_field` (and :func:`flag_field`).
    positive : sequence of str
        Gains that must be > 0 (their range starts at 0).
    limits : sequence of str
        Limits that must be > 0, ``inf`` meaning none.
    flags : sequence of str
        Options that must be bools.

    Raises
    ------
    ValueError
        Naming the first gain out of its range (:func:`validate_ranges`), then the first
        flag not a bool, positive gain not > 0 or limit that is 0.

    """
    validate_ranges(gains)
    units = {f.name: f.metadata.get('unit', '') for f in fields(gains)}
    for name in flags:
        value = getattr(gains, name)
        if not isinstance(value, (bool, np.bool_)):
            raise ValueError(f'{name} must be true or false (got {value!r})')
    for name in positive:
        value = getattr(gains, name)
        if not value > 0.0:
            raise ValueError(' '.join(w for w in (f'{name} must be > 0', units[name]) if w)
                             + f' (got {value})')
    for name in limits:
        if getattr(gains, name) == 0.0:
            raise ValueError(' '.join(w for w in (f'{name} must be > 0', units[name]) if w)
                             + ' (use inf for none)')


def require_finite(**values):
    """Raise InvalidMeasurement naming the first non-finite input."""
    for name, value in values.items():
        if not np.isfinite(value):
            raise InvalidMeasurement(f'{name} is not finite ({value})')


def check_sample_time(sample_time):
    """Return ``sample_time`` as float, or raise ValueError if it is not finite and > 0."""
    if isinstance(sample_time, bool) or not (
            isinstance(sample_time, (int, float)) and math.isfinite(sample_time)
            and sample_time > 0.0):
        raise ValueError(f'sample_time must be > 0 s (got {sample_time})')
    return float(sample_time)


def invalid_input(name, value, bound, bound_name):
    """Return the InvalidMeasurement for an input that is not finite or beyond its bound."""
    if not math.isfinite(value):
        return InvalidMeasurement(f'{name} is not finite ({value})')
    return InvalidMeasurement(f'{name} {value:g} is beyond the plausibility bound '
                              f'{bound:g} (limits.{bound_name})')


def clip_with_conditional_integration(command, state, held_state, drive, limit):
    """
    Saturate a command at ``+-limit``, freezing the integration that would wind it up.

    The anti-windup of every integrating law: ``command(state)`` is the unsaturated output
    with the integrator(s) advanced this sample. If it is clipped and ``drive`` (the sign of
    the integrator's input) pushes it further into the limit, the integrator keeps its value
    (``held_state``, conditional integration) and the command is computed again from it.

    Returns
    -------
    effort : float
        The command clipped to ``+-limit``.
    unsaturated : float
        ``command`` of the state returned.
    saturated : bool
        Whether the command with the advanced state was clipped.
    state
        ``state`` or, when integration was frozen, ``held_state``.

    """
    unsaturated = command(state)
    effort = clip(unsaturated, -limit, limit)
    saturated = bool(effort != unsaturated)
    if saturated and drive * unsaturated > 0.0:
        state = held_state
        unsaturated = command(state)
        effort = clip(unsaturated, -limit, limit)
    return effort, unsaturated, saturated, state


def _bound_field(default, description, unit):
    return gain_field(default, description, unit, minimum=1e-300)


@dataclass(frozen=True)
class LawLimits:
    """
    Plausibility bounds on a law's inputs and the safety bound on its state (SI units).

    The same fields for every law (the joint controller declares them as ``limits.*``
    parameters). An input beyond its bound is rejected like NaN
    (:class:`InvalidMeasurement`); a law whose internal state or (unsaturated) output
    leaves ``+-max_state`` trips (zero effort, state reset, fault counted). All are finite
    and > 0. The defaults are 10^5 and more above the largest value any law sees in any
    run of the three studies (positions 4.2 rad, velocities 2.3 rad/s, reference
    accelerations 14 rad/s², strain-gauge torques 11.3 N·m, states and unsaturated
    outputs 2,808, the GPI's at the start of a trajectory); no run trips.
    """

    max_position: float = _bound_field(
        1e6, 'measured and reference positions beyond +-this are rejected', 'rad or m')
    max_velocity: float = _bound_field(
        1e6, 'measured and reference velocities beyond +-this are rejected', 'rad/s or m/s')
    max_acceleration: float = _bound_field(
        1e9, 'reference accelerations beyond +-this are rejected', 'rad/s² or m/s²')
    max_coupling_torque: float = _bound_field(
        1e6, 'strain-gauge (coupling) torques beyond +-this are rejected', 'N·m')
    max_state: float = _bound_field(
        1e12, 'a law whose internal state or unsaturated output leaves +-this outputs 0 '
        'and is reset', 'state units')

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, int) and not isinstance(value, bool):
                object.__setattr__(self, f.name, float(value))
        validate_ranges(self)

    def check_reference(self, positions, velocities=None, accelerations=None):
        """
        Raise ValueError unless every reference point is finite and within the bounds.

        For a node to refuse a whole reference message at receipt (arrays of any shape).
        """
        for what, values, bound, name in (
                ('position', positions, self.max_position, 'max_position'),
                ('velocity', velocities, self.max_velocity, 'max_velocity'),
                ('acceleration', accelerations, self.max_acceleration, 'max_acceleration')):
            if values is None:
                continue
            values = np.asarray(values, dtype=float)
            bad = ~(np.abs(values) <= bound)
            if np.any(bad):
                worst = values[bad].flat[0]
                raise ValueError(f'reference {what} {worst} is not finite or beyond the '
                                 f'plausibility bound {bound:g} (limits.{name})')


#: input name -> (read from the reference?, attribute, LawLimits field bounding it)
INPUTS = {
    'reference_position': (True, 'position', 'max_position'),
    'reference_velocity': (True, 'velocity', 'max_velocity'),
    'reference_acceleration': (True, 'acceleration', 'max_acceleration'),
    'measured_position': (False, 'position', 'max_position'),
    'measured_velocity': (False, 'velocity', 'max_velocity'),
    'coupling_torque': (False, 'coupling_torque', 'max_coupling_torque'),
}

_SAFE_OUTPUT = ControlOutput(effort=0.0, effort_unsaturated=0.0, saturated=False,
                             internals={}, fault=True)


class ControlLaw:
    """
    What every joint law shares: sample time, gains, limits and the safety checks.

    A subclass sets ``controller_type``, ``inputs`` (the names of :data:`INPUTS` its
    ``_update`` reads) and ``state_names``, and defines ``_update(reference,
    measurement) -> ControlOutput`` (the law itself, free to assume checked inputs),
    ``reset()``, ``_state_values()`` (the state as a tuple, ordered as ``state_names``)
    and ``set_state(state)``; ``_use_gains(gains)`` validates and stores gains (called
    by the constructor and :meth:`set_gains`' default).

    The constructor is every law's: ``Law(gains, sample_time, limits=None)``, each law's
    docstring naming its gains dataclass.

    Parameters
    ----------
    gains : dataclass
        The law's gains (its frozen gains dataclass, validated).
    sample_time : float
        Controller sample time Ts in s (> 0).
    limits : LawLimits, optional
        Input plausibility and state bounds (default ``LawLimits()``).

    """

    controller_type = ''
    uses_coupling_torque = False
    inputs = ('reference_position', 'reference_velocity', 'reference_acceleration',
              'measured_position', 'measured_velocity')
    state_names = ()

    def __init__(self, gains, sample_time: float, limits: Optional[LawLimits] = None):
        self._ts = check_sample_time(sample_time)
        self.set_limits(LawLimits() if limits is None else limits)
        self._fault_count = 0
        self._last_fault = None
        self._pending_fault = None
        self._use_gains(gains)
        self.reset()

    # ------------------------------------------------------------ gains, limits
    def _use_gains(self, gains):
        """Validate and store gains (a subclass adds its checks and derived values)."""
        self._gains = gains

    @property
    def gains(self):
        return self._gains

    @property
    def sample_time(self) -> float:
        return self._ts

    def set_gains(self, gains):
        """Change gains (a subclass keeps its state bumpless)."""
        self._use_gains(gains)

    def update_gains(self, **changes):
        """Return and apply gains with some fields replaced (validated)."""
        self.set_gains(replace(self._gains, **changes))
        return self._gains

    @property
    def limits(self) -> LawLimits:
        """LawLimits: the input plausibility and state bounds in use."""
        return self._limits

    def set_limits(self, limits: LawLimits):
        """Use other limits from the next sample on (the state is kept)."""
        if not isinstance(limits, LawLimits):
            raise ValueError(f'limits must be LawLimits (got {type(limits).__name__})')
        self._limits = limits
        self._checks = tuple(
            (name, reference, attribute, getattr(limits, bound), bound)
            for name, (reference, attribute, bound) in
            ((name, INPUTS[name]) for name in self.inputs))
        self._max_state = limits.max_state
        # The same checks by field index for the compiled pass (None without the extension;
        # it says "ask Python" for a bound that is not a float).
        self._plan = None if inputs_within is None else tuple(
            (reference, (ReferenceSample if reference else JointMeasurement)
             ._fields.index(attribute), bound)
            for _, reference, attribute, bound, _ in self._checks)

    # ------------------------------------------------------------------ faults
    @property
    def fault_count(self) -> int:
        """int: how many times the law tripped since it was built."""
        return self._fault_count

    @property
    def last_fault(self) -> Optional[str]:
        """Return what made the law trip last (None: it never tripped)."""
        return self._last_fault

    def take_fault_report(self) -> Optional[str]:
        """Return the report of a fault not yet taken (once), else None."""
        report, self._pending_fault = self._pending_fault, None
        return report

    def trip(self, why):
        """Declare a fault: reset the state, count and report it; return the safe output."""
        self._fault_count += 1
        self._last_fault = (f'{self.controller_type} tripped ({why}): command 0, state '
                            f'reset; {self._fault_count} fault(s) so far')
        self._pending_fault = self._last_fault
        self.reset()
        return _SAFE_OUTPUT

    # ------------------------------------------------------------------- state
    def state(self) -> np.ndarray:
        """Return the internal state, ordered as :attr:`state_names`."""
        return np.array(self._state_values(), dtype=float)

    def _state_within(self, bound):
        """Whether every state entry is finite and within ``+-bound``."""
        values = self._state_values()
        if all_within is not None and all_within(values, bound):
            return True  # exact floats, all within (else the loop answers)
        for value in values:
            if not -bound <= value <= bound:
                return False
        return True

    # ------------------------------------------------------------------ update
    def update(self, reference: ReferenceSample, measurement: JointMeasurement) -> ControlOutput:
        """
        Compute the command for one sample, checked.

        Returns
        -------
        ControlOutput
            The law's output, or the safe one (zero effort, ``fault`` set) if the law's
            output or state left ``limits.max_state`` or went non-finite (it is reset).

        Raises
        ------
        InvalidMeasurement
            If an input the law uses is not finite or beyond its plausibility bound; the
            state is then left unchanged.

        """
        # One compiled pass where every input is an exact float within its bound (a tenth of
        # the loop's time); else the loop, which raises naming the input.
        if self._plan is None or not inputs_within(reference, measurement, self._plan,
                                                   ReferenceSample, JointMeasurement):
            for name, from_reference, attribute, bound, bound_name in self._checks:
                value = getattr(reference if from_reference else measurement, attribute)
                if not -bound <= value <= bound:  # False for NaN too
                    raise invalid_input(name, value, bound, bound_name)
        try:
            out = self._update(reference, measurement)
        except ArithmeticError as exc:  # e.g. OverflowError of a power
            return self.trip(f'{type(exc).__name__}: {exc}')
        bound = self._max_state
        if not (-bound <= out.effort_unsaturated <= bound and -bound <= out.effort <= bound):
            return self.trip(f'output {out.effort_unsaturated:g} beyond limits.max_state '
                             f'{bound:g}')
        if not self._state_within(bound):
            return self.trip(f'state beyond limits.max_state {bound:g}')
        return out
