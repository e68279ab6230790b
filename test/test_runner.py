"""The generic experiment runner: parameter resolution, trajectory files, plateau motions."""

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
import pytest

from flexarm_control.experiments import flywheel, runner
from flexarm_control.trajectories.flywheel_experiments import flywheel_trajectory
from flexarm_control.trajectories.trajectory_file import (
    read_trajectory_csv, write_trajectory_csv)
from flexarm_control.trajectories.velocity_plateaus import (
    plateau_velocity_profile, plateau_windows)


def test_trajectory_csv_round_trip_is_bit_exact(tmp_path):
    traj = flywheel_trajectory('circle', 0.001)
    path = tmp_path / 'ref.csv'
    write_trajectory_csv(traj, path)
    back = read_trajectory_csv(path)
    assert back.joint_names == traj.joint_names
    for name in ('times', 'positions', 'velocities', 'accelerations'):
        assert_array_equal(getattr(back, name), getattr(traj, name), err_msg=name)


def test_trajectory_csv_errors_name_the_file(tmp_path):
    path = tmp_path / 'bad.csv'
    path.write_text('t,a.position\n0,1\n')
    with pytest.raises(ValueError, match='bad.csv'):
        read_trajectory_csv(path)
    path.write_text('time,a.speed\n0,1\n')
    with pytest.raises(ValueError, match='a.speed'):
        read_trajectory_csv(path)


def test_plateau_profile_is_consistent():
    t = np.linspace(0.0, 4.5, 45001)
    pos, vel, acc = plateau_velocity_profile(t, (0.4, -0.4), 1.5, 0.5)
    dt = t[1] - t[0]
    # Position is the integral of velocity, velocity that of acceleration (trapezoid rule).
    assert_allclose(pos[1:] - pos[:-1], 0.5 * (vel[1:] + vel[:-1]) * dt, atol=1e-9)
    assert_allclose(vel[1:] - vel[:-1], 0.5 * (acc[1:] + acc[:-1]) * dt, atol=2e-7)
    for level, t0, t1 in plateau_windows((0.4, -0.4), 1.5, 0.5, 0.0):
        inside = (t >= t0) & (t < t1)
        assert_allclose(vel[inside], level, rtol=0, atol=1e-12)
    assert_allclose(pos[-1], 0.0, atol=1e-12)  # +v and -v plateaus cancel


def test_overrides_reach_the_resolved_parameters():
    e = flywheel.make_experiment('pid', 'circle', coupled=False)
    params = runner.resolved_parameters(e)
    assert params['plant_simulator']['rig']['coupled'] is False
    assert set(params) == {'plant_simulator', 'joint1_controller', 'joint2_controller'}
    bad = runner.Experiment('x', e.plant_config, e.controller_config, e.trajectory,
                            controller_overrides=(('nobody', 'gains.k', 1.0),))
    with pytest.raises(ValueError, match='nobody'):
        runner.resolved_parameters(bad)


def test_resolved_parameters_are_the_files_current_text_and_each_call_its_own(tmp_path):
    # The parsed files are cached by their text: a caller's change to what it got
    # never reaches the next call, and an edited file is read again.
    e = flywheel.make_experiment('pid', 'circle', coupled=True)
    source = runner.config_path(e.controller_config)
    edited = tmp_path / 'controllers.yaml'
    edited.write_text(open(source).read())
    e = runner.Experiment('x', e.plant_config, str(edited), e.trajectory)
    first = runner.resolved_parameters(e)
    kp = first['joint1_controller']['gains']['position_kp']
    first['joint1_controller']['gains']['position_kp'] = -1.0
    assert runner.resolved_parameters(e)['joint1_controller']['gains']['position_kp'] == kp
    text = edited.read_text()
    edited.write_text(text.replace('joint1_controller', 'jointA_controller', 1))
    assert 'jointA_controller' in runner.resolved_parameters(e)


def test_plain_loop_honours_a_gain_override():
    base = flywheel.make_experiment('pid', 'point_to_point', coupled=True, settle_time=0.1)
    soft = runner.Experiment(
        'soft', base.plant_config, base.controller_config, base.trajectory, settle_time=0.1,
        plant_overrides=base.plant_overrides,
        controller_overrides=(('joint1_controller', 'gains.position_kp', 10.0),))
    a = runner.run_plain_loop(base)
    b = runner.run_plain_loop(soft)
    err = [np.max(np.abs(r.reference_position()[:, 0] - r.position[:, 0])) for r in (a, b)]
    assert err[1] > 2.0 * err[0]  # a softer position loop tracks worse
    assert_array_equal(a.position[:1], b.position[:1])


# ------------------------------------------- computation delay, schedules, replay (issue 10)
DELAY_EXPERIMENTS = ['flywheel-pid-point-to-point-coupled', 'arm-gpi-omega1x-coulomb',
                     'cmm-flexible-ptc-93.8']


def _experiment(name):
    from flexarm_control.experiments import get_experiment
    return get_experiment(name)


def _assert_same_samples(a, b, atol=0.0):
    for name in ('position', 'velocity', 'effort', 'command', 'applied_command',
                 'true_position', 'true_velocity', 'true_effort', 'coupling_torque'):
        x, y = getattr(a, name), getattr(b, name)
        if x is None or y is None:
            assert x is None and y is None, name
        else:
            assert_allclose(x, y, rtol=0, atol=atol, equal_nan=True, err_msg=name)


@pytest.mark.parametrize('name', DELAY_EXPERIMENTS)
def test_zero_delay_is_the_lockstep_and_one_sample_delay_shifts_the_applied_command(name):
    e = _experiment(name)
    lockstep = runner.run_plain_loop(e)
    assert_array_equal(lockstep.applied_command, lockstep.command)
    assert_array_equal(lockstep.command_schedule,
                       np.repeat(np.arange(lockstep.samples)[:, None], 2 if 'arm' not in name
                                 else 1, axis=1))
    same = runner.run_plain_loop(e, command_schedule=lockstep.command_schedule)
    _assert_same_samples(lockstep, same)

    delayed = runner.run_plain_loop(e, command_delay_samples=1)
    # Sample by sample: nothing before the first command, then the previous sample's.
    assert_array_equal(delayed.applied_command[0], 0.0)
    assert_array_equal(delayed.applied_command[1:], delayed.command[:-1])
    assert_array_equal(delayed.command_schedule[:, 0], np.arange(delayed.samples) - 1)
    # The first measurement is the same, the delayed plant then differs.
    assert_array_equal(delayed.position[0], lockstep.position[0])
    assert np.any(delayed.true_position != lockstep.true_position)


@pytest.mark.parametrize('name', DELAY_EXPERIMENTS)
def test_replaying_the_applied_efforts_reproduces_the_run(name):
    e = _experiment(name)
    run = runner.run_plain_loop(e, command_delay_samples=2)
    replay = runner.run_plain_loop(e, applied_efforts=run.applied_command)
    assert replay.command_schedule is None
    _assert_same_samples(run, replay, atol=1e-12)


def test_a_schedule_per_joint_with_gaps_applies_exactly_the_scheduled_commands():
    e = _experiment('flywheel-dic-circle-coupled')
    n = runner.run_plain_loop(e, command_delay_samples=0).samples
    rng = np.random.default_rng(1)
    k = np.arange(n)[:, None]
    # Joint 1: a jittery delay of 0..3 samples; joint 2: every 50th sample no command.
    m = np.concatenate([k - rng.integers(0, 4, size=(n, 1)), k.copy()], axis=1)
    m[::50, 1] = -1
    m[m < 0] = -1
    run = runner.run_plain_loop(e, command_schedule=m)
    for j in range(2):
        expected = np.where(m[:, j] >= 0, run.command[np.maximum(m[:, j], 0), j], 0.0)
        assert_array_equal(run.applied_command[:, j], expected)
    replay = runner.run_plain_loop(e, applied_efforts=run.applied_command)
    _assert_same_samples(run, replay, atol=1e-12)


@pytest.mark.parametrize('options, message', [
    ({'command_delay_samples': -1}, '^command_delay_samples must be an integer >= 0'),
    ({'command_delay_samples': 1.5}, '^command_delay_samples must be'),
    ({'command_schedule': np.zeros((3, 2), dtype=int)}, r'^command_schedule must be an '
     r'integer array of shape \(2501, 2\)'),
    ({'command_schedule': np.full((2501, 2), 5)}, r'^command_schedule\[0, 0\] = 5: must be'),
    ({'command_schedule': np.full((2501, 2), -2)}, r'^command_schedule\[0, 0\] = -2'),
    ({'applied_efforts': np.full((2501, 2), np.nan)}, '^applied_efforts must be a finite'),
    ({'command_delay_samples': 1, 'applied_efforts': np.zeros((2501, 2))},
     '^give at most one of'),
])
def test_bad_loop_options_are_refused_in_one_line(options, message):
    with pytest.raises(ValueError, match=message):
        runner.run_plain_loop(_experiment('flywheel-pid-point-to-point-coupled'), **options)


def test_a_run_pauses_the_cyclic_collector_and_gives_it_back():
    # The loop runs without the collector's walks (they cost a study worker 40 %); after
    # the run, and after a refused one, the collector is as the caller had it.
    import gc
    seen = []
    experiment = _experiment('flywheel-pid-point-to-point-coupled')
    assert gc.isenabled()
    runner.run_plain_loop(experiment, progress=lambda k, n: seen.append(gc.isenabled()))
    assert seen and not any(seen)
    assert gc.isenabled()
    with pytest.raises(ValueError):
        runner.run_plain_loop(experiment, command_delay_samples=-1)
    assert gc.isenabled()
    gc.disable()
    try:
        runner.run_plain_loop(experiment)
        assert not gc.isenabled()  # a caller's own pause is not ended by a run
    finally:
        gc.enable()
