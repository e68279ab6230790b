"""
Cascaded PID joint controller: velocity PI inside a position PD (no ROS).

The structure of the industrial drives in SPEC S2 (Jatta et al.): the outer loop turns the
position error into a velocity set-point through a PD whose derivative is low-pass filtered;
the inner loop is a PI on the velocity error (tachometer) producing the torque.

Discretization (sample time ``Ts``), chosen so that every term uses only the current
sample and the law is causal:

* filtered derivative of the position error, ``Tf*dd/dt + d = de/dt`` by backward Euler:
  ``d[k] = (Tf*d[k-1] + e[k] - e[k-1]) / (Tf + Ts)`` (``Tf = 0`` gives the plain difference);
* velocity-error integral by backward Euler: ``I[k] = I[k-1] + Ts*ev[k]``;
* output low-pass ``Tu*dy/dt + y = u`` by backward Euler.

Options an industrial user expects: velocity and acceleration feed-forward gains, a limit on
the integral term, a limit on the error that is integrated, output saturation with
anti-windup (conditional integration: the integral is frozen while the output is saturated
and the error would drive it further into saturation), and the output low-pass.
"""

from dataclasses import dataclass
import math

import numpy as np

from flexarm_control.controllers.base import (
    check_gains, clip, clip_with_conditional_integration, ControlLaw, control_output,
    ControlOutput, gain_field, JointMeasurement, ReferenceSample)


@dataclass(frozen=True)
class CascadedPidGains:
    """Gains and options of :class:`CascadedPid` (SI units, torque output in N·m)."""

    position_kp: float = gain_field(
        20.0, 'outer-loop proportional gain: velocity set-point per position error', '1/s')
    position_kd: float = gain_field(
        0.0, 'outer-loop derivative gain on the filtered position-error rate', '1')
    derivative_filter_time: float = gain_field(
        0.005, 'time constant of the low-pass on the position-error derivative', 's',
        maximum=10.0)
    velocity_kp: float = gain_field(
        5.0, 'inner-loop proportional gain: torque per velocity error', 'N·m·s/rad')
    velocity_ki: float = gain_field(
        100.0, 'inner-loop integral gain: torque per integrated velocity error', 'N·m/rad')
    velocity_feedforward: float = gain_field(
        1.0, 'gain on the reference velocity added to the velocity set-point', '1',
        maximum=10.0)
    acceleration_feedforward: float = gain_field(
        0.0, 'gain on the reference acceleration added to the torque', 'N·m·s²/rad')
    integral_limit: float = gain_field(
        math.inf, 'bound on |velocity_ki * integral| (anti-windup clamp)', 'N·m')
    max_integrated_error: float = gain_field(
        math.inf, 'velocity errors are clipped to this before being integrated', 'rad/s')
    output_limit: float = gain_field(
        math.inf, 'saturation of the torque command', 'N·m')
    output_filter_time: float = gain_field(
        0.0, 'time constant of the output low-pass (0: off)', 's', maximum=10.0)

    def __post_init__(self):
        check_gains(self, limits=('integral_limit', 'output_limit'))


class CascadedPid(ControlLaw):
    """
    Velocity PI inside a position PD with filtered derivative, for one joint.

    Gains: :class:`CascadedPidGains`; constructor parameters as for ``ControlLaw``.
    """

    controller_type = 'cascaded_pid'
    state_names = ('previous_error', 'filtered_derivative', 'velocity_integral',
                   'output_filter')

    def set_gains(self, gains: CascadedPidGains):
        """Change gains bumplessly: the integral keeps the torque it contributes."""
        if self._gains.velocity_ki > 0.0 and gains.velocity_ki > 0.0:
            self._integral *= self._gains.velocity_ki / gains.velocity_ki
        self._gains = gains

    def reset(self):
        """Forget all history; the next sample starts without a derivative kick."""
        self._initialized = False
        self._previous_error = 0.0
        self._derivative = 0.0
        self._integral = 0.0
        self._output = 0.0

    def _state_values(self):
        return (self._previous_error, self._derivative, self._integral, self._output)

    def set_state(self, state):
        """Set the internal state (ordered as :attr:`state_names`); marks it initialized."""
        self._previous_error, self._derivative, self._integral, self._output = (
            float(x) for x in state)
        self._initialized = True

    def _update(self, reference: ReferenceSample,
                measurement: JointMeasurement) -> ControlOutput:
        """Compute the torque for one sample (inputs checked by ``update``)."""
        g, ts = self._gains, self._ts
        error = reference.position - measurement.position
        previous = error if not self._initialized else self._previous_error
        tf = g.derivative_filter_time
        derivative = (tf * self._derivative + (error - previous)) / (tf + ts)

        velocity_setpoint = (g.position_kp * error + g.position_kd * derivative
                             + g.velocity_feedforward * reference.velocity)
        velocity_error = velocity_setpoint - measurement.velocity
        integrated = clip(velocity_error, -g.max_integrated_error, g.max_integrated_error)
        integral = self._integral + ts * integrated
        if g.velocity_ki > 0.0 and math.isfinite(g.integral_limit):
            bound = g.integral_limit / g.velocity_ki
            integral = clip(integral, -bound, bound)

        proportional = g.velocity_kp * velocity_error
        feedforward = g.acceleration_feedforward * reference.acceleration
        effort, unsaturated, saturated, integral = clip_with_conditional_integration(
            lambda i: proportional + g.velocity_ki * i + feedforward,
            integral, self._integral, integrated, g.output_limit)
        if g.output_filter_time > 0.0:
            effort = self._output + ts / (g.output_filter_time + ts) * (effort - self._output)

        self._initialized = True
        self._previous_error = error
        self._derivative = derivative
        self._integral = integral
        self._output = effort
        return control_output(effort, unsaturated, saturated, {
            'velocity_setpoint': velocity_setpoint, 'filtered_error_rate': derivative,
            'integral_term': g.velocity_ki * integral})


def cascade_characteristic_polynomial(inertia, gains: CascadedPidGains) -> np.ndarray:
    """
    Continuous closed-loop characteristic polynomial of the cascade on ``J*s^2``.

    With velocity measured exactly and the derivative filtered by ``1/(Tf*s + 1)``::

        J*Tf*s^4 + (J + Kv*Tf)*s^3 + (Kv*b + Ki*Tf)*s^2 + (Kv*Kp + Ki*b)*s + Ki*Kp,
        b = 1 + Kp*Tf + Kd

    Returns the coefficients, highest power first, normalized to a monic polynomial.
    """
    j, tf = float(inertia), gains.derivative_filter_time
    kp, kd, kv, ki = gains.position_kp, gains.position_kd, gains.velocity_kp, gains.velocity_ki
    b = 1.0 + kp * tf + kd
    coeffs = np.array([j * tf, j + kv * tf, kv * b + ki * tf, kv * kp + ki * b, ki * kp])
    if tf == 0.0:
        coeffs = coeffs[1:]
    return coeffs / coeffs[0]


def tune_cascaded_pid(inertia, poles, derivative_filter_time, **options) -> CascadedPidGains:
    """
    Place the cascade's four closed-loop poles on a rigid inertia (the tuning rule).

    The closed loop of :func:`cascade_characteristic_polynomial` is matched to
    ``prod(s - p_i)``. The ``s^3`` coefficient fixes ``Kv = J*(c3 - 1/Tf)``; eliminating
    ``Ki = A0/Kp`` and ``b`` leaves a cubic in ``Kp``::

        Kv^2*Kp^3 - A1*Kv*Kp^2 + A0*A2*Kp - A0^2*Tf = 0,   A_i = J*Tf*c_i,

    whose positive roots giving ``Kd >= 0`` and ``Ki > 0`` are admissible; the one with the
    smallest ``Kd`` is returned.

    Parameters
    ----------
    inertia : float
        Joint inertia J in kg·m² (the plant ``J*q'' = u``).
    poles : sequence of 4 complex
        Desired closed-loop poles in rad/s (left half plane, conjugate pairs).
    derivative_filter_time : float
        Tf in s; needs ``sum(-poles) > 1/Tf``.
    **options
        Other :class:`CascadedPidGains` fields (limits, feed-forward), passed through.

    Returns
    -------
    CascadedPidGains

    Raises
    ------
    ValueError
        If no admissible gains place the poles.

    """
    poles = np.asarray(poles, dtype=complex)
    if poles.shape != (4,) or np.any(poles.real >= 0.0):
        raise ValueError('poles must be 4 values in the open left half plane')
    j, tf = float(inertia), float(derivative_filter_time)
    if j <= 0.0 or tf <= 0.0:
        raise ValueError('inertia and derivative_filter_time must be > 0')
    c = np.real_if_close(np.poly(poles))
    if np.iscomplexobj(c):
        raise ValueError('complex poles must come in conjugate pairs')
    kv = j * (c[1] - 1.0 / tf)
    if kv <= 0.0:
        raise ValueError(f'poles too slow for derivative_filter_time={tf}: '
                         f'need sum(-poles) > 1/Tf = {1.0 / tf:g} rad/s')
    a2, a1, a0 = j * tf * c[2], j * tf * c[3], j * tf * c[4]
    candidates = []
    for kp in np.roots([kv * kv, -a1 * kv, a0 * a2, -a0 * a0 * tf]):
        if abs(kp.imag) > 1e-9 * abs(kp) or kp.real <= 0.0:
            continue
        kp = kp.real
        ki = a0 / kp
        kd = (a2 - ki * tf) / kv - 1.0 - kp * tf
        if ki > 0.0 and kd >= 0.0:
            candidates.append((kd, kp, ki))
    if not candidates:
        raise ValueError('no positive gains place these poles with this filter time')
    kd, kp, ki = min(candidates)
    return CascadedPidGains(position_kp=kp, position_kd=kd, derivative_filter_time=tf,
                            velocity_kp=kv, velocity_ki=ki, **options)
