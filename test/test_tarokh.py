"""Tarokh's three-term law on an exactly sampled double integrator with a disturbance."""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest

from flexarm_control.controllers import make_controller
from flexarm_control.controllers.base import (
    InvalidMeasurement, JointMeasurement, ReferenceSample)
from flexarm_control.controllers.tarokh import gain_bound, Tarokh, TarokhGains
from law_faults import assert_recovers, CASES, fault_cases
from simple_joints import blocked_joint, INERTIA, zoh_step

TS = 1e-3
PD = dict(lam=20.0, k=10.0, inertia=INERTIA)
FULL = dict(PD, p=1e4, q=100.0, boundary_layer=0.01)


def simulate(law, duration=10.0, q0=0.01):
    """Regulate to 0 from q0; return (t, error, effort, internals rows)."""
    n = int(round(duration / TS))
    q, v = q0, 0.0
    t = np.arange(n) * TS
    error, effort = np.empty(n), np.empty(n)
    for i in range(n):
        out = law.update(ReferenceSample(0.0), JointMeasurement(q, v))
        error[i], effort[i] = -q, out.effort
        q, v = zoh_step(q, v, out.effort, t[i], TS)
        if not math.isfinite(q) or abs(q) > 1e3:
            return t[:i + 1], error[:i + 1], effort[:i + 1]
    return t, error, effort


def window_max(t, x, start, stop):
    return np.max(np.abs(x[(t >= start) & (t < stop)]))


def test_error_converges_under_disturbance_and_beats_the_pd_term_alone():
    t, e_pd, _ = simulate(Tarokh(TarokhGains(**PD), TS))
    t, e_full, u = simulate(Tarokh(TarokhGains(**FULL), TS))
    assert t[-1] > 9.99  # no divergence
    # PD alone: steady error ~ |d|/(k*lam) = 0.4/200 = 2e-3 rad, not decreasing.
    assert_allclose(window_max(t, e_pd, 8, 10), 0.4 / 200.0, rtol=0.2)
    # The integral terms build up the holding torque: the error keeps shrinking and ends
    # far below the PD level (observed 8.8e-5 rad vs 1.8e-3 rad).
    late = window_max(t, e_full, 8, 10)
    assert late < 0.1 * window_max(t, e_pd, 8, 10)
    assert late < window_max(t, e_full, 4, 6) < window_max(t, e_full, 1, 2)
    assert np.max(np.abs(u)) < 3.0


def test_update_is_the_law_with_rectangle_rule_integrals_sample_by_sample():
    g = TarokhGains(lam=15.0, k=3.0, p=2e3, q=40.0, boundary_layer=0.02)
    law = Tarokh(g, TS)
    q, v = 0.02, 0.0
    i2 = i1 = 0.0
    for i in range(2000):
        t = i * TS
        ref = ReferenceSample(0.1 * math.sin(t), 0.1 * math.cos(t))
        out = law.update(ref, JointMeasurement(q, v))
        eta = 15.0 * (ref.position - q) + (ref.velocity - v)
        i2 += TS * eta * eta
        i1 += TS * abs(eta)
        expected = 3.0 * eta + 2e3 * eta * i2 + 40.0 * min(max(eta / 0.02, -1.0), 1.0) * i1
        assert_allclose(out.effort, expected, rtol=1e-12, atol=1e-15)
        assert_allclose([out.internals['eta'], out.internals['int_eta2'],
                         out.internals['int_abs_eta']], [eta, i2, i1], rtol=1e-12)
        q, v = zoh_step(q, v, out.effort, t, TS)


def test_unlimited_integrals_destabilize_the_sampled_loop_and_limits_prevent_it():
    # The gain on eta inside the boundary layer, k + q*I1/eps, grows while I1 grows; past
    # ~2*J/Ts = 400 N·m·s/rad the sampled loop is unstable.
    aggressive = dict(PD, q=1000.0, boundary_layer=0.01)
    law = Tarokh(TarokhGains(**aggressive), TS)
    assert any('K unbounded' in w for w in law.warnings())
    t, e, _ = simulate(law)
    assert np.max(np.abs(e[t > 5.0])) > 1e-2  # grows past the initial error: unstable

    # Limit I1 so that K stays at half the bound: J/Ts = k + q*I1max/eps.
    i1_max = (INERTIA / TS - PD['k']) * 0.01 / 1000.0
    limited = TarokhGains(**aggressive, integral_abs_limit=i1_max)
    assert_allclose(gain_bound(limited), INERTIA / TS, rtol=1e-12)
    law = Tarokh(limited, TS)
    assert law.warnings() == []
    t, e, _ = simulate(law)
    assert t[-1] > 9.99
    # Still holds the load: q*I1max = 1.9 N·m > |d| (0.4), so the error ends small.
    assert window_max(t, e, 8, 10) < 0.1 * 0.4 / 200.0


def test_integrals_frozen_while_saturated():
    law = Tarokh(TarokhGains(**FULL, output_limit=0.5), TS)
    for out in blocked_joint(law, 2000):
        assert abs(out.effort) <= 0.5
    # k*eta = 200 N·m alone saturates: the integrals never grow.
    assert out.effort == 0.5
    assert_allclose(law.state(), [0.0, 0.0], atol=0)


def test_set_gains_keeps_the_integral_torques():
    law = Tarokh(TarokhGains(**FULL), TS)
    simulate(law, duration=1.0)
    i2, i1 = law.state()
    law.update_gains(p=4e4, q=25.0)
    assert_allclose(law.state(), [i2 * 1e4 / 4e4, i1 * 100.0 / 25.0], rtol=1e-12)


def test_nan_never_becomes_a_command_and_state_is_kept():
    law = Tarokh(TarokhGains(**FULL), TS)
    law.update(ReferenceSample(0.1), JointMeasurement(0.0, 0.0))
    before = law.state().copy()
    for meas in (JointMeasurement(0.0), JointMeasurement(math.nan, 0.0),
                 JointMeasurement(0.0, -math.inf)):
        with pytest.raises(InvalidMeasurement):
            law.update(ReferenceSample(0.1), meas)
    with pytest.raises(InvalidMeasurement):
        law.update(ReferenceSample(math.nan), JointMeasurement(0.0, 0.0))
    assert_allclose(law.state(), before, rtol=0, atol=0)


@pytest.mark.parametrize('field, value', [('lam', 0.0), ('k', -1.0), ('p', math.nan),
                                          ('boundary_layer', -0.1),
                                          ('integral_abs_limit', 0.0), ('output_limit', 0.0)])
def test_bad_gains_refused_with_name(field, value):
    with pytest.raises(ValueError) as info:
        TarokhGains(**{field: value})
    assert str(info.value).startswith(field)


def test_registry_and_sample_time():
    assert isinstance(make_controller('tarokh', {'lam': 5.0}, TS), Tarokh)
    with pytest.raises(ValueError, match='sample_time'):
        Tarokh(TarokhGains(), 0.0)


# ------------------------------------------------------------- faults (issue 11)
@pytest.mark.parametrize('corruption, wide', fault_cases('huge_velocity'))
def test_tarokh_one_bad_sample_then_good_ones_recovers(corruption, wide):
    # flywheel rig joint 1, the study's tuned Tarokh law: the bad input is rejected (bounded),
    # or passes wide bounds and trips the law (zero effort, state reset); every command stays
    # finite and the loop converges back onto the healthy run.
    assert_recovers(CASES['tarokh'], corruption, wide)
