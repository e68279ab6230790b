"""Tests of the ROS-free trajectory generators (profiles, SCARA IK, paths, sampling)."""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest

from flexarm_control.trajectories import (
    BangBangProfile,
    CirclePath,
    JOINT_NAMES,
    LINEAR_SWEEP_DURATIONS,
    LinePath,
    SampledTrajectory,
    ScaraKinematics,
    TRAJECTORIES,
    TrapezoidalAccelerationProfile,
    cartesian_trajectory,
    flywheel_reference_path,
    flywheel_trajectory,
    joint_point_to_point,
    peak_joint_rates,
)

LINE_START = np.array([-0.3, 0.54])
LINE_END = np.array([0.6, 0.15])
CIRCLE_CENTRE = np.array([0.33, 0.33])
CIRCLE_RADIUS = 0.075
SAMPLE_TIME = 1e-3


@pytest.fixture(scope='module')
def kinematics():
    return ScaraKinematics((0.33, 0.33), elbow='down')


@pytest.fixture(scope='module', params=['linear', 'circle'])
def cartesian_case(request):
    return request.param, flywheel_trajectory(request.param, SAMPLE_TIME)


def _cross(a, b):
    """z-component of the planar cross product a x b."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _wrap(angle):
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


# --------------------------------------------------------------------------- kinematics

def test_fk_of_ik_is_identity_on_reachable_grid(kinematics):
    radius = np.linspace(0.01, 0.66, 60)
    angle = np.linspace(-np.pi, np.pi, 73)
    rr, aa = np.meshgrid(radius, angle)
    points = np.stack((rr * np.cos(aa), rr * np.sin(aa)), axis=-1)
    for branch in ('down', 'up'):
        arm = ScaraKinematics((0.33, 0.33), elbow=branch)
        assert_allclose(arm.forward(arm.inverse(points)), points, rtol=0, atol=1e-12)


def test_fk_of_ik_on_unequal_links():
    arm = ScaraKinematics((0.4, 0.25), elbow='up')
    radius = np.linspace(0.15, 0.65, 40)
    angle = np.linspace(-3.0, 3.0, 41)
    rr, aa = np.meshgrid(radius, angle)
    points = np.stack((rr * np.cos(aa), rr * np.sin(aa)), axis=-1)
    assert_allclose(arm.forward(arm.inverse(points)), points, rtol=0, atol=1e-12)


@pytest.mark.parametrize('branch, q2_range', [('down', (0.05, np.pi - 0.05)),
                                              ('up', (-np.pi + 0.05, -0.05))])
def test_ik_of_fk_recovers_joints_on_branch(branch, q2_range):
    arm = ScaraKinematics((0.33, 0.33), elbow=branch)
    q1, q2 = np.meshgrid(np.linspace(-3.0, 3.0, 50), np.linspace(*q2_range, 50))
    joints = np.stack((q1, q2), axis=-1)
    recovered = arm.inverse(arm.forward(joints))
    assert_allclose(_wrap(recovered[..., 0] - joints[..., 0]), 0.0, rtol=0, atol=1e-12)
    assert_allclose(recovered[..., 1], joints[..., 1], rtol=0, atol=1e-12)


def test_ik_branch_signs(kinematics):
    point = np.array([0.3, 0.3])
    assert kinematics.inverse(point)[1] > 0.0
    assert ScaraKinematics(elbow='up').inverse(point)[1] < 0.0


@pytest.mark.parametrize('point', [(0.7, 0.0), (0.0, -0.661), (0.5, 0.5)])
def test_unreachable_point_raises(kinematics, point):
    with pytest.raises(ValueError, match='unreachable'):
        kinematics.inverse(point)


def test_point_inside_inner_radius_raises():
    with pytest.raises(ValueError, match='unreachable'):
        ScaraKinematics((0.4, 0.25)).inverse([0.1, 0.0])


def test_bad_kinematics_arguments():
    with pytest.raises(ValueError, match='elbow'):
        ScaraKinematics(elbow='left')
    with pytest.raises(ValueError, match='link_lengths'):
        ScaraKinematics((0.33, -0.1))


def test_jacobian_matches_finite_differences(kinematics):
    rng = np.random.default_rng(1)
    joints = rng.uniform(-np.pi, np.pi, size=(200, 2))
    step = 1e-6
    jac = kinematics.jacobian(joints)
    for j in range(2):
        offset = np.zeros(2)
        offset[j] = step
        column = (kinematics.forward(joints + offset)
                  - kinematics.forward(joints - offset)) / (2 * step)
        # Central difference error ~ step^2 * |p'''| / 6 ~ 1e-13, roundoff ~ 1e-10.
        assert_allclose(jac[:, :, j], column, rtol=0, atol=1e-9)


def test_joint_velocity_and_acceleration_invert_forward_map(kinematics):
    rng = np.random.default_rng(2)
    q = np.column_stack((rng.uniform(-3, 3, 100), rng.uniform(0.2, 2.9, 100)))
    qd = rng.normal(size=(100, 2))
    qdd = rng.normal(size=(100, 2))
    jac = kinematics.jacobian(q)
    pd = np.einsum('...ij,...j->...i', jac, qd)
    # Second time derivative of FK by central differences along q(t) = q + qd t + qdd t^2/2.
    h = 1e-4

    def position(t):
        return kinematics.forward(q + qd * t + 0.5 * qdd * t ** 2)

    pdd = (position(h) - 2 * position(0.0) + position(-h)) / h ** 2
    assert_allclose(kinematics.joint_velocity(q, pd), qd, rtol=0, atol=1e-12)
    # FD error ~ h^2 |p''''| / 12 + 4 eps / h^2 ~ 1e-7.
    assert_allclose(kinematics.joint_acceleration(q, qd, pdd), qdd, rtol=0, atol=1e-5)


def test_singular_jacobian_raises(kinematics):
    with pytest.raises(ValueError, match='singular'):
        kinematics.joint_velocity([0.3, 0.0], [0.1, 0.0])


# --------------------------------------------------------------------------- profiles

def test_bang_bang_end_points_and_switching():
    distance, duration = 1.3, 2.0
    profile = BangBangProfile(distance, duration)
    accel = 4 * distance / duration ** 2
    s, sd, sdd = profile.evaluate(np.array([0.0, duration]))
    assert s[0] == 0.0 and s[1] == distance
    assert sd[0] == 0.0 and sd[1] == 0.0
    assert profile.peak_acceleration == pytest.approx(accel, rel=1e-15)
    assert profile.peak_velocity == pytest.approx(2 * distance / duration, rel=1e-15)
    # +a on [0, T/2), -a on [T/2, T], 0 outside.
    times = np.array([-1e-9, 0.0, 0.5 * duration - 1e-9, 0.5 * duration, duration,
                      duration + 1e-9])
    assert_allclose(profile.evaluate(times)[2], [0.0, accel, accel, -accel, -accel, 0.0],
                    rtol=1e-15, atol=0)
    _, sd_mid, _ = profile.evaluate(0.5 * duration)
    assert_allclose(sd_mid, 2 * distance / duration, rtol=1e-15)


def test_bang_bang_velocity_is_continuous():
    profile = BangBangProfile(math.pi / 2, 2.0)
    for dt in (1e-4, 1e-6):
        _, sd, _ = profile.evaluate(np.arange(0.0, 2.0 + dt / 2, dt))
        # |sdd| <= a everywhere, so adjacent velocities differ by at most a*dt.
        assert np.max(np.abs(np.diff(sd))) <= abs(profile.peak_acceleration) * dt * (1 + 1e-6)


@pytest.mark.parametrize('accel_fraction, jerk_fraction',
                         [(0.25, 1 / 3), (0.5, 0.5), (0.1, 0.2), (0.4, 0.5)])
def test_trapezoidal_end_points_and_peaks(accel_fraction, jerk_fraction):
    distance, duration = 0.98, 3.5
    profile = TrapezoidalAccelerationProfile(distance, duration, accel_fraction, jerk_fraction)
    s, sd, sdd = profile.evaluate(np.array([0.0, duration]))
    assert s[0] == 0.0 and s[1] == distance
    assert np.all(sd == 0.0) and np.all(sdd == 0.0)
    times = np.linspace(0.0, duration, 700001)
    s, sd, sdd = profile.evaluate(times)
    assert_allclose(sd.max(), profile.peak_velocity, rtol=1e-9)
    assert_allclose(sdd.max(), profile.peak_acceleration, rtol=1e-6)
    assert_allclose(sdd.min(), -profile.peak_acceleration, rtol=1e-6)
    # Velocity integrates to the distance (trapezoid rule, error ~ dt^2).
    assert_allclose(np.trapezoid(sd, times), distance, rtol=1e-9)
    assert np.all(np.diff(s) >= 0.0)


@pytest.mark.parametrize('accel_fraction, jerk_fraction', [(0.25, 1 / 3), (0.5, 0.5)])
def test_trapezoidal_velocity_and_acceleration_continuous(accel_fraction, jerk_fraction):
    profile = TrapezoidalAccelerationProfile(0.98, 6.0, accel_fraction, jerk_fraction)
    for dt in (1e-4, 1e-6):
        times = np.arange(0.0, 6.0 + dt / 2, dt)
        _, sd, sdd = profile.evaluate(times)
        assert np.max(np.abs(np.diff(sdd))) <= profile.peak_jerk * dt * (1 + 1e-9)
        assert np.max(np.abs(np.diff(sd))) <= profile.peak_acceleration * dt * (1 + 1e-9)


def test_trapezoidal_shape_default():
    """Default: acceleration ramps on [0, T/12], holds to T/6, ramps down to T/4, cruise."""
    duration = 6.0
    profile = TrapezoidalAccelerationProfile(1.0, duration)
    assert profile.accel_time == pytest.approx(duration / 4, rel=1e-15)
    assert profile.jerk_time == pytest.approx(duration / 12, rel=1e-15)
    _, sd, sdd = profile.evaluate(np.array([0.25, 0.75, 1.25, 2.0, 3.0, 4.0, 4.75, 5.25]))
    big_a, jerk = profile.peak_acceleration, profile.peak_jerk
    assert_allclose(sdd, [jerk * 0.25, big_a, jerk * 0.25, 0, 0, 0, -jerk * 0.25, -big_a],
                    rtol=1e-12, atol=1e-12)
    assert_allclose(sd[3:6], profile.peak_velocity, rtol=1e-14)


def test_profiles_hold_outside_interval():
    for profile in (BangBangProfile(2.0, 1.5), TrapezoidalAccelerationProfile(2.0, 1.5)):
        s, sd, sdd = profile.evaluate(np.array([-3.0, 10.0]))
        assert_allclose(s, [0.0, 2.0], rtol=0, atol=0)
        assert np.all(sd == 0.0) and np.all(sdd == 0.0)


@pytest.mark.parametrize('kwargs, argument', [
    (dict(distance=1.0, duration=0.0), 'duration'),
    (dict(distance=1.0, duration=-1.0), 'duration'),
    (dict(distance=np.nan, duration=1.0), 'distance'),
    (dict(distance=1.0, duration=1.0, accel_fraction=0.6), 'accel_fraction'),
    (dict(distance=1.0, duration=1.0, accel_fraction=0.0), 'accel_fraction'),
    (dict(distance=1.0, duration=1.0, jerk_fraction=0.51), 'jerk_fraction'),
])
def test_profile_argument_validation(kwargs, argument):
    with pytest.raises(ValueError, match=argument):
        TrapezoidalAccelerationProfile(**kwargs)
    if 'accel_fraction' not in kwargs and 'jerk_fraction' not in kwargs:
        with pytest.raises(ValueError, match=argument):
            BangBangProfile(**kwargs)


# --------------------------------------------------------------------------- paths

def test_line_path_geometry():
    path = LinePath(LINE_START, LINE_END)
    assert path.length == pytest.approx(np.hypot(0.9, -0.39), rel=1e-15)
    assert_allclose(path.point(0.0), LINE_START, rtol=0, atol=0)
    assert_allclose(path.point(path.length), LINE_END, rtol=0, atol=1e-15)
    assert_allclose(np.linalg.norm(path.tangent(np.linspace(0, 1, 5)), axis=-1), 1.0,
                    rtol=1e-15)
    assert np.all(path.second_derivative([0.1, 0.2]) == 0.0)
    with pytest.raises(ValueError):
        LinePath(LINE_START, LINE_START)


@pytest.mark.parametrize('ccw', [True, False])
def test_circle_path_derivatives_match_finite_differences(ccw):
    path = CirclePath(CIRCLE_CENTRE, 0.15, -np.pi / 2, counter_clockwise=ccw)
    assert path.length == pytest.approx(np.pi * 0.15, rel=1e-15)
    s = np.linspace(0.0, path.length, 101)
    h = 1e-5
    first = (path.point(s + h) - path.point(s - h)) / (2 * h)
    second = (path.point(s + h) - 2 * path.point(s) + path.point(s - h)) / h ** 2
    assert_allclose(path.first_derivative(s), first, rtol=0, atol=1e-8)
    assert_allclose(path.second_derivative(s), second, rtol=0, atol=1e-4)
    # Direction of travel: the z-component of p' x p'' is +1/R for ccw, -1/R for cw.
    cross = _cross(path.first_derivative(s), path.second_derivative(s))
    assert_allclose(cross, (1 if ccw else -1) / CIRCLE_RADIUS, rtol=1e-12)
    assert_allclose(path.curvature(s), (1 if ccw else -1) / CIRCLE_RADIUS, rtol=1e-15)


# --------------------------------------------------------------------------- flywheel trajectories

def test_trajectory_samples_satisfy_fk_ik(kinematics, cartesian_case):
    name, trajectory = cartesian_case
    points = kinematics.forward(trajectory.positions)
    assert_allclose(kinematics.forward(kinematics.inverse(points)), points, rtol=0, atol=1e-12)
    reference = flywheel_reference_path(name, kinematics)
    assert reference.shape == (20000, 2)
    # Every sample lies on the geometric path (polyline spacing ~5e-5 m; check distance).
    if name == 'linear':
        direction = (LINE_END - LINE_START) / np.linalg.norm(LINE_END - LINE_START)
        offset = points - LINE_START
        assert_allclose(_cross(direction, offset), 0.0, rtol=0, atol=1e-12)
    else:
        assert_allclose(np.linalg.norm(points - CIRCLE_CENTRE, axis=-1), CIRCLE_RADIUS,
                        rtol=0, atol=1e-12)
        assert_allclose(np.linalg.norm(reference - CIRCLE_CENTRE, axis=-1), CIRCLE_RADIUS,
                        rtol=0, atol=1e-15)


def _finite_difference_tolerances(trajectory):
    """FD error bounds: |v_fd - v| <= h^2 max|jerk| / 6, |a_fd - a| <= h max|jerk jump| / 4."""
    h = SAMPLE_TIME
    jerk = np.max(np.abs(np.diff(trajectory.accelerations, axis=0)) / h)
    return 1.5 * h ** 2 * jerk / 6 + 1e-10, 0.5 * h * jerk + 1e-10


def test_trajectory_velocity_and_acceleration_match_finite_differences(cartesian_case):
    _, trajectory = cartesian_case
    h = SAMPLE_TIME
    q, qd, qdd = trajectory.positions, trajectory.velocities, trajectory.accelerations
    velocity_tol, acceleration_tol = _finite_difference_tolerances(trajectory)
    # Sanity of the tolerances: tiny compared with the signals they check.
    assert velocity_tol < 1e-5 * np.abs(qd).max()
    assert acceleration_tol < 5e-3 * np.abs(qdd).max()
    assert_allclose((q[2:] - q[:-2]) / (2 * h), qd[1:-1], rtol=0, atol=velocity_tol)
    assert_allclose((qd[2:] - qd[:-2]) / (2 * h), qdd[1:-1], rtol=0, atol=acceleration_tol)
    # Rest to rest.
    assert np.all(qd[[0, -1]] == 0.0) and np.all(np.abs(qdd[[0, -1]]) < 1e-12)


def test_linear_trajectory_end_points_and_duration(kinematics):
    trajectory = flywheel_trajectory('linear')
    assert trajectory.joint_names == JOINT_NAMES
    assert trajectory.duration == 6.0
    assert len(trajectory.times) == round(6.0 / SAMPLE_TIME) + 1
    assert_allclose(kinematics.forward(trajectory.positions[0]), LINE_START, rtol=0, atol=1e-12)
    assert_allclose(kinematics.forward(trajectory.positions[-1]), LINE_END, rtol=0, atol=1e-12)
    assert np.all(trajectory.positions[:, 1] > 0.0)   # elbow-down branch throughout


def test_circle_trajectory_closes_and_stays_on_circle(kinematics):
    trajectory = flywheel_trajectory('circle')
    assert trajectory.duration == 4.0
    assert len(trajectory.times) == 4001
    points = kinematics.forward(trajectory.positions)
    assert_allclose(points[0], CIRCLE_CENTRE + [0.0, -CIRCLE_RADIUS], rtol=0, atol=1e-12)
    assert_allclose(points[-1], points[0], rtol=0, atol=1e-12)
    assert_allclose(np.linalg.norm(points - CIRCLE_CENTRE, axis=-1), CIRCLE_RADIUS,
                    rtol=0, atol=1e-12)
    # Counter-clockwise: the polar angle about the centre increases by 2*pi.
    angle = np.unwrap(np.arctan2(*(points - CIRCLE_CENTRE).T[::-1]))
    assert np.all(np.diff(angle) >= 0.0)
    assert_allclose(angle[-1] - angle[0], 2 * np.pi, rtol=0, atol=1e-10)
    # Closed path in joint space too (no 2*pi jump in q1).
    assert_allclose(trajectory.positions[-1], trajectory.positions[0], rtol=0, atol=1e-12)


@pytest.mark.parametrize('duration', LINEAR_SWEEP_DURATIONS)
def test_linear_duration_sweep(kinematics, duration):
    trajectory = flywheel_trajectory('linear', duration=duration)
    assert trajectory.times[-1] == duration
    assert len(trajectory.times) == round(duration / SAMPLE_TIME) + 1
    assert_allclose(kinematics.forward(trajectory.positions[-1]), LINE_END, rtol=0, atol=1e-12)
    assert np.all(np.isfinite(trajectory.velocities))


def test_two_second_line_has_no_singularity(kinematics):
    """
    2 s line: peak |qd| = (1.987, 2.289) rad/s, peak |qdd| = (7.50, 10.96) rad/s^2.

    The elbow stays far from the stretched/folded singularity (q2 in [0.71, 1.93] rad).
    """
    trajectory = flywheel_trajectory('linear', duration=2.0)
    speeds, accelerations = peak_joint_rates(trajectory)
    print(f'2 s line: peak joint speeds {speeds} rad/s, peak accelerations '
          f'{accelerations} rad/s^2')
    assert np.min(np.sin(trajectory.positions[:, 1])) > 0.6
    assert_allclose(speeds, [1.987, 2.289], rtol=0, atol=1e-3)
    assert_allclose(accelerations, [7.498, 10.961], rtol=0, atol=1e-3)
    # Halving the duration of a time-scaled trajectory doubles speeds, x4 accelerations.
    # (4 s sampled at 2 ms hits the same path parameters as 2 s at 1 ms.)
    speeds_4, accelerations_4 = peak_joint_rates(
        flywheel_trajectory('linear', sample_time=2 * SAMPLE_TIME, duration=4.0))
    assert_allclose(speeds, 2 * speeds_4, rtol=1e-9)
    assert_allclose(accelerations, 4 * accelerations_4, rtol=1e-9)


def test_point_to_point():
    trajectory = flywheel_trajectory('point_to_point')
    assert trajectory.duration == 2.0 and len(trajectory.times) == 2001
    assert np.all(trajectory.positions[0] == 0.0)
    assert_allclose(trajectory.positions[-1], [np.pi / 2, np.pi / 2], rtol=0, atol=0)
    assert np.all(trajectory.velocities[[0, -1]] == 0.0)
    speeds, accelerations = peak_joint_rates(trajectory)
    assert_allclose(speeds, 2 * (np.pi / 2) / 2.0, rtol=1e-12)
    assert_allclose(accelerations, 4 * (np.pi / 2) / 2.0 ** 2, rtol=1e-12)
    h, accel = SAMPLE_TIME, np.pi / 2
    q, qd, qdd = trajectory.positions, trajectory.velocities, trajectory.accelerations
    # Piecewise quadratic: exact except at the switch, where the kink costs a*h/2.
    assert_allclose((q[2:] - q[:-2]) / (2 * h), qd[1:-1], rtol=0, atol=0.5 * accel * h + 1e-9)
    keep = np.abs(trajectory.times[1:-1] - 1.0) > 1.5 * h
    assert_allclose(((qd[2:] - qd[:-2]) / (2 * h))[keep], qdd[1:-1][keep], rtol=0, atol=1e-9)


def test_joint_point_to_point_custom():
    trajectory = joint_point_to_point(('a', 'b', 'c'), [0.1, -0.2, 0.0], [1.0, -0.5, 0.0],
                                      1.5, 0.01)
    assert trajectory.positions.shape == (151, 3)
    assert_allclose(trajectory.positions[-1], [1.1, -0.7, 0.0], rtol=1e-15, atol=1e-16)
    assert_allclose(trajectory.velocities[75], [2 * 1.0 / 1.5, 2 * -0.5 / 1.5, 0.0],
                    rtol=1e-12)


def test_unknown_trajectory_name_lists_valid_names():
    with pytest.raises(ValueError) as error:
        flywheel_trajectory('spiral')
    for name in TRAJECTORIES:
        assert name in str(error.value)
    assert flywheel_reference_path('point_to_point') is None


def test_duration_must_be_multiple_of_sample_time():
    with pytest.raises(ValueError, match='multiple'):
        flywheel_trajectory('linear', sample_time=0.001, duration=2.0005)


def test_profile_must_match_path_length(kinematics):
    path = LinePath(LINE_START, LINE_END)
    with pytest.raises(ValueError, match='path.length'):
        cartesian_trajectory(path, TrapezoidalAccelerationProfile(1.0, 2.0), kinematics,
                             JOINT_NAMES, 0.01)


# --------------------------------------------------------------------------- sampled trajectory

@pytest.fixture(scope='module')
def random_trajectory():
    rng = np.random.default_rng(3)
    times = np.concatenate(([0.0], np.cumsum(rng.uniform(0.001, 0.1, 60))))
    values = [rng.normal(size=(times.size, 2)) for _ in range(3)]
    return SampledTrajectory(('a', 'b'), times, *values)


def test_sample_at_sample_instants_is_exact(random_trajectory):
    tr = random_trajectory
    for k, t in enumerate(tr.times):
        pos, vel, acc = tr.sample(t)
        assert np.array_equal(pos, tr.positions[k])
        assert np.array_equal(vel, tr.velocities[k])
        assert np.array_equal(acc, tr.accelerations[k])
    pos, vel, acc = tr.sample_many(tr.times)
    assert np.array_equal(pos, tr.positions)
    assert np.array_equal(vel, tr.velocities)
    assert np.array_equal(acc, tr.accelerations)


def test_sample_exact_on_flywheel_grid():
    tr = flywheel_trajectory('circle')
    for k in (0, 1, 999, 2000, 3999, 4000):
        assert np.array_equal(tr.sample(k * SAMPLE_TIME)[0], tr.positions[k])


def test_sample_interpolates_linearly(random_trajectory):
    tr = random_trajectory
    t = 0.3 * tr.times[4] + 0.7 * tr.times[5]
    pos, vel, _ = tr.sample(t)
    assert_allclose(pos, 0.3 * tr.positions[4] + 0.7 * tr.positions[5], rtol=1e-12, atol=1e-14)
    assert_allclose(vel, 0.3 * tr.velocities[4] + 0.7 * tr.velocities[5], rtol=1e-12, atol=1e-14)


def test_sample_holds_outside(random_trajectory):
    tr = random_trajectory
    pos, vel, acc = tr.sample(-0.5)
    assert np.array_equal(pos, tr.positions[0]) and np.all(vel == 0) and np.all(acc == 0)
    pos, vel, acc = tr.sample(tr.duration + 1.0)
    assert np.array_equal(pos, tr.positions[-1]) and np.all(vel == 0) and np.all(acc == 0)


def test_sample_many_equals_sample(random_trajectory):
    tr = random_trajectory
    queries = np.linspace(-0.2, tr.duration + 0.2, 997)
    many = tr.sample_many(queries)
    for i, t in enumerate(queries):
        for single, batch in zip(tr.sample(t), many):
            assert np.array_equal(single, batch[i])


@pytest.mark.parametrize('times, error', [
    ([0.1, 0.2], 'start at 0'),
    ([0.0, 0.2, 0.2], 'strictly increasing'),
    ([0.0, np.inf], 'finite'),
])
def test_sampled_trajectory_validates_times(times, error):
    values = np.zeros((len(times), 1))
    with pytest.raises(ValueError, match=error):
        SampledTrajectory(('j',), times, values, values, values)


def test_sampled_trajectory_validates_arrays():
    good = np.zeros((3, 2))
    with pytest.raises(ValueError, match='positions must have shape'):
        SampledTrajectory(('a', 'b'), [0, 1, 2], np.zeros((3, 1)), good, good)
    bad = good.copy()
    bad[1, 1] = np.nan
    with pytest.raises(ValueError, match='accelerations must be finite'):
        SampledTrajectory(('a', 'b'), [0, 1, 2], good, good, bad)
    with pytest.raises(ValueError, match='unique'):
        SampledTrajectory(('a', 'a'), [0, 1, 2], good, good, good)
