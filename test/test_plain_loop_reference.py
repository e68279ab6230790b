"""
The optimised plain loop and plants compute what the pre-optimisation ones did.

The baseline is the code of :data:`benchmarks._baseline.BASELINE_COMMIT` (the commit before
the plain-loop speed work), checked out from git history into a temporary worktree and run
in a child process (``benchmarks/_baseline.py``), so old and new modules never share one
interpreter. Both run here, on this machine, with the same Python, numpy and libm; what
differs is the arithmetic's order (the plant kernels, compiled with numba, sum a matrix
product in index order where the old plants called BLAS). So the records must agree to
the tolerance of a change of rounding (:mod:`same_computation`): 1e-9 of each signal's
magnitude, 2e-2 where Coulomb friction switches stick and slip on a rounding.

Without git history (a source tarball, a shallow clone) these tests skip, saying so; the
study numbers (``test/test_study_numbers.py``) then still guard every study's plain-loop
results against the committed baseline.
"""

import contextlib
import os
import sys

import numpy as np
import pytest

from flexarm_control.experiments import get_experiment, runner
from flexarm_plants.cmm_axis import CmmAxes, CmmAxesParams
from flexarm_plants.flexible_arm import FlexibleArm, FlexibleArmParams
from flexarm_plants.flywheel_rig import FlywheelRig, FlywheelRigParams
from same_computation import assert_same_computation, COULOMB_RTOL, RTOL

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                'benchmarks'))
from _baseline import (  # noqa: E402
    baseline_tree, BaselineProcess, BaselineUnavailable, LOOP_FIELDS)


@pytest.fixture(scope='module')
def baseline():
    """Yield the baseline commit's modules in a child process (skip without git)."""
    with contextlib.ExitStack() as stack:
        try:
            tree = stack.enter_context(baseline_tree())
        except BaselineUnavailable as exc:
            pytest.skip(f'no git history for the baseline ({exc}); test_study_numbers.py '
                        'still guards the plain-loop results')
        yield stack.enter_context(BaselineProcess(tree))


@pytest.mark.parametrize('name', [
    'flywheel-pid-point-to-point-coupled', 'flywheel-dic-circle-uncoupled-fc',
    'flywheel-ddic-point-to-point-uncoupled', 'flywheel-tarokh-circle-coupled',
    'arm-gpi-omega1x-coulomb', 'arm-integral-omega1.3x-frictionless',
    'cmm-flexible-ptc-93.8', 'cmm-rigid-pi-93.8', 'cmm-flexible-ptc-93.8-sat10'])
@pytest.mark.parametrize('delay', [0, 1])
def test_the_loop_reproduces_the_reference_loop(baseline, name, delay):
    new = runner.run_plain_loop(get_experiment(name), command_delay_samples=delay)
    old = baseline.loop(name, command_delay_samples=delay)
    rtol = COULOMB_RTOL if name.endswith('-coulomb') else RTOL
    for field in LOOP_FIELDS:
        assert_same_computation(getattr(new, field), old[field], field, rtol)
    assert list(new.joint_names) == old['joint_names']
    assert (None if new.truth_names is None else list(new.truth_names)) == old['truth_names']


def _compare_plants(new, old, commands, rtol=RTOL):
    """Step the current plant as the baseline one was stepped; every record agrees."""
    for k, command in enumerate(commands):
        m_new, t_new = new.measure(), new.truth()
        for field in ('position', 'velocity', 'effort', 'coupling_torque'):
            assert_same_computation(getattr(m_new, field), None if f'measure_{field}' not in old
                                    else old[f'measure_{field}'][k], f'{k} {field}', rtol)
        assert list(t_new.names) == old['truth_names']
        for field in ('position', 'velocity', 'effort'):
            assert_same_computation(getattr(t_new, field), old[f'truth_{field}'][k],
                                    f'{k} {field}', rtol)
        new.step(command)
    assert new.time == old['time']


@pytest.mark.parametrize('options', [{}, {'coupled': False}, {'friction': False},
                                     {'tacho_noise_std': 0.0}])
def test_flywheel_rig_steps_as_before(baseline, options):
    rng = np.random.default_rng(3)
    commands = rng.uniform(-7.0, 7.0, size=(1500, 2))
    commands[::9] = 0.0  # sticking and the sign of zero
    args = [(0.3, -0.2), (0.5, 0.0)]
    _compare_plants(FlywheelRig(FlywheelRigParams(**options), 1e-3, *args),
                    baseline.plant('flywheel_rig', options, 1e-3, args, commands), commands)


@pytest.mark.parametrize('options', [{}, {'coulomb_friction': False},
                                     {'coupling_torque_noise_std': 0.01}])
def test_flexible_arm_steps_as_before(baseline, options):
    rng = np.random.default_rng(4)
    commands = rng.uniform(-2.5, 2.5, size=(1500, 1))
    commands[200:500] = 0.01  # inside the friction dead band: stick and slip
    args = [(0.2,)]
    rtol = RTOL if options.get('coulomb_friction') is False else COULOMB_RTOL
    _compare_plants(FlexibleArm(FlexibleArmParams(**options), 1e-3, *args),
                    baseline.plant('flexible_arm', options, 1e-3, args, commands), commands,
                    rtol)


@pytest.mark.parametrize('options', [{}, {'drive': 'flexible'},
                                     {'tacho_noise_std': 1e-4, 'scale_resolution': 0.0}])
def test_cmm_axes_step_as_before(baseline, options):
    rng = np.random.default_rng(5)
    commands = rng.uniform(-1.0, 1.0, size=(800, 2))
    args = [(0.01, 0.02)]
    _compare_plants(CmmAxes(CmmAxesParams(**options), 0.004, *args),
                    baseline.plant('cmm', options, 0.004, args, commands), commands)
