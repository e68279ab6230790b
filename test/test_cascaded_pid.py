"""Cascaded PID core: pole placement, anti-windup, rejection of bad inputs."""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest

from flexarm_control.controllers.base import (
    InvalidMeasurement, JointMeasurement, ReferenceSample)
from flexarm_control.controllers.cascaded_pid import (
    cascade_characteristic_polynomial, CascadedPid, CascadedPidGains, tune_cascaded_pid)
from law_faults import assert_recovers, CASES, fault_cases
from simple_joints import blocked_joint

INERTIA = 0.2
POLES = np.array([-10.0, -40.0, -80.0, -300.0])
FILTER_TIME = 0.02


def closed_loop_matrix(controller, inertia, ts):
    """
    Probe the implemented controller + ZOH double integrator for its transition matrix.

    The closed loop is linear (no limits active), so column i of A is the next state from
    the i-th unit state. State: q, v, then the controller's internal state.
    """
    n_ctrl = len(controller.state_names)
    n = 2 + n_ctrl
    a = np.zeros((n, n))
    for i in range(n):
        x = np.zeros(n)
        x[i] = 1.0
        controller.set_state(x[2:])
        q, v = x[0], x[1]
        u = controller.update(ReferenceSample(0.0), JointMeasurement(q, v)).effort
        # Exact ZOH step of J*q'' = u.
        q_next = q + ts * v + 0.5 * ts * ts * u / inertia
        v_next = v + ts * u / inertia
        a[:, i] = np.concatenate([[q_next, v_next], controller.state()])
    return a


def discrete_poles_as_continuous(ts):
    gains = tune_cascaded_pid(INERTIA, POLES, FILTER_TIME)
    a = closed_loop_matrix(CascadedPid(gains, ts), INERTIA, ts)
    z = np.linalg.eigvals(a)
    # The output-filter state is unused (filter off) and gives an eigenvalue at 0.
    z = z[np.abs(z) > 1e-12]
    return np.sort(np.log(z).real / ts)


def test_tuning_rule_places_continuous_poles():
    gains = tune_cascaded_pid(INERTIA, POLES, FILTER_TIME)
    assert gains.position_kd >= 0.0 and gains.velocity_ki > 0.0
    roots = np.sort(np.roots(cascade_characteristic_polynomial(INERTIA, gains)).real)
    assert_allclose(roots, np.sort(POLES), rtol=1e-9)


@pytest.mark.parametrize('ts', [1e-3, 1e-4, 1e-5])
def test_discretized_cascade_poles_where_the_rule_says(ts):
    # Backward-Euler integral and derivative are first-order accurate: the mapped poles
    # log(z)/Ts deviate from the design by at most |p|^2*Ts (observed: 0.9x that for the
    # 300 rad/s filter pole at Ts = 1 ms, 0.25x for the others).
    poles = discrete_poles_as_continuous(ts)
    design = np.sort(POLES)
    assert poles.shape == (4,)
    assert np.all(np.abs(poles - design) <= design ** 2 * ts)
    # The two dominant (slowest) poles, which set the tracking response: within 2 %.
    assert_allclose(poles[2:], design[2:], rtol=0.02)


def test_pole_error_shrinks_with_sample_time():
    err_coarse = np.max(np.abs(discrete_poles_as_continuous(1e-3) / np.sort(POLES) - 1))
    err_fine = np.max(np.abs(discrete_poles_as_continuous(1e-4) / np.sort(POLES) - 1))
    assert err_fine < 0.2 * err_coarse


def test_unreachable_poles_refused():
    with pytest.raises(ValueError, match='derivative_filter_time'):
        tune_cascaded_pid(INERTIA, [-1.0, -1.0, -1.0, -1.0], 0.01)


def test_tracks_ramp_without_steady_error_on_double_integrator():
    ts = 1e-3
    gains = tune_cascaded_pid(INERTIA, POLES, FILTER_TIME)
    pid = CascadedPid(gains, ts)
    q = v = 0.0
    for k in range(3000):
        t = k * ts
        out = pid.update(ReferenceSample(0.5 * t, 0.5), JointMeasurement(q, v))
        q, v = q + ts * v + 0.5 * ts * ts * out.effort / INERTIA, v + ts * out.effort / INERTIA
    assert abs(0.5 * 3000 * ts - q) < 1e-6


def test_anti_windup_bounds_integral_under_saturation():
    ts = 1e-3
    gains = CascadedPidGains(position_kp=20.0, velocity_kp=2.0, velocity_ki=50.0,
                             output_limit=1.0)
    pid = CascadedPid(gains, ts)
    # A joint held still (blocked) with a large error: the output saturates.
    for out in blocked_joint(pid, 5000):
        assert abs(out.effort) <= 1.0
    integral_term = out.internals['integral_term']
    # Conditional integration stops the integral once it alone reaches the limit region:
    # it cannot exceed the output limit (without anti-windup it would reach 50*20*5 = 5000).
    assert integral_term <= 1.0 + 1e-12
    # Releasing: when the error reverses, the output leaves saturation within a few samples.
    for k, out in enumerate(blocked_joint(pid, 50, reference=-1.0)):
        if out.effort < 0.0:
            break
    assert k < 5


def test_integral_limit_clamps_integral_term():
    gains = CascadedPidGains(position_kp=10.0, velocity_kp=1.0, velocity_ki=100.0,
                             integral_limit=0.3)
    pid = CascadedPid(gains, 1e-3)
    *_, out = blocked_joint(pid, 1000)
    assert_allclose(out.internals['integral_term'], 0.3, rtol=1e-12)


def test_nan_never_becomes_a_command_and_state_is_kept():
    pid = CascadedPid(CascadedPidGains(), 1e-3)
    pid.update(ReferenceSample(0.1), JointMeasurement(0.0, 0.0))
    before = pid.state().copy()
    for bad in (JointMeasurement(math.nan, 0.0), JointMeasurement(0.0, math.inf)):
        with pytest.raises(InvalidMeasurement):
            pid.update(ReferenceSample(0.1), bad)
    with pytest.raises(InvalidMeasurement):
        pid.update(ReferenceSample(math.nan), JointMeasurement(0.0, 0.0))
    assert_allclose(pid.state(), before, rtol=0, atol=0)


@pytest.mark.parametrize('field, value', [('position_kp', -1.0), ('velocity_ki', -0.1),
                                          ('output_limit', 0.0), ('velocity_kp', math.nan)])
def test_bad_gains_refused_with_name(field, value):
    with pytest.raises(ValueError, match=field):
        CascadedPidGains(**{field: value})


def test_zero_sample_time_refused():
    with pytest.raises(ValueError, match='sample_time'):
        CascadedPid(CascadedPidGains(), 0.0)


def test_output_filter_and_feedforward():
    gains = CascadedPidGains(position_kp=0.0, velocity_kp=0.0, velocity_ki=0.0,
                             velocity_feedforward=0.0, acceleration_feedforward=2.0,
                             output_filter_time=0.01)
    pid = CascadedPid(gains, 1e-3)
    outs = [pid.update(ReferenceSample(0.0, 0.0, 1.0), JointMeasurement(0.0, 0.0)).effort
            for _ in range(200)]
    # Backward-Euler first-order response to a step of 2 N·m.
    k = np.arange(1, 201)
    assert_allclose(outs, 2.0 * (1.0 - (0.01 / 0.011) ** k), rtol=1e-12)


# ------------------------------------------------------------- faults (issue 11)
@pytest.mark.parametrize('corruption, wide', fault_cases('huge_velocity'))
def test_cascaded_pid_one_bad_sample_then_good_ones_recovers(corruption, wide):
    # flywheel rig joint 1, the study's tuned PID: the bad input is rejected (bounded), or
    # passes wide bounds and trips the law (zero effort, state reset); every command stays
    # finite and the loop converges back onto the healthy run.
    assert_recovers(CASES['cascaded_pid'], corruption, wide)
