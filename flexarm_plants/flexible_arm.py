"""
One-link flexible arm driven by a geared DC motor: ROS-free plant model (SPEC S1).

A very light link with all its mass lumped at the tip is driven by a DC motor through a
reduction gear. Every angle is on the gear's output side (SI units)::

    mL2 * dd(theta_t) = c * (theta_m - theta_t)                        (link)
    k * u = J * dd(theta_m) + V * d(theta_m) + Tc + Gamma / n          (motor)
    Gamma = c * (theta_m - theta_t),   Tc = mu * sign(d(theta_m))

``theta_m`` is the motor (gear output) angle, ``theta_t`` the tip angle, ``u`` the motor
voltage after the +-``voltage_limit`` saturation, held constant over one sample (zero-order
hold). With ``A = k/J`` and ``B = V/J`` the decoupled motor is ``A / (s (s + B))`` and the
free link oscillates at ``omega0 = sqrt(c / mL2)``.

The motor equation is written as the group's papers write it: it is the motor-shaft
equation ``K u = Jm dd(n theta_m) + nu d(n theta_m) + Tc + Gamma / n`` with ``J = n Jm``
and ``V = n nu``. Multiplied by ``n`` it is Newton's law on the gear output with inertia
``n J``, so the stored energy is ``(n J wm^2 + mL2 wt^2 + c (theta_m - theta_t)^2) / 2``
(:meth:`FlexibleArm.energy`) and the voltage does the work ``n k u wm``.

Coulomb friction is the set-valued ``sign``: while the motor sticks (zero velocity) the
friction torque balances the rest of the motor torque up to ``mu`` (static friction =
Coulomb level, no Stribeck effect). It is integrated as a stick-slip switch, not smoothed:
RK4 with the friction torque ``mu * direction`` held over each substep; a substep in which
the velocity changes sign is re-integrated up to the (linearly interpolated) instant of zero
velocity, where the motor sticks if ``|k u - Gamma/n| <= mu``. A stuck motor keeps its angle
exactly (only the link moves) and breaks away at the first substep where the torque exceeds
``mu``. A tanh-smoothed sign would let a P controller creep to zero error and need tiny
substeps; the switch gives the real dead band.

Sensors: motor encoder quantized to ``encoder_step`` (no velocity sensor), strain gauges at
the link base giving ``Gamma`` (optionally with seeded Gaussian noise), and the applied
voltage as the drive's read-back. See ``docs/flexible_arm.md`` for where each number comes
from.
"""

from dataclasses import dataclass, replace
import math

import numpy as np

from flexarm_plants.kernels import arm_substeps, constants, encoder_reading
from flexarm_plants.plant_interface import (
    is_real_number, NoiseStream, param, Plant, PlantParams)

#: Stiffness of the link, N m/rad (the paper: c = 1.584, "perfectly known").
STIFFNESS = 1.584
#: Natural frequency of the link the controller is designed with, rad/s (paper: 9).
OMEGA0_ESTIMATE = 9.0
#: Motor estimates of the paper: A = k/J in rad/(V s^2) and B = V/J in 1/s.
A_ESTIMATE = 61.14
B_ESTIMATE = 15.15
#: Torque constant (N m/V, drive included) and reduction ratio. The seed paper does not
#: give them; these are the values of the group's laboratory arm (Feliu et al.), which
#: with the motor inertia 6.87e-5 kg m^2 and viscous 1.041e-3 N m s/rad reproduce
#: A = 0.21 / (50 * 6.87e-5) = 61.14 and B = 1.041e-3 / 6.87e-5 = 15.15.
TORQUE_CONSTANT = 0.21
GEAR_RATIO = 50.0
#: Voltage that would compensate the Coulomb friction (paper: "about 0.36 sign(w) Volts").
COULOMB_VOLTAGE = 0.36
#: Encoder: 1000 lines x 4 (quadrature) on the motor shaft, times the gear ratio 50, gives
#: 2e5 counts per output turn. Assumed (the paper gives no resolution).
ENCODER_STEP = 2.0 * math.pi / (4 * 1000 * 50)


@dataclass(frozen=True)
class FlexibleArmParams(PlantParams):
    """
    True physical parameters of the flexible arm (gear output side, SI units).

    The defaults make the truth equal to the controller's estimates: ``omega0 = 9``,
    ``A = k/J = 61.14`` and ``B = V/J = 15.15`` exactly. Use
    :func:`params_with_omega0` for the robustness study (another tip mass).

    Parameters
    ----------
    stiffness : float
        Link stiffness ``c`` in N m/rad, > 0.
    tip_inertia : float
        ``mL^2`` in kg m^2, > 0; default ``c / 9^2``.
    torque_constant : float
        ``k`` in N m/V (amplifier included), > 0.
    gear_ratio : float
        Reduction ratio ``n``, >= 1.
    motor_inertia : float
        ``J`` in kg m^2 as in ``k u = J dd(theta_m) + ...``, > 0; default ``k / A``.
    viscous_friction : float
        ``V`` in N m s/rad, >= 0; default ``B J``.
    coulomb_friction : bool
        Whether the Coulomb friction acts.
    coulomb_torque : float
        ``mu`` in N m (same units as ``k u``), >= 0; default ``0.36 k`` (0.36 V).
    voltage_limit : float
        Saturation of the motor voltage in V, > 0.
    encoder_step : float
        Motor encoder quantization step in rad (gear output side), > 0.
    coupling_torque_noise_std : float
        Standard deviation of the strain-gauge noise in N m, >= 0.
    integration_substeps : int
        RK4 substeps per sample, >= 1.
    seed : int
        Seed of the strain-gauge noise generator, >= 0.

    """

    stiffness: float = param(STIFFNESS, gt=0.0)
    tip_inertia: float = param(STIFFNESS / OMEGA0_ESTIMATE ** 2, gt=0.0)
    torque_constant: float = param(TORQUE_CONSTANT, gt=0.0)
    gear_ratio: float = param(GEAR_RATIO, ge=1.0)
    motor_inertia: float = param(TORQUE_CONSTANT / A_ESTIMATE, gt=0.0)
    viscous_friction: float = param(B_ESTIMATE * TORQUE_CONSTANT / A_ESTIMATE, ge=0.0)
    coulomb_friction: bool = True
    coulomb_torque: float = param(COULOMB_VOLTAGE * TORQUE_CONSTANT, ge=0.0)
    voltage_limit: float = param(2.0, gt=0.0)
    encoder_step: float = param(ENCODER_STEP, gt=0.0)
    coupling_torque_noise_std: float = param(0.0, ge=0.0)
    integration_substeps: int = param(10, ge=1)
    seed: int = param(0, ge=0)

    # ----------------------------------------------------------- derived values
    @property
    def omega0(self):
        """float: natural frequency of the link with the motor held, ``sqrt(c/mL2)``, rad/s."""
        return math.sqrt(self.stiffness / self.tip_inertia)

    @property
    def motor_gain(self):
        """float: ``A = k / J`` in rad/(V s^2)."""
        return self.torque_constant / self.motor_inertia

    @property
    def motor_pole(self):
        """float: ``B = V / J`` in 1/s."""
        return self.viscous_friction / self.motor_inertia

    @property
    def decoupling_gain(self):
        """float: ``1 / (k n)`` in V/(N m), the voltage that cancels 1 N m of ``Gamma``."""
        return 1.0 / (self.torque_constant * self.gear_ratio)

    @property
    def coulomb_voltage(self):
        """float: ``mu / k`` in V, the input voltage equivalent of the Coulomb friction."""
        return self.coulomb_torque / self.torque_constant if self.coulomb_friction else 0.0


def params_with_omega0(params, omega0):
    """
    Return parameters whose link has the natural frequency ``omega0`` (another tip mass).

    Parameters
    ----------
    params : FlexibleArmParams
        Parameters to change; the stiffness is kept.
    omega0 : float
        True natural frequency ``sqrt(c / mL2)`` in rad/s, > 0.

    Returns
    -------
    FlexibleArmParams
        ``params`` with ``tip_inertia = c / omega0**2``.

    """
    if not is_real_number(omega0) or not math.isfinite(omega0) or omega0 <= 0.0:
        raise ValueError(f'omega0 must be > 0 rad/s (got {omega0!r})')
    return replace(params, tip_inertia=params.stiffness / float(omega0) ** 2)


class FlexibleArm(Plant):
    """
    Sampled simulation of the one-link flexible arm.

    Parameters
    ----------
    params : FlexibleArmParams
        True physical parameters.
    sample_time : float
        Control sample time in s (> 0); the voltage is held over one sample.
    initial_position : sequence of float
        ``(theta,)``: motor and tip start at this angle, at rest, the link undeformed.

    """

    params_type = FlexibleArmParams
    joint_names = ('arm',)
    effort_unit = 'V'
    truth_names = ('motor', 'tip')

    def __init__(self, params, sample_time, initial_position=(0.0,)):
        super().__init__(params, sample_time, initial_position)

    def _setup(self):
        p = self._params
        # Plain floats for the scalar RK4 loop.
        self._w0sq = p.stiffness / p.tip_inertia
        self._c = p.stiffness
        self._inv_j = 1.0 / p.motor_inertia
        self._k = p.torque_constant
        self._v = p.viscous_friction
        self._c_over_n = p.stiffness / p.gear_ratio
        self._mu = p.coulomb_torque if p.coulomb_friction else 0.0
        self._h = self._sample_time / p.integration_substeps
        # In the order of kernels.ARM_CONSTANTS.
        self._kernel_constants = constants((self._h, p.integration_substeps, self._w0sq,
                                            self._inv_j, self._v, self._c_over_n, self._mu))

    # ------------------------------------------------------------------ state
    def reset(self, initial_position=(0.0,)):
        """
        Put the arm at rest at ``initial_position`` and restart time and noise.

        Parameters
        ----------
        initial_position : sequence of float
            ``(theta,)`` in rad for motor and tip (link undeformed).

        """
        super().reset(initial_position)

    def _reset(self, initial_position):
        (theta,) = initial_position
        self._applied = 0.0
        self._rng = np.random.default_rng(self._params.seed)
        self._noise = NoiseStream(self._rng, 0)
        self.set_state(theta, 0.0, theta, 0.0)

    def set_state(self, motor_position, motor_velocity, tip_position, tip_velocity):
        """
        Set the mechanical state (for tests and experiments that start deflected).

        Parameters
        ----------
        motor_position, motor_velocity : float
            ``theta_m`` in rad and its rate in rad/s.
        tip_position, tip_velocity : float
            ``theta_t`` in rad and its rate in rad/s.

        """
        values = [float(v) for v in (motor_position, motor_velocity, tip_position,
                                     tip_velocity)]
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f'state must be finite (got {values!r})')
        self._qm, self._wm, self._qt, self._wt = values
        # A motor at rest with friction starts stuck; it breaks away when the torque
        # exceeds mu (checked at every substep).
        self._stuck = self._mu > 0.0 and self._wm == 0.0
        self._direction = 1.0 if self._wm >= 0.0 else -1.0
        self._draw_noise()

    def _draw_noise(self):
        # Drawn once per sample so that measure() is a pure function of the state.
        std = self._params.coupling_torque_noise_std
        self._gauge_noise = std * self._noise.next() if std > 0.0 else 0.0

    @property
    def state(self):
        """numpy.ndarray: ``[theta_m, w_m, theta_t, w_t]`` (a copy)."""
        return np.array((self._qm, self._wm, self._qt, self._wt))

    @property
    def stuck(self):
        """bool: whether the motor is held by static friction now."""
        return self._stuck

    @property
    def applied_voltage(self):
        """float: voltage applied during the last sample (after saturation), V."""
        return self._applied

    def coupling_torque(self):
        """Return the true coupling torque ``Gamma = c (theta_m - theta_t)`` in N m."""
        return self._c * (self._qm - self._qt)

    def energy(self):
        """
        Return the mechanical energy, the motor seen from the gear output as ``n J``.

        Returns
        -------
        float
            ``(n J wm^2 + mL2 wt^2 + c (theta_m - theta_t)^2) / 2`` in J.

        """
        p = self._params
        deflection = self._qm - self._qt
        return 0.5 * (p.gear_ratio * p.motor_inertia * self._wm ** 2
                      + p.tip_inertia * self._wt ** 2 + p.stiffness * deflection ** 2)

    # --------------------------------------------------------------- physics
    def saturate(self, command):
        """Return the command limited to +-``voltage_limit`` (V)."""
        limit = self._params.voltage_limit
        return min(max(float(command), -limit), limit)

    def _step(self, command):
        """Advance the arm by one sample with the (saturated) voltage held constant."""
        u = self.saturate(command[0])
        (self._qm, self._wm, self._qt, self._wt, self._stuck,
         self._direction) = arm_substeps(self._qm, self._wm, self._qt, self._wt, self._stuck,
                                         self._direction, self._k * u,
                                         self._kernel_constants)
        self._applied = u
        self._draw_noise()

    # --------------------------------------------------------------- sensors
    def sense(self):
        """
        Read the sensors; a pure function of the current state.

        Returns
        -------
        tuple
            ``position``: encoder angle (nearest step, half to even as ``numpy.round``);
            ``velocity``: None (no tachometer); ``effort``: the applied voltage;
            ``coupling_torque``: the strain-gauge ``Gamma`` (plus the sample's noise).

        """
        return ((encoder_reading(self._qm, self._params.encoder_step),), None, (self._applied,),
                (self.coupling_torque() + self._gauge_noise,))

    def true_values(self):
        """
        Return the ground truth, named ``('motor', 'tip')``.

        Returns
        -------
        tuple
            position ``[theta_m, theta_t]``, velocity ``[w_m, w_t]``, effort
            ``[u applied, Gamma]``.

        """
        return ((self._qm, self._qt), (self._wm, self._wt),
                (self._applied, self.coupling_torque()))
