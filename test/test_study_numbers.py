"""
The three studies' numbers: the one evaluation pipeline against the old one, and fresh runs.

``data/study_baseline.json`` holds what the evaluator gave before the pipeline was unified
(made by ``data/record_study_baseline.py`` at commit 4042aab, on a CPU where numpy
dispatches AVX-512): each study's metrics of five plain-loop runs, of the same runs written
as the recorder lays them out (mcap and sqlite3, ``project_bags.py``) and read back, and
``flexarm evaluate BAG``'s metrics of those bags.

Two questions, kept apart because only one of them is machine-independent:

* Does the pipeline compute what the old one did? It is fed the very samples that made the
  baseline (``data/study_recordings.npz``, ``study_recordings.py``), so nothing but the
  evaluation differs.
* Does a fresh plain-loop run still give the baseline? A simulated number is only as
  machine-independent as its computation: each is compared to within the tolerance stated
  next to it in ``data/study_sensitivity.json``, ten times the spread measured with numpy's
  SIMD dispatch lowered and with the initial state moved by one ulp
  (``data/measure_study_sensitivity.py``; the Coulomb-friction arm holds about three digits,
  ``docs/reproduction.md``).
"""

import json
import os
import sys

from numpy.testing import assert_array_equal
import pytest

from flexarm_control.evaluation.pipeline import evaluate_bag
from flexarm_control.evaluation.recording import read_recording
from flexarm_control.experiments import get_experiment, study_module
from flexarm_control.experiments.runner import run_plain_loop
from project_bags import write_project_bag
from study_recordings import load_recordings

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'data')
sys.path.insert(0, DATA)
from measure_study_sensitivity import (  # noqa: E402
    baseline, flatten, MARGIN, plain, RTOL_FLOOR, SENSITIVITY)

EXPECTED = baseline()
with open(SENSITIVITY, encoding='utf-8') as _stream:
    SENSITIVITY_DOC = json.load(_stream)
TOLERANCES = SENSITIVITY_DOC['experiments']


def assert_within(actual, expected, stated, where=''):
    """
    Compare a nested result with the baseline: each float to its stated tolerance.

    ``stated`` is ``{flattened path: {'value', 'spread', 'tolerance'}}``; strings, integers,
    booleans and the structure must be equal.
    """
    _assert_structure(actual, expected, where)
    got = flatten(actual)
    for key, want in flatten(expected).items():
        tolerance = stated[key]['tolerance']
        assert abs(got[key] - want) <= tolerance, \
            f'{where} {key}: {got[key]!r} differs from {want!r} by ' \
            f'{abs(got[key] - want):.3g} > {tolerance:.3g} (stated tolerance)'


def _assert_structure(actual, expected, where):
    if isinstance(expected, dict):
        assert set(actual) == set(expected), where
        for key in expected:
            _assert_structure(actual[key], expected[key], f'{where}/{key}')
    elif isinstance(expected, list):
        assert len(actual) == len(expected), where
        for index, (a, e) in enumerate(zip(actual, expected)):
            _assert_structure(a, e, f'{where}[{index}]')
    elif isinstance(expected, float) and not isinstance(expected, bool):
        assert isinstance(actual, float), f'{where}: {actual!r} is not a float'
    else:
        assert actual == expected, f'{where}: {actual!r} != {expected!r}'


@pytest.fixture(scope='module')
def stored():
    return load_recordings(os.path.join(DATA, 'study_recordings.npz'))


@pytest.fixture(scope='module', params=sorted(EXPECTED))
def run(request, stored, tmp_path_factory):
    name = request.param
    experiment = get_experiment(name)
    recording = stored[name]
    folder = tmp_path_factory.mktemp('study_bags')
    bags = {storage: write_project_bag(folder / f'{name}-{storage}', recording, storage)
            for storage in ('mcap', 'sqlite3')}
    return name, experiment, study_module(experiment.study), recording, bags


def evaluation_tolerance(name, entry):
    return TOLERANCES[name]['evaluation'][entry]


def test_every_golden_number_states_its_tolerance():
    """Each baseline number has its measured spread and a tolerance of at least 10x it."""
    assert set(TOLERANCES) == set(EXPECTED)
    assert SENSITIVITY_DOC['measured_on']['numpy_simd']['found'], \
        'the spreads must be measured with dispatch to lower'
    for name, entries in EXPECTED.items():
        stated_sets = [('simulation', entries['plain'], TOLERANCES[name]['simulation'])]
        stated_sets += [(entry, numbers, TOLERANCES[name]['evaluation'][entry])
                        for entry, numbers in entries.items()]
        for label, numbers, stated in stated_sets:
            flat = flatten(numbers)
            assert set(stated) == set(flat), f'{name} {label}'
            for key, value in flat.items():
                s = stated[key]
                assert s['value'] == value, f'{name} {label} {key}'
                assert s['tolerance'] >= MARGIN * s['spread'], f'{name} {label} {key}'
                assert s['tolerance'] >= RTOL_FLOOR * abs(value), f'{name} {label} {key}'


def test_plain_loop_numbers_unchanged(run):
    """The study's evaluation of the baseline's own samples gives the baseline."""
    name, experiment, study, recording, _ = run
    assert_within(plain(study.evaluate(experiment, recording)), EXPECTED[name]['plain'],
                  evaluation_tolerance(name, 'plain'), name)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_bag_read_back_numbers_unchanged(run, storage):
    name, experiment, study, recording, bags = run
    read = read_recording(bags[storage])
    # The one reader returns the run exactly (the bag carries the same float64 bytes).
    for key in ('times', 'position', 'command', 'true_position', 'true_velocity'):
        assert_array_equal(getattr(read, key), getattr(recording, key), err_msg=key)
    assert_within(plain(study.evaluate(experiment, read)), EXPECTED[name][f'bag_{storage}'],
                  evaluation_tolerance(name, f'bag_{storage}'), f'{name} {storage}')


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
@pytest.mark.parametrize('kinematics', ['scara', 'none'])
def test_flexarm_evaluate_numbers_unchanged(run, storage, kinematics):
    name, _, _, _, bags = run
    entry = f'evaluate_{storage}_{kinematics}'
    expected = EXPECTED[name][entry]
    if 'error' in expected:  # one joint: the scara model cannot apply, then and now
        with pytest.raises(ValueError, match='exactly 2 joints'):
            evaluate_bag(bags[storage], kinematics=kinematics)
        return
    evaluation = evaluate_bag(bags[storage], kinematics=kinematics)
    assert_within(plain(evaluation.result), expected, evaluation_tolerance(name, entry),
                  f'{name} {storage} {kinematics}')
    assert evaluation.settings['kind'] == 'flexarm recording'


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_default_kinematics_of_a_flexarm_bag(run, storage):
    """``flexarm evaluate BAG``: the scara path error with two joints, none with one."""
    name, _, _, recording, bags = run
    evaluation = evaluate_bag(bags[storage])
    kinematics = 'scara' if len(recording.joint_names) == 2 else 'none'
    assert evaluation.settings['kinematics'] == kinematics
    entry = f'evaluate_{storage}_{kinematics}'
    assert_within(plain(evaluation.result), EXPECTED[name][entry],
                  evaluation_tolerance(name, entry), f'{name} {storage} default')
    if kinematics == 'none':
        assert any('needs 2 joints' in n for n in evaluation.notices)


@pytest.mark.parametrize('name', sorted(EXPECTED))
def test_fresh_run_within_measured_sensitivity(name):
    """A plain-loop run made now gives the baseline to the tolerance measured for it."""
    experiment = get_experiment(name)
    result = study_module(experiment.study).evaluate(experiment, run_plain_loop(experiment))
    assert_within(plain(result), EXPECTED[name]['plain'], TOLERANCES[name]['simulation'],
                  f'{name} fresh run')
