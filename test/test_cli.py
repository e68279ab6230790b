"""The flexarm command: experiment list, --json output, one-line errors."""

import json

from flexarm_control.cli import main


def test_list_names_the_experiments(capsys):
    assert main(['list']) == 0
    out = capsys.readouterr().out
    for name in ('flywheel-pid-circle-coupled', 'flywheel-pid-linear-uncoupled',
                 'flywheel-pid-point-to-point-coupled'):
        assert name in out


def test_plain_run_writes_json_metrics(tmp_path, capsys):
    out_json = tmp_path / 'm.json'
    rc = main(['run', 'flywheel-pid-circle-coupled', '--plain', '--output',
               str(tmp_path / 'run'), '--json', str(out_json)])
    assert rc == 0
    metrics = json.loads(out_json.read_text())
    assert metrics['path']['unit'] == 'mm' and metrics['joint1']['unit'] == 'rad'
    for signal in ('joint1', 'joint2', 'path'):
        assert set(metrics[signal]) >= {'max', 'rms', 'ei', 'unit'}
        assert 0.0 < metrics[signal]['rms'] <= metrics[signal]['max']
    assert set(metrics['chattering_index']) >= {'joint1', 'joint2', 'unit', 'cutoff_hz'}
    assert 'path' in capsys.readouterr().out


def test_errors_are_one_line_with_nonzero_exit(tmp_path, capsys):
    assert main(['evaluate', str(tmp_path / 'missing_bag')]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith('flexarm:') and '\n' not in err
    assert main(['run', 'no-such-experiment']) == 2
    assert 'valid:' in capsys.readouterr().err


def test_a_stop_signal_whose_interrupt_was_lost_still_ends_in_130(monkeypatch, capsys):
    # Python drops a KeyboardInterrupt raised while the main thread runs a finalizer (it
    # prints "Exception ignored in ..."); the command then runs on to its end. The signal
    # was still received: the exit code says so and every node process is stopped.
    import signal

    from flexarm_control import cli
    stopped = []
    monkeypatch.setattr('flexarm_control.experiments.ros_run.stop_all',
                        lambda: stopped.append(True))
    monkeypatch.setattr(cli, '_SIGNALLED', [])

    def names():
        try:
            cli._terminate(signal.SIGINT, None)
        except KeyboardInterrupt:
            pass  # as Python does for an exception in a __del__
        return ['flywheel-pid-circle-coupled']
    monkeypatch.setattr(cli, '_experiment_names', names)
    saved = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    try:
        assert main(['list']) == 130
    finally:
        signal.signal(signal.SIGINT, saved[0])
        signal.signal(signal.SIGTERM, saved[1])
    assert stopped == [True]
    assert 'interrupted' in capsys.readouterr().err


def test_command_timeout_reaches_the_simulator_of_a_ros_run(tmp_path, monkeypatch, capsys):
    # --command-timeout is how a user of a loaded machine follows the starved-controller
    # error's advice: it must reach run_through_ros as the simulator's parameter, and a
    # value the simulator would refuse is refused here first, naming the option.
    from flexarm_control.experiments import ros_run
    seen = {}

    def fake_run(experiment, output, **options):
        seen.update(options)
        raise ros_run.RunError('stopped by the test')
    monkeypatch.setattr(ros_run, 'run_through_ros', fake_run)
    assert main(['run', 'flywheel-pid-circle-coupled', '--command-timeout', '10',
                 '--output', str(tmp_path / 'a')]) == 1
    assert seen['node_parameters'] == {'plant_simulator': {'command_timeout': 10.0}}
    assert 'stopped by the test' in capsys.readouterr().err
    seen.clear()
    assert main(['run', 'flywheel-pid-circle-coupled', '--output', str(tmp_path / 'b')]) == 1
    assert seen['node_parameters'] is None  # the simulator's own default
    for bad in ('61', '0', 'nan'):
        try:
            main(['run', 'flywheel-pid-circle-coupled', '--command-timeout', bad])
        except SystemExit as exc:
            assert exc.code == 2
        assert '--command-timeout' in capsys.readouterr().err


def test_the_real_time_report_says_where_late_wake_ups_went_and_what_helps():
    from flexarm_control.cli import realtime_report
    run = {'samples': 60001, 'realtime_factor': 1.0, 'late_wakeups': 2832}
    waited = realtime_report(dict(run, cpu_wait_ms=4955.0, steal_ms=40.0))
    assert '2832 late wake-ups (4.72 % of 60001 samples)' in waited
    assert 'waited 4955 ms for a CPU' in waited and '--priority 49' in waited
    stolen = realtime_report(dict(run, cpu_wait_ms=8.0, steal_ms=1580.0), priority=49)
    assert 'steal 1580 ms' in stolen and 'nothing inside this machine' in stolen
    assert '--priority' not in stolen
    # Already under SCHED_FIFO, still waiting: no advice to do what was done.
    assert '--priority 49 runs' not in realtime_report(dict(run, cpu_wait_ms=90.0,
                                                            steal_ms=10.0), priority=49)
    quiet = realtime_report(dict(run, late_wakeups=0, cpu_wait_ms=5.0, steal_ms=0.0))
    assert '0 late wake-ups' in quiet and '(' not in quiet.split('samples)')[1]
    assert 'no timing summary' in realtime_report({'samples': 10})
