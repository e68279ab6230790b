"""Tests of the PTC design (SPEC S3): FIR factors, achieved closed loop, ZN PI, CLI."""

import json
import math
import os
import subprocess
import sys

import numpy as np
from numpy.testing import assert_allclose
import pytest
from scipy import signal
import yaml

from flexarm_control.cli import main as cli_main
from flexarm_control.design.ptc_design import (
    closed_loop, DEFAULT_CS0, design_ptc, discretize, DiscreteTF, fir_inverse,
    pi_controller, ultimate_gain, zero_damping_ratio, ziegler_nichols_pi)
from flexarm_control.experiments.cmm_design import cmm_plant
from flexarm_plants.cmm_axis import axis_model, CmmAxesParams

T = 0.004
ROOT = os.path.join(os.path.dirname(__file__), '..')
PRINTED_RIGID = DiscreteTF((0.0, 0.00076765, 0.0029404, 0.000720139),
                           tuple(np.convolve([1.0, -1.0], [1.0, -1.66651, 0.880463])))
PRINTED_FLEX_NUM = 1e-4 * np.array([0.0, 0.0034, 0.0836, 0.2005, 0.0756, 0.0028])
PRINTED_FLEX = DiscreteTF(tuple(PRINTED_FLEX_NUM), (1.0, -4.4475, 8.0883, -7.5779, 3.681, -0.7438))


def response(tf, z):
    """Frequency response of an ascending-z^-1 transfer function at points z."""
    zi = 1.0 / np.asarray(z)
    return np.polyval(tf.num[::-1], zi) / np.polyval(tf.den[::-1], zi)


def test_printed_rigid_plant_gives_the_printed_fir():
    design = design_ptc(PRINTED_RIGID)
    assert_allclose(design.fir, (0.7248, 0.2752), atol=5e-5)
    assert_allclose(sum(design.fir), 1.0, rtol=1e-14)
    assert_allclose([z.real for z in design.replaced_zeros], [-3.5674], rtol=5e-5)
    assert_allclose([z.real for z in design.cancelled_zeros], [-0.262964], rtol=5e-5)
    # The printed controller (37): 0.2 A (0.7248 + 0.2752 z^-1) / (K (1 - z^-1)(1 +
    # 0.262964 z^-1)), K = b1 Bu(1) = 0.00076765 * 4.5674; ours has (1 - z^-1) divided out.
    z = np.exp(1j * np.linspace(0.05, 3.0, 7))
    printed = DiscreteTF(
        tuple(np.convolve(0.2 * np.asarray(PRINTED_RIGID.den), (0.7248, 0.2752))),
        tuple(0.00076765 * 4.5674 * np.convolve([1.0, -1.0], [1.0, 0.262964])))
    assert_allclose(response(design.controller, z), response(printed, z), rtol=2e-4)


def test_model_rigid_plant_gives_the_printed_fir_to_four_digits():
    design = design_ptc(cmm_plant('cmm-rigid', T))
    assert_allclose(design.fir, (0.7248, 0.2752), atol=5e-5)


def test_flexible_fir_printed_and_ours():
    # From the printed zeros -21.7301, -2.1904 the first tap is the printed 0.5216; the
    # printed second tap 0.478452 breaks the unit DC gain by 5e-5 (rounding in the paper).
    bu = np.poly([-21.7301, -2.1904])
    h = fir_inverse(bu / bu.sum(), 0, 1)
    assert_allclose(h[0], 0.5216, atol=5e-5)
    assert_allclose(h[1], 0.478452, atol=1e-4)
    assert abs(0.5216 + 0.478452 - 1.0) > 4e-5
    # Our physical flexible axis (zeros -21.676, -2.1847): 0.521764 + 0.478236 z^-1.
    ours = design_ptc(cmm_plant('cmm-flexible', T))
    assert_allclose(ours.fir, (0.521764, 0.478236), atol=1e-6)
    assert_allclose(ours.fir, (0.5216, 0.478452), atol=3e-4)
    assert_allclose(sorted(z.real for z in ours.replaced_zeros), [-21.6758, -2.18468],
                    rtol=1e-4)
    assert_allclose(sorted(z.real for z in ours.cancelled_zeros), [-0.411045, -0.0414489],
                    rtol=1e-4)


def test_printed_flexible_plant_cannot_be_used():
    # Its denominator is unstable (|z| = 1.035): the PTC would cancel unstable poles.
    with pytest.raises(ValueError, match='outside the unit circle'):
        design_ptc(PRINTED_FLEX)


@pytest.mark.parametrize('drive', ['rigid', 'flexible'])
@pytest.mark.parametrize('axis', [1, 2])
def test_achieved_closed_loop_is_stable_with_unit_dc_gain(drive, axis):
    plant = cmm_plant(f'cmm-{drive}', T, axis=axis)
    design = design_ptc(plant)
    cl = closed_loop(plant, design.controller)
    assert np.max(np.abs(cl.poles())) < 0.95
    assert_allclose(cl.dc_gain(), 1.0, rtol=1e-9)
    # The multiplied-out loop equals the design formula CS = CS0 H Bu~ / (1 - CS0 + CS0 H
    # Bu~) (with CS0's z^-1 and the plant delay cancelled): check on the unit circle.
    bu = np.poly(design.replaced_zeros).real
    hb = DiscreteTF(tuple(np.convolve(design.fir, bu / bu.sum())), (1.0,))
    z = np.exp(1j * np.linspace(0.01, 3.1, 11))
    cs0 = response(DEFAULT_CS0, z)
    achieved = cs0 * response(hb, z) / (1.0 - cs0 + cs0 * response(hb, z))
    assert_allclose(response(cl, z), achieved, rtol=1e-7)


def test_without_bad_zeros_the_target_is_met_exactly():
    # A plant whose zeros may all be cancelled: CS = CS0 at every frequency.
    plant = DiscreteTF((0.0, 0.5, 0.2), tuple(np.convolve([1.0, -1.0], [1.0, -0.6])))
    design = design_ptc(plant)
    assert design.replaced_zeros == () and design.fir == (1.0, 0.0)
    z = np.exp(1j * np.linspace(0.01, 3.1, 9))
    assert_allclose(response(closed_loop(plant, design.controller), z),
                    response(DEFAULT_CS0, z), rtol=1e-10)
    # Without a plant integrator the controller keeps the integrator of 1/(1 - CS0).
    stable = DiscreteTF((0.0, 0.5, 0.2), (1.0, -0.6))
    q = design_ptc(stable).controller
    assert_allclose(np.max(np.abs(q.poles() - 1.0).min()), 0.0, atol=1e-12)


def test_zero_classification_uses_modulus_and_damping():
    assert zero_damping_ratio(0.5) == 1.0
    assert zero_damping_ratio(-0.262964) > 0.2 > zero_damping_ratio(-0.7)
    assert zero_damping_ratio(-3.5) < 0.0
    plant = DiscreteTF((0.0, 1.0, 0.7), tuple(np.convolve([1.0, -1.0], [1.0, -0.5])))
    assert_allclose([z.real for z in design_ptc(plant).replaced_zeros], [-0.7])
    assert design_ptc(plant, zero_damping=0.0).replaced_zeros == ()


@pytest.mark.parametrize('plant, message', [
    (DiscreteTF((0.0, 1.0), (1.0, -1.2)), 'outside the unit circle'),
    (DiscreteTF((0.0, 1.0), (1.0, -2.0, 1.0)), 'more than one pole at z = 1'),
    (DiscreteTF((0.0, 0.0, 1.0), (1.0, -0.5)), 'non-causal'),
    (DiscreteTF((0.0, 1.0, -1.0), (1.0, -0.5)), 'zero at z = 1'),
    (DiscreteTF((0.0,), (1.0,)), 'numerator is zero'),
])
def test_design_refuses_what_it_cannot_do(plant, message):
    with pytest.raises(ValueError, match=message):
        design_ptc(plant)


def test_design_refuses_bad_cs0_and_steps():
    plant = PRINTED_RIGID
    with pytest.raises(ValueError, match='unit DC gain'):
        design_ptc(plant, cs0=((0.0, 0.3), (1.0, -0.8)))
    with pytest.raises(ValueError, match='non-causal'):
        design_ptc(plant, noncausal_steps=1)
    with pytest.raises(ValueError, match='^causal_steps'):
        design_ptc(plant, causal_steps=-1)
    # With a two-delay CS0 one non-causal step is possible; the FIR then has 3 taps.
    cs0 = DiscreteTF((0.0, 0.0, 0.2), (1.0, -0.8))
    design = design_ptc(plant, cs0=cs0, noncausal_steps=1, causal_steps=1)
    assert len(design.fir) == 3
    cl = closed_loop(plant, design.controller)
    assert np.max(np.abs(cl.poles())) < 1.0 and math.isclose(cl.dc_gain(), 1.0)


def test_discretize_matches_scipy_zoh():
    model = axis_model(1, 'flexible')
    ours = discretize(model, T)
    ad, bd, cd, dd, _ = signal.cont2discrete((model.A, model.B, model.C, model.D), T, 'zoh')
    theirs_num, theirs_den = signal.ss2tf(ad, bd, cd, dd)
    assert_allclose(ours.den, theirs_den, rtol=1e-10)
    assert_allclose(ours.num, theirs_num[0], rtol=1e-6, atol=1e-20)
    with pytest.raises(ValueError, match='^sample_time'):
        discretize(model, -1.0)


@pytest.mark.parametrize('drive', ['rigid', 'flexible'])
def test_ziegler_nichols_pi(drive):
    plant = cmm_plant(f'cmm-{drive}', T)
    ku, pu = ultimate_gain(plant, T)
    radius = [np.max(np.abs(closed_loop(plant, DiscreteTF((k,), (1.0,))).poles()))
              for k in (0.999 * ku, 1.001 * ku)]
    assert radius[0] < 1.0 < radius[1]
    kp, ki = ziegler_nichols_pi(plant, T)
    assert_allclose((kp, ki), (0.45 * ku, 0.45 * ku * 1.2 / pu), rtol=1e-12)
    cl = closed_loop(plant, pi_controller(kp, ki, T))
    assert np.max(np.abs(cl.poles())) < 1.0
    assert_allclose(cl.dc_gain(), 1.0, rtol=1e-6)


@pytest.mark.parametrize('drive', ['rigid', 'flexible'])
def test_controller_configs_are_the_designs(drive):
    params = CmmAxesParams(drive=drive)
    with open(os.path.join(ROOT, 'config', f'cmm_{drive}_ptc.yaml')) as f:
        ptc = yaml.safe_load(f)
    with open(os.path.join(ROOT, 'config', f'cmm_{drive}_pi.yaml')) as f:
        pi = yaml.safe_load(f)
    for axis in params.axes:
        plant = cmm_plant(f'cmm-{drive}', T, axis=axis, params=params)
        gains = ptc[f'axis{axis}_controller']['ros__parameters']['gains']
        design = design_ptc(plant)
        assert_allclose(gains['numerator'], design.controller.num, rtol=1e-12)
        assert_allclose(gains['denominator'], design.controller.den, rtol=1e-12)
        gains = pi[f'axis{axis}_controller']['ros__parameters']['gains']
        assert_allclose((gains['kp'], gains['ki']), ziegler_nichols_pi(plant, T), rtol=1e-9)


def test_cli_json(capsys):
    assert cli_main(['design', 'ptc', '--plant', 'cmm-rigid', '--json']) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {'plant', 'fir', 'controller'}
    assert set(out['plant']) == set(out['controller']) == {'num', 'den'}
    assert_allclose(out['fir'], (0.7248, 0.2752), atol=5e-5)
    design = design_ptc(cmm_plant('cmm-rigid', T))
    assert out['controller']['num'] == list(design.controller.num)
    assert cli_main(['design', 'ptc', '--plant', 'cmm-flexible', '--T', '0.002',
                     '--yaml']) == 0
    gains = yaml.safe_load(capsys.readouterr().out)['gains']
    assert_allclose(gains['numerator'],
                    design_ptc(cmm_plant('cmm-flexible', 0.002)).controller.num)


@pytest.mark.parametrize('args', [
    ['--plant', 'cmm-soft'], ['--plant', 'cmm-rigid', '--T', '0'],
    ['--plant', 'cmm-rigid', '--T', 'x'], ['--plant', 'cmm-rigid', '--axis', '4'],
    ['--plant', 'cmm-rigid', '--json', '--yaml'], [],
])
def test_cli_bad_arguments_exit_2_with_one_line(args, capsys):
    try:
        code = cli_main(['design', 'ptc'] + args)
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and 'error' in err


def test_cli_as_module():
    run = subprocess.run([sys.executable, '-m', 'flexarm_control.cli', 'design', 'ptc',
                          '--plant', 'cmm-flexible', '--json'], capture_output=True,
                         text=True, timeout=120, cwd=ROOT)
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert_allclose(out['fir'], (0.521764, 0.478236), atol=1e-6)
