"""
Two-stage GPI controller of the one-link flexible arm (SPEC S1), discrete time, no ROS.

Measured: the motor encoder angle ``theta_m`` and the strain-gauge coupling torque
``Gamma``. No velocity is measured or computed from measurements. Per sample:

1. tip reconstruction ``theta_t = theta_m - Gamma / c``;
2. flat motor reference from the tip reference ``theta_t*`` (position, velocity,
   acceleration of the trajectory): ``theta_m* = theta_t* + dd(theta_t*) / omega0^2`` and
   its two derivatives, which need ``theta_t*'''`` and ``theta_t*''''``;
3. outer compensator ``theta_m,ref = theta_m* + (gamma1 s + gamma0)/(s + gamma2)
   (theta_t - theta_t*)``;
4. inner GPI ``u_c = u_c* + (beta2 s^2 + beta1 s + beta0)/(s (s + beta3)) (theta_m,ref -
   theta_m)`` with the feed-forward ``u_c* = dd(theta_m*)/A + (B/A) d(theta_m*)``;
5. decoupling ``u = u_c + Gamma / (k n)``, saturation to +-``output_limit``.

The gains come from :func:`flexarm_control.design.gpi_design.gpi_design` (pole placement).

Discretization (sample time ``Ts``):

* Both compensators are split into parallel form, ``(g1 s + g0)/(s + g2) = g1 + (g0 -
  g1 g2)/(s + g2)`` and ``(b2 s^2 + b1 s + b0)/(s (s + b3)) = b2 + R1/s + R2/(s + b3)`` with
  ``R1 = b0/b3``, ``R2 = b1 - b2 b3 - R1``, and each part is discretized with Tustin
  (bilinear, ``s = 2/Ts (z-1)/(z+1)``). Tustin maps the stable left half plane into the unit
  disc (a stable design stays stable for every Ts), keeps the integrator an exact
  trapezoidal integrator (so the constant-disturbance rejection the GPI was designed for is
  kept), and keeps the biproper compensators' direct feed-through: the command of sample k
  uses the measurement of sample k, as the ZOH plant in lockstep expects. At Ts = 1 ms the
  frequency warping at the fastest compensator pole (364.85 rad/s) is 1 % and at the
  design poles below 0.1 %. The split form is the same filter as the bilinear transform of
  the whole transfer function (tested against scipy.signal.cont2discrete) but exposes the
  integrator state for the anti-windup.
* Anti-windup: conditional integration. When the command saturates and the integrator
  increment has the sign that drives it further into the limit, the increment is dropped.
* ``theta_t*'''`` and ``theta_t*''''`` come from backward differences of the sampled
  reference acceleration (reference only, never of a measurement), second-order
  accurate: ``j_k = (3 a_k - 4 a_{k-1} + a_{k-2}) / (2 Ts)`` and ``s_k = (2 a_k - 5 a_{k-1}
  + 4 a_{k-2} - a_{k-3}) / Ts^2``. Before the fourth sample the missing history is the first
  acceleration (a reference that starts at rest gives zero). The law must therefore be
  updated once per sample, which the lockstep simulator and the node guarantee.
"""

from dataclasses import dataclass
import math

import numpy as np

from flexarm_control.controllers.base import (
    check_gains, clip_with_conditional_integration, ControlLaw, control_output,
    ControlOutput, gain_field, JointMeasurement, ReferenceSample)
from flexarm_control.design.gpi_design import gpi_design


@dataclass(frozen=True)
class TwoStageGpiGains:
    """
    Estimates, design poles and options of :class:`TwoStageGpi` (SI units, output in V).

    Defaults: the paper's estimates, the poles its printed controllers correspond to
    (a = 10, p = 95; see docs/flexible_arm.md), the link stiffness and the decoupling gain
    ``1/(k n)`` of the nominal arm.
    """

    motor_gain: float = gain_field(
        61.14, 'estimate of A = k/J in the motor model A/(s (s + B))', 'rad/(V·s²)')
    motor_pole: float = gain_field(
        15.15, 'estimate of B = V/J in the motor model A/(s (s + B))', '1/s')
    omega0: float = gain_field(
        9.0, 'estimate of the link natural frequency sqrt(c/(m L^2))', 'rad/s')
    outer_pole: float = gain_field(
        10.0, 'outer (link) loop: triple closed-loop pole at -a', 'rad/s')
    inner_pole: float = gain_field(
        95.0, 'inner (motor) loop: quadruple closed-loop pole at -p', 'rad/s')
    stiffness: float = gain_field(
        1.584, 'link stiffness c for the tip reconstruction theta_m - Gamma/c', 'N·m/rad')
    decoupling_gain: float = gain_field(
        1.0 / (0.21 * 50.0), '1/(k n): volts added per N·m of coupling torque (0: off)',
        'V/(N·m)')
    feedforward_scale: float = gain_field(
        1.0, 'scale of the feed-forward u_c* (1: as designed, 0: off)', '1', maximum=1.0)
    output_limit: float = gain_field(2.0, 'saturation of the motor voltage (inf: none)', 'V',
                                     allow_infinite=True)

    def __post_init__(self):
        check_gains(self, positive=('motor_gain', 'omega0', 'outer_pole', 'inner_pole',
                                    'stiffness', 'output_limit'))
        if 4.0 * self.inner_pole <= self.motor_pole:
            raise ValueError(f'inner_pole must be > motor_pole/4 = {self.motor_pole / 4.0} '
                             f'rad/s (got {self.inner_pole})')

    def design(self):
        """Return the :class:`~flexarm_control.design.gpi_design.GpiDesign` of these gains."""
        return gpi_design(self.motor_gain, self.motor_pole, self.omega0, self.outer_pole,
                          self.inner_pole)


def _tustin_lag(pole, ts):
    """Coefficients ``(alpha, beta)`` of Tustin's ``1/(s + pole)``: x = alpha x + beta (e + e')."""
    half = 0.5 * pole * ts
    return (1.0 - half) / (1.0 + half), 0.5 * ts / (1.0 + half)


class TwoStageGpi(ControlLaw):
    """
    Two-stage GPI tip-position controller for one flexible joint.

    Gains: :class:`TwoStageGpiGains`; constructor parameters as for ``ControlLaw``.

    Notes
    -----
    ``update`` takes the tip reference (``ReferenceSample`` of the tip angle) and the
    joint's measurement with ``position`` = encoder angle and ``coupling_torque`` = Gamma.

    """

    controller_type = 'two_stage_gpi'
    uses_coupling_torque = True
    inputs = ('reference_position', 'reference_velocity', 'reference_acceleration',
              'measured_position', 'coupling_torque')
    state_names = ('outer_lag', 'outer_previous_error', 'integral', 'inner_lag',
                   'inner_previous_error', 'acceleration_1', 'acceleration_2',
                   'acceleration_3')

    def _use_gains(self, gains):
        d = gains.design()
        ts = self._ts
        self._gains = gains
        self._design = d
        self._w2 = gains.omega0 ** 2
        self._ff_acc, self._ff_vel = d.feedforward
        self._g1 = d.gamma1
        self._go = d.gamma0 - d.gamma1 * d.gamma2
        self._ao, self._bo = _tustin_lag(d.gamma2, ts)
        self._b2 = d.beta2
        self._r1 = d.beta0 / d.beta3
        self._r2 = d.beta1 - d.beta2 * d.beta3 - self._r1
        self._ai, self._bi = _tustin_lag(d.beta3, ts)

    @property
    def design(self):
        """GpiDesign: the continuous-time coefficients in use."""
        return self._design

    def set_gains(self, gains: TwoStageGpiGains):
        """Redesign from new gains; the integral keeps the voltage it contributes."""
        old_r1 = self._r1
        self._use_gains(gains)
        self._integral *= old_r1 / self._r1

    def reset(self):
        """Forget all history (controller at rest, no reference history)."""
        self._outer_lag = 0.0
        self._outer_prev = 0.0
        self._integral = 0.0
        self._inner_lag = 0.0
        self._inner_prev = 0.0
        self._acc_history = None  # (a_{k-1}, a_{k-2}, a_{k-3}) once started

    def state(self) -> np.ndarray:
        """Return the internal state, ordered as :attr:`state_names` (NaN: no history)."""
        values = self._state_values()
        return np.array(values + (math.nan,) * (len(self.state_names) - len(values)))

    def _state_values(self):
        values = (self._outer_lag, self._outer_prev, self._integral, self._inner_lag,
                  self._inner_prev)
        return values if self._acc_history is None else values + self._acc_history

    def set_state(self, state):
        """Set the internal state (ordered as :attr:`state_names`)."""
        values = [float(x) for x in state]
        (self._outer_lag, self._outer_prev, self._integral, self._inner_lag,
         self._inner_prev) = values[:5]
        hist = tuple(values[5:8])
        self._acc_history = None if any(math.isnan(v) for v in hist) else hist

    def _reference_derivatives(self, acceleration):
        """Return the reference jerk and snap from the acceleration history."""
        a0 = acceleration
        if self._acc_history is None:
            self._acc_history = (a0, a0, a0)
        a1, a2, a3 = self._acc_history
        ts = self._ts
        jerk = (3.0 * a0 - 4.0 * a1 + a2) / (2.0 * ts)
        snap = (2.0 * a0 - 5.0 * a1 + 4.0 * a2 - a3) / (ts * ts)
        return jerk, snap

    def _update(self, reference: ReferenceSample,
                measurement: JointMeasurement) -> ControlOutput:
        """
        Compute the motor voltage for one sample (inputs checked by ``update``).

        Parameters
        ----------
        reference : ReferenceSample
            Tip reference ``theta_t*`` with its velocity and acceleration.
        measurement : JointMeasurement
            ``position``: encoder angle theta_m; ``coupling_torque``: Gamma. The velocity
            and effort fields are not used.

        Returns
        -------
        ControlOutput
            The saturated voltage and internals (tip estimate, flat and outer-loop motor
            references, u_c, feed-forward, decoupling, integral term, reference jerk/snap).

        """
        g = self._gains
        theta_m = measurement.position
        gamma = measurement.coupling_torque
        theta_tip = theta_m - gamma / g.stiffness

        acc = reference.acceleration
        jerk, snap = self._reference_derivatives(acc)
        w2 = self._w2
        theta_m_flat = reference.position + acc / w2
        omega_m_flat = reference.velocity + jerk / w2
        alpha_m_flat = acc + snap / w2

        # Outer compensator on the reconstructed tip error (sign: theta_t - theta_t*).
        outer_error = theta_tip - reference.position
        outer_lag = self._ao * self._outer_lag + self._bo * (outer_error + self._outer_prev)
        theta_m_ref = theta_m_flat + self._g1 * outer_error + self._go * outer_lag

        # Inner GPI on the motor error, feed-forward of the flat reference.
        inner_error = theta_m_ref - theta_m
        increment = 0.5 * self._ts * (inner_error + self._inner_prev)
        integral = self._integral + increment
        inner_lag = self._ai * self._inner_lag + self._bi * (inner_error + self._inner_prev)
        feedforward = g.feedforward_scale * (self._ff_acc * alpha_m_flat
                                             + self._ff_vel * omega_m_flat)
        decoupling = g.decoupling_gain * gamma
        feedback = self._b2 * inner_error + self._r2 * inner_lag
        r1 = self._r1
        effort, unsaturated, saturated, integral = clip_with_conditional_integration(
            lambda i: feedforward + feedback + r1 * i + decoupling,  # u_c + decoupling
            integral, self._integral, increment, g.output_limit)
        uc = feedforward + feedback + r1 * integral

        self._outer_lag = outer_lag
        self._outer_prev = outer_error
        self._integral = integral
        self._inner_lag = inner_lag
        self._inner_prev = inner_error
        a1, a2, _ = self._acc_history
        self._acc_history = (acc, a1, a2)
        return control_output(effort, unsaturated, saturated, {
            'theta_tip_estimate': theta_tip, 'tip_error': reference.position - theta_tip,
            'theta_m_flat': theta_m_flat, 'theta_m_ref': theta_m_ref, 'uc': uc,
            'feedforward': feedforward, 'decoupling': decoupling,
            'integral_term': self._r1 * integral, 'reference_jerk': jerk,
            'reference_snap': snap})
