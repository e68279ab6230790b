"""
The plant kernels: the numba backend computes what the plain-Python one does.

Every loop steps the plants through :mod:`flexarm_plants.kernels`; numba compiles them when
it is installed (the default), and the same functions run as plain Python with
``FLEXARM_PLANT_BACKEND=python``. Both backends run here, on this machine, one in a child
process: their records must agree to the tolerance of a change of rounding
(:mod:`same_computation`; in practice they are equal bit for bit, both using the system's
libm in the same order of operations).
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


@pytest.mark.skipif(kernels.BACKEND != 'numba', reason='numba is not installed here: '
                    'the plain-Python kernels are the only backend')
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
    assert "FLEXARM_PLANT_BACKEND must be auto, numba or python (got 'fortran')" in done.stderr


def test_the_python_backend_packs_constants_as_a_tuple():
    done = subprocess.run(
        [sys.executable, '-c', 'from flexarm_plants import kernels; '
         'print(kernels.BACKEND, type(kernels.constants([1, 2])).__name__)'],
        capture_output=True, text=True, check=True, timeout=120,
        env=dict(os.environ, FLEXARM_PLANT_BACKEND='python',
                 PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', '')))
    assert done.stdout.split() == ['python', 'tuple']


def test_the_arm_kernel_sticks_inside_the_dead_band_and_breaks_away_beyond_it():
    # mu = 1 N m on the motor; a net torque inside +-mu leaves the motor where it is.
    c = kernels.constants((1e-4, 10, 100.0, 10.0, 0.1, 1.0, 1.0))
    qm, wm, qt, wt, stuck, direction = kernels.arm_substeps(0.0, 0.0, 0.0, 0.0, True, 1.0,
                                                            0.5, c)
    assert (qm, wm, stuck) == (0.0, 0.0, True)
    qm, wm, qt, wt, stuck, direction = kernels.arm_substeps(0.0, 0.0, 0.0, 0.0, True, 1.0,
                                                            -1.5, c)
    assert not stuck and direction == -1.0 and wm < 0.0 and qm < 0.0
