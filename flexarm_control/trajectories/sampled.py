"""
Time-sampled joint trajectories and the builders that produce them.

``SampledTrajectory`` stores positions, velocities and accelerations at
strictly increasing instants starting at 0 and interpolates them linearly in
between.  ``cartesian_trajectory`` samples a path + motion law through the
inverse kinematics (velocities and accelerations from the Jacobian, not from
finite differences); ``joint_point_to_point`` builds a bang-bang move per
joint.
"""

import numpy as np

from .profiles import BangBangProfile


class SampledTrajectory:
    """
    Joint trajectory given at discrete instants.

    Parameters
    ----------
    joint_names : sequence of str
        Names of the ``nj`` joints (unique).
    times : array_like, shape (N,)
        Sample instants in seconds; ``times[0] == 0``, strictly increasing.
    positions, velocities, accelerations : array_like, shape (N, nj)
        Finite joint values at ``times``.

    Notes
    -----
    Arrays are stored as read-only copies.  Between samples the values are
    interpolated linearly (each of position, velocity, acceleration on its
    own); before ``0`` the first position and after ``duration`` the last
    position is held, with zero velocity and acceleration.

    """

    def __init__(self, joint_names, times, positions, velocities, accelerations):
        self.joint_names = tuple(str(name) for name in joint_names)
        n_joints = len(self.joint_names)
        if n_joints == 0 or len(set(self.joint_names)) != n_joints:
            raise ValueError('joint_names must be a non-empty sequence of unique names')
        times = np.array(times, dtype=float)
        if times.ndim != 1 or times.size < 1:
            raise ValueError(f'times must have shape (N,) with N >= 1, got {times.shape}')
        if not np.all(np.isfinite(times)):
            raise ValueError('times must be finite')
        if times[0] != 0.0:
            raise ValueError(f'times must start at 0, got {times[0]!r}')
        if np.any(np.diff(times) <= 0.0):
            raise ValueError('times must be strictly increasing')
        arrays = []
        for name, values in (('positions', positions), ('velocities', velocities),
                             ('accelerations', accelerations)):
            values = np.array(values, dtype=float)
            if values.shape != (times.size, n_joints):
                raise ValueError(f'{name} must have shape {(times.size, n_joints)}, '
                                 f'got {values.shape}')
            if not np.all(np.isfinite(values)):
                raise ValueError(f'{name} must be finite')
            values.setflags(write=False)
            arrays.append(values)
        times.setflags(write=False)
        self.times = times
        self.positions, self.velocities, self.accelerations = arrays

    @property
    def duration(self):
        """Last sample instant ``times[-1]`` in seconds."""
        return float(self.times[-1])

    def __len__(self):
        return self.times.size

    def sample_many(self, t_array):
        """
        Interpolate at many instants.

        Parameters
        ----------
        t_array : array_like, shape (M,)
            Query instants in seconds (any order, may lie outside).

        Returns
        -------
        positions, velocities, accelerations : numpy.ndarray, shape (M, nj)
            At ``t == times[k]`` the stored row ``k`` is returned exactly.

        """
        t = np.asarray(t_array, dtype=float).reshape(-1)
        if np.any(np.isnan(t)):
            raise ValueError('t must not contain NaN')
        times = self.times
        last = times.size - 1
        clipped = np.clip(t, 0.0, times[-1])
        lower = np.clip(np.searchsorted(times, clipped, side='right') - 1, 0, last)
        upper = np.minimum(lower + 1, last)
        gap = times[upper] - times[lower]
        # weight is exactly 0 at a sample instant, so row + 0 * delta == row.
        weight = np.where(gap > 0.0, (clipped - times[lower]) / np.where(gap > 0.0, gap, 1.0),
                          0.0)[:, np.newaxis]

        def interpolate(values):
            return values[lower] + weight * (values[upper] - values[lower])

        positions = interpolate(self.positions)
        outside = ((t < 0.0) | (t > times[-1]))[:, np.newaxis]
        velocities = np.where(outside, 0.0, interpolate(self.velocities))
        accelerations = np.where(outside, 0.0, interpolate(self.accelerations))
        return positions, velocities, accelerations

    def sample(self, t):
        """
        Interpolate at one instant.

        Parameters
        ----------
        t : float
            Query instant in seconds.

        Returns
        -------
        position, velocity, acceleration : numpy.ndarray, shape (nj,)
            Same values as :meth:`sample_many`.

        """
        positions, velocities, accelerations = self.sample_many([float(t)])
        return positions[0], velocities[0], accelerations[0]


def sample_times(duration, sample_time):
    """
    Sample instants ``k * Ts`` for ``k = 0 .. round(duration / Ts)``.

    Parameters
    ----------
    duration : float
        Trajectory length in seconds, > 0 and an integer multiple of
        ``sample_time`` (to a relative 1e-9).
    sample_time : float
        Sampling period ``Ts`` in seconds, > 0.

    Returns
    -------
    numpy.ndarray, shape (round(duration / Ts) + 1,)
        The last element is set to ``duration`` exactly.

    """
    duration, sample_time = float(duration), float(sample_time)
    if not np.isfinite(sample_time) or sample_time <= 0.0:
        raise ValueError(f'sample_time must be finite and > 0, got {sample_time!r}')
    if not np.isfinite(duration) or duration <= 0.0:
        raise ValueError(f'duration must be finite and > 0, got {duration!r}')
    n_steps = int(round(duration / sample_time))
    if n_steps < 1 or abs(n_steps * sample_time - duration) > 1e-9 * duration:
        raise ValueError(f'duration ({duration!r} s) must be a positive integer multiple '
                         f'of sample_time ({sample_time!r} s)')
    times = np.arange(n_steps + 1) * sample_time
    times[-1] = duration
    return times


def cartesian_trajectory(path, profile, kinematics, joint_names, sample_time):
    """
    Sample a Cartesian path driven by a motion law, through inverse kinematics.

    Parameters
    ----------
    path : LinePath or CirclePath
        Geometric path parametrised by arc length.
    profile : BangBangProfile or TrapezoidalAccelerationProfile
        Motion law ``s(t)``; its ``distance`` must equal ``path.length``.
    kinematics : ScaraKinematics
        Arm model (fixes the elbow branch).
    joint_names : sequence of str
        Two joint names.
    sample_time : float
        Sampling period in seconds; ``profile.duration`` must be a multiple.

    Returns
    -------
    SampledTrajectory
        ``q = IK(p(s(t)))`` (continuous, unwrapped along time),
        ``qd = J^-1 pd``, ``qdd = J^-1 (pdd - Jdot qd)``.

    """
    if abs(profile.distance - path.length) > 1e-9 * path.length:
        raise ValueError(f'profile.distance ({profile.distance!r}) must equal '
                         f'path.length ({path.length!r})')
    times = sample_times(profile.duration, sample_time)
    s, sd, sdd = profile.evaluate(times)
    tangent = path.first_derivative(s)
    point_velocity = tangent * sd[:, np.newaxis]
    point_acceleration = (tangent * sdd[:, np.newaxis]
                          + path.second_derivative(s) * (sd ** 2)[:, np.newaxis])
    # IK wraps q1 into [-pi, pi]; unwrap so the joint path has no 2*pi jumps.
    positions = np.unwrap(kinematics.inverse(path.point(s)), axis=0)
    velocities = kinematics.joint_velocity(positions, point_velocity)
    accelerations = kinematics.joint_acceleration(positions, velocities, point_acceleration)
    return SampledTrajectory(joint_names, times, positions, velocities, accelerations)


def joint_point_to_point(joint_names, start, displacement, duration, sample_time):
    """
    Rest-to-rest bang-bang move of every joint, all finishing together.

    Parameters
    ----------
    joint_names : sequence of str
        Names of the ``nj`` joints.
    start : array_like, shape (nj,)
        Start positions in rad.
    displacement : array_like, shape (nj,)
        Signed travel of each joint in rad.
    duration : float
        Motion time in seconds (multiple of ``sample_time``).
    sample_time : float
        Sampling period in seconds.

    Returns
    -------
    SampledTrajectory
        Joint ``j`` follows ``start[j] + BangBangProfile(displacement[j], duration)``.

    """
    joint_names = tuple(joint_names)
    start = np.asarray(start, dtype=float)
    displacement = np.asarray(displacement, dtype=float)
    shape = (len(joint_names),)
    if start.shape != shape or displacement.shape != shape:
        raise ValueError(f'start and displacement must have shape {shape}, '
                         f'got {start.shape} and {displacement.shape}')
    times = sample_times(duration, sample_time)
    columns = [BangBangProfile(d, duration).evaluate(times) for d in displacement]
    positions = start + np.stack([c[0] for c in columns], axis=-1)
    velocities = np.stack([c[1] for c in columns], axis=-1)
    accelerations = np.stack([c[2] for c in columns], axis=-1)
    return SampledTrajectory(joint_names, times, positions, velocities, accelerations)
