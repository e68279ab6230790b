"""
Reference trajectories of the flywheel rig that emulates a 2-link SCARA arm.

All Cartesian trajectories use ``ScaraKinematics((0.33, 0.33), elbow='down')``
(``q2 > 0``) by default.  Both paths stay well inside the annulus
``0 < r < 0.66 m`` (line: 0.376 m ... 0.619 m; circle: 0.392 m ... 0.542 m),
so they never reach a singularity and never change branch.

``'point_to_point'``
    Joint space, from ``(0, 0)`` rad each joint turns ``+pi/2`` in 2 s with a
    bang-bang acceleration (1 s at ``+a``, 1 s at ``-a``).
``'linear'``
    Tool from ``(-0.3, 0.54)`` m to ``(0.6, 0.15)`` m along a straight line in
    6 s (``duration`` overrides it; the paper sweeps 2 s ... 6 s by 0.5 s, see
    ``LINEAR_SWEEP_DURATIONS``), trapezoidal-acceleration motion law.
``'circle'``
    Tool once around the circle of centre ``(0.33, 0.33)`` m and diameter
    0.15 m in 4 s, trapezoidal-acceleration law along the arc length.  It
    starts at polar angle ``-pi/2`` about the centre, i.e. at
    ``(0.33, 0.255)`` m, and runs counter-clockwise.

The trapezoidal-acceleration law uses ``PROFILE_ACCEL_FRACTION = 1/4`` (each
of the acceleration and deceleration phases lasts a quarter of the duration)
and ``PROFILE_JERK_FRACTION = 1/3`` (each phase is jerk ramp, plateau, jerk
ramp of equal length).

``print_peak_rate_table()`` prints the peak joint speeds and accelerations
of every trajectory (the table in ``docs/trajectories.md``).
"""

import numpy as np

from .paths import CirclePath, LinePath
from .profiles import TrapezoidalAccelerationProfile
from .sampled import cartesian_trajectory, joint_point_to_point
from .scara import ScaraKinematics

JOINT_NAMES = ('joint1', 'joint2')
TRAJECTORIES = ('point_to_point', 'linear', 'circle')

LINK_LENGTHS = (0.33, 0.33)
ELBOW_BRANCH = 'down'

POINT_TO_POINT_START = (0.0, 0.0)
POINT_TO_POINT_DISPLACEMENT = (0.5 * np.pi, 0.5 * np.pi)
POINT_TO_POINT_DURATION = 2.0

LINE_START = (-0.3, 0.54)
LINE_END = (0.6, 0.15)
LINE_DURATION = 6.0
LINEAR_SWEEP_DURATIONS = tuple(2.0 + 0.5 * k for k in range(9))

CIRCLE_CENTRE = (0.33, 0.33)
CIRCLE_DIAMETER = 0.15
CIRCLE_START_ANGLE = -0.5 * np.pi
CIRCLE_COUNTER_CLOCKWISE = True
CIRCLE_DURATION = 4.0

PROFILE_ACCEL_FRACTION = 0.25
PROFILE_JERK_FRACTION = 1.0 / 3.0

REFERENCE_PATH_POINTS = 20000


def _check_name(name):
    if name not in TRAJECTORIES:
        raise ValueError(f'unknown trajectory {name!r}; valid names: {", ".join(TRAJECTORIES)}')


def default_kinematics():
    """Arm model of the paper: links 0.33 m / 0.33 m, elbow-down branch (q2 > 0)."""
    return ScaraKinematics(LINK_LENGTHS, elbow=ELBOW_BRANCH)


def flywheel_path(name):
    """
    Geometric path of a Cartesian trajectory.

    Parameters
    ----------
    name : {'linear', 'circle'}
        Trajectory name.

    Returns
    -------
    LinePath or CirclePath

    """
    _check_name(name)
    if name == 'linear':
        return LinePath(LINE_START, LINE_END)
    if name == 'circle':
        return CirclePath(CIRCLE_CENTRE, CIRCLE_DIAMETER, CIRCLE_START_ANGLE,
                          counter_clockwise=CIRCLE_COUNTER_CLOCKWISE)
    raise ValueError(f'{name!r} is a joint-space trajectory without a Cartesian path')


def flywheel_trajectory(name, sample_time=0.001, duration=None, kinematics=None):
    """
    Build one of the paper's reference trajectories.

    Parameters
    ----------
    name : {'point_to_point', 'linear', 'circle'}
        Trajectory name.
    sample_time : float, optional
        Sampling period in seconds.  Default 1 ms.
    duration : float, optional
        Overrides the default duration (2 s, 6 s, 4 s respectively); must be
        a multiple of ``sample_time``.
    kinematics : ScaraKinematics, optional
        Arm model for the Cartesian trajectories; default
        :func:`default_kinematics`.

    Returns
    -------
    SampledTrajectory
        Joints ``JOINT_NAMES``.

    Raises
    ------
    ValueError
        For an unknown name (the message lists the valid ones), a bad
        duration/sample time or an unreachable path.

    """
    _check_name(name)
    if name == 'point_to_point':
        return joint_point_to_point(
            JOINT_NAMES, POINT_TO_POINT_START, POINT_TO_POINT_DISPLACEMENT,
            POINT_TO_POINT_DURATION if duration is None else duration, sample_time)
    if kinematics is None:
        kinematics = default_kinematics()
    if duration is None:
        duration = LINE_DURATION if name == 'linear' else CIRCLE_DURATION
    path = flywheel_path(name)
    profile = TrapezoidalAccelerationProfile(path.length, duration,
                                             accel_fraction=PROFILE_ACCEL_FRACTION,
                                             jerk_fraction=PROFILE_JERK_FRACTION)
    return cartesian_trajectory(path, profile, kinematics, JOINT_NAMES, sample_time)


def flywheel_reference_path(name, kinematics=None):
    """
    Dense polyline of the geometric Cartesian path, for plotting and errors.

    Parameters
    ----------
    name : {'point_to_point', 'linear', 'circle'}
        Trajectory name.
    kinematics : ScaraKinematics, optional
        If given, the path is checked to be reachable (ValueError otherwise).

    Returns
    -------
    numpy.ndarray, shape (REFERENCE_PATH_POINTS, 2) or None
        Points equally spaced in arc length from start to end (inclusive);
        ``None`` for ``'point_to_point'``, which is defined in joint space.

    """
    _check_name(name)
    if name == 'point_to_point':
        return None
    path = flywheel_path(name)
    points = path.point(np.linspace(0.0, path.length, REFERENCE_PATH_POINTS))
    if kinematics is not None:
        kinematics.inverse(points)
    return points


def peak_joint_rates(trajectory):
    """
    Peak absolute joint speed and acceleration of a trajectory.

    Parameters
    ----------
    trajectory : SampledTrajectory
        Any trajectory.

    Returns
    -------
    speeds, accelerations : numpy.ndarray, shape (nj,)
        ``max |qd|`` in rad/s and ``max |qdd|`` in rad/s^2 per joint.

    """
    return (np.max(np.abs(trajectory.velocities), axis=0),
            np.max(np.abs(trajectory.accelerations), axis=0))


def peak_rate_table(sample_time=0.001):
    """
    Peak joint rates of all trajectories, including the linear sweep.

    Parameters
    ----------
    sample_time : float, optional
        Sampling period in seconds.

    Returns
    -------
    list of tuple
        ``(label, duration, speeds, accelerations)`` rows.

    """
    cases = [('point_to_point', None), ('circle', None)]
    cases += [('linear', d) for d in LINEAR_SWEEP_DURATIONS]
    rows = []
    for name, duration in cases:
        trajectory = flywheel_trajectory(name, sample_time, duration=duration)
        speeds, accelerations = peak_joint_rates(trajectory)
        rows.append((name, trajectory.duration, speeds, accelerations))
    return rows


def print_peak_rate_table(sample_time=0.001):
    """Print :func:`peak_rate_table` as a Markdown table."""
    print('| trajectory | T [s] | max abs qd1 [rad/s] | max abs qd2 [rad/s] '
          '| max abs qdd1 [rad/s^2] | max abs qdd2 [rad/s^2] |')
    print('|---|---|---|---|---|---|')
    for name, duration, speeds, accelerations in peak_rate_table(sample_time):
        print(f'| {name} | {duration:.1f} | {speeds[0]:.3f} | {speeds[1]:.3f} '
              f'| {accelerations[0]:.3f} | {accelerations[1]:.3f} |')
