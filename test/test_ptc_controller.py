"""Tests of the PrecisionTracking law: difference equation, saturation, invalid input."""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest
from scipy import signal

from flexarm_control.controllers import make_controller
from flexarm_control.controllers.base import (
    InvalidMeasurement, JointMeasurement, ReferenceSample)
from flexarm_control.controllers.ptc import PrecisionTracking, PrecisionTrackingGains
from flexarm_control.design.ptc_design import closed_loop, design_ptc
from flexarm_control.experiments.cmm_design import cmm_plant
from flexarm_plants.cmm_axis import CmmAxes, CmmAxesParams
from law_faults import assert_recovers, CASES, fault_cases

T = 0.004


def flexible_gains(**options):
    design = design_ptc(cmm_plant('cmm-flexible', T))
    return PrecisionTrackingGains(design.controller.num, design.controller.den, **options)


def run(law, errors):
    """Feed errors (reference = error, measurement = 0); return efforts and outputs."""
    outs = [law.update(ReferenceSample(float(e)), JointMeasurement(0.0)) for e in errors]
    return np.array([o.effort for o in outs]), outs


@pytest.mark.parametrize('seed', [0, 1])
def test_difference_equation_equals_lfilter(seed):
    rng = np.random.default_rng(seed)
    if seed == 0:
        gains = flexible_gains()
    else:
        den = np.poly(rng.uniform(-0.9, 0.9, 3))
        gains = PrecisionTrackingGains(tuple(rng.normal(size=5)), tuple(den))
    errors = rng.normal(0.0, 1e-4, 500)
    efforts, outs = run(PrecisionTracking(gains, T), errors)
    expected = signal.lfilter(gains.numerator, gains.denominator, errors)
    assert_allclose(efforts, expected, rtol=1e-10, atol=1e-12 * np.max(np.abs(expected)))
    assert not any(o.saturated for o in outs)
    assert_allclose([o.internals['error'] for o in outs], errors, rtol=0, atol=0)


def test_error_is_reference_minus_measurement():
    law = PrecisionTracking(PrecisionTrackingGains((2.0, -1.0), (1.0, -0.5)), T)
    out = law.update(ReferenceSample(0.3), JointMeasurement(0.1))
    assert_allclose(out.effort, 2.0 * 0.2)
    out = law.update(ReferenceSample(0.3), JointMeasurement(0.2))
    assert_allclose(out.effort, 2.0 * 0.1 - 0.2 + 0.5 * 0.4)


def test_saturation_and_recursion_choice():
    errors = np.r_[np.full(20, 1e-3), np.zeros(30)]
    rigid = design_ptc(cmm_plant('cmm-rigid', T)).controller
    linear = signal.lfilter(rigid.num, rigid.den, errors)
    limit = 0.5 * np.max(np.abs(linear))
    # Default: saturate the output, keep the linear recursion.
    law = PrecisionTracking(PrecisionTrackingGains(rigid.num, rigid.den, output_limit=limit),
                            T)
    efforts, outs = run(law, errors)
    assert_allclose(efforts, np.clip(linear, -limit, limit), rtol=1e-12, atol=1e-15)
    assert_allclose([o.effort_unsaturated for o in outs], linear, rtol=1e-12, atol=1e-15)
    assert [o.saturated for o in outs] == list(np.abs(linear) > limit)
    # feed_back_saturated: the recursion runs on the applied output.
    law = PrecisionTracking(PrecisionTrackingGains(rigid.num, rigid.den, output_limit=limit,
                                                   feed_back_saturated=True), T)
    efforts, _ = run(law, errors)
    b, a = np.asarray(rigid.num), np.asarray(rigid.den)
    u = np.zeros(errors.size)
    for k in range(errors.size):
        past_e = [errors[k - i] if k - i >= 0 else 0.0 for i in range(b.size)]
        past_u = [u[k - j] if k - j >= 0 else 0.0 for j in range(1, a.size)]
        u[k] = np.clip(b @ past_e - a[1:] @ past_u, -limit, limit)
    assert_allclose(efforts, u, rtol=1e-12, atol=1e-15)
    assert np.max(np.abs(efforts)) <= limit


def test_nan_raises_and_leaves_the_state():
    gains = flexible_gains()
    law, reference = PrecisionTracking(gains, T), PrecisionTracking(gains, T)
    errors = np.linspace(0.0, 1e-4, 10)
    run(law, errors[:5])
    run(reference, errors[:5])
    for reference_position, measured_position in ((math.nan, 0.0), (0.0, math.nan)):
        with pytest.raises(InvalidMeasurement):
            law.update(ReferenceSample(reference_position),
                       JointMeasurement(measured_position))
    assert_allclose(run(law, errors[5:])[0], run(reference, errors[5:])[0], rtol=0, atol=0)
    # A NaN velocity (no tacho used) is fine.
    law.update(ReferenceSample(0.0, math.nan), JointMeasurement(0.0, velocity=math.nan))


def test_state_round_trip_and_set_gains():
    gains = flexible_gains()
    law = PrecisionTracking(gains, T)
    run(law, np.linspace(0.0, 1e-4, 7))
    state = law.state()
    assert state.shape == (len(law.state_names),) == (5 + 2,)
    other = PrecisionTracking(gains, T)
    other.set_state(state)
    assert_allclose(run(other, [1e-5])[0], run(law, [1e-5])[0], rtol=0, atol=0)
    law.set_gains(PrecisionTrackingGains(gains.numerator, gains.denominator,
                                         output_limit=10.0))
    assert law.gains.output_limit == 10.0 and law.state().shape == state.shape


@pytest.mark.parametrize('kwargs, field', [
    ({'numerator': ()}, 'numerator'),
    ({'numerator': (1.0, math.inf)}, 'numerator'),
    ({'numerator': 'abc'}, 'numerator'),
    ({'denominator': (2.0, 0.1)}, 'denominator'),
    ({'denominator': (1.0, -2.5, 1.0)}, 'denominator'),      # roots 2 and 0.5: unstable
    ({'output_limit': -1.0}, 'output_limit'),
    ({'output_limit': 0.0}, 'output_limit'),
    ({'feed_back_saturated': 1}, 'feed_back_saturated'),
])
def test_invalid_gains_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f'^{field} '):
        PrecisionTrackingGains(**kwargs)


def test_registry_builds_it_from_ros_lists():
    law = make_controller('ptc', {'numerator': [1.0, 2.0], 'denominator': [1.0, -1.0],
                                  'output_limit': 5.0}, T)
    assert isinstance(law, PrecisionTracking) and law.uses_coupling_torque is False
    assert law.gains.numerator == (1.0, 2.0)      # an integrator is allowed (|z| = 1)
    with pytest.raises(ValueError, match='^sample_time'):
        PrecisionTracking(law.gains, 0.0)


@pytest.mark.parametrize('drive', ['rigid', 'flexible'])
def test_loop_with_the_plant_follows_the_designed_closed_loop(drive):
    # Step reference on axis 1 (no gravity, no quantization): the carriage follows the
    # closed loop of the plant and the controller multiplied out.
    params = CmmAxesParams(drive=drive, gravity=False, scale_resolution=0.0)
    plant = CmmAxes(params, T)
    q = design_ptc(cmm_plant(f'cmm-{drive}', T, params=params)).controller
    law = PrecisionTracking(PrecisionTrackingGains(q.num, q.den), T)
    step = 1e-3
    y = []
    for _ in range(300):
        y.append(plant.truth().position[0])
        u = law.update(ReferenceSample(step), JointMeasurement(plant.measure().position[0]))
        plant.step((u.effort, 0.0))
    cl = closed_loop(cmm_plant(f'cmm-{drive}', T, params=params), q)
    expected = signal.lfilter(cl.num, cl.den, np.full(300, step))
    assert_allclose(y, expected, rtol=0, atol=1e-9 * step)
    assert abs(y[-1] - step) < 1e-6 * step


# ------------------------------------------------------------- faults (issue 11)
@pytest.mark.parametrize('corruption, wide', fault_cases())
def test_ptc_one_bad_sample_then_good_ones_recovers(corruption, wide):
    # CMM axis 2 (gravity), the study's flexible-drive PTC: the bad input is rejected
    # (bounded), or passes wide bounds and trips the law (zero effort, state reset); every
    # command stays finite and the loop converges back onto the healthy run.
    assert_recovers(CASES['ptc'], corruption, wide)
