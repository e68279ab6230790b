"""Lockstep run through the real nodes (separate processes) vs the plain-Python loop."""

import os
import resource
import time

import numpy as np
from numpy.testing import assert_allclose
import pytest

from conftest import unique_domain_id
from flexarm_control.evaluation.pipeline import evaluate_bag, evaluate_recording
from flexarm_control.evaluation.recording import count_messages, read_recording
from flexarm_control.experiments.flywheel import get_experiment
from flexarm_control.experiments.ros_run import run_through_ros
from flexarm_control.experiments.runner import (
    reference_trajectory, run_plain_loop, sample_count)

EXPERIMENT = 'flywheel-pid-circle-coupled'


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    experiment = get_experiment(EXPERIMENT)
    out = tmp_path_factory.mktemp('lockstep')
    bag = run_through_ros(experiment, str(out), domain_id=unique_domain_id(), timeout=300,
                          verbose=False)
    return experiment, bag, run_plain_loop(experiment)


def test_bag_has_every_published_sample(runs):
    experiment, bag, plain = runs
    n = sample_count(experiment, reference_trajectory(experiment, 0.001), 0.001)
    counts = count_messages(bag)
    assert counts['/joint_states'] == n
    assert counts['/plant_simulator/true_state'] == n
    assert counts['/joint_commands'] == 2 * n
    assert counts['/joint1_controller/controller_state'] == n
    assert counts['/joint2_controller/controller_state'] == n
    assert counts['/reference_trajectory'] == 1


def test_ros_samples_equal_plain_loop(runs):
    _, bag, plain = runs
    ros = read_recording(bag)
    assert ros.joint_names == plain.joint_names
    assert_allclose(ros.times, plain.times, rtol=0, atol=1e-12)
    for name in ('position', 'velocity', 'effort', 'command', 'true_position'):
        assert_allclose(getattr(ros, name), getattr(plain, name), rtol=0, atol=1e-9,
                        err_msg=name)
    assert not np.isnan(ros.command).any(), 'a command is missing in the bag'


def test_evaluator_numbers_from_bag_equal_plain_loop(runs):
    _, bag, plain = runs
    from_bag = evaluate_bag(bag).result
    from_loop = evaluate_recording(plain).result
    assert set(from_bag.signals) == {'joint1', 'joint2', 'path'}
    for name, stats in from_loop.signals.items():
        other = from_bag.signals[name]
        for key in ('max', 'rms', 'ei', 'mean', 'std'):
            assert_allclose(getattr(other, key), getattr(stats, key), rtol=1e-9, atol=1e-15,
                            err_msg=f'{name}.{key}')
    for joint, value in from_loop.chattering.items():
        assert_allclose(from_bag.chattering[joint], value, rtol=1e-9)


def test_pid_tracks_the_circle(runs):
    # Behaviour, not a snapshot: on the coupled rig the joint errors stay within a few
    # encoder steps and the path error well below the paper's PID figure (0.2 mm).
    _, _, plain = runs
    result = evaluate_recording(plain).result
    assert result.signals['path'].max < 0.2
    for joint in ('joint1', 'joint2'):
        assert result.signals[joint].max < 5 * np.pi * 1e-5


@pytest.mark.parametrize('layout', ['shared', 'isolated'])
def test_realtime_run_is_reproduced_by_replaying_its_applied_commands(tmp_path, layout):
    # Real time is not deterministic: machine load decides which command each sample
    # gets. What holds on any machine: no crash, every sample stepped and logged with the
    # command it actually applied, latency reported, and the plant replayed with that
    # log reproduces every sample the recorder kept, to 1e-9.
    from flexarm_control.experiments import flywheel
    from flexarm_control.experiments.ros_run import (
        SCHEDULE_FILE, simulator_summary)
    from flexarm_plants.nodes.plant_simulator import read_schedule
    e = flywheel.make_experiment('pid', 'point_to_point', True, settle_time=0.2)
    bag = run_through_ros(e, str(tmp_path), domain_id=unique_domain_id(), timeout=300,
                          verbose=False, mode='realtime', layout=layout)
    n = sample_count(e, reference_trajectory(e, 0.001), 0.001)
    summary = simulator_summary(str(tmp_path))
    assert summary['samples'] == n
    assert summary['realtime_factor'] > 0 and 'latency_p99_ms' in summary
    if os.path.exists('/proc/stat'):  # Linux: the hypervisor's steal is reported
        assert summary['steal_ms'] >= 0
    if os.path.exists('/proc/thread-self/schedstat'):  # and the stepper's wait for a CPU
        assert summary['cpu_wait_ms'] >= 0
    names, answered, efforts = read_schedule(str(tmp_path / 'logs' / SCHEDULE_FILE))
    assert names == ['joint1', 'joint2'] and efforts.shape == (n, 2)
    assert np.all(np.isfinite(efforts))
    # A command applied at sample k answers a measurement taken no later than k.
    assert np.all(answered <= np.arange(n)[:, None])
    replay = run_plain_loop(e, applied_efforts=efforts)
    rec = read_recording(bag)
    k = np.round(rec.times / 0.001).astype(int)
    assert 0 < k.size <= n and len(set(k)) == k.size
    for name in ('position', 'velocity'):
        assert_allclose(getattr(rec, name), getattr(replay, name)[k], rtol=0, atol=1e-9,
                        err_msg=name)
    kept = ~np.isnan(rec.true_position[:, 0])
    assert_allclose(rec.true_position[kept], replay.true_position[k[kept]], rtol=0,
                    atol=1e-9)


def _fifo_permitted():
    try:
        return os.sched_get_priority_max(os.SCHED_FIFO) > 0 and (
            os.geteuid() == 0 or resource.getrlimit(resource.RLIMIT_RTPRIO)[0] >= 11)
    except (AttributeError, OSError):
        return False


def test_process_priority_puts_the_control_processes_under_sched_fifo(tmp_path, capfd):
    # The policy is set in each process before it starts (as chrt -f), so the DDS threads
    # it creates inherit it; the recorder's process keeps the default scheduler.
    from flexarm_control.experiments import flywheel
    e = flywheel.make_experiment('pid', 'point_to_point', True, settle_time=0.1)
    policies = {}

    def started(pids):
        for name, pid in pids.items():  # of each process's main thread
            policies[name] = os.sched_getscheduler(pid)
            policies[name + ' priority'] = os.sched_getparam(pid).sched_priority
    run_through_ros(e, str(tmp_path), domain_id=unique_domain_id(), timeout=300,
                    verbose=False, mode='realtime', layout='isolated', process_priority=10,
                    realtime_options={'realtime_priority': 11}, on_start=started)
    control = [n for n in policies if not n.endswith('priority') and n != 'bag_recorder']
    assert {'joint1_controller', 'joint2_controller', 'plant_simulator'} <= set(control)
    assert policies['bag_recorder'] != os.SCHED_FIFO
    if _fifo_permitted():
        assert all(policies[n] == os.SCHED_FIFO for n in control), policies
        assert all(policies[n + ' priority'] == 10 for n in control), policies
    else:
        assert 'SCHED_FIFO priority 10 not permitted here' in capfd.readouterr().err
    with pytest.raises(ValueError, match='process_priority'):
        run_through_ros(e, str(tmp_path / 'bad'), process_priority=100)


@pytest.mark.parametrize('layout', ['shared', 'isolated'])
def test_lockstep_with_a_one_sample_delay_equals_the_plain_loop(tmp_path, layout):
    # command_delay_samples=1 (a digital rig: the command computed from sample k acts from
    # k+1) through the nodes gives the plain loop's samples with the same delay.
    from flexarm_control.experiments import flywheel
    e = flywheel.make_experiment('pid', 'point_to_point', True, settle_time=0.2)
    bag = run_through_ros(e, str(tmp_path), domain_id=unique_domain_id(), timeout=300,
                          verbose=False, layout=layout, command_delay_samples=1,
                          controller_state=False)
    ros, plain = read_recording(bag), run_plain_loop(e, command_delay_samples=1)
    for name in ('position', 'velocity', 'command', 'true_position'):
        assert_allclose(getattr(ros, name), getattr(plain, name), rtol=0, atol=1e-9,
                        err_msg=name)
    assert not np.allclose(plain.position, run_plain_loop(e).position, rtol=0, atol=1e-9)


def _stopping(process, seconds, output_dir):
    """
    Return an ``on_start`` that SIGSTOPs ``process`` for ``seconds``, and its log.

    The stop begins once the simulator has logged that it started stepping (a stop during
    a loaded machine's start-up would delay the run, not starve a sample). The log gets
    True if the simulator was still stepping when the process was continued.
    """
    import signal
    import threading
    log = os.path.join(output_dir, 'logs', 'plant_simulator.log')
    stopped = []

    def simulator_log():
        try:
            with open(log) as f:
                return f.read()
        except FileNotFoundError:
            return ''

    def on_start(pids):
        pid = pids[process]

        def pause():
            deadline = time.monotonic() + 120
            while ': started' not in simulator_log() and time.monotonic() < deadline:
                time.sleep(0.005)
            os.kill(pid, signal.SIGSTOP)
            time.sleep(seconds)
            stopped.append('done:' not in simulator_log())
            os.kill(pid, signal.SIGCONT)
        threading.Thread(target=pause, daemon=True).start()
    return on_start, stopped


def test_a_lockstep_run_with_a_zeroed_sample_is_an_error_not_a_result(tmp_path):
    # A controller stopped (SIGSTOP) for longer than the simulator's command_timeout, as a
    # starved process is: the simulator gives its joint zero effort for those samples and
    # goes on (a drive's watchdog), so the run is no longer the plain loop's. That must be
    # an error naming the joint, not a bag whose numbers pass for the plain loop's.
    from flexarm_control.experiments import flywheel
    from flexarm_control.experiments.ros_run import RunError, simulator_summary
    e = flywheel.make_experiment('pid', 'point_to_point', True, settle_time=1.0)
    # > 2 timeouts of 0.5 s, once the simulator steps
    stop_joint1, stopped = _stopping('joint1_controller', 1.2, str(tmp_path))
    with pytest.raises(RunError, match=r'zero effort for \d+ sample\(s\) \(joint1: \d+'):
        # The first sample's wait (startup_timeout, 30 s by default) set to the others':
        # the pause misses a sample wherever in the run it falls.
        run_through_ros(e, str(tmp_path), domain_id=unique_domain_id(), timeout=300,
                        verbose=False, controller_state=False, on_start=stop_joint1,
                        node_parameters={'plant_simulator': {'startup_timeout': 0.5}})
    assert stopped == [True]  # the stop fell while the simulator stepped
    assert simulator_summary(str(tmp_path))['missed_commands']['joint1'] > 0


def test_a_longer_command_timeout_rides_out_the_same_starvation(tmp_path):
    # What the error above advises (--command-timeout): the same 1.2 s stop of a
    # controller, with the simulator waiting 10 s for a command, is waited out, and the
    # run is the plain loop's.
    from flexarm_control.experiments import flywheel
    from flexarm_control.experiments.ros_run import simulator_summary
    e = flywheel.make_experiment('pid', 'point_to_point', True, settle_time=1.0)
    stop_joint1, stopped = _stopping('joint1_controller', 1.2, str(tmp_path))
    bag = run_through_ros(e, str(tmp_path), domain_id=unique_domain_id(), timeout=300,
                          verbose=False, controller_state=False, on_start=stop_joint1,
                          node_parameters={'plant_simulator': {'startup_timeout': 10.0,
                                                               'command_timeout': 10.0}})
    assert stopped == [True]  # the stop fell while the simulator stepped: it waited
    assert simulator_summary(str(tmp_path))['missed_commands'] == {'joint1': 0, 'joint2': 0}
    ros, plain = read_recording(bag), run_plain_loop(e)
    assert_allclose(ros.position, plain.position, rtol=0, atol=1e-9)


def test_the_summary_reads_the_missed_commands_of_the_simulators_last_line(tmp_path):
    from flexarm_control.experiments.ros_run import (
        check_every_command_applied, RunError, simulator_summary)
    (tmp_path / 'logs').mkdir()
    line = ('[INFO] [1798198857.27] [plant_simulator]: done: 4501 samples published in '
            '2.00 s wall (2250 samples/s, process CPU 0.95 s); missed commands '
            "{'joint1': 0, 'joint2': %d}; rejected 0; dead []\n")
    (tmp_path / 'logs' / 'plant_simulator.log').write_text(line % 0)
    summary = simulator_summary(str(tmp_path))
    assert summary['missed_commands'] == {'joint1': 0, 'joint2': 0}
    check_every_command_applied(summary)  # nothing zeroed: no error
    (tmp_path / 'logs' / 'plant_simulator.log').write_text(line % 7)
    with pytest.raises(RunError, match=r'zero effort for 7 sample\(s\) \(joint2: 7\)'):
        check_every_command_applied(simulator_summary(str(tmp_path)))
