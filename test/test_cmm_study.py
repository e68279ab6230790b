"""The CMM study: ROS lockstep run = plain loop, and the paper's claims (plain loop)."""

from numpy.testing import assert_allclose
import pytest

from flexarm_control.evaluation.recording import read_recording
from flexarm_control.experiments import cmm, runner
from conftest import unique_domain_id
from study_checks import (
    assert_registered, assert_ros_equals_plain, ros_and_plain_runs, samples_and_messages)

T = cmm.SAMPLE_TIME


def short_experiment():
    # Flexible PTC, 93.8 mm/s, 10 mm legs, limited to 10 V (saturates): 0.6 s, 150 samples.
    return cmm.make_experiment('flexible', 'ptc', 93.8, output_limit=10.0, leg_length=0.01,
                               dwell=0.1, settle_time=0.2, name='cmm-flexible-ptc-short-test')


@pytest.fixture(scope='module')
def ros_run(tmp_path_factory):
    return ros_and_plain_runs(short_experiment(), tmp_path_factory.mktemp('cmm'),
                              unique_domain_id())


def test_study_is_registered():
    assert_registered('cmm', cmm, 2 * 2 * 3 + 3, 'cmm-rigid-ptc-37.5',
                      'cmm-flexible-ptc-93.8-sat10')
    with pytest.raises(ValueError, match='unknown experiment'):
        cmm.get_experiment('cmm-soft-ptc-1')


def test_ros_run_equals_plain_loop(ros_run):
    experiment, bag, plain = ros_run
    n, counts = samples_and_messages(experiment, bag, T)
    assert counts['/joint_states'] == n and counts['/joint_commands'] == 2 * n
    ros = read_recording(bag)
    assert ros.truth_names == ('axis1', 'axis2')
    assert_ros_equals_plain(ros, plain, ('position', 'velocity', 'effort', 'command',
                                         'true_position', 'true_velocity', 'true_effort'))
    metrics = cmm.evaluate(experiment, ros)
    assert metrics['saturated_samples'] > 0 and metrics['peak_effort_v'] == 10.0
    assert metrics == cmm.evaluate(experiment, plain)


# ------------------------------------------------------ claims, plain loop
@pytest.fixture(scope='module')
def grid():
    out = {}
    for e in cmm.experiments().values():
        if e.info['output_limit'] is None:
            info = e.info
            out[(info['drive'], info['controller'], info['speed_mm_s'])] = cmm.evaluate(
                e, runner.run_plain_loop(e))
    return out


def max_contour(grid, drive, law, speed):
    return grid[(drive, law, speed)]['contour']['max']


def test_ptc_beats_pi_at_every_speed(grid):
    for drive in cmm.DRIVES:
        for speed in cmm.SPEEDS_MM_S:
            assert max_contour(grid, drive, 'ptc', speed) < \
                0.2 * max_contour(grid, drive, 'pi', speed)


def test_contour_error_grows_with_speed_and_is_linear_above_gravity(grid):
    for drive in cmm.DRIVES:
        for law in cmm.LAWS:
            errors = [max_contour(grid, drive, law, s) for s in cmm.SPEEDS_MM_S]
            assert errors[0] < errors[1] < errors[2]
            # A linear loop's corner error scales with the speed; at 3.33 mm/s the
            # micrometre gravity offset of the PTC (no integrator) is of the same size.
            assert_allclose(errors[2] / errors[1], 93.8 / 37.5, rtol=0.05)


def test_flexible_drive_is_worse_under_pi(grid):
    for speed in cmm.SPEEDS_MM_S:
        assert max_contour(grid, 'flexible', 'pi', speed) > \
            2.0 * max_contour(grid, 'rigid', 'pi', speed)


def test_ptc_needs_more_effort_on_the_flexible_drive_less_on_the_rigid(grid):
    for speed in cmm.SPEEDS_MM_S:
        flexible = [grid[('flexible', law, speed)]['peak_effort_v'] for law in cmm.LAWS]
        assert flexible[1] > 10.0 * flexible[0]
        # The physics differs from the paper's general claim on the rigid drive: its PTC
        # cancels the 19 Hz drive resonance and needs less peak voltage than the PI.
        rigid = [grid[('rigid', law, speed)]['peak_effort_v'] for law in cmm.LAWS]
        assert rigid[1] < rigid[0]


def test_ptc_cuts_the_corner_pi_overshoots_it(grid):
    for speed in (37.5, 93.8):
        ptc = grid[('rigid', 'ptc', speed)]
        pi = grid[('rigid', 'pi', speed)]
        assert ptc['contour_inside_mm'] > 10.0 * ptc['contour_outside_mm']
        assert pi['contour_outside_mm'] > 2.0 * pi['contour_inside_mm']


def test_voltage_limit_costs_the_flexible_ptc_its_advantage():
    e = cmm.get_experiment('cmm-flexible-ptc-37.5-sat10')
    limited = cmm.evaluate(e, runner.run_plain_loop(e))
    free = cmm.get_experiment('cmm-flexible-ptc-37.5')
    free = cmm.evaluate(free, runner.run_plain_loop(free))
    assert limited['peak_effort_v'] == 10.0 and limited['saturated_samples'] > 0
    assert limited['contour']['max'] > 5.0 * free['contour']['max']
