"""
Two-flywheel test rig: ROS-free plant model.

Two DC motors in torque mode drive two flywheels through Harmonic Drives
(ratio 100). An extension spring between pins on the flywheels couples the
joints. Per joint ``i`` (flywheel side, SI units)::

    J_i * dd(theta_i) = u_i + tau_spring_i(theta) - g_i(d(theta_i))

with ``tau_spring = -grad V``, ``V = k/2 * (l - l0)**2`` and ``g`` the
Coulomb + Stribeck + viscous friction. The applied torque ``u`` is the
command after the drive limits, held constant over one sample (zero-order
hold). Sensors: quantized encoder, noisy tachometer and the drive's torque
test point behind a first-order 100 Hz low-pass.

See ``docs/flywheel_rig.md`` for the model, the geometry and the reasons
behind every nominal parameter value.
"""

from dataclasses import dataclass
import math

import numpy as np
import yaml

from flexarm_plants.kernels import constants, drive_limit, encoder_reading, flywheel_sample
from flexarm_plants.plant_interface import (
    NoiseStream, param, Plant, PlantParams, SensorReading)

#: The words of a pair field's message.
_PAIR = '(joint1, joint2)'


@dataclass(frozen=True)
class FlywheelRigParams(PlantParams):
    """
    Physical parameters of the two-flywheel rig.

    The defaults are the documented nominal rig (``docs/flywheel_rig.md``).
    Pair-valued fields are ``(joint1, joint2)`` and are normalised to tuples
    of floats, so values read from YAML/ROS lists compare equal to defaults.

    Parameters
    ----------
    inertia : tuple of float
        Flywheel inertias ``(J1, J2)`` in kg m^2, > 0.
    coupled : bool
        Whether the spring is attached.
    spring_stiffness : float
        Spring stiffness ``k`` in N/m, >= 0.
    pin_radius : float
        Radius ``r`` of the spring pins on the flywheels in m, > 0.
    centre_distance : float
        Distance ``d`` between the flywheel centres in m, > 2 r.
    rest_length : float
        Spring rest length ``l0`` in m, 0 <= l0 < d - 2 r (always in tension).
    friction : bool
        Whether friction acts.
    coulomb : tuple of float
        Coulomb friction torques ``Tc`` in N m, >= 0.
    static : tuple of float
        Breakaway friction torques ``Ts`` in N m, >= Tc.
    stribeck_velocity : tuple of float
        Stribeck velocities ``vs`` in rad/s, > 0.
    viscous : tuple of float
        Viscous coefficients ``b`` in N m s/rad, >= 0.
    friction_smoothing_velocity : float
        Velocity ``v_eps`` of the tanh sign smoothing in rad/s, > 0.
    torque_limit : tuple of float
        Peak drive torques (flywheel side) in N m, > 0.
    no_load_speed : tuple of float
        Speeds at which the drive torque in the direction of motion reaches
        zero, in rad/s, > 0.
    encoder_step : float
        Encoder quantization step in rad, > 0.
    tacho_noise_std : float
        Standard deviation of the tachometer noise in rad/s, >= 0.
    torque_noise_std : float
        Standard deviation of white noise on the torque test point after its low-pass, in
        N m, >= 0 (0: the ideal sensor; drawn from its own generator, so the tacho noise
        is the same with or without it).
    torque_filter_cutoff : float
        Cut-off of the torque test-point low-pass in Hz, > 0.
    integration_substeps : int
        RK4 substeps per sample, >= 1.
    seed : int
        Seed of the tachometer noise generator, >= 0.

    """

    inertia: tuple = param((0.2, 0.08), gt=0.0, length=2, note=_PAIR)
    coupled: bool = True
    spring_stiffness: float = param(25.0, ge=0.0)
    pin_radius: float = param(0.05, gt=0.0)
    centre_distance: float = 0.3
    rest_length: float = 0.15
    friction: bool = True
    coulomb: tuple = param((0.12, 0.06), ge=0.0, length=2, note=_PAIR)
    static: tuple = param((0.16, 0.08), length=2, note=_PAIR)
    stribeck_velocity: tuple = param((0.05, 0.05), gt=0.0, length=2, note=_PAIR)
    viscous: tuple = param((0.04, 0.02), ge=0.0, length=2, note=_PAIR)
    friction_smoothing_velocity: float = param(1e-3, gt=0.0)
    torque_limit: tuple = param((8.0, 5.0), gt=0.0, length=2, note=_PAIR)
    no_load_speed: tuple = param((2.5, 2.5), gt=0.0, length=2, note=_PAIR)
    encoder_step: float = param(math.pi * 1e-5, gt=0.0)
    tacho_noise_std: float = param(1e-3, ge=0.0)
    torque_noise_std: float = param(0.0, ge=0.0)
    torque_filter_cutoff: float = param(100.0, gt=0.0)
    integration_substeps: int = param(10, ge=1)
    seed: int = param(0, ge=0)

    def _validate(self):
        self._require('centre_distance', self.centre_distance > 2.0 * self.pin_radius,
                      f'> 2 * pin_radius = {2.0 * self.pin_radius!r}')
        free = self.centre_distance - 2.0 * self.pin_radius
        self._require('rest_length', 0.0 <= self.rest_length < free,
                      f'>= 0 and < centre_distance - 2 * pin_radius = {free!r} '
                      '(spring always in tension)')
        self._require('static', all(s >= c for s, c in zip(self.static, self.coulomb)),
                      f'>= coulomb {self.coulomb!r} per joint')

    @classmethod
    def from_yaml(cls, path):
        """
        Read ``plant_simulator.ros__parameters.rig`` from a ROS 2 params file.

        Parameters
        ----------
        path : str or os.PathLike
            Path of the YAML parameters file.

        Returns
        -------
        FlywheelRigParams
            The validated parameters.

        """
        with open(path, 'r', encoding='utf-8') as stream:
            document = yaml.safe_load(stream)
        try:
            rig = document['plant_simulator']['ros__parameters']['rig']
        except (KeyError, TypeError) as err:
            raise ValueError(
                f'{path}: missing plant_simulator.ros__parameters.rig mapping') from err
        if not isinstance(rig, dict):
            raise ValueError(f'{path}: plant_simulator.ros__parameters.rig must be a mapping')
        return cls.from_dict(rig)


#: The rig's sensor record (the common one; the rig has no strain gauges).
RigMeasurement = SensorReading


class FlywheelRig(Plant):
    """
    Sampled simulation of the two-flywheel rig.

    Parameters
    ----------
    params : FlywheelRigParams
        Physical parameters.
    sample_time : float
        Control sample time in s (> 0); torque is held over one sample.
    initial_position : array_like
        Initial flywheel angles (2,), rad.
    initial_velocity : array_like
        Initial flywheel velocities (2,), rad/s.

    """

    params_type = FlywheelRigParams
    joint_names = ('joint1', 'joint2')
    effort_unit = 'N m'

    def __init__(self, params, sample_time, initial_position=(0.0, 0.0),
                 initial_velocity=(0.0, 0.0)):
        super().__init__(params, sample_time, initial_position,
                         initial_velocity=initial_velocity)

    def _setup(self):
        p = self._params
        # Cache scalars as plain floats: the RK4 inner loop avoids numpy overhead.
        self._inv_inertia = (1.0 / p.inertia[0], 1.0 / p.inertia[1])
        self._spring_on = p.coupled and p.spring_stiffness > 0.0
        self._k = p.spring_stiffness
        self._r = p.pin_radius
        self._d = p.centre_distance
        self._l0 = p.rest_length
        self._friction_on = p.friction
        self._tc = p.coulomb
        self._ts_minus_tc = (p.static[0] - p.coulomb[0], p.static[1] - p.coulomb[1])
        self._inv_vs = (1.0 / p.stribeck_velocity[0], 1.0 / p.stribeck_velocity[1])
        self._b = p.viscous
        self._inv_veps = 1.0 / p.friction_smoothing_velocity
        self._filter_gain = 1.0 - math.exp(
            -2.0 * math.pi * p.torque_filter_cutoff * self._sample_time)
        self._h = self._sample_time / p.integration_substeps
        # In the order of kernels.FLYWHEEL_SAMPLE_CONSTANTS.
        self._kernel_constants = constants((
            self._h, p.integration_substeps, self._spring_on, self._friction_on, self._r,
            self._d, self._l0, -self._k, *self._inv_inertia, *self._tc, *self._ts_minus_tc,
            *self._inv_vs, *self._b, self._inv_veps, *p.torque_limit, *p.no_load_speed,
            self._filter_gain, p.encoder_step))

    # ------------------------------------------------------------------ state
    def reset(self, initial_position=(0.0, 0.0), initial_velocity=(0.0, 0.0)):
        """
        Reset state, sample counter, torque filter (to 0) and noise RNG (to seed).

        Parameters
        ----------
        initial_position : array_like
            Flywheel angles (2,), rad.
        initial_velocity : array_like
            Flywheel velocities (2,), rad/s.

        """
        super().reset(initial_position, initial_velocity=initial_velocity)

    def _reset(self, initial_position, initial_velocity=(0.0, 0.0)):
        v = self._finite_pair(initial_velocity, 'initial_velocity')
        self._q1, self._q2 = initial_position
        self._v1, self._v2 = v
        self._applied = (0.0, 0.0)
        self._effort = (0.0, 0.0)
        self._encoder = self._encoder_reading(self._q1, self._q2)
        self._rng = np.random.default_rng(self._params.seed)
        self._noise = NoiseStream(self._rng, 2)
        self._torque_noise_stream = NoiseStream(
            np.random.default_rng([self._params.seed, 1]), 2)
        self._draw_tacho_noise()

    @staticmethod
    def _finite_pair(value, name):
        arr = np.asarray(value, dtype=float)
        if arr.shape != (2,) or not np.all(np.isfinite(arr)):
            raise ValueError(f'{name} must be 2 finite numbers (got {value!r})')
        return float(arr[0]), float(arr[1])

    def _draw_tacho_noise(self):
        # Drawn once per sample so that measure() is a pure function of the state.
        std = self._params.tacho_noise_std
        if std > 0.0:
            z1, z2 = self._noise.next()
            self._tacho_noise = (std * z1, std * z2)
        else:
            self._tacho_noise = (0.0, 0.0)
        std = self._params.torque_noise_std
        if std > 0.0:
            z1, z2 = self._torque_noise_stream.next()
            self._torque_noise = (std * z1, std * z2)
        else:
            self._torque_noise = None

    @property
    def position(self):
        """numpy.ndarray: true flywheel angles (2,), rad (a copy)."""
        return np.array((self._q1, self._q2))

    @property
    def velocity(self):
        """numpy.ndarray: true flywheel velocities (2,), rad/s (a copy)."""
        return np.array((self._v1, self._v2))

    @property
    def applied_torque(self):
        """numpy.ndarray: torque applied during the last sample (2,), N m (a copy)."""
        return np.array(self._applied)

    # --------------------------------------------------------------- physics
    def _spring_scalar(self, q1, q2):
        """Return ``(V, tau1, tau2)`` for the coupled spring (plain floats)."""
        r, d = self._r, self._d
        s1, c1 = math.sin(q1), math.cos(q1)
        s2, c2 = math.sin(q2), math.cos(q2)
        dx = d + r * (c2 - c1)
        dy = r * (s2 - s1)
        length = math.sqrt(dx * dx + dy * dy)  # >= d - 2r > 0 by validation
        stretch = length - self._l0
        s12 = math.sin(q1 - q2)
        # dl/dq1 = (d r sin q1 + r^2 sin(q1 - q2)) / l
        # dl/dq2 = (-d r sin q2 - r^2 sin(q1 - q2)) / l
        scale = -self._k * stretch / length
        tau1 = scale * (d * r * s1 + r * r * s12)
        tau2 = scale * (-d * r * s2 - r * r * s12)
        return 0.5 * self._k * stretch * stretch, tau1, tau2

    def _friction_scalar(self, v, i):
        x = v * self._inv_vs[i]
        return ((self._tc[i] + self._ts_minus_tc[i] * math.exp(-x * x))
                * math.tanh(v * self._inv_veps) + self._b[i] * v)

    def _spring_at(self, position):
        # (V, tau1, tau2) at a checked position; zeros, unchecked, when not coupled.
        if not self._spring_on:
            return 0.0, 0.0, 0.0
        return self._spring_scalar(*self._finite_pair(position, 'position'))

    def spring_potential(self, position):
        """
        Spring potential energy ``V = k/2 (l - l0)^2``.

        Parameters
        ----------
        position : array_like
            Flywheel angles (2,), rad.

        Returns
        -------
        float
            Potential energy in J; 0 when not coupled.

        """
        return self._spring_at(position)[0]

    def spring_torque(self, position):
        """
        Spring generalized force ``-grad V`` on the two joints.

        ``position`` as for :meth:`spring_potential`.

        Returns
        -------
        numpy.ndarray
            Torques (2,), N m; zeros when not coupled.

        """
        return np.array(self._spring_at(position)[1:])

    def friction_torque(self, velocity):
        """
        Friction torque ``g(v)``; it resists motion and enters the dynamics as ``-g``.

        Parameters
        ----------
        velocity : array_like
            Flywheel velocities (2,), rad/s.

        Returns
        -------
        numpy.ndarray
            Friction torques (2,), N m, same sign as ``velocity``; zeros when off.

        """
        if not self._friction_on:
            return np.zeros(2)
        v1, v2 = self._finite_pair(velocity, 'velocity')
        return np.array((self._friction_scalar(v1, 0), self._friction_scalar(v2, 1)))

    def limit_torque(self, command, velocity):
        """
        Apply the drive limits to a torque command.

        ``|u| <= torque_limit``; torque in the direction of motion is further
        limited to ``torque_limit * max(0, 1 - |v| / no_load_speed)``. Braking
        torque is limited by ``torque_limit`` only.

        Parameters
        ----------
        command : array_like
            Commanded torques (2,), N m.
        velocity : array_like
            Flywheel velocities (2,), rad/s, at which the limit is evaluated.

        Returns
        -------
        numpy.ndarray
            Applicable torques (2,), N m.

        """
        u = self._finite_pair(command, 'command')
        v = self._finite_pair(velocity, 'velocity')
        return np.array(self._limit_scalar(u, v))

    def _limit_scalar(self, u, v):
        p = self._params
        return [drive_limit(ui, vi, limit, speed) for ui, vi, limit, speed in zip(
            u, v, p.torque_limit, p.no_load_speed)]

    def _encoder_reading(self, q1, q2):
        # Rounded to the nearest step, half to even (as numpy.round); kernels.flywheel_sample
        # reads it so after each sample.
        step = self._params.encoder_step
        return encoder_reading(q1, step), encoder_reading(q2, step)

    def _acceleration(self, q1, q2, v1, v2, u1, u2):
        a1, a2 = u1, u2
        if self._spring_on:
            _, t1, t2 = self._spring_scalar(q1, q2)
            a1 += t1
            a2 += t2
        if self._friction_on:
            a1 -= self._friction_scalar(v1, 0)
            a2 -= self._friction_scalar(v2, 1)
        return a1 * self._inv_inertia[0], a2 * self._inv_inertia[1]

    def _step(self, command):
        """Advance the rig by one sample with the (limited) command held constant."""
        # One kernel call: the speed-dependent limit at the start of the sample (ZOH), the
        # RK4 substeps, the exact discretization of the test point's first-order low-pass
        # (input held) and the encoder reading.
        e1, e2 = self._effort
        c1, c2 = command
        (self._q1, self._q2, self._v1, self._v2, u1, u2, e1, e2, n1, n2) = flywheel_sample(
            self._q1, self._q2, self._v1, self._v2, e1, e2, c1, c2, self._kernel_constants)
        self._applied = (u1, u2)
        self._effort = (e1, e2)
        self._encoder = (n1, n2)
        self._draw_tacho_noise()

    # --------------------------------------------------------------- sensors
    def sense(self):
        """
        Read the sensors; a pure function of the current state.

        Returns
        -------
        tuple
            Encoder angles (rounded to the nearest step, half to even as
            ``numpy.round``), tachometer velocities, the filtered torque test point, and
            None (no strain gauges).

        """
        n1, n2 = self._tacho_noise
        effort = self._effort
        if self._torque_noise is not None:
            effort = (effort[0] + self._torque_noise[0], effort[1] + self._torque_noise[1])
        return self._encoder, (self._v1 + n1, self._v2 + n2), effort, None

    def true_values(self):
        """Return the flywheel angles, velocities and the torque applied last sample."""
        return (self._q1, self._q2), (self._v1, self._v2), self._applied

    # ---------------------------------------------------------------- energy
    def kinetic_energy(self):
        """
        Kinetic energy of the two flywheels.

        Returns
        -------
        float
            ``sum(J_i v_i^2) / 2`` in J.

        """
        j1, j2 = self._params.inertia
        return 0.5 * (j1 * self._v1 * self._v1 + j2 * self._v2 * self._v2)

    def total_energy(self):
        """
        Kinetic plus spring potential energy.

        Returns
        -------
        float
            Energy in J.

        """
        return self.kinetic_energy() + self.spring_potential((self._q1, self._q2))
