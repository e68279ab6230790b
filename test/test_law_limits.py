"""The safety mechanism every law shares: LawLimits, finite gains, trips and their report."""

from dataclasses import fields
import math
from typing import NamedTuple

import numpy as np
import pytest

from flexarm_control.controllers import (
    CONTROLLER_TYPES, InvalidMeasurement, JointMeasurement, LawLimits, make_controller,
    ReferenceSample)
from flexarm_control.controllers import base
from flexarm_control.controllers.cascaded_pid import CascadedPid, CascadedPidGains


@pytest.mark.parametrize('name', [f.name for f in fields(LawLimits)])
@pytest.mark.parametrize('value', [0.0, -1.0, math.nan, math.inf])
def test_limits_must_be_finite_and_positive(name, value):
    with pytest.raises(ValueError, match=f'^{name} must be'):
        LawLimits(**{name: value})


def test_limits_accept_integers_and_reach_the_law():
    limits = LawLimits(max_position=10)
    assert limits.max_position == 10.0 and isinstance(limits.max_position, float)
    law = make_controller('cascaded_pid', {}, 1e-3, limits={'max_position': 2.0})
    assert law.limits.max_position == 2.0
    law.update(ReferenceSample(1.9), JointMeasurement(-1.9, 0.0))
    with pytest.raises(InvalidMeasurement, match=r'^measured_position 2\.5 is beyond the '
                       r'plausibility bound 2 \(limits\.max_position\)'):
        law.update(ReferenceSample(0.0), JointMeasurement(2.5, 0.0))
    with pytest.raises(ValueError, match='unknown limits: max_pos'):
        make_controller('cascaded_pid', {}, 1e-3, limits={'max_pos': 2.0})


def _gain_fields():
    for ctype, (_, gains_cls) in CONTROLLER_TYPES.items():
        for f in fields(gains_cls):
            if 'min' in f.metadata:
                yield ctype, gains_cls, f


@pytest.mark.parametrize('ctype, gains_cls, f', list(_gain_fields()),
                         ids=lambda v: getattr(v, 'name', v if isinstance(v, str) else ''))
def test_every_gain_must_be_finite_unless_inf_means_none(ctype, gains_cls, f):
    if f.metadata['allow_infinite']:
        assert gains_cls(**{f.name: math.inf}) is not None  # a limit: inf is "none"
        assert 'limit' in f.name or f.name.startswith('max_')
    else:
        with pytest.raises(ValueError, match=f'^{f.name} must be'):
            gains_cls(**{f.name: math.inf})
    with pytest.raises(ValueError, match=f'^{f.name} must be'):
        gains_cls(**{f.name: math.nan})


def test_a_trip_is_counted_reported_once_and_the_next_sample_starts_afresh():
    wide = LawLimits(max_position=1e308, max_velocity=1e308)
    law = CascadedPid(CascadedPidGains(), 1e-3, wide)
    fresh = CascadedPid(CascadedPidGains(), 1e-3, wide)
    for _ in range(10):
        law.update(ReferenceSample(0.1), JointMeasurement(0.0, 0.0))
    out = law.update(ReferenceSample(0.1), JointMeasurement(1e300, 0.0))
    assert out.fault and out.effort == 0.0 and out.effort_unsaturated == 0.0
    assert law.fault_count == 1 and 'max_state' in law.last_fault
    assert law.take_fault_report() == law.last_fault
    assert law.take_fault_report() is None
    np.testing.assert_array_equal(law.state(), fresh.state())
    for k in range(5):
        ref, meas = ReferenceSample(0.1 * k), JointMeasurement(0.01 * k, 0.1)
        a, b = law.update(ref, meas), fresh.update(ref, meas)
        assert a == b and not a.fault


def test_limits_changed_at_run_time_apply_from_the_next_sample():
    law = CascadedPid(CascadedPidGains(), 1e-3)
    law.update(ReferenceSample(0.0), JointMeasurement(5.0, 0.0))
    before = law.state()
    law.set_limits(LawLimits(max_position=1.0))
    with pytest.raises(InvalidMeasurement, match='max_position'):
        law.update(ReferenceSample(0.0), JointMeasurement(5.0, 0.0))
    np.testing.assert_array_equal(law.state(), before)  # kept through a rejection
    with pytest.raises(ValueError, match='^limits must be LawLimits'):
        law.set_limits({'max_position': 1.0})


def test_state_bound_trips_a_diverging_law():
    # A huge but finite input within generous bounds: the integral leaves max_state.
    law = CascadedPid(CascadedPidGains(), 1e-3, LawLimits(max_state=10.0))
    out = law.update(ReferenceSample(0.0), JointMeasurement(100.0, 0.0))
    assert out.fault and law.fault_count == 1


def test_reference_check_names_the_bound():
    limits = LawLimits()
    limits.check_reference([[0.0, 1.0]], [[0.0, 0.0]], [[0.0, 0.0]])
    with pytest.raises(ValueError, match=r'reference position 1e\+308 .*limits\.max_position'):
        limits.check_reference([[0.0, 1e308]])
    with pytest.raises(ValueError, match=r'reference acceleration nan .*max_acceleration'):
        limits.check_reference([0.0], accelerations=[math.nan])


def test_the_laws_clip_chooses_as_min_of_max():
    # clip replaced min(max(value, low), high) in every law: the same value on ties, NaN,
    # infinities and signed zeros (bit for bit: the recorded commands did not move).
    from flexarm_control.controllers.base import clip
    values = [0.0, -0.0, 1.0, -1.0, 2.0, -2.0, 0.5, math.nan, math.inf, -math.inf, 1e-300]
    for low, high in [(-1.0, 1.0), (-0.0, 0.0), (0.0, -0.0), (-math.inf, math.inf),
                      (math.nan, 1.0), (-1.0, math.nan), (0.5, 0.5)]:
        for value in values:
            expected = min(max(value, low), high)
            got = clip(value, low, high)
            assert (math.isnan(got) and math.isnan(expected)) or (
                got == expected and math.copysign(1.0, got) == math.copysign(1.0, expected)), \
                (value, low, high, got, expected)


def test_a_laws_output_is_the_named_tuple_its_keywords_make():
    from flexarm_control.controllers.base import control_output, ControlOutput
    out = control_output(1.5, 2.0, True, {'e': 0.1})
    assert type(out) is ControlOutput
    assert out == ControlOutput(effort=1.5, effort_unsaturated=2.0, saturated=True,
                                internals={'e': 0.1}, fault=False)
    assert out.fault is False and out.internals == {'e': 0.1}


_EDGES = (0.0, -0.0, 1.5, 2.0, -2.0, float(np.nextafter(2.0, 3.0)), -float(np.nextafter(2.0, 3.0)),
          math.nan, math.inf, -math.inf, 2, 3)  # the bound is 2: ties, beyond, NaN, ints


def _outcome(law, reference, measurement):
    try:
        return law.update(reference, measurement)
    except InvalidMeasurement as exc:
        return str(exc)


@pytest.mark.skipif(base.inputs_within is None, reason='the C bound checks are not built here')
@pytest.mark.parametrize('ctype', sorted(CONTROLLER_TYPES))
def test_the_compiled_checks_decide_as_the_python_loop(ctype):
    # Every input at every edge value: the same command or the same refusal with the
    # compiled pass as with the loop alone (the pass only ever says "all within").
    bounds = {'max_position': 2.0, 'max_velocity': 2.0, 'max_acceleration': 2.0,
              'max_coupling_torque': 2.0}
    fast = make_controller(ctype, {}, 1e-3, limits=bounds)
    slow = make_controller(ctype, {}, 1e-3, limits=bounds)
    slow._plan = None
    assert fast._plan is not None
    for field in ('reference_position', 'reference_velocity', 'reference_acceleration',
                  'measured_position', 'measured_velocity', 'coupling_torque'):
        for value in _EDGES:
            ref, meas = [0.1, 0.2, 0.0], [0.1, 0.2, 0.0, 0.5]
            where, index = (ref, 'pva'.index(field[10])) if field.startswith('reference') \
                else (meas, {'measured_position': 0, 'measured_velocity': 1,
                             'coupling_torque': 3}[field])
            where[index] = value
            reference, measurement = ReferenceSample(*ref), JointMeasurement(*meas)
            assert _outcome(fast, reference, measurement) == \
                _outcome(slow, reference, measurement), (field, value)


@pytest.mark.skipif(base.inputs_within is None, reason='the C bound checks are not built here')
def test_the_compiled_checks_read_only_the_laws_own_records_by_position():
    # A look-alike record with its fields in another order is checked by name, in Python.
    class Reversed(NamedTuple):
        velocity: float
        position: float

    law = make_controller('cascaded_pid', {}, 1e-3, limits={'max_position': 2.0})
    assert not base.inputs_within(ReferenceSample(0.0), Reversed(0.0, 2.5), law._plan,
                                  ReferenceSample, JointMeasurement)
    with pytest.raises(InvalidMeasurement, match='^measured_position 2.5 is beyond'):
        law.update(ReferenceSample(0.0), Reversed(0.0, 2.5))


@pytest.mark.skipif(base.all_within is None, reason='the C bound checks are not built here')
def test_the_compiled_state_check_says_within_only_where_the_loop_does():
    for values in [(v,) for v in _EDGES] + [(0.0, v, 1.0) for v in _EDGES] + [(), [1.0]]:
        loop = all(-2.0 <= v <= 2.0 for v in values)
        assert not base.all_within(values, 2.0) or loop, values  # never "within" wrongly
        if loop and type(values) is tuple and all(type(v) is float for v in values):
            assert base.all_within(values, 2.0), values  # the common case compiled
