"""
Position PI and pure integral joint controllers (no ROS): the flexible-arm baselines.

Both act on the joint's own position sensor only (for the flexible arm: the motor
encoder, no strain gauge, no velocity), the classical joint servo that ignores the link's
flexibility. The paper compares its GPI with "an integral controller" and "a PI
controller" without defining them further; docs/flexible_arm.md says how they are tuned.
The same :class:`PositionPi` is the CMM study's PI (SPEC S3).

Discretization (sample time ``Ts``), the integral by forward accumulation of the current
error (backward Euler of ``dI/dt = ki e``, so ``u_k`` uses ``e_k``)::

    e_k = r_k - y_k
    I_k = I_{k-1} + ki * Ts * e_k
    u_k = kp * e_k + I_k            (PositionPi)
    u_k = I_k - kpm * y_k           (IntegralController; kpm = 0: pure integral)

The command is saturated at +-``output_limit``; anti-windup by conditional integration:
while the command is saturated and ``e_k`` has the sign that drives it further into the
limit, ``I`` keeps its previous value. Optional ``velocity_feedforward`` /
``acceleration_feedforward`` add ``kv * r'`` and ``ka * r''`` of the reference (default 0).
"""

from dataclasses import dataclass
import math

from flexarm_control.controllers.base import (
    check_gains, clip_with_conditional_integration, ControlLaw, control_output,
    ControlOutput, gain_field, JointMeasurement, ReferenceSample)


@dataclass(frozen=True)
class PositionPiGains:
    """
    Gains of :class:`PositionPi`; the command unit is the plant's (N·m or V).

    Units are given per rad of position error; for a linear axis read m for rad.
    """

    kp: float = gain_field(1.0, 'proportional gain: command per position error', 'unit/rad')
    ki: float = gain_field(
        0.0, 'integral gain: command per integrated position error', 'unit/(rad·s)')
    output_limit: float = gain_field(math.inf, 'saturation of the command', 'unit')
    velocity_feedforward: float = gain_field(
        0.0, 'command per reference velocity', 'unit·s/rad')
    acceleration_feedforward: float = gain_field(
        0.0, 'command per reference acceleration', 'unit·s²/rad')

    def __post_init__(self):
        check_gains(self, limits=('output_limit',))


@dataclass(frozen=True)
class IntegralGains:
    """
    Gains of :class:`IntegralController`; the command unit is the plant's (N·m or V).

    ``measurement_feedback`` > 0 turns the pure integral law into the I-P servo (the error
    enters only through the integrator, the proportional term acts on the measurement).
    """

    ki: float = gain_field(
        1.0, 'integral gain: command per integrated position error', 'unit/(rad·s)')
    output_limit: float = gain_field(math.inf, 'saturation of the command', 'unit')
    measurement_feedback: float = gain_field(
        0.0, 'proportional gain on the measured position (0: pure integral)', 'unit/rad')

    def __post_init__(self):
        check_gains(self, limits=('output_limit',))


class _IntegratingLaw(ControlLaw):
    """
    Shared state handling of the PI and I laws (integral of the position error).

    :meth:`set_gains` is bumpless: the integral term keeps its value (it is in output
    units).
    """

    state_names = ('integral',)

    def reset(self):
        """Forget the integral."""
        self._integral = 0.0
        self._started = False

    def _state_values(self):
        return (self._integral,)

    def set_state(self, state):
        """Set the internal state (ordered as :attr:`state_names`)."""
        (self._integral,) = (float(x) for x in state)
        self._started = True

    def _output(self, error, static):
        """Saturate ``static + I`` with conditional integration of ``ki Ts error``."""
        g = self._gains
        integral = self._integral + g.ki * self._ts * error
        effort, unsaturated, saturated, integral = clip_with_conditional_integration(
            lambda i: static + i, integral, self._integral, error, g.output_limit)
        self._integral = integral
        return effort, unsaturated, saturated, integral


class PositionPi(_IntegratingLaw):
    """
    Position PI with optional reference feed-forward, for one joint.

    Gains: :class:`PositionPiGains`; constructor parameters as for ``ControlLaw``.
    """

    controller_type = 'pi'
    inputs = ('reference_position', 'reference_velocity', 'reference_acceleration',
              'measured_position')

    def _update(self, reference: ReferenceSample,
                measurement: JointMeasurement) -> ControlOutput:
        """Compute the command for one sample (inputs checked by ``update``)."""
        g = self._gains
        error = reference.position - measurement.position
        static = (g.kp * error + g.velocity_feedforward * reference.velocity
                  + g.acceleration_feedforward * reference.acceleration)
        effort, unsaturated, saturated, integral = self._output(error, static)
        return control_output(effort, unsaturated, saturated, {
            'error': error, 'proportional_term': g.kp * error, 'integral_term': integral})


class IntegralController(_IntegratingLaw):
    """
    Pure integral position controller ``u = ki * integral(e)``, for one joint.

    With ``measurement_feedback = kpm > 0`` it is the I-P servo ``u = ki integral(e) - kpm
    y``. The pure integral law (``kpm = 0``) on a position servo ``A/(s (s + B))`` is
    unstable for every ``ki > 0`` (``s^3 + B s^2 + A ki`` lacks the ``s`` term), and so it is
    on the flexible arm (the ``s`` coefficient of its closed loop is zero as well); the I-P
    form has the PI's closed-loop poles without the PI's zero (docs/flexible_arm.md).

    Gains: :class:`IntegralGains`; constructor parameters as for ``ControlLaw``.
    """

    controller_type = 'integral'
    inputs = ('reference_position', 'measured_position')

    def _update(self, reference: ReferenceSample,
                measurement: JointMeasurement) -> ControlOutput:
        """Compute the command for one sample (inputs checked by ``update``)."""
        g = self._gains
        position = measurement.position
        if not self._started:
            # Bumpless start of the I-P form: -kpm*y is balanced by the integral at the
            # first sample, so the command starts at 0 wherever the joint is.
            self._integral = g.measurement_feedback * position
            self._started = True
        error = reference.position - position
        static = -g.measurement_feedback * position
        effort, unsaturated, saturated, integral = self._output(error, static)
        return control_output(effort, unsaturated, saturated, {
            'error': error, 'integral_term': integral, 'measurement_term': static})
