"""
Horizontal-arm CMM: two linear axes driven by DC motors, gears and lead screws (no ROS).

SPEC S3 (Özel 2006). Each axis is an armature-controlled DC motor with a tachometer
velocity loop inside the drive, a gear ``N`` (``theta_screw = N * theta_motor``), a lead
screw of lead ``p`` (carriage travel per screw revolution) and the carriage with the masses
it carries. With the probe parked the rigid body dynamics decouple (paper eqs. 14-16)::

    T1 = (m1 + ... + m5) * q1''         (horizontal, carries everything)
    T2 = (m2 + ... + m5) * (q2'' + g)   (vertical column carriage: gravity)
    T3 = (m3 + m4 + m5) * q3''          (horizontal arm)

Drive of one axis (SI, motor-side coordinates, ``r = N * p / (2 pi)`` metres of carriage
travel per motor radian)::

    La di/dt + Ra i = ea - Kg wm,   ea = k (u - kv wm)     (tacho loop inside the drive)
    Tm = Kt i

* rigid drive (3rd order): ``J_eff wm' = Tm - B_eff wm - tau_g``, ``q = r theta_m`` with
  ``J_eff = Jm + N^2 (J_screw + M (p / 2 pi)^2)``, ``B_eff = Bm + N^2 BL``;
* flexible drive (5th order): motor and load inertias coupled by one equivalent spring
  ``ks`` (the motor-side spring ``km`` in series with the screw-side spring ``kl``
  referred to the motor, ``N^2 kl``)::

      Jm wm' = Tm - Bm wm - ks (theta_m - theta_l)
      Jl wl' = -Bl wl - ks (theta_l - theta_m) - tau_g,     q = r theta_l

  with ``Jl = N^2 (J_screw + M (p / 2 pi)^2)`` (``theta_l`` is the load angle referred
  to the motor) and ``Bl = BL`` as the published plant (38) requires (``refer_screw_damping``
  gives the consistently referred ``N^2 BL`` instead).

``tau_g = M_g g r`` is gravity on the vertical axis 2 referred to the motor; it enters the
sampled model as a constant input. ``u`` is the position controller's voltage [V] and the
output is the carriage position [m].

Unit conversion: Table 1 is imperial and is converted ONCE below with the factors written
out. The published discrete plants (36), (38) are reproduced by this SI model up to one
constant output scale: their output is ``p[ft] * theta`` (no gear, no 2 pi), i.e. the
printed plant equals the SI plant divided by :func:`printed_output_unit` ``= N * 0.3048 /
(2 pi)`` m. The torque-like constants (Kt, J, B, k) all scale by the same factor 1.3558179
between lbf ft and N m, so poles and zeros are unit-independent. See ``docs/cmm.md``.
"""

from dataclasses import dataclass
import math
from typing import Tuple

import numpy as np

from flexarm_plants.kernels import linear_zoh_step
from flexarm_plants.plant_interface import (
    copied_array, is_real_number, NoiseStream, param, Plant, PlantParams)

# ---------------------------------------------------------------- unit conversion (once)
SLUG_TO_KG = 14.593903          # 1 slug in kg
FT_TO_M = 0.3048                # 1 ft in m (exact)
LBF_FT_TO_N_M = 1.3558179       # 1 lbf ft in N m (torque, and per rad, per rad/s, per A)
SLUG_FT2_TO_KG_M2 = 1.3558179   # 1 slug ft^2 in kg m^2 (= SLUG_TO_KG * FT_TO_M**2)

#: Table 1 of the paper as printed (imperial units, see docs/cmm.md for the unit reading).
TABLE1_IMPERIAL = {
    'Ra': (0.086, 'ohm'),
    'La': (0.0258, 'H'),
    'Kg': (0.89, 'V s/rad'),
    'Kt': (0.65104, 'lbf ft/A'),
    'Bm': (0.071354, 'lbf ft s/rad'),
    'Jm': (0.002083, 'slug ft^2'),
    'N': (0.15, '1 (screw turns per motor turn)'),
    'JL': (0.2, 'slug ft^2 (not used by the printed plants)'),
    'BL': (0.0187, 'lbf ft s/rad (screw shaft)'),
    'km': (9.271, 'lbf ft/rad'),
    'kl': (9.271, 'lbf ft/rad'),
    'p': (0.15, 'ft per screw revolution'),
    'm': ((15.0, 10.0, 8.0, 0.8, 0.2), 'slug'),
    'kv': (0.011, 'V s/rad'),
    'k': (50.0, 'V/V'),
    'T': (0.004, 's'),
}

#: Table 1's screw inertia JL in SI; the published plants are reproduced only WITHOUT it
#: (SPEC S3), so :class:`CmmAxesParams` defaults ``screw_inertia`` to 0.
TABLE1_SCREW_INERTIA = 0.2 * SLUG_FT2_TO_KG_M2

_DRIVES = ('rigid', 'flexible')


@dataclass(frozen=True)
class CmmAxesParams(PlantParams):
    """
    Two CMM axes forming the corner of the tracking study; Table 1 in SI units.

    Parameters
    ----------
    drive : str
        ``'rigid'`` (3rd order per axis) or ``'flexible'`` (5th order, lumped springs).
    axes : tuple of int
        The two axes (of 1, 2, 3) that make the corner, in command order. Default
        ``(1, 2)``: the horizontal X travel (axis 1, carries m1..m5, the axis of the
        published plants) and the vertical travel (axis 2, m2..m5, gravity), the plane a
        horizontal-arm CMM probes a vertical face in. The paper does not name them.
    gravity : bool
        Whether gravity acts on axis 2 (the only vertical axis).
    armature_resistance : float
        ``Ra`` [ohm], > 0.
    armature_inductance : float
        ``La`` [H], > 0.
    back_emf_constant : float
        ``Kg`` [V s/rad], >= 0.
    torque_constant : float
        ``Kt`` [N m/A], > 0 (0.65104 lbf ft/A).
    motor_inertia : float
        ``Jm`` [kg m^2], > 0 (0.002083 slug ft^2).
    motor_damping : float
        ``Bm`` [N m s/rad], >= 0 (0.071354 lbf ft s/rad).
    gear_ratio : float
        ``N`` = screw angle / motor angle, > 0.
    screw_inertia : float
        Screw inertia on the screw shaft [kg m^2], >= 0. Default 0: the published plants
        leave Table 1's JL (:data:`TABLE1_SCREW_INERTIA`) out.
    screw_damping : float
        ``BL`` on the screw shaft [N m s/rad], >= 0 (0.0187 lbf ft s/rad).
    motor_stiffness : float
        ``km`` motor-side spring [N m/rad], > 0 (9.271 lbf ft/rad); flexible drive only.
    screw_stiffness : float
        ``kl`` screw-side spring [N m/rad], > 0 (9.271 lbf ft/rad); flexible drive only.
    lead : float
        ``p`` carriage travel per screw revolution [m/rev], > 0 (0.15 ft).
    masses : tuple of float
        ``(m1, ..., m5)`` [kg], >= 0 (15, 10, 8, 0.8, 0.2 slug).
    tacho_gain : float
        ``kv`` [V s/rad], >= 0.
    amplifier_gain : float
        ``k`` tacho-loop amplifier gain [V/V], > 0.
    refer_screw_damping : bool
        Flexible drive: ``Bl = N^2 BL`` (consistent referral) instead of the published
        ``Bl = BL``. The rigid drive always uses ``N^2 BL`` (as published).
    gravity_acceleration : float
        ``g`` [m/s^2], >= 0.
    scale_resolution : float
        Resolution of the carriage position measurement (linear scale) [m], >= 0 (0: not
        quantized). Default 0.1 um, a common CMM glass-scale resolution.
    tacho_noise_std : float
        Standard deviation of the noise on the reported tacho velocity [m/s], >= 0. The
        drive's internal tacho loop always uses the true motor speed.
    seed : int
        Seed of the tacho-noise generator, >= 0.

    """

    drive: str = param('rigid', choices=_DRIVES)
    axes: tuple = param((1, 2), custom=True)
    gravity: bool = True
    armature_resistance: float = param(0.086, gt=0.0)
    armature_inductance: float = param(0.0258, gt=0.0)
    back_emf_constant: float = param(0.89, ge=0.0)
    torque_constant: float = param(0.65104 * LBF_FT_TO_N_M, gt=0.0)
    motor_inertia: float = param(0.002083 * SLUG_FT2_TO_KG_M2, gt=0.0)
    motor_damping: float = param(0.071354 * LBF_FT_TO_N_M, ge=0.0)
    gear_ratio: float = param(0.15, gt=0.0)
    screw_inertia: float = param(0.0, ge=0.0)
    screw_damping: float = param(0.0187 * LBF_FT_TO_N_M, ge=0.0)
    motor_stiffness: float = param(9.271 * LBF_FT_TO_N_M, gt=0.0)
    screw_stiffness: float = param(9.271 * LBF_FT_TO_N_M, gt=0.0)
    lead: float = param(0.15 * FT_TO_M, gt=0.0)
    masses: tuple = param(tuple(m * SLUG_TO_KG for m in (15.0, 10.0, 8.0, 0.8, 0.2)),
                          ge=0.0, length=5, note='(m1..m5, kg)')
    tacho_gain: float = param(0.011, ge=0.0)
    amplifier_gain: float = param(50.0, gt=0.0)
    refer_screw_damping: bool = False
    gravity_acceleration: float = param(9.80665, ge=0.0)
    scale_resolution: float = param(1e-7, ge=0.0)
    tacho_noise_std: float = param(0.0, ge=0.0)
    seed: int = param(0, ge=0)

    def _validate(self):
        axes = self.axes
        ok = (not isinstance(axes, (str, bytes)) and hasattr(axes, '__len__')
              and len(axes) == 2 and all(is_real_number(a) for a in axes))
        # ROS parameters turn the integer pair into doubles; accept integral values.
        ok = ok and all(float(a) in (1.0, 2.0, 3.0) for a in axes) \
            and float(axes[0]) != float(axes[1])
        if not ok:
            raise ValueError(f'axes must be two different axes of 1, 2, 3 (got {axes!r})')
        object.__setattr__(self, 'axes', (int(axes[0]), int(axes[1])))


# ------------------------------------------------------------------ continuous models
# ``axis`` is 1, 2 or 3 and ``params`` a CmmAxesParams wherever they stand below.
def carried_mass(axis, params):
    """Return the mass moved by an axis's carriage, ``m_axis + ... + m5`` in kg (eqs. 14-16)."""
    _check_axis(axis)
    return float(sum(params.masses[axis - 1:]))


def _check_axis(axis):
    if isinstance(axis, bool) or axis not in (1, 2, 3):
        raise ValueError(f'axis must be 1, 2 or 3 (got {axis!r})')


def motor_to_carriage(params):
    """Return the carriage travel per motor radian, ``r = N p / (2 pi)`` [m/rad]."""
    return params.gear_ratio * params.lead / (2.0 * math.pi)


def printed_output_unit(params=None):
    """
    Metres of carriage travel per output unit of the published plants (36) and (38).

    The printed plants have the numerator ``k Kt p`` with ``p`` in ft and no gear ratio or
    2 pi: their output is ``p[ft] * theta_motor``. The carriage travels ``N p / (2 pi)``
    per motor radian, so ``G_printed = G_SI / (N * 0.3048 / (2 pi))``.

    Parameters
    ----------
    params : CmmAxesParams, optional
        Parameters (the gear ratio is used); default Table 1.

    Returns
    -------
    float
        ``N * FT_TO_M / (2 pi)`` in m (7.2766e-3 m = 7.28 mm for N = 0.15).

    """
    params = params or CmmAxesParams()
    return params.gear_ratio * FT_TO_M / (2.0 * math.pi)


def equivalent_stiffness(params):
    """
    Return the drive stiffness ``ks`` between motor and load, on the motor shaft [N m/rad].

    The motor-side spring ``km`` is in series with the screw-side spring ``kl``, which
    the gear refers to the motor as ``N^2 kl``: ``ks = N^2 km kl / (km + N^2 kl)``. SPEC
    writes ``N^2 kl km / (kl + N^2 km)``; both are equal when ``km == kl`` (Table 1).
    """
    n2kl = params.gear_ratio ** 2 * params.screw_stiffness
    return params.motor_stiffness * n2kl / (params.motor_stiffness + n2kl)


@dataclass(frozen=True)
class AxisModel:
    """
    Continuous linear model of one axis: ``x' = A x + B u + E``, ``q = C x + D u``.

    Attributes
    ----------
    axis : int
        1, 2 or 3.
    drive : str
        ``'rigid'`` or ``'flexible'``.
    A, B, C, D : numpy.ndarray
        State space from the controller voltage u [V] to the carriage position q [m].
    E : numpy.ndarray
        Constant state-derivative input of gravity, shape (n,) (zeros if none).
    tacho_row : numpy.ndarray
        Row giving the tacho-derived carriage velocity ``r * wm`` [m/s] from x.
    velocity_row : numpy.ndarray
        Row giving the true carriage velocity [m/s] from x.
    gravity_torque : float
        Gravity on the carriage referred to the motor shaft ``M g r`` [N m] (0 if none).
    state_names : tuple of str
        Names and units of the states.

    """

    axis: int
    drive: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    E: np.ndarray
    tacho_row: np.ndarray
    velocity_row: np.ndarray
    gravity_torque: float
    state_names: Tuple[str, ...]


def axis_model(axis, drive=None, params=None):
    """
    Continuous model of one CMM axis with its drive (see the module docstring).

    Parameters
    ----------
    axis : int
        1, 2 or 3 (axis 2 carries gravity).
    drive : str, optional
        ``'rigid'`` or ``'flexible'``; default ``params.drive``.
    params : CmmAxesParams, optional
        Parameters; default Table 1.

    Returns
    -------
    AxisModel
        States ``[i, theta_m, w_m]`` (rigid) or ``[i, theta_m, w_m, theta_l, w_l]``
        (flexible) in A, rad, rad/s, all referred to the motor shaft.

    """
    params = params or CmmAxesParams()
    drive = params.drive if drive is None else drive
    if drive not in _DRIVES:
        raise ValueError(f'drive must be one of {", ".join(_DRIVES)} (got {drive!r})')
    _check_axis(axis)
    p = params
    n2 = p.gear_ratio ** 2
    r = motor_to_carriage(p)
    mass = carried_mass(axis, p)
    # Load inertia on the motor: screw plus carriage mass through the screw and the gear.
    load_inertia = n2 * (p.screw_inertia + mass * (p.lead / (2.0 * math.pi)) ** 2)
    kg = p.back_emf_constant + p.amplifier_gain * p.tacho_gain
    gravity_torque = 0.0
    if p.gravity and axis == 2:
        gravity_torque = mass * p.gravity_acceleration * r
    if drive == 'rigid':
        inertia = p.motor_inertia + load_inertia
        damping = p.motor_damping + n2 * p.screw_damping
        A = np.array([
            [-p.armature_resistance / p.armature_inductance, 0.0, -kg / p.armature_inductance],
            [0.0, 0.0, 1.0],
            [p.torque_constant / inertia, 0.0, -damping / inertia]])
        E = np.array([0.0, 0.0, -gravity_torque / inertia])
        C = np.array([[0.0, r, 0.0]])
        tacho = np.array([0.0, 0.0, r])
        velocity = tacho.copy()
        names = ('current [A]', 'motor angle [rad]', 'motor speed [rad/s]')
    else:
        if load_inertia <= 0.0:
            raise ValueError(f'axis {axis} has no load inertia (masses and screw_inertia '
                             'are 0); the flexible drive needs one')
        ks = equivalent_stiffness(p)
        jm, jl = p.motor_inertia, load_inertia
        bl = n2 * p.screw_damping if p.refer_screw_damping else p.screw_damping
        A = np.array([
            [-p.armature_resistance / p.armature_inductance, 0.0, -kg / p.armature_inductance,
             0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0, 0.0],
            [p.torque_constant / jm, -ks / jm, -p.motor_damping / jm, ks / jm, 0.0],
            [0.0, 0.0, 0.0, 0.0, 1.0],
            [0.0, ks / jl, 0.0, -ks / jl, -bl / jl]])
        E = np.array([0.0, 0.0, 0.0, 0.0, -gravity_torque / jl])
        C = np.array([[0.0, 0.0, 0.0, r, 0.0]])
        tacho = np.array([0.0, 0.0, r, 0.0, 0.0])
        velocity = np.array([0.0, 0.0, 0.0, 0.0, r])
        names = ('current [A]', 'motor angle [rad]', 'motor speed [rad/s]',
                 'load angle on motor side [rad]', 'load speed on motor side [rad/s]')
    B = np.zeros((A.shape[0], 1))
    B[0, 0] = p.amplifier_gain / p.armature_inductance
    return AxisModel(axis=axis, drive=drive, A=A, B=B, C=C, D=np.zeros((1, 1)), E=E,
                     tacho_row=tacho, velocity_row=velocity,
                     gravity_torque=gravity_torque, state_names=names)


def axis_state_space(axis, drive='rigid', params=None):
    """
    Continuous state space of one axis from u [V] to carriage position [m].

    ``drive`` is ``'rigid'`` or ``'flexible'``; ``params`` as for :func:`axis_model`.

    Returns
    -------
    A, B, C, D : numpy.ndarray
        Shapes (n, n), (n, 1), (1, n), (1, 1); gravity is not part of it (see
        :func:`axis_model`).

    """
    model = axis_model(axis, drive, params)
    return model.A, model.B, model.C, model.D


def zoh_matrices(model, sample_time):
    """
    Exact zero-order-hold discretization of an axis model, gravity included.

    The voltage and gravity are constant over the sample, so one matrix exponential of
    the augmented system ``[[A, B, E], [0, 0, 0], [0, 0, 0]] * Ts`` gives them exactly.

    Parameters
    ----------
    model : AxisModel
        Continuous model.
    sample_time : float
        Ts [s], > 0.

    Returns
    -------
    Ad, Bd, Ed : numpy.ndarray
        ``x[k+1] = Ad x[k] + Bd u[k] + Ed``; shapes (n, n), (n,), (n,).

    """
    n = model.A.shape[0]
    aug = np.zeros((n + 2, n + 2))
    aug[:n, :n] = model.A
    aug[:n, n] = model.B[:, 0]
    aug[:n, n + 1] = model.E
    from scipy.linalg import expm  # 1 s to import: only where a model is discretised
    phi = expm(aug * float(sample_time))
    return phi[:n, :n], phi[:n, n].copy(), phi[:n, n + 1].copy()


def holding_state(model, position, params):
    """
    Return the static equilibrium at a carriage position, gravity held by the current.

    Parameters
    ----------
    model : AxisModel
        The axis.
    position : float
        Carriage position [m].
    params : CmmAxesParams
        The parameters the model was built from.

    Returns
    -------
    numpy.ndarray
        State at rest with the current ``i0 = tau_g / Kt`` that balances gravity and, on
        the flexible drive, the spring wound up by ``tau_g / ks``: the equilibrium under
        the constant voltage :func:`holding_voltage` (all zero but the angles without
        gravity).

    """
    r = motor_to_carriage(params)
    x = np.zeros(model.A.shape[0])
    x[0] = model.gravity_torque / params.torque_constant
    if model.drive == 'rigid':
        x[1] = position / r
    else:
        x[3] = position / r
        x[1] = x[3] + model.gravity_torque / equivalent_stiffness(params)
    return x


def holding_voltage(model, params):
    """
    Return the controller voltage that holds an axis at rest against gravity.

    Parameters
    ----------
    model : AxisModel
        The axis.
    params : CmmAxesParams
        Its parameters.

    Returns
    -------
    float
        ``u0 = Ra tau_g / (Kt k)`` [V] (at rest the tacho and back-emf terms vanish).

    """
    return (params.armature_resistance * model.gravity_torque
            / (params.torque_constant * params.amplifier_gain))


# ----------------------------------------------------------------------- the plant
class CmmAxes(Plant):
    """
    Two CMM axes sampled with a zero-order hold on the controller voltages.

    Implements the contract of :mod:`flexarm_plants.plant_interface`. The linear model is
    discretized exactly once (matrix exponential); ``step`` is one matrix product.

    Parameters
    ----------
    params : CmmAxesParams
        Parameters (drive, axes, gravity, sensors).
    sample_time : float
        Ts [s], > 0; the voltage is held over one sample.
    initial_position : array_like
        Carriage positions (2,) [m]; the axes start at rest in static equilibrium
        (:func:`holding_state`: under gravity axis 2 starts with the holding current and
        the wound-up spring, as if it had been held; it sags once the controller's output
        departs from :func:`holding_voltage`).

    """

    params_type = CmmAxesParams
    #: Names with the default axes; an instance names its own ``params.axes``.
    joint_names = ('axis1', 'axis2')
    effort_unit = 'V'

    def __init__(self, params, sample_time, initial_position=(0.0, 0.0)):
        super().__init__(params, sample_time, initial_position)

    def _setup(self):
        params, sample_time = self._params, self._sample_time
        self.joint_names = tuple(f'axis{a}' for a in params.axes)
        self.models = tuple(axis_model(a, params.drive, params) for a in params.axes)
        n = self.models[0].A.shape[0]
        self._n = n
        ad = np.zeros((2 * n, 2 * n))
        bd = np.zeros((2 * n, 2))
        ed = np.zeros(2 * n)
        self._c = np.zeros((2, 2 * n))
        self._tacho = np.zeros((2, 2 * n))
        self._vel = np.zeros((2, 2 * n))
        for j, model in enumerate(self.models):
            block = slice(j * n, (j + 1) * n)
            ad[block, block], bd[block, j], ed[block] = zoh_matrices(model, sample_time)
            self._c[j, block] = model.C[0]
            self._tacho[j, block] = model.tacho_row
            self._vel[j, block] = model.velocity_row
        self._ad, self._bd, self._ed = ad, bd, ed
        # The three output rows of the state, as one matrix for the step kernel.
        self._outputs = np.vstack((self._c, self._tacho, self._vel))
        self._r = motor_to_carriage(params)

    def reset(self, initial_position=(0.0, 0.0)):
        """
        Put both axes at rest at ``initial_position`` [m]; reset time and noise.

        Parameters
        ----------
        initial_position : array_like
            Carriage positions (2,) [m].

        """
        super().reset(initial_position)

    def _reset(self, initial_position):
        x = np.zeros(2 * self._n)
        for j, model in enumerate(self.models):
            x[j * self._n:(j + 1) * self._n] = holding_state(model, initial_position[j],
                                                             self._params)
        self._set_x(x)
        self._applied = np.zeros(2)
        self._rng = np.random.default_rng(self._params.seed)
        self._noise_stream = NoiseStream(self._rng, 2)
        self._draw_noise()

    def _set_x(self, x, outputs=None):
        # The outputs (position, tacho, velocity per axis) are made once per sample here.
        if outputs is None:
            outputs = self._outputs @ x
        self._x = x
        self._q = outputs[0:2]
        self._tacho_x = outputs[2:4]
        self._v = outputs[4:6]

    def _draw_noise(self):
        # Drawn once per sample so that measure() is a pure function of the state.
        std = self._params.tacho_noise_std
        if std > 0.0:
            z1, z2 = self._noise_stream.next()
            self._noise = np.array((std * z1, std * z2))
        else:
            self._noise = np.zeros(2)

    state = copied_array('_x', 'numpy.ndarray: the stacked states of both axes, (2 n,) '
                         '(a copy).')
    position = copied_array('_q', 'numpy.ndarray: true carriage positions (2,) [m] (a copy).')
    velocity = copied_array('_v', 'numpy.ndarray: true carriage velocities (2,) [m/s] '
                            '(a copy).')
    applied_voltage = copied_array(
        '_applied', 'numpy.ndarray: voltage held during the last sample (2,) [V] (a copy).')

    def _step(self, command):
        """Advance one sample with the voltages held (exact ZOH, gravity included)."""
        u1, u2 = command
        # Fresh arrays each sample: true_values() hands out views of them.
        x = np.empty(self._x.shape[0])
        outputs = np.empty(self._outputs.shape[0])
        linear_zoh_step(self._ad, self._bd, self._ed, self._x, u1, u2, self._outputs, x,
                        outputs)
        self._set_x(x, outputs)
        self._applied = np.array(command)
        self._draw_noise()

    def sense(self):
        """
        Read the sensors; a pure function of the state.

        Returns
        -------
        tuple
            ``position``: carriage positions [m] rounded to ``scale_resolution``;
            ``velocity``: the tacho (motor speed) as carriage velocity ``r * wm`` [m/s]
            plus noise (the load velocity itself on the rigid drive); ``effort``: the
            voltage applied during the last sample [V]; no strain gauges (None).

        """
        q = self._q
        step = self._params.scale_resolution
        if step > 0.0:
            q = np.round(q / step) * step
        return q, self._tacho_x + self._noise, self._applied, None

    def true_values(self):
        """Return the true carriage positions [m], velocities [m/s], applied voltage [V]."""
        return self._q, self._v, self._applied
