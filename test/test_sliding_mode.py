"""
DIC and DDIC on an exactly sampled double integrator with a smooth disturbance.

Plant ``J*q'' = u + d(t)``, ``d = 0.3*sin(2t) + 0.1`` N·m, stepped exactly over each sample
with the command held (ZOH). With ``e = r - q`` the sliding variable obeys
``J*dsigma/dt = psi - u``, ``psi = J*(c*de/dt + r'') - d``: the estimates converge to
``-d`` (regulation) and, in a discrete sliding mode, ``sigma`` stays in a band of width
about ``(k + |estimation error|)*Ts/J`` -- proportional to Ts.
"""

from dataclasses import fields
import math

import numpy as np
from numpy.testing import assert_allclose
import pytest

from flexarm_control.controllers import CONTROLLER_TYPES, make_controller
from flexarm_control.controllers.base import (
    InvalidMeasurement, JointMeasurement, ReferenceSample)
from flexarm_control.controllers.ddic import Ddic, DdicGains
from flexarm_control.controllers.dic import Dic, DicGains, LN2_MARGIN
from law_faults import assert_recovers, CASES, fault_cases
from simple_joints import blocked_joint, disturbance, INERTIA, zoh_step

SAMPLE_TIMES = (1e-3, 5e-4, 2.5e-4)
DURATION, TAIL = 6.0, 2.0
DIC_GAINS = dict(c=20.0, l=10.0, k=0.05, h=20.0)
DDIC_GAINS = dict(c=20.0, k=0.05, ke=0.1, inertia=INERTIA)


def regulation(t):
    return ReferenceSample(0.0, 0.0, 0.0)


def sine_reference(t):
    return ReferenceSample(0.2 * math.sin(1.5 * t), 0.3 * math.cos(1.5 * t),
                           -0.45 * math.sin(1.5 * t))


def simulate(law, ts, duration=DURATION, reference=regulation, q0=0.01):
    """
    Run the closed loop; return per-sample arrays (t, q, v, sigma, estimate, effort).

    A diverging loop ends at the first measurement the law rejects as implausible.
    """
    n = int(round(duration / ts))
    q, v = q0, 0.0
    rows = np.empty((n, 6))
    for i in range(n):
        t = i * ts
        try:
            out = law.update(reference(t), JointMeasurement(q, v))
        except InvalidMeasurement:
            rows = rows[:i]
            break
        rows[i] = (t, q, v, out.internals['sigma'], out.internals['disturbance_estimate'],
                   out.effort)
        q, v = zoh_step(q, v, out.effort, t, ts)
    return dict(zip(('t', 'q', 'v', 'sigma', 'estimate', 'effort'), rows.T))


def make_dic(ts):
    return Dic(DicGains(**DIC_GAINS), ts)


def make_ddic(ts):
    return Ddic(DdicGains(**DDIC_GAINS), ts)


LAWS = {'dic': (make_dic, DIC_GAINS['k']), 'ddic': (make_ddic, DDIC_GAINS['k'])}


@pytest.fixture(scope='module')
def regulation_runs():
    """{law: {Ts: (band, relative RMS estimate error)}} over the last TAIL seconds."""
    result = {}
    for name, (make, _) in LAWS.items():
        result[name] = {}
        for ts in SAMPLE_TIMES:
            run = simulate(make(ts), ts)
            tail = run['t'] >= DURATION - TAIL
            d = disturbance(run['t'][tail])
            band = np.max(np.abs(run['sigma'][tail]))
            rel = np.sqrt(np.mean((run['estimate'][tail] + d) ** 2) / np.mean(d ** 2))
            result[name][ts] = (band, rel)
    return result


@pytest.mark.parametrize('name', LAWS)
def test_sigma_band_shrinks_proportionally_to_sample_time(regulation_runs, name):
    bands = np.array([regulation_runs[name][ts][0] for ts in SAMPLE_TIMES])
    # Fitted exponent of band ~ Ts^alpha (observed: 1.23 DIC, 1.06 DDIC).
    alpha = np.polyfit(np.log(SAMPLE_TIMES), np.log(bands), 1)[0]
    assert 0.8 <= alpha <= 1.5, alpha
    assert np.all(bands[:-1] / bands[1:] > 1.6)
    # Discrete sliding: sigma moves by (k +- |estimation error|)*Ts/J per sample, so the
    # band is of the order of k*Ts/J and below 2*k*Ts/J (observed ratio 1.2 - 1.6).
    k = LAWS[name][1]
    ratio = bands / (k * np.array(SAMPLE_TIMES) / INERTIA)
    assert np.all((ratio > 0.5) & (ratio < 2.0)), ratio
    # After the reaching phase from |sigma(0)| = c*0.01 = 0.2 rad/s.
    assert bands[0] < 0.01 * 0.2


@pytest.mark.parametrize('name', LAWS)
def test_estimate_converges_to_minus_the_disturbance(regulation_runs, name):
    rel = np.array([regulation_runs[name][ts][1] for ts in SAMPLE_TIMES])
    # RMS(psi_hat + d) / RMS(d) over the last 2 s: a few % (the DIC estimate chatters by
    # h*Ts per sample, so its error is ~ proportional to Ts as well).
    assert np.all(rel < 0.1), rel
    assert np.all(np.diff(rel) < 0.0), rel


@pytest.mark.parametrize('name', LAWS)
def test_tracking_error_bounded_by_the_sigma_band(name):
    make, _ = LAWS[name]
    ts = 1e-3
    run = simulate(make(ts), ts, reference=sine_reference, q0=0.0)
    ref = np.array([sine_reference(t).position for t in run['t']])
    error = ref - run['q']
    c = DIC_GAINS['c']
    # On the surface de/dt = -c*e + sigma, so |e| settles below max|sigma|/c.
    late = run['t'] >= DURATION - TAIL
    band = np.max(np.abs(run['sigma'][run['t'] >= DURATION - TAIL - 1.0]))
    assert np.max(np.abs(error[late])) <= 1.05 * band / c
    # The estimate follows J*r'' - d (the torque the trajectory and the disturbance need).
    need = INERTIA * np.array([sine_reference(t).acceleration for t in run['t']]) \
        - disturbance(run['t'])
    rel = np.sqrt(np.mean((run['estimate'][late] - need[late]) ** 2) / np.mean(need ** 2))
    assert rel < 0.1


def test_ddic_without_estimator_is_pure_switching():
    ts = 1e-3
    gains = DdicGains(c=20.0, k=0.5, ke=0.0)
    law = Ddic(gains, ts)
    q, v = 0.01, 0.0
    efforts = []
    for i in range(2000):
        t = i * ts
        out = law.update(regulation(t), JointMeasurement(q, v))
        sigma = 20.0 * (0.0 - q) + (0.0 - v)
        assert out.effort == 0.5 * np.sign(sigma)
        assert out.internals['disturbance_estimate'] == 0.0
        efforts.append(out.effort)
        q, v = zoh_step(q, v, out.effort, t, ts)
    assert set(efforts) == {-0.5, 0.5}


def test_ddic_default_inertia_is_the_printed_law_sample_by_sample():
    # u(n) = k*sign(s(n)) + p(n), p(n) = p(n-1) + ke*((s(n) - s(n-1))/Ts + k*sign(s(n-1))),
    # first sample: Delta sigma = 0 and no previous switching, so p(0) = 0.
    ts, c, k, ke = 1e-3, 15.0, 0.3, 0.004
    law = Ddic(DdicGains(c=c, k=k, ke=ke), ts)
    q, v = 0.02, -0.1
    s_prev = p = None
    for i in range(3000):
        t = i * ts
        ref = sine_reference(t)
        out = law.update(ref, JointMeasurement(q, v))
        s = c * (ref.position - q) + (ref.velocity - v)
        p = 0.0 if s_prev is None else p + ke * ((s - s_prev) / ts + k * np.sign(s_prev))
        assert_allclose(out.effort, k * np.sign(s) + p, rtol=1e-12, atol=1e-12)
        s_prev = s
        q, v = zoh_step(q, v, out.effort, t, ts)


def test_declaring_the_inertia_shrinks_the_ddic_band_on_a_non_unit_joint():
    # The printed gamma mixes a sigma rate with a torque; on J = 0.2 it leaves
    # (1 - 1/J)*k*sign(sigma(n-1)) in the estimate update. Same estimator pole in both runs
    # (ke/J of the printed law = ke of the declared one = 0.1).
    ts = 1e-3
    bands = {}
    for label, gains in (('printed', DdicGains(c=20.0, k=0.05, ke=0.1 * INERTIA)),
                         ('declared', DdicGains(**DDIC_GAINS))):
        run = simulate(Ddic(gains, ts), ts)
        bands[label] = np.max(np.abs(run['sigma'][run['t'] >= DURATION - TAIL]))
    assert bands['declared'] < 0.1 * bands['printed'], bands


@pytest.mark.parametrize('ke, diverges', [(1.9, False), (2.1, True)])
def test_ddic_estimator_gain_bound_is_necessary(ke, diverges):
    gains = DdicGains(c=20.0, k=0.05, ke=ke, inertia=INERTIA)
    run = simulate(Ddic(gains, 1e-3), 1e-3, duration=1.0)
    peak = np.max(np.abs(run['estimate']))
    assert (peak > 1e3) == diverges, peak
    # The diverging loop is stopped by the velocity's plausibility bound before 1 s.
    assert (run['t'].size < 1000) == diverges


@pytest.mark.parametrize('changes, starts', [
    (dict(h=0.5, disturbance_rate_bound=1.0), 'h must satisfy the stability condition h > '),
    (dict(h=2.0, l=1.0, k=0.01, disturbance_rate_bound=1.0, inertia=1.0),
     'h, l, k must satisfy the stability condition h*l*k > J*Delta1^2'),
    (dict(l=0.0, disturbance_rate_bound=1.0), 'l must satisfy'),
    (dict(k=0.0, disturbance_rate_bound=1.0), 'k must satisfy'),
    (dict(estimate_limit=0.3, disturbance_bound=0.5), 'estimate_limit must satisfy'),
    (dict(output_limit=0.52, disturbance_bound=0.5), 'output_limit must satisfy'),
    (dict(c=0.0), 'c must be > 0'),
    (dict(h=-1.0), 'h must be in'),
    (dict(enforce_stability_conditions='yes'), 'enforce_stability_conditions must be'),
])
def test_dic_gains_refused_naming_the_condition(changes, starts):
    with pytest.raises(ValueError) as info:
        DicGains(**{**DIC_GAINS, **changes})
    assert str(info.value).startswith(starts), str(info.value)


def test_dic_product_condition_uses_the_declared_inertia():
    # h*l*k = 2*5*0.01 = 0.1; J*Delta1^2*(1 - ln 2) = J*0.307: fails for J = 1 (the printed
    # form), holds for the rig's J = 0.2 (0.061).
    base = dict(c=20.0, h=2.0, l=5.0, k=0.01, disturbance_rate_bound=1.0)
    assert 0.2 * LN2_MARGIN < 2.0 * 5.0 * 0.01 < LN2_MARGIN
    DicGains(**base, inertia=0.2)
    with pytest.raises(ValueError, match='J=1'):
        DicGains(**base, inertia=1.0)


def test_dic_conditions_reported_not_refused_when_not_enforced_or_not_declared():
    law = Dic(DicGains(**{**DIC_GAINS, 'h': 0.5, 'disturbance_rate_bound': 1.0,
                          'enforce_stability_conditions': False}), 1e-3)
    assert any(w.startswith('FAIL: h > Delta1') and 'h=0.5' in w for w in law.warnings())
    # Bounds not declared: k = 0 is accepted, the report says why nothing is guaranteed.
    law = Dic(DicGains(**{**DIC_GAINS, 'k': 0.0}), 1e-3)
    report = law.stability_report()
    assert any(line.startswith('FAIL: k > 0') and 'not enforced' in line for line in report)
    assert any(line.startswith('not checked: h > Delta1') for line in report)
    # Declared and met: every condition passes, including the sampled linear part.
    law = Dic(DicGains(**{**DIC_GAINS, 'disturbance_rate_bound': 1.0,
                          'disturbance_bound': 0.5, 'inertia': INERTIA}), 1e-3)
    assert law.warnings() == []
    assert len(law.stability_report()) == 7
    assert any(line.startswith('PASS: l*Ts/J < 2') for line in law.stability_report())


def test_ddic_conditions_refused_and_ts_dependence():
    declared = dict(DDIC_GAINS, disturbance_rate_bound=100.0, k=2.0)
    with pytest.raises(ValueError, match='^ke must satisfy the stability condition 0 < ke'):
        DdicGains(**{**declared, 'ke': 2.5})
    # k > Delta_psi*Ts/(1 - |1 - ke|) = 100*Ts/0.1: fails at 1 ms, holds at 0.25 ms.
    gains = DdicGains(**{**declared, 'k': 0.5})
    with pytest.raises(ValueError, match=r'^k must satisfy .*Ts=0\.001'):
        Ddic(gains, 1e-3)
    law = Ddic(gains, 2.5e-4)
    assert law.warnings() == []
    # set_gains refuses the same way and keeps the old gains.
    coarse = Ddic(DdicGains(**declared), 1e-3)
    with pytest.raises(ValueError, match='^k must satisfy'):
        coarse.set_gains(gains)
    assert coarse.gains == DdicGains(**declared)
    # Not enforced: constructed, reported.
    loose = Ddic(DdicGains(**{**declared, 'k': 0.5, 'enforce_stability_conditions': False}),
                 1e-3)
    assert [w.split(':')[1].strip().split(' (')[0] for w in loose.warnings()] == [
        'k > Delta_psi*Ts/(1 - |1 - ke|)']
    # Not declared: only necessary conditions shown, ke = 0 accepted (pure switching).
    assert Ddic(DdicGains(c=20.0, k=0.1, ke=0.0), 1e-3).warnings() == [
        'FAIL: 0 < ke < 2 (necessary, not enforced; ke=0; estimator pole 1 - ke=1)']


@pytest.mark.parametrize('make', [make_dic, make_ddic])
def test_nan_never_becomes_a_command_and_state_is_kept(make):
    law = make(1e-3)
    law.update(ReferenceSample(0.1), JointMeasurement(0.0, 0.0))
    law.update(ReferenceSample(0.1), JointMeasurement(0.001, 0.2))
    before = law.state().copy()
    for ref, meas in ((ReferenceSample(0.1), JointMeasurement(0.0)),  # no tacho
                      (ReferenceSample(0.1), JointMeasurement(math.nan, 0.0)),
                      (ReferenceSample(0.1), JointMeasurement(0.0, math.inf)),
                      (ReferenceSample(0.1, math.nan), JointMeasurement(0.0, 0.0))):
        with pytest.raises(InvalidMeasurement):
            law.update(ref, meas)
    assert_allclose(law.state(), before, rtol=0, atol=0)


@pytest.mark.parametrize('cls, gains_cls, base', [(Dic, DicGains, DIC_GAINS),
                                                  (Ddic, DdicGains, DDIC_GAINS)])
def test_saturation_and_bounded_estimate_on_a_blocked_joint(cls, gains_cls, base):
    law = cls(gains_cls(**{**base, 'output_limit': 0.5}), 1e-3)
    for out in blocked_joint(law, 3000):
        assert abs(out.effort) <= 0.5
    # Held at the limit (conditional integration stops the estimate within one increment
    # of it: h*Ts = 0.02 for DIC, ke*k = 0.005 for DDIC).
    assert 0.5 - 0.02 <= out.effort <= 0.5
    assert abs(out.internals['disturbance_estimate']) <= 0.5
    # Released (the error reverses): the command leaves the limit within a few samples.
    for i, out in enumerate(blocked_joint(law, 100, reference=-1.0)):
        if out.effort < 0.0:
            break
    assert i < 60


def test_registry_builds_the_laws_and_gains_are_ros_parameter_types():
    law = make_controller('dic', {'c': 10.0, 'k': 0.1}, 1e-3)
    assert isinstance(law, Dic) and law.gains.c == 10.0
    assert isinstance(make_controller('ddic', {'ke': 0.2}, 1e-3), Ddic)
    for name in ('tarokh', 'dic', 'ddic'):
        _, gains_cls = CONTROLLER_TYPES[name]
        for f in fields(gains_cls):
            assert isinstance(f.default, (float, int, bool, str)), f.name
            assert 'unit' in f.metadata and f.metadata['description'], f.name
            if not isinstance(f.default, bool):
                assert 'min' in f.metadata and 'max' in f.metadata, f.name


# ------------------------------------------------------------- faults (issue 11)
@pytest.mark.parametrize('corruption, wide', fault_cases('huge_velocity'))
def test_dic_one_bad_sample_then_good_ones_recovers(corruption, wide):
    # flywheel rig joint 1, the study's tuned DIC: the bad input is rejected (bounded), or
    # passes wide bounds and trips the law (zero effort, state reset); every command stays
    # finite and the loop converges back onto the healthy run.
    assert_recovers(CASES['dic'], corruption, wide)


# ------------------------------------------------------------- faults (issue 11)
@pytest.mark.parametrize('corruption, wide', fault_cases('huge_velocity'))
def test_ddic_one_bad_sample_then_good_ones_recovers(corruption, wide):
    # flywheel rig joint 1, the study's tuned DDIC: the bad input is rejected (bounded), or
    # passes wide bounds and trips the law (zero effort, state reset); every command stays
    # finite and the loop converges back onto the healthy run.
    assert_recovers(CASES['ddic'], corruption, wide)
