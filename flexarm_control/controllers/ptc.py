"""
Feedback precision tracking controller (SPEC S3): a discrete transfer function on the error.

``u = Qc(z^-1) e`` with ``e = reference.position - measured position`` [m] and ``u`` the
drive voltage [V], implemented as the direct-form difference equation::

    u[k] = sum_{i=0}^{nb} b_i e[k-i] - sum_{j=1}^{na} a_j u[k-j]      (a_0 = 1)

The coefficients are the controller's numerator ``b`` and denominator ``a`` in ascending
powers of ``z^-1``, as designed by :func:`flexarm_control.design.ptc_design.design_ptc`
(``flexarm design ptc --plant cmm-rigid --yaml`` prints the gains block). The law is used
as published: no feed-forward, no velocity measurement. The output is saturated at
``output_limit``; the recursion uses the unsaturated output (the exact linear filter)
unless ``feed_back_saturated`` is set, which feeds the applied output back instead (the
standard anti-windup of a direct-form controller that contains an integrator).
"""

from dataclasses import dataclass, field
import math

import numpy as np

from flexarm_control.controllers.base import (
    clip, ControlLaw, control_output, ControlOutput, gain_field, JointMeasurement,
    ReferenceSample, validate_ranges)

#: Longest numerator/denominator accepted (a typo guard; PTC designs have < 10).
MAX_COEFFICIENTS = 64


def _coefficients(name, value):
    if isinstance(value, (str, bytes)) or not hasattr(value, '__len__') or len(value) == 0:
        raise ValueError(f'{name} must be a non-empty sequence of numbers (got {value!r})')
    if len(value) > MAX_COEFFICIENTS:
        raise ValueError(f'{name} must have at most {MAX_COEFFICIENTS} coefficients '
                         f'(got {len(value)})')
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                or not math.isfinite(float(v)):
            raise ValueError(f'{name} must contain finite numbers (got {value!r})')
        out.append(float(v))
    return tuple(out)


@dataclass(frozen=True)
class PrecisionTrackingGains:
    """
    Coefficients and limits of :class:`PrecisionTracking` (error in m, output in V).

    The default is the zero controller: configure ``numerator``/``denominator`` from a
    design (``flexarm design ptc --plant ... --yaml``).
    """

    numerator: tuple = field(default=(0.0,), metadata={
        'description': 'Qc numerator b_0, b_1, ... in ascending powers of z^-1',
        'unit': 'V/m'})
    denominator: tuple = field(default=(1.0,), metadata={
        'description': 'Qc denominator 1, a_1, ... in ascending powers of z^-1 (a_0 = 1; '
        'roots in the closed unit disc)', 'unit': '1'})
    output_limit: float = gain_field(math.inf, 'saturation of the voltage command', 'V')
    feed_back_saturated: bool = field(default=False, metadata={
        'description': 'recursion on the applied (saturated) output instead of the '
                       'unsaturated one (anti-windup)', 'unit': ''})

    def __post_init__(self):
        object.__setattr__(self, 'numerator', _coefficients('numerator', self.numerator))
        den = _coefficients('denominator', self.denominator)
        if den[0] != 1.0:
            raise ValueError(f'denominator must start with 1.0 (a_0 = 1; got {den[0]!r})')
        roots = np.roots(np.trim_zeros(np.asarray(den), 'b')) if len(den) > 1 else []
        if len(roots) and np.max(np.abs(roots)) > 1.0 + 1e-9:
            raise ValueError('denominator must have its roots in the closed unit disc '
                             f'(largest |root| {np.max(np.abs(roots)):.6g}): an unstable '
                             'controller')
        object.__setattr__(self, 'denominator', den)
        if not isinstance(self.feed_back_saturated, (bool, np.bool_)):
            raise ValueError(f'feed_back_saturated must be a bool (got '
                             f'{self.feed_back_saturated!r})')
        object.__setattr__(self, 'feed_back_saturated', bool(self.feed_back_saturated))
        validate_ranges(self)
        if self.output_limit == 0.0:
            raise ValueError('output_limit must be > 0 (use inf for none)')


class _History:
    """
    The last ``size`` values, newest first, as one contiguous array (a doubled ring).

    Pushing a value writes it twice (at ``start`` and ``start + size`` of a buffer of
    ``2 * size``) and moves ``start`` back by one, so ``values`` is always a contiguous
    view: the same array the dot products took before, without a copy per sample.
    """

    def __init__(self, size):
        self.size = size
        self._buffer = np.zeros(2 * size)
        self._start = 0
        self.values = self._buffer[:size]

    def push(self, value):
        """Make ``value`` the newest entry (the oldest drops out)."""
        start = (self._start or self.size) - 1
        self._buffer[start] = value
        self._buffer[start + self.size] = value
        self._start = start
        self.values = self._buffer[start:start + self.size]

    def assign(self, values):
        """Set all entries, newest first."""
        self._buffer[:self.size] = values
        self._buffer[self.size:] = values
        self._start = 0
        self.values = self._buffer[:self.size]


class PrecisionTracking(ControlLaw):
    """
    Feedback PTC ``u = Qc(z^-1) e`` of one axis.

    Gains: :class:`PrecisionTrackingGains` (valid for the sample time they were designed
    at); constructor parameters as for ``ControlLaw``.
    """

    controller_type = 'ptc'
    inputs = ('reference_position', 'measured_position')

    def _use_gains(self, gains):
        if not isinstance(gains, PrecisionTrackingGains):
            raise ValueError(f'gains must be PrecisionTrackingGains (got '
                             f'{type(gains).__name__})')
        self._gains = gains
        self._b = np.asarray(gains.numerator, dtype=float)
        self._a = np.asarray(gains.denominator[1:], dtype=float)

    @property
    def state_names(self):
        """Return the history entries ``e[k-1].., u[k-1]..`` as ordered by :meth:`state`."""
        return tuple([f'error_{i}' for i in range(1, self._b.size)]
                     + [f'output_{j}' for j in range(1, self._a.size + 1)])

    def reset(self):
        """Clear the error and output histories (the controller starts from rest)."""
        self._e = _History(self._b.size)       # e[k], e[k-1], ... (e[k] pushed in update)
        self._u = _History(self._a.size)       # u[k-1], u[k-2], ...
        self._newest = ()
        self._check_all = False

    def set_gains(self, gains: PrecisionTrackingGains):
        """Change the coefficients; histories are kept where the orders allow it."""
        old_e, old_u = self._e.values.copy(), self._u.values.copy()
        self._use_gains(gains)
        self.reset()
        for history, old in ((self._e, old_e), (self._u, old_u)):
            values = np.zeros(history.size)
            k = min(old.size, history.size)
            values[:k] = old[:k]
            history.assign(values)
        self._check_all = True

    def state(self) -> np.ndarray:
        """Return the histories ``(e[k-1], ..., u[k-1], ...)`` (see :attr:`state_names`)."""
        e = self._e.values
        return np.concatenate([e[:-1] if e.size > 1 else [], self._u.values])

    def _state_within(self, bound):
        # Every older entry was checked when it was the newest; after set_state or
        # set_gains all are checked once. NaN compares False, so it fails too.
        if self._check_all:
            self._check_all = False
            return bool(np.all(np.abs(self._e.values) <= bound)
                        and np.all(np.abs(self._u.values) <= bound))
        for value in self._newest:
            if not -bound <= value <= bound:
                return False
        return True

    def set_state(self, state):
        """Set the histories, ordered as :meth:`state` returns them."""
        state = np.asarray(state, dtype=float)
        ne = self._b.size - 1
        if state.shape != (ne + self._a.size,):
            raise ValueError(f'state must have {ne + self._a.size} entries')
        e = self._e.values.copy()
        if ne:
            e[:-1] = state[:ne]
        self._e.assign(e)
        self._u.assign(state[ne:])
        self._check_all = True

    def _update(self, reference: ReferenceSample,
                measurement: JointMeasurement) -> ControlOutput:
        """Compute the voltage for one sample (inputs checked by ``update``)."""
        error = reference.position - measurement.position
        self._e.push(error)
        # numpy's dot (BLAS) on the same arrays as before: its rounding, bit for bit
        # (ndarray.dot is the same dot as @, with less call overhead).
        unsaturated = float(self._b.dot(self._e.values) - self._a.dot(self._u.values))
        limit = self._gains.output_limit
        effort = clip(unsaturated, -limit, limit)
        saturated = effort != unsaturated
        if self._u.size:
            fed_back = effort if self._gains.feed_back_saturated else unsaturated
            self._u.push(fed_back)
            self._newest = (error, fed_back)
        else:
            self._newest = (error,)
        return control_output(effort, unsaturated, saturated, {'error': error})
