"""
The plant kernels: the compiled backend (C) computes what the plain-Python one does.

Every loop steps the plants through :mod:`flexarm_plants.kernels`; ``setup.py`` builds
their C extension where a compiler is present (the default backend then), and the same
functions run as plain Python with ``FLEXARM_PLANT_BACKEND=python``. Both backends run
here, on this machine, one in a child process: their records must agree to the tolerance of
a change of rounding (:mod:`same_computation`; in practice they are equal bit for bit, both
using the system's libm in the same order of operations).
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from flexarm_control.experiments import get_experiment, runner
from flexarm_plants import kernels
from same_computation import assert_same_computation, COULOMB_RTOL, RTOL

EXPERIMENTS = ('flywheel-pid-circle-coupled', 'flywheel-dic-circle-uncoupled-fc',
               'arm-gpi-omega1x-coulomb', 'arm-integral-omega1.3x-frictionless',
               'cmm-flexible-ptc-93.8', 'cmm-rigid-pi-93.8')
FIELDS = ('position', 'velocity', 'effort', 'command', 'true_position', 'true_velocity',
          'true_effort', 'coupling_torque')
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

_CHILD = '''
import json, sys
import numpy as np
from flexarm_control.experiments import get_experiment, runner
from flexarm_plants import kernels
out = {'backend': kernels.BACKEND}
for name in json.loads(sys.argv[1]):
    r = runner.run_plain_loop(get_experiment(name))
    out[name] = {f: None if getattr(r, f) is None else np.asarray(getattr(r, f)).tolist()
                 for f in json.loads(sys.argv[2])}
json.dump(out, sys.stdout)
'''


def _child(backend, *args, check=True):
    env = dict(os.environ, FLEXARM_PLANT_BACKEND=backend)
    env['PYTHONPATH'] = ROOT + os.pathsep + env.get('PYTHONPATH', '')
    return subprocess.run([sys.executable, '-c', _CHILD, *args], capture_output=True,
                          text=True, env=env, timeout=600, check=check)


@pytest.fixture(scope='module')
def python_backend_runs():
    """Return the experiments' records with the plain-Python kernels (a child process)."""
    done = _child('python', json.dumps(EXPERIMENTS), json.dumps(FIELDS))
    out = json.loads(done.stdout)
    assert out.pop('backend') == 'python'
    return out


@pytest.mark.skipif(kernels.BACKEND != 'compiled', reason='the C kernels are not built '
                    'here (no compiler at build time): the Python ones are the only backend')
@pytest.mark.parametrize('name', EXPERIMENTS)
def test_compiled_kernels_compute_what_python_does(python_backend_runs, name):
    recording = runner.run_plain_loop(get_experiment(name))
    rtol = COULOMB_RTOL if name.endswith('-coulomb') else RTOL
    for field in FIELDS:
        expected = python_backend_runs[name][field]
        assert_same_computation(getattr(recording, field),
                                None if expected is None else np.array(expected, dtype=float),
                                f'{name} {field}', rtol)


def test_an_unknown_backend_is_refused_naming_the_variable():
    done = _child('fortran', '[]', '[]', check=False)
    assert done.returncode != 0
    assert "FLEXARM_PLANT_BACKEND must be auto, compiled or python (got 'fortran')" \
        in done.stderr


def test_the_backend_variable_selects_the_python_kernels():
    done = subprocess.run(
        [sys.executable, '-c', 'from flexarm_plants import kernels; '
         'print(kernels.BACKEND, type(kernels.flywheel_substeps).__name__)'],
        capture_output=True, text=True, check=True, timeout=120,
        env=dict(os.environ, FLEXARM_PLANT_BACKEND='python',
                 PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', '')))
    assert done.stdout.split() == ['python', 'function']


@pytest.mark.skipif(kernels.BACKEND != 'compiled', reason='the C kernels are not built here')
def test_the_compiled_kernels_refuse_wrong_arguments_with_a_message():
    with pytest.raises(ValueError, match='expected 19 constants, got 2'):
        kernels.flywheel_substeps(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, (1.0, 2.0))
    with pytest.raises(ValueError, match='expected 25 constants, got 19'):
        kernels.flywheel_sample(*(0.0,) * 8, (1.0,) * 19)
    with pytest.raises(TypeError, match='flywheel_sample takes 9 arguments'):
        kernels.flywheel_sample(0.0, 0.0)
    with pytest.raises(ValueError, match='ad must be a C-contiguous 2-D float64 array'):
        kernels.linear_zoh_step(np.zeros(3), np.zeros((3, 2)), np.zeros(3), np.zeros(3),
                                0.0, 0.0, np.zeros((1, 3)), np.zeros(3), np.zeros(1))
    with pytest.raises(ValueError, match='inconsistent shapes'):
        kernels.linear_zoh_step(np.zeros((3, 3)), np.zeros((3, 2)), np.zeros(3), np.zeros(3),
                                0.0, 0.0, np.zeros((1, 3)), np.zeros(2), np.zeros(1))


def _edge_values(limit, speed):
    # Ties with the limits and the no-load speed, signed zeros, beyond and in between.
    return sorted({x * s for x in (0.0, 1e-300, 0.5 * limit, limit, np.nextafter(limit, 0),
                                   np.nextafter(limit, 2 * limit), 2 * limit, 0.5 * speed,
                                   speed, np.nextafter(speed, 0), 3 * speed, 1e300)
                   for s in (1.0, -1.0)}) + [-0.0]


@pytest.mark.skipif(kernels.BACKEND != 'compiled', reason='the C kernels are not built here')
def test_the_compiled_sample_limits_filters_and_reads_as_python_does():
    # The drive limit on every tie (the C comparisons must choose as Python's), then one
    # whole sample from a moving, coupled state: every output bit-equal.
    from flexarm_plants.flywheel_rig import FlywheelRig, FlywheelRigParams
    params = FlywheelRigParams()
    c = FlywheelRig(params, 1e-3)._kernel_constants
    python = _python_kernels()
    for j in (0, 1):
        limit, speed = params.torque_limit[j], params.no_load_speed[j]
        commands = _edge_values(limit, speed)
        velocities = _edge_values(limit, speed)
        for command in commands:
            for velocity in velocities:
                state = [0.1, -0.2, 0.0, 0.0, 0.3, -0.4, 0.0, 0.0]
                state[2 + j], state[6 + j] = velocity, command
                got = kernels.flywheel_sample(*state, c)[4 + j]
                want = python.drive_limit(command, velocity, limit, speed)
                assert (got, np.signbit(got)) == (want, np.signbit(want)), \
                    (j, command, velocity)
    state = (0.4, -1.1, 0.7, -0.3, 0.25, -0.5, 3.0, -9.0)
    got, want = kernels.flywheel_sample(*state, c), python.flywheel_sample(*state, c)
    assert got == want
    step = params.encoder_step
    assert got[8:] == (round(got[0] / step) * step, round(got[1] / step) * step)
    # joint2: -9 N m clipped to the 5 N m peak, then to what is left at -0.3 rad/s (along)
    assert got[5] == -5.0 * (1.0 - 0.3 / 2.5)


@pytest.mark.parametrize('backend', ['python', 'compiled'])
def test_the_linear_kernel_is_the_matrix_product(backend):
    if backend == 'compiled' and kernels.BACKEND != 'compiled':
        pytest.skip('the C kernels are not built here')
    step = kernels.linear_zoh_step if backend == 'compiled' else \
        _python_kernels().linear_zoh_step
    rng = np.random.default_rng(7)
    ad, bd, ed, x = rng.normal(size=(4, 4)), rng.normal(size=(4, 2)), rng.normal(size=4), \
        rng.normal(size=4)
    out = rng.normal(size=(3, 4))
    nxt, y = np.empty(4), np.empty(3)
    step(ad, bd, ed, x, 0.3, -0.7, out, nxt, y)
    expected = ad @ x + bd @ np.array((0.3, -0.7)) + ed
    np.testing.assert_allclose(nxt, expected, rtol=1e-13, atol=1e-13)  # BLAS order differs
    np.testing.assert_allclose(y, out @ expected, rtol=1e-13, atol=1e-13)


def _python_kernels():
    """Return the kernels module with the plain-Python backend, whatever this process's."""
    import importlib.util
    spec = importlib.util.spec_from_file_location('kernels_python', kernels.__file__)
    module = importlib.util.module_from_spec(spec)
    saved = os.environ.get('FLEXARM_PLANT_BACKEND')
    os.environ['FLEXARM_PLANT_BACKEND'] = 'python'
    try:
        spec.loader.exec_module(module)
    finally:
        if saved is None:
            del os.environ['FLEXARM_PLANT_BACKEND']
        else:
            os.environ['FLEXARM_PLANT_BACKEND'] = saved
    return module


def test_the_arm_kernel_sticks_inside_the_dead_band_and_breaks_away_beyond_it():
    # mu = 1 N m on the motor; a net torque inside +-mu leaves the motor where it is.
    c = kernels.constants((1e-4, 10, 100.0, 10.0, 0.1, 1.0, 1.0))
    qm, wm, qt, wt, stuck, direction = kernels.arm_substeps(0.0, 0.0, 0.0, 0.0, True, 1.0,
                                                            0.5, c)
    assert (qm, wm, stuck) == (0.0, 0.0, True)
    qm, wm, qt, wt, stuck, direction = kernels.arm_substeps(0.0, 0.0, 0.0, 0.0, True, 1.0,
                                                            -1.5, c)
    assert not stuck and direction == -1.0 and wm < 0.0 and qm < 0.0
