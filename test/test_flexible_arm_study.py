"""The flexible-arm study: ROS lockstep run = plain loop, and the paper's claims (plain loop)."""

import numpy as np
from numpy.testing import assert_allclose
import pytest

from flexarm_control.evaluation.recording import read_recording
from flexarm_control.experiments import flexible_arm, runner
from flexarm_plants.flexible_arm import ENCODER_STEP
from conftest import unique_domain_id
from study_checks import (
    assert_registered, assert_ros_equals_plain, ros_and_plain_runs, samples_and_messages)


def short_experiment():
    # 0.2 rad in tau = 50 ms after 0.1 s (peak feed-forward ~1 V): 2.0 s in all.
    return flexible_arm.make_experiment(
        'gpi', coulomb_friction=False, settle_time=0.3, name='arm-gpi-short-test',
        amplitude=0.2, delay=0.1, time_constant=0.05)


@pytest.fixture(scope='module')
def ros_run(tmp_path_factory):
    return ros_and_plain_runs(short_experiment(), tmp_path_factory.mktemp('arm'),
                              unique_domain_id())


def test_study_is_registered():
    assert_registered('flexible-arm', flexible_arm, len(flexible_arm.LAWS) * 3 * 2,
                      'arm-gpi-omega1x-coulomb', 'arm-gpi-stated-omega1.3x-frictionless')


def test_ros_run_equals_plain_loop(ros_run):
    experiment, bag, plain = ros_run
    n, counts = samples_and_messages(experiment, bag, 0.001)
    assert counts['/joint_states'] == n and counts['/joint_commands'] == n
    assert counts['/coupling_torque'] == n
    ros = read_recording(bag)
    assert ros.truth_names == ('motor', 'tip')
    assert_ros_equals_plain(ros, plain, ('position', 'effort', 'command', 'true_position',
                                         'true_velocity', 'true_effort', 'coupling_torque'))


def test_ros_run_tip_error_converges_below_one_encoder_step(ros_run):
    experiment, bag, _ = ros_run
    metrics = flexible_arm.evaluate(experiment, read_recording(bag))
    assert metrics['final_tip_error_steps'] < 1.0
    assert metrics['saturation_time'] == 0.0


# ------------------------------------------------------ claims, plain loop
def run(name_or_experiment):
    e = (flexible_arm.get_experiment(name_or_experiment)
         if isinstance(name_or_experiment, str) else name_or_experiment)
    recording = runner.run_plain_loop(e)
    return recording, flexible_arm.evaluate(e, recording)


def test_gpi_integral_action_beats_coulomb_friction():
    _, gpi = run('arm-gpi-omega1x-coulomb')
    assert gpi['final_tip_error_steps'] < 1.0
    assert gpi['tip']['max'] < 1.0  # mrad
    # The same PI law without its integral (a P law) stops inside the friction dead band.
    p_law = flexible_arm.make_experiment('pi', name='arm-p-test',
                                         controller_overrides=(('gains.ki', 0.0),))
    recording, _ = run(p_law)
    motor_error = recording.reference_position()[-500:, 0] - recording.truth('motor')[-500:]
    assert abs(np.mean(motor_error)) > 100 * ENCODER_STEP


def test_baselines_leave_the_link_swinging():
    # Motor-encoder PI / I-P cannot damp the link; with friction the motor sticks while
    # the undamped link swings (the paper: "a highly oscillatory response").
    for law in ('pi', 'integral'):
        _, metrics = run(f'arm-{law}-omega1x-coulomb')
        assert metrics['final_tip_error_steps'] > 100.0
        assert metrics['tip']['max'] > 100.0  # mrad


def test_gpi_robust_to_omega0_with_printed_poles_not_with_stated_ones():
    for factor in (0.7, 1.3):
        _, metrics = run(f'arm-gpi-omega{factor:g}x-frictionless')
        assert metrics['final_tip_error_steps'] < 5.0
        assert metrics['saturation_time'] == 0.0
    # a = 35, p = 60 on a 1.3x stiffer link: the linear cascade is unstable
    # (test_gpi_design), so the tip diverges into saturation.
    recording, stated = run('arm-gpi-stated-omega1.3x-frictionless')
    assert stated['tip']['max'] > 1000.0  # mrad
    command = recording.command[:, 0]
    assert_allclose(stated['saturation_time'],
                    0.001 * np.count_nonzero(np.abs(command) >= 2.0), rtol=0, atol=1e-12)
    assert stated['saturation_time'] > 1.0 and stated['max_command'] == 2.0
