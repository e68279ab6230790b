"""
Friction model from constant-velocity runs, and its compensation added to any law (no ROS).

SPEC S2 (Jatta et al., section 5): the friction torque is measured at several constant
velocities and interpolated by a polynomial; the torque predicted from the measured velocity
is added to the control law. The model here is a polynomial in the speed with the sign of
the velocity, one polynomial per direction (equal for a symmetric model)::

    tau_f(v) =  P+(|v|)   for v >=  dead_band,   P+(s) = a0 + a1*s + ... + an*s^n
    tau_f(v) = -P-(|v|)   for v <= -dead_band
    tau_f(v) = v/dead_band * P(dead_band)      inside the dead band (P of v's side)

``a0`` is the Coulomb level and the higher terms the viscous part. Inside the dead band the
sign is replaced by a line through zero, so tacho noise around standstill does not switch
the compensation by ``+-2*a0`` every sample. The polynomial is evaluated at the speed clamped
to the fitted range ``[v_min, v_max]``: polynomials extrapolate badly, and below ``v_min``
(the Stribeck region, usually not measurable at constant speed) the lowest measured level is
the honest estimate.

Identification (the experiment is run on the rig; see ``docs/controllers.md``):
:func:`fit_friction` fits the coefficients by linear least squares to (velocity, torque)
samples of steady runs. :meth:`FrictionModel.save` / :meth:`FrictionModel.load` keep the
model with its data in YAML.
"""

from dataclasses import dataclass, field
import math
from typing import Dict, Optional, Tuple

import numpy as np
import yaml

from flexarm_control.config_files import yaml_loader
from flexarm_control.controllers.base import (
    clip, ControlLaw, control_output, ControlOutput, invalid_input, JointMeasurement,
    ReferenceSample)

FORM = 'tau = sign(v) * sum_i a_i * |v|^i (a_i per direction), linear inside the dead band'


def _coefficients(value, name):
    coeffs = tuple(float(c) for c in value)
    if not coeffs or not all(math.isfinite(c) for c in coeffs):
        raise ValueError(f'{name} must be a non-empty sequence of finite numbers '
                         f'(got {value!r})')
    return coeffs


@dataclass(frozen=True)
class FrictionModel:
    """
    Friction torque as a signed polynomial of the velocity.

    Parameters
    ----------
    coefficients : tuple of float
        ``a0 .. an`` of ``P+`` (N·m, N·m·s/rad, ...), lowest order first.
    negative_coefficients : tuple of float, optional
        ``P-`` for negative velocities (same length); None: symmetric (``P- = P+``).
    velocity_range : tuple of float
        ``(v_min, v_max)`` speeds (rad/s, ``0 <= v_min < v_max``) the fit is valid for.
    dead_band : float
        Speed (rad/s, > 0) below which the sign is replaced by a line through zero.
    units : dict
        ``{'velocity': ..., 'torque': ...}`` (for the YAML file and reports).
    data_velocity, data_torque : tuple of float
        The samples it was fitted to (kept with the model; may be empty).
    residual_rms : float
        RMS of the fit residual over those samples (nan if unknown).

    """

    coefficients: Tuple[float, ...]
    negative_coefficients: Optional[Tuple[float, ...]] = None
    velocity_range: Tuple[float, float] = (0.0, math.inf)
    dead_band: float = 0.01
    units: Dict[str, str] = field(
        default_factory=lambda: {'velocity': 'rad/s', 'torque': 'N·m'})
    data_velocity: Tuple[float, ...] = ()
    data_torque: Tuple[float, ...] = ()
    residual_rms: float = math.nan

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, 'coefficients', _coefficients(self.coefficients, 'coefficients'))
        if self.negative_coefficients is not None:
            neg = _coefficients(self.negative_coefficients, 'negative_coefficients')
            if len(neg) != len(self.coefficients):
                raise ValueError('negative_coefficients must have as many terms as '
                                 f'coefficients ({len(self.coefficients)}, got {len(neg)})')
            set_(self, 'negative_coefficients', neg)
        lo, hi = (float(v) for v in self.velocity_range)
        if not (0.0 <= lo < hi) or math.isnan(hi):
            raise ValueError(f'velocity_range must be (v_min, v_max) with 0 <= v_min < v_max '
                             f'rad/s (got {self.velocity_range!r})')
        set_(self, 'velocity_range', (lo, hi))
        if not (math.isfinite(self.dead_band) and self.dead_band > 0.0):
            raise ValueError(f'dead_band must be > 0 rad/s (got {self.dead_band!r})')
        set_(self, 'dead_band', float(self.dead_band))
        v = tuple(float(x) for x in self.data_velocity)
        t = tuple(float(x) for x in self.data_torque)
        if len(v) != len(t):
            raise ValueError(f'data_velocity and data_torque must have the same length '
                             f'({len(v)} and {len(t)})')
        set_(self, 'data_velocity', v)
        set_(self, 'data_torque', t)
        set_(self, 'units', dict(self.units))
        # The dead-band edge torque of each direction, for the scalar path of predict.
        set_(self, '_edge', (float(self._polynomial(np.float64(self.dead_band), False)),
                             float(self._polynomial(np.float64(self.dead_band), True))))

    @property
    def degree(self) -> int:
        """int: degree n of the polynomials."""
        return len(self.coefficients) - 1

    @property
    def symmetric(self) -> bool:
        """bool: whether both directions share one polynomial."""
        return self.negative_coefficients is None

    def _polynomial(self, speed, negative):
        coeffs = self.negative_coefficients if (negative and not self.symmetric) \
            else self.coefficients
        lo, hi = self.velocity_range
        s = np.clip(speed, lo, hi)
        # Horner, highest order first.
        total = np.zeros_like(s)
        for c in reversed(coeffs):
            total = total * s + c
        return total

    def _polynomial_scalar(self, speed, negative):
        """Return ``_polynomial`` of one float: the same operations, without numpy."""
        coeffs = self.negative_coefficients if (negative and not self.symmetric) \
            else self.coefficients
        lo, hi = self.velocity_range
        s = clip(speed, lo, hi)
        total = 0.0
        for c in reversed(coeffs):
            total = total * s + c
        return total

    def predict_scalar(self, velocity):
        """Return :meth:`predict` of one finite float (bit for bit), without numpy."""
        speed = abs(velocity)
        negative = velocity < 0.0
        if speed >= self.dead_band:
            torque = self._polynomial_scalar(speed, negative)
            return -torque if negative else torque
        return velocity / self.dead_band * self._edge[negative]

    def predict(self, velocity):
        """
        Friction torque the drive must add to cancel friction at ``velocity``.

        Parameters
        ----------
        velocity : float or array_like
            Velocity in rad/s (finite).

        Returns
        -------
        float or numpy.ndarray
            Torque in N·m with the sign of the velocity (a float for a scalar input).

        """
        v = np.asarray(velocity, dtype=float)
        speed = np.abs(v)
        negative = v < 0.0
        outside = np.sign(v) * np.where(
            negative, self._polynomial(speed, True), self._polynomial(speed, False))
        band_edge = np.where(negative, self._polynomial(np.full_like(v, self.dead_band), True),
                             self._polynomial(np.full_like(v, self.dead_band), False))
        inside = v / self.dead_band * band_edge
        tau = np.where(speed >= self.dead_band, outside, inside)
        return float(tau) if tau.ndim == 0 else tau

    # ------------------------------------------------------------------ file
    def to_dict(self):
        """Return the model as a plain mapping (the YAML document's ``friction_model``)."""
        return {
            'form': FORM,
            'degree': self.degree,
            'symmetric': self.symmetric,
            'coefficients': list(self.coefficients),
            'negative_coefficients': (None if self.symmetric
                                      else list(self.negative_coefficients)),
            'velocity_range': list(self.velocity_range),
            'dead_band': self.dead_band,
            'units': dict(self.units),
            'residual_rms': self.residual_rms,
            'data': {'velocity': list(self.data_velocity), 'torque': list(self.data_torque)},
        }

    @classmethod
    def from_dict(cls, d):
        """
        Build a model from :meth:`to_dict`'s mapping.

        Raises
        ------
        ValueError
            On a missing or invalid entry (the message names it).

        """
        if not isinstance(d, dict):
            raise ValueError(f'friction_model must be a mapping (got {type(d).__name__})')
        try:
            coefficients = d['coefficients']
        except KeyError:
            raise ValueError('friction_model.coefficients is missing') from None
        if 'degree' in d and d['degree'] != len(coefficients) - 1:
            raise ValueError(f"friction_model.degree {d['degree']} does not match "
                             f'{len(coefficients)} coefficients')
        data = d.get('data') or {}
        residual = d.get('residual_rms')
        return cls(
            coefficients=coefficients,
            negative_coefficients=d.get('negative_coefficients'),
            velocity_range=tuple(d.get('velocity_range', (0.0, math.inf))),
            dead_band=float(d.get('dead_band', 0.01)),
            units=d.get('units') or {'velocity': 'rad/s', 'torque': 'N·m'},
            data_velocity=data.get('velocity') or (),
            data_torque=data.get('torque') or (),
            residual_rms=math.nan if residual is None else float(residual))

    def save(self, path):
        """Write the model (coefficients, range, units and data) to a YAML file."""
        doc = {'friction_model': self.to_dict()}
        # inf/nan are YAML's .inf/.nan; safe_dump writes and safe_load reads them.
        with open(path, 'w', encoding='utf-8') as stream:
            yaml.safe_dump(doc, stream, sort_keys=False, allow_unicode=True)

    @classmethod
    def load(cls, path):
        """
        Read a model written by :meth:`save`.

        Raises
        ------
        ValueError
            If the file has no valid ``friction_model`` mapping.
        OSError
            If the file cannot be read.

        """
        with open(path, 'r', encoding='utf-8') as stream:
            doc = yaml.load(stream, Loader=yaml_loader())
        if not isinstance(doc, dict) or 'friction_model' not in doc:
            raise ValueError(f'{path}: no friction_model mapping')
        try:
            return cls.from_dict(doc['friction_model'])
        except (TypeError, ValueError) as exc:
            raise ValueError(f'{path}: {exc}') from None


def _design_matrix(speed, degree):
    return np.vander(speed, degree + 1, increasing=True)


def fit_friction(velocities, torques, degree, symmetric=True, dead_band=0.01,
                 units=None) -> FrictionModel:
    """
    Fit a :class:`FrictionModel` by linear least squares.

    Samples at zero velocity are dropped (no direction). A symmetric model fits
    ``tau = sign(v)*P(|v|)`` to all samples; an asymmetric one fits ``P+`` to the positive
    and ``P-`` to the negative samples separately.

    Parameters
    ----------
    velocities, torques : array_like
        Steady-state velocity (rad/s) and drive torque (N·m) samples of equal length.
    degree : int
        Polynomial degree n >= 0.
    symmetric : bool
        One polynomial for both directions.
    dead_band : float
        Dead band of the returned model, rad/s.
    units : dict, optional
        Units to record (default rad/s and N·m).

    Returns
    -------
    FrictionModel
        With ``velocity_range`` the fitted speeds' span and the data attached.

    Raises
    ------
    ValueError
        On non-finite or mismatched data, or fewer distinct speeds than ``degree + 1``
        (per direction for an asymmetric fit).

    """
    if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)) or degree < 0:
        raise ValueError(f'degree must be an integer >= 0 (got {degree!r})')
    v = np.asarray(velocities, dtype=float).ravel()
    tau = np.asarray(torques, dtype=float).ravel()
    if v.shape != tau.shape:
        raise ValueError(f'velocities and torques must have the same length '
                         f'({v.size} and {tau.size})')
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(tau))):
        raise ValueError('velocities and torques must be finite')
    keep = v != 0.0
    v, tau = v[keep], tau[keep]
    speed = np.abs(v)

    def solve(s, y, what):
        if np.unique(s).size < degree + 1:
            raise ValueError(f'velocities: {what} needs at least {degree + 1} distinct speeds '
                             f'for degree {degree} (got {np.unique(s).size})')
        # Scale the speed to [0, 1] so the Vandermonde matrix is well conditioned.
        scale = float(np.max(s))
        coeffs, *_ = np.linalg.lstsq(_design_matrix(s / scale, degree), y, rcond=None)
        return tuple(coeffs / scale ** np.arange(degree + 1))

    if symmetric:
        positive = solve(speed, np.sign(v) * tau, 'the fit')
        negative = None
    else:
        positive = solve(speed[v > 0.0], tau[v > 0.0], 'the positive direction')
        negative = solve(speed[v < 0.0], -tau[v < 0.0], 'the negative direction')
    model = FrictionModel(
        coefficients=positive, negative_coefficients=negative,
        velocity_range=(float(np.min(speed)), float(np.max(speed))), dead_band=dead_band,
        units=units or {'velocity': 'rad/s', 'torque': 'N·m'},
        data_velocity=tuple(v), data_torque=tuple(tau))
    residual = tau - model.predict(v)
    object.__setattr__(model, 'residual_rms', float(np.sqrt(np.mean(residual ** 2))))
    return model


class FrictionCompensated:
    """
    Any control law plus the friction torque predicted from the measured velocity.

    Order of operations per sample: the wrapped law computes its (already saturated, and
    possibly output-filtered) effort ``u_law``; the compensation ``tau_f = predict(v)`` is
    added; the sum is saturated again at the wrapped law's ``output_limit`` (its gains'
    field; none if it has no such field). The compensation is a feed-forward torque, so it is
    added to what the law would command rather than inside the law's own saturation, whose
    anti-windup logic is the law's business; the re-saturation keeps the drive limit.
    ``effort_unsaturated`` is the law's unsaturated effort plus ``tau_f``. The internals are
    the law's, plus ``friction_compensation`` (``tau_f``) and ``law_effort`` (``u_law``).

    Parameters
    ----------
    law : ControlLaw
        A control law; its ``limits`` also bound the measured velocity, and its faults
        (``fault_count``, ``take_fault_report``, ...) are the wrapper's.
    model : FrictionModel
        The friction model.

    """

    def __init__(self, law, model: FrictionModel):
        if not isinstance(model, FrictionModel):
            raise ValueError(f'model must be a FrictionModel (got {type(model).__name__})')
        if not isinstance(law, ControlLaw):
            raise ValueError(f'law must be a ControlLaw (got {type(law).__name__})')
        self._law = law
        self._model = model

    @property
    def law(self):
        """Return the wrapped control law."""
        return self._law

    @property
    def model(self) -> FrictionModel:
        """FrictionModel: the friction model."""
        return self._model

    @property
    def uses_coupling_torque(self) -> bool:
        """bool: forwarded from the wrapped law."""
        return bool(getattr(self._law, 'uses_coupling_torque', False))

    @property
    def gains(self):
        """Return the wrapped law's gains."""
        return self._law.gains

    @property
    def output_limit(self) -> float:
        """float: saturation applied after adding the compensation (the law's limit)."""
        return float(getattr(self._law.gains, 'output_limit', math.inf))

    def set_gains(self, gains):
        """Forward to the wrapped law."""
        self._law.set_gains(gains)

    def __getattr__(self, name):
        # Everything else (sample_time, state, set_state, state_names, reset,
        # stability_report, update_gains, controller_type, limits, set_limits,
        # fault_count, take_fault_report, ...) is the wrapped law's.
        if name.startswith('_'):
            raise AttributeError(name)
        return getattr(self._law, name)

    def update(self, reference: ReferenceSample, measurement: JointMeasurement) -> ControlOutput:
        """
        Compute the wrapped law's effort plus the friction compensation for one sample.

        The measured velocity is checked against the wrapped law's ``limits`` like its own
        inputs. When the wrapped law trips (``fault``), or the sum leaves
        ``limits.max_state``, the safe output (zero effort) is returned unchanged.

        Raises
        ------
        InvalidMeasurement
            If the measured velocity (needed for the compensation) or any input the wrapped
            law checks is not finite or beyond its bound; the wrapped law's state is then
            unchanged.

        """
        velocity = measurement.velocity
        bound = self._law.limits.max_velocity
        if not -bound <= velocity <= bound:
            raise invalid_input('measured_velocity', velocity, bound, 'max_velocity')
        out = self._law.update(reference, measurement)
        if out.fault:
            return out
        compensation = self._model.predict_scalar(float(velocity))
        limit = self.output_limit
        total = out.effort + compensation
        unsaturated = out.effort_unsaturated + compensation
        bound = self._law.limits.max_state
        if not (-bound <= total <= bound and -bound <= unsaturated <= bound):
            return self._law.trip(f'output with friction compensation {unsaturated:g} '
                                  f'beyond limits.max_state {bound:g}')
        effort = clip(total, -limit, limit)
        internals = dict(out.internals)
        internals['friction_compensation'] = compensation
        internals['law_effort'] = out.effort
        return control_output(effort, unsaturated, bool(out.saturated or effort != total),
                              internals)
