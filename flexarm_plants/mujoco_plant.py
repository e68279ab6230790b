"""
Any robot as a plant: an MJCF or URDF model stepped by MuJoCo behind the plant interface.

The model file's joints named in ``joints`` (all hinge joints of the model when empty) are
driven by effort actuators that this plant adds (gear 1, so the command is the joint
torque in N m); actuators the file defines are removed, so that nothing else pulls on the
joints. The command is saturated at each joint's torque limit and held over the sample
(zero-order hold), while MuJoCo integrates ``substeps`` physics steps of
``sample_time / substeps`` with the chosen integrator (RK4 by default).

What the sensors report (``measure()``), after each sample:

* ``position``: an absolute encoder, ``encoder_step * round(q / encoder_step)``;
* ``velocity``: the backward difference of two encoder readings over one sample
  (``velocity_sensor='difference'``, what a drive without a tachometer reports; 0 at the
  first sample), or the true velocity plus seeded Gaussian noise (``'tacho'``);
* ``effort``: a joint torque sensor between the gear output and the link: the drive torque
  less the rotor's inertial torque (MuJoCo's ``armature * qacc``) and less the drive's
  friction (``damping``, ``frictionloss``), i.e. the torque transmitted into the link,
  which equals the link-side inverse dynamics ``M(q) qdd + c(q, qd) + g(q)`` of the outboard
  links when no contact or joint stop acts (``g(q)`` in a static pose). Computed from
  ``qfrc_actuator + qfrc_damper + (frictionloss constraint force) - armature * qacc`` at
  the sample instant, with the command of the sample just ended still applied; optional
  seeded Gaussian noise.

Ground truth (``truth()``): the true joint positions and velocities, the torque applied
during the last sample (after saturation) and, when ``end_effector_site`` names a site,
its world position and linear velocity as coordinates ``<site>_x/_y/_z`` (effort 0).

The plant is deterministic: two instances built from the same parameters give the same
samples bit for bit (single-threaded engine, noise from ``numpy.random.default_rng(seed)``
drawn in a fixed order once per sample). :class:`MujocoPhysics` holds the engine side,
:class:`MujocoPlant` the sampling and the sensors, on the plant base class
(:class:`~flexarm_plants.plant_interface.Plant`) that does the bookkeeping. See ``docs/arm6.md``.
"""

from dataclasses import dataclass
import math
import os
from pathlib import Path
import re

import mujoco
import numpy as np

from flexarm_plants.plant_interface import copied_array, param, Plant, PlantParams

#: Directory of the models shipped with the package (``arm6.xml``, ``arm2.xml``).
MODELS_DIR = Path(__file__).resolve().parent / 'models'

INTEGRATORS = {
    'RK4': mujoco.mjtIntegrator.mjINT_RK4,
    'implicitfast': mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    'implicit': mujoco.mjtIntegrator.mjINT_IMPLICIT,
    'Euler': mujoco.mjtIntegrator.mjINT_EULER,
}
VELOCITY_SENSORS = ('difference', 'tacho')


def split_joint_names(joints):
    """
    Return the joint names of a ``joints`` string (comma and/or blank separated).

    Parameters
    ----------
    joints : str
        E.g. ``'joint1, joint2'``; empty for every hinge joint of the model.

    Returns
    -------
    tuple of str

    """
    return tuple(name for name in re.split(r'[,\s]+', joints) if name)


@dataclass(frozen=True)
class MujocoPlantParams(PlantParams):
    """
    Parameters of the MuJoCo plant (``rig.*`` on the simulator node).

    Parameters
    ----------
    model_file : str
        MJCF (``.xml``) or URDF (``.urdf``) file: a path, or the name of a model shipped in
        ``flexarm_plants/models`` (``arm6.xml``: PUMA 560; ``arm2.xml``: 2-link planar).
    joints : str
        The commanded joints, in command order, comma or blank separated; empty: every
        hinge joint of the model, in model order.
    torque_limit : tuple of float
        Saturation of each joint's torque in N m, one value per joint or one for all;
        0 takes the model's limit for that joint (MJCF ``actuatorfrcrange``, URDF
        ``effort``), which must then exist.
    substeps : int
        Physics steps per control sample (the physics step is ``sample_time / substeps``).
    integrator : str
        MuJoCo integrator: ``RK4``, ``implicitfast``, ``implicit`` or ``Euler``.
    gravity : bool
        Whether gravity acts.
    friction : bool
        Whether the model's joint friction acts (``damping`` and ``frictionloss``).
    joint_limits : bool
        Whether the model's joint ranges act as end stops.
    contacts : bool
        Whether MuJoCo's contacts act (off: the arm passes through itself).
    encoder_step : float
        Encoder quantization step in rad (default: 20-bit absolute encoder).
    velocity_sensor : str
        ``difference`` (encoder backward difference over one sample) or ``tacho`` (true
        velocity plus Gaussian noise of ``tacho_noise_std``).
    tacho_noise_std : float
        Standard deviation of the tachometer noise in rad/s, used with ``tacho``.
    torque_sensor_noise_std : float
        Standard deviation of the joint torque sensor noise in N m.
    end_effector_site : str
        A site whose world position and velocity the ground truth carries; empty: none.
    seed : int
        Seed of the sensor noise generator.

    """

    model_file: str = param('arm6.xml', description=(
        'MJCF or URDF model file (path, or a model in flexarm_plants/models)'))
    joints: str = param('', description=(
        'commanded joints, comma separated (empty: every hinge joint)'))
    torque_limit: tuple = param((0.0,), ge=0.0, description=(
        'torque saturation per joint, or one for all (0: the model limit)'), unit='N m')
    substeps: int = param(4, ge=1, le=100000, description='physics steps per sample')
    integrator: str = param('RK4', choices=tuple(INTEGRATORS), description=(
        'MuJoCo integrator: ' + ', '.join(INTEGRATORS)))
    gravity: bool = param(True, description='gravity acts')
    friction: bool = param(True, description=(
        'joint damping and frictionloss of the model act'))
    joint_limits: bool = param(True, description=(
        'joint ranges of the model act as end stops'))
    contacts: bool = param(False, description='MuJoCo contacts act')
    encoder_step: float = param(2.0 * math.pi / 2 ** 20, gt=0.0, description=(
        'encoder quantization step'), unit='rad')
    velocity_sensor: str = param('difference', choices=VELOCITY_SENSORS, description=(
        'velocity sensor: difference (encoder backward difference) or tacho'))
    tacho_noise_std: float = param(1e-3, ge=0.0, description=(
        'tachometer noise standard deviation (velocity_sensor tacho)'), unit='rad/s')
    torque_sensor_noise_std: float = param(0.0, ge=0.0, description=(
        'joint torque sensor noise standard deviation'), unit='N m')
    end_effector_site: str = param('', description=(
        'site reported in the ground truth (empty: none)'))
    seed: int = param(0, ge=0, description='seed of the sensor noise')

    def _validate(self):
        self._require('model_file', self.model_file.strip() != '', 'a file name')
        names = split_joint_names(self.joints)
        self._require('joints', len(set(names)) == len(names), 'distinct joint names')

    @property
    def joint_list(self):
        """Return the names in ``joints`` (empty: every hinge joint of the model)."""
        return split_joint_names(self.joints)


def _as_slice(index):
    """Return ``index`` as a slice if it is a run of consecutive integers, else as is."""
    if len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        return slice(int(index[0]), int(index[0]) + len(index))
    return index


def resolve_model_file(model_file):
    """
    Return the path of a model file: as given if it exists, else in :data:`MODELS_DIR`.

    Raises
    ------
    ValueError
        If neither exists.

    """
    given = Path(os.path.expanduser(model_file))
    if given.is_file():
        return given.resolve()
    shipped = MODELS_DIR / model_file
    if not given.is_absolute() and shipped.is_file():
        return shipped
    raise ValueError(f'model_file: no such file {model_file!r} (looked in the working '
                     f'directory and in {MODELS_DIR})')


class MujocoPhysics:
    """
    The engine side: a compiled MuJoCo model with one effort actuator per commanded joint.

    Parameters
    ----------
    model_file : str or os.PathLike
        MJCF or URDF file (resolved by :func:`resolve_model_file`).
    joints : sequence of str
        Commanded hinge joints, in command order; empty: every hinge joint of the model.
    timestep : float
        Physics step in s.
    integrator : str
        A key of :data:`INTEGRATORS`.
    gravity, friction, joint_limits, contacts : bool
        Switches of gravity, joint damping + frictionloss, joint stops and contacts.

    """

    def __init__(self, model_file, joints=(), timestep=2.5e-4, integrator='RK4',
                 gravity=True, friction=True, joint_limits=True, contacts=False):
        path = resolve_model_file(str(model_file))
        try:
            spec = mujoco.MjSpec.from_file(str(path))
        except Exception as exc:  # the engine's parser error, one line
            raise ValueError(f'model_file: {path}: {str(exc).splitlines()[0]}') from None
        hinges = [j.name for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_HINGE]
        by_name = {j.name: j for j in spec.joints}
        names = tuple(joints) if joints else tuple(hinges)
        if not names:
            raise ValueError(f'joints: {path.name} has no hinge joint')
        for name in names:
            if name not in by_name:
                raise ValueError(f'joints: {path.name} has no joint {name!r} (it has '
                                 f'{", ".join(j.name for j in spec.joints) or "none"})')
            if by_name[name].type != mujoco.mjtJoint.mjJNT_HINGE:
                raise ValueError(f'joints: {name!r} is not a hinge joint (only hinge '
                                 'joints can be commanded in N m)')
        for actuator in list(spec.actuators):
            spec.delete(actuator)
        for name in names:
            actuator = spec.add_actuator(name=f'flexarm_effort_{name}', target=name,
                                         trntype=mujoco.mjtTrn.mjTRN_JOINT)
            actuator.set_to_motor()
        try:
            self.model = spec.compile()
        except Exception as exc:
            raise ValueError(f'model_file: {path}: {str(exc).splitlines()[0]}') from None
        m = self.model
        m.opt.timestep = float(timestep)
        m.opt.integrator = int(INTEGRATORS[integrator])
        off = 0
        for enabled, bits in ((gravity, (mujoco.mjtDisableBit.mjDSBL_GRAVITY,)),
                              (friction, (mujoco.mjtDisableBit.mjDSBL_DAMPER,
                                          mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS)),
                              (joint_limits, (mujoco.mjtDisableBit.mjDSBL_LIMIT,)),
                              (contacts, (mujoco.mjtDisableBit.mjDSBL_CONTACT,))):
            if not enabled:
                for bit in bits:
                    off |= int(bit)
        m.opt.disableflags |= off
        self.path = path
        self.joint_names = names
        ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
        self.qpos_index = np.array([m.jnt_qposadr[i] for i in ids])
        self.dof_index = np.array([m.jnt_dofadr[i] for i in ids])
        # Slices where the joints are consecutive (the usual case): cheaper than fancy
        # indexing on every sample.
        self._qpos = _as_slice(self.qpos_index)
        self._dof = _as_slice(self.dof_index)
        self.armature = m.dof_armature[self.dof_index].copy()
        limited = m.jnt_actfrclimited[ids]
        upper = np.abs(m.jnt_actfrcrange[ids]).min(axis=1)
        #: Model torque limit per joint, N m (nan where the model sets none).
        self.model_torque_limit = np.where(limited, upper, np.nan)
        # The plant saturates the command itself (at its own, possibly other, limits).
        m.jnt_actfrclimited[ids] = 0
        self.data = mujoco.MjData(m)
        self._query = mujoco.MjData(m)  # model queries never touch the simulated state
        self._friction_dof = int(mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF)

    # ------------------------------------------------------------------ state
    def reset(self, position, velocity):
        """Set the commanded joints' positions/velocities (others at the model's qpos0)."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[self.qpos_index] = position
        d.qvel[self.dof_index] = velocity
        mujoco.mj_forward(m, d)

    def step(self, torque, substeps):
        """Hold ``torque`` (N m, per joint) over ``substeps`` physics steps, then forward."""
        m, d = self.model, self.data
        d.ctrl[:] = torque
        mujoco.mj_step(m, d, nstep=substeps)
        # The sensors read the new state with the held command still applied.
        mujoco.mj_forward(m, d)

    @property
    def position(self):
        """numpy.ndarray: joint positions, rad (a copy)."""
        return self.data.qpos[self._qpos].copy()

    @property
    def velocity(self):
        """numpy.ndarray: joint velocities, rad/s (a copy)."""
        return self.data.qvel[self._dof].copy()

    @property
    def acceleration(self):
        """numpy.ndarray: joint accelerations at the current state and command, rad/s^2."""
        return self.data.qacc[self._dof].copy()

    def transmitted_torque(self):
        """
        Torque transmitted from each drive into its link (a joint torque sensor), N m.

        ``qfrc_actuator + qfrc_damper + frictionloss force - armature * qacc`` of the joint:
        what the drive applies, less its friction and its rotor's inertial torque.
        """
        d = self.data
        dof = self._dof
        torque = d.qfrc_actuator[dof] + d.qfrc_damper[dof] - self.armature * d.qacc[dof]
        nefc = d.nefc
        if nefc:
            friction_rows = d.efc_type[:nefc] == self._friction_dof
            if friction_rows.all():
                # Only dof friction acts (no stop, contact, ...): its Jacobian rows are
                # unit vectors, so qfrc_constraint is exactly the friction force per dof.
                torque += d.qfrc_constraint[dof]
            elif friction_rows.any():
                friction = np.bincount(d.efc_id[:nefc][friction_rows],
                                       weights=d.efc_force[:nefc][friction_rows],
                                       minlength=self.model.nv)
                torque += friction[dof]
        return torque

    def forward_dynamics(self, position, velocity, torque):
        """
        Joint accelerations of the model at a state under joint torques (a query).

        Parameters
        ----------
        position, velocity, torque : array_like
            Commanded joints' positions (rad), velocities (rad/s) and torques (N m);
            the other joints at the model's qpos0 and at rest.

        Returns
        -------
        numpy.ndarray
            Accelerations of the commanded joints, rad/s^2 (friction, stops and contacts
            as switched on; the torques are not saturated).

        """
        m, q = self.model, self._query
        mujoco.mj_resetData(m, q)
        q.qpos[self.qpos_index] = position
        q.qvel[self.dof_index] = velocity
        q.ctrl[:] = torque
        mujoco.mj_forward(m, q)
        return q.qacc[self.dof_index].copy()

    def bias_torque(self, position, velocity=None):
        """
        Torque ``c(q, qd) + g(q)`` that holds the joints at zero acceleration (a query).

        Parameters
        ----------
        position : array_like
            Commanded joints' positions, rad.
        velocity : array_like, optional
            Their velocities, rad/s (default: at rest, giving the gravity torque g(q)).

        Returns
        -------
        numpy.ndarray
            N m per commanded joint (MuJoCo's ``qfrc_bias``).

        """
        m, q = self.model, self._query
        mujoco.mj_resetData(m, q)
        q.qpos[self.qpos_index] = position
        if velocity is not None:
            q.qvel[self.dof_index] = velocity
        mujoco.mj_forward(m, q)
        return q.qfrc_bias[self.dof_index].copy()

    def site_id(self, name):
        """Return the id of a site, or raise ValueError naming the model's sites."""
        sid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, name)
        if sid < 0:
            sites = [mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_SITE, i)
                     for i in range(self.model.nsite)]
            raise ValueError(f'end_effector_site: {self.path.name} has no site {name!r} '
                             f'(it has {", ".join(s or "?" for s in sites) or "none"})')
        return sid

    def site_state(self, site):
        """Return ``(position, linear velocity)`` of a site in the world frame."""
        jacp = np.zeros((3, self.model.nv))
        mujoco.mj_jacSite(self.model, self.data, jacp, None, site)
        return self.data.site_xpos[site].copy(), jacp @ self.data.qvel

    # ------------------------------------------------------------ model queries
    def _query_at(self, position, velocity=None):
        m, q = self.model, self._query
        mujoco.mj_resetData(m, q)
        q.qpos[self.qpos_index] = position
        if velocity is not None:
            q.qvel[self.dof_index] = velocity
        return m, q

    def mass_matrix(self, position):
        """
        Joint-space mass matrix of the commanded joints at a pose (a query).

        Parameters
        ----------
        position : array_like
            Commanded joints' positions, rad (the others at qpos0).

        Returns
        -------
        numpy.ndarray
            (n, n) in kg m^2, the rotors' ``armature`` included on the diagonal.

        """
        m, q = self._query_at(position)
        mujoco.mj_forward(m, q)
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, q, full)
        return full[np.ix_(self.dof_index, self.dof_index)]

    def site_kinematics(self, position, site):
        """
        World pose and Jacobian of a site at a pose (a query).

        Parameters
        ----------
        position : array_like
            Commanded joints' positions, rad.
        site : int
            Site id (:meth:`site_id`).

        Returns
        -------
        point : numpy.ndarray
            (3,) position, m.
        rotation : numpy.ndarray
            (3, 3) orientation (columns: the site's axes in the world frame).
        jacobian : numpy.ndarray
            (6, n): linear (m/rad) over angular (rad/rad) velocity per joint rate.

        """
        # Only positions enter the kinematics; the query data's other joints stay at
        # qpos0 (every query sets them so), so no reset is needed here.
        m, q = self.model, self._query
        q.qpos[self.qpos_index] = position
        mujoco.mj_kinematics(m, q)
        mujoco.mj_comPos(m, q)
        jacp = np.zeros((3, m.nv))
        jacr = np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, q, jacp, jacr, site)
        jacobian = np.vstack([jacp[:, self.dof_index], jacr[:, self.dof_index]])
        return (q.site_xpos[site].copy(), q.site_xmat[site].reshape(3, 3).copy(), jacobian)

    def site_points(self, positions, site):
        """
        World positions of a site at many poses (forward kinematics only).

        Parameters
        ----------
        positions : array_like
            (K, n) commanded joints' positions, rad.
        site : int
            Site id.

        Returns
        -------
        numpy.ndarray
            (K, 3) in m.

        """
        m, q = self.model, self._query
        mujoco.mj_resetData(m, q)
        rows = np.asarray(positions, dtype=float)
        out = np.empty((rows.shape[0], 3))
        index = self.qpos_index
        for k, row in enumerate(rows):
            q.qpos[index] = row
            mujoco.mj_kinematics(m, q)
            out[k] = q.site_xpos[site]
        return out

    def inverse_dynamics(self, position, velocity, acceleration):
        """
        Joint torques that give an acceleration at a state (rigid bodies and rotors).

        Parameters
        ----------
        position, velocity, acceleration : array_like
            Commanded joints' values (rad, rad/s, rad/s^2).

        Returns
        -------
        numpy.ndarray
            ``M(q) qdd + c(q, qd) + g(q)`` plus the joints' viscous damping (when the
            ``friction`` switch is on), N m; the dry friction is left out (a constraint
            force, not a function of the state).

        """
        m, q = self._query_at(position, velocity)
        mujoco.mj_forward(m, q)
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, q, full)
        dof = self.dof_index
        # qfrc_passive is the damping (and any spring) as the friction switch sets it.
        return (full[np.ix_(dof, dof)] @ np.asarray(acceleration, dtype=float)
                + q.qfrc_bias[dof] - q.qfrc_passive[dof])


class MujocoPlant(Plant):
    """
    Sampled simulation of a MuJoCo model with encoders and joint torque sensors.

    A :class:`~flexarm_plants.plant_interface.Plant`: the base class gives the
    construction, ``params``, ``sample_time``, ``time``, ``reset``, ``step`` (with its
    command check), ``measure()`` and ``truth()``; this class writes the physics and the
    sensors.

    Parameters
    ----------
    params : MujocoPlantParams
        Model file, joints, limits, physics and sensor parameters.
    sample_time : float
        Control sample time in s (> 0); the command is held over one sample.
    initial_position : array_like, optional
        Initial positions of the commanded joints, rad (default: zeros).
    initial_velocity : array_like, optional
        Initial velocities, rad/s (default: zeros).

    """

    params_type = MujocoPlantParams
    effort_unit = 'N m'

    def _setup(self):
        params = self.params
        self.physics = MujocoPhysics(
            params.model_file, params.joint_list, self.sample_time / params.substeps,
            params.integrator, params.gravity, params.friction, params.joint_limits,
            params.contacts)
        self.joint_names = self.physics.joint_names
        n = len(self.joint_names)
        self._torque_limit = self._resolve_torque_limit(params.torque_limit, n)
        self._negative_limit = -self._torque_limit
        self._site = (self.physics.site_id(params.end_effector_site)
                      if params.end_effector_site else None)
        site = params.end_effector_site
        self.truth_names = self.joint_names + (
            (f'{site}_x', f'{site}_y', f'{site}_z') if site else ())

    def _resolve_torque_limit(self, given, n):
        if len(given) not in (1, n):
            raise ValueError(f'torque_limit must have 1 or {n} values, one per joint of '
                             f'{", ".join(self.joint_names)} (got {len(given)})')
        limit = np.array(given * n if len(given) == 1 else given, dtype=float)
        from_model = limit == 0.0
        limit[from_model] = self.physics.model_torque_limit[from_model]
        missing = [name for name, v in zip(self.joint_names, limit) if not np.isfinite(v)]
        if missing:
            raise ValueError(f'torque_limit: the model sets no torque limit for '
                             f'{", ".join(missing)}; give one (N m)')
        if np.any(limit <= 0.0):
            raise ValueError(f'torque_limit must be > 0 for every joint (got {limit})')
        return limit

    # ------------------------------------------------------------------ state
    def _reset(self, initial_position, initial_velocity=None):
        """Set the state; the noise generator restarts from ``seed``."""
        v = (np.zeros(len(self.joint_names)) if initial_velocity is None
             else np.array(self.finite_values(initial_velocity, 'initial_velocity')))
        self.physics.reset(np.array(initial_position), v)
        self._applied = np.zeros(len(self.joint_names))
        self._rng = np.random.default_rng(self.params.seed)
        self._encoder = self._read_encoder()
        self._previous_encoder = self._encoder
        self._read_sensors()

    def _read_encoder(self):
        step = self.params.encoder_step
        return np.round(self.physics.position / step) * step

    def _read_sensors(self):
        # Noise is drawn here, once per sample and in a fixed order, so that measure() is
        # a pure function of the state and two instances draw the same numbers.
        p = self.params
        n = len(self.joint_names)
        if p.velocity_sensor == 'tacho':
            velocity = self.physics.velocity
            if p.tacho_noise_std > 0.0:
                velocity = velocity + p.tacho_noise_std * self._rng.standard_normal(n)
        else:
            velocity = (self._encoder - self._previous_encoder) / self.sample_time
        torque = self.physics.transmitted_torque()
        if p.torque_sensor_noise_std > 0.0:
            torque = torque + p.torque_sensor_noise_std * self._rng.standard_normal(n)
        self._velocity_reading = velocity
        self._torque_reading = torque

    @property
    def position(self):
        """numpy.ndarray: true joint positions, rad (a copy)."""
        return self.physics.position

    @property
    def velocity(self):
        """numpy.ndarray: true joint velocities, rad/s (a copy)."""
        return self.physics.velocity

    applied_torque = copied_array(
        '_applied', 'numpy.ndarray: torque applied during the last sample, N m (a copy).')
    torque_limit = copied_array(
        '_torque_limit', 'numpy.ndarray: torque saturation per joint, N m (a copy).')

    def limit_torque(self, command):
        """Return the command (one finite number per joint) saturated at the limits."""
        u = np.array(self.finite_values(command, 'command'))
        return np.clip(u, self._negative_limit, self._torque_limit)

    def _step(self, command):
        """Advance one sample with the saturated command held; read the sensors."""
        self._applied = np.clip(np.array(command), self._negative_limit, self._torque_limit)
        self.physics.step(self._applied, self.params.substeps)
        self._previous_encoder = self._encoder
        self._encoder = self._read_encoder()
        self._read_sensors()

    # --------------------------------------------------------------- sensors
    def sense(self):
        """
        Read the sensors; a pure function of the current state.

        Returns
        -------
        tuple
            Encoder positions (rad), velocities (rad/s, see ``velocity_sensor``), the
            joint torque sensors (N m; the ``effort``), and None (no coupling torque).

        """
        return (self._encoder.tolist(), self._velocity_reading.tolist(),
                self._torque_reading.tolist(), None)

    def true_values(self):
        """
        Ground truth: joint positions, velocities and applied torques, and the site.

        Returns
        -------
        tuple
            Ordered as ``truth_names``: the joints (+ ``<site>_x/_y/_z`` in m and m/s,
            effort 0).

        """
        position, velocity, effort = self.position, self.velocity, self._applied
        if self._site is None:
            return position.tolist(), velocity.tolist(), effort.tolist()
        site_position, site_velocity = self.physics.site_state(self._site)
        return (position.tolist() + site_position.tolist(),
                velocity.tolist() + site_velocity.tolist(), effort.tolist() + [0.0] * 3)
