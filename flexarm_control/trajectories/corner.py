"""
Two-axis sharp (90 degree) corner at constant speed: the CMM tracking task of SPEC S3.

After a dwell at the start point the reference moves along axis A at the constant speed
``v`` for one leg, turns through 90 degrees without slowing down and moves along axis B for
a second leg of the same length, then holds the end point. Each axis's reference is a ramp
whose velocity steps between 0 and ``v`` (the paper's "sharp corner": the corner is neither
rounded nor slowed down), so the reference accelerations are impulses and are given as 0.

Speeds of the paper: 3.33, 37.5 and 93.8 mm/s; it gives no leg length. Ours: each leg at
least 50 mm long AND at least 2 s long (50 mm at 3.33 mm/s, 75 mm at 37.5 mm/s, 187.6 mm at
93.8 mm/s), so the slowest loop compared (the PI on the flexible drive, closed-loop time
constant about 0.8 s) has settled from the start before the corner, rounded to a whole
number of samples so that the corner and the end fall on sample instants (the PTC's corner
error is about one sample of travel, so an unaligned corner would make it depend on the
sub-sample phase).
"""

import math

import numpy as np

from .sampled import SampledTrajectory

#: The published corner speeds [m/s].
PAPER_SPEEDS = (3.33e-3, 37.5e-3, 93.8e-3)
#: Shortest leg [m].
MIN_LEG_LENGTH = 0.05
#: Shortest leg duration [s].
MIN_LEG_DURATION = 2.0
#: Default dwell before the motion starts [s].
DEFAULT_DWELL = 0.5


def _positive(value, name):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) \
            or not math.isfinite(value) or value <= 0.0:
        raise ValueError(f'{name} must be a finite number > 0 (got {value!r})')
    return float(value)


def _non_negative(value, name):
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or value < 0.0:
        raise ValueError(f'{name} must be a finite number >= 0 (got {value!r})')
    return value


def _point(start):
    start = np.asarray(start, dtype=float)
    if start.shape != (2,) or not np.all(np.isfinite(start)):
        raise ValueError(f'start must be 2 finite numbers (got {start!r})')
    return float(start[0]), float(start[1])


def leg_samples(speed, sample_time, leg_length=None):
    """
    Return the number of samples per leg.

    Parameters
    ----------
    speed : float
        Path speed ``v`` [m/s], > 0.
    sample_time : float
        Ts [s], > 0.
    leg_length : float, optional
        Wanted leg length [m]; default ``max(MIN_LEG_LENGTH, v * MIN_LEG_DURATION)``.

    Returns
    -------
    int
        ``round(leg_length / (v Ts))``, >= 1.

    """
    v = _positive(speed, 'speed')
    ts = _positive(sample_time, 'sample_time')
    if leg_length is None:
        leg_length = max(MIN_LEG_LENGTH, v * MIN_LEG_DURATION)
    length = _positive(leg_length, 'leg_length')
    return max(1, int(round(length / (v * ts))))


def corner_leg_length(speed, sample_time, leg_length=None):
    """
    Leg length the trajectory actually uses: a whole number of samples of travel.

    Parameters
    ----------
    speed, sample_time, leg_length
        As :func:`leg_samples`.

    Returns
    -------
    float
        ``leg_samples * v * Ts`` [m].

    """
    return leg_samples(speed, sample_time, leg_length) * float(speed) * float(sample_time)


def corner_path(leg_length, start=(0.0, 0.0), extension=0.0):
    """
    Return the corner as a polyline in the plane of the two axes.

    Parameters
    ----------
    leg_length : float
        Length of each leg [m], > 0.
    start : array_like
        Start point (axis A, axis B) [m].
    extension : float
        Straight continuation added before the start and after the end [m], >= 0. With
        it the distance to the path stays normal to the legs when the carriage overshoots
        the end point or lags behind the start (a tangential error, not a contour error).

    Returns
    -------
    numpy.ndarray, shape (3, 2) or (4, 2) or (5, 2)
        Vertices in travel order, for
        :func:`flexarm_control.evaluation.path_error.signed_path_distance`.

    """
    length = _positive(leg_length, 'leg_length')
    x0, y0 = _point(start)
    extension = _non_negative(extension, 'extension')
    vertices = [[x0, y0], [x0 + length, y0], [x0 + length, y0 + length]]
    if extension > 0.0:
        vertices = ([[x0 - extension, y0]] + vertices
                    + [[x0 + length, y0 + length + extension]])
    return np.array(vertices)


def corner_trajectory(speed, sample_time, leg_length=None, dwell=DEFAULT_DWELL,
                      joint_names=('axis1', 'axis2'), start=(0.0, 0.0)):
    """
    Sample the constant-speed corner at ``k * sample_time``.

    Parameters
    ----------
    speed, sample_time
        As :func:`leg_samples`.
    leg_length : float, optional
        Wanted leg length [m] (rounded to whole samples, :func:`corner_leg_length`);
        default the module's rule (>= 50 mm and >= 2 s).
    dwell : float
        Hold at the start point before the motion [s], >= 0 (rounded to whole samples).
    joint_names : sequence of str
        The axis moving first (A) and the axis moving second (B).
    start : array_like
        Start point [m].

    Returns
    -------
    SampledTrajectory
        Sample ``k``: arc length ``s = v Ts (k - k_dwell)`` clipped to ``[0, 2 L]``;
        velocities the leg velocities (0 or ``v``; at the corner sample axis B's);
        accelerations 0. The last sample is the end of the second leg.

    """
    v = _positive(speed, 'speed')
    ts = _positive(sample_time, 'sample_time')
    dwell = _non_negative(dwell, 'dwell')
    x0, y0 = _point(start)
    n_leg = leg_samples(v, ts, leg_length)
    n_dwell = int(round(dwell / ts))
    k = np.arange(n_dwell + 2 * n_leg + 1)
    travelled = np.clip(k - n_dwell, 0, 2 * n_leg)       # samples of travel
    step = v * ts
    length = n_leg * step
    positions = np.empty((k.size, 2))
    positions[:, 0] = x0 + np.minimum(travelled, n_leg) * step
    positions[:, 1] = y0 + np.maximum(travelled - n_leg, 0) * step
    # Land exactly on the vertices (no rounding drift from the products above).
    positions[travelled >= n_leg, 0] = x0 + length
    velocities = np.zeros((k.size, 2))
    moving = (k >= n_dwell) & (travelled < 2 * n_leg)
    velocities[moving & (travelled < n_leg), 0] = v
    velocities[moving & (travelled >= n_leg), 1] = v
    return SampledTrajectory(joint_names, k * ts, positions, velocities,
                             np.zeros((k.size, 2)))
