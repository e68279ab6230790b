"""
Runs as Dask tasks: a local cluster, a scheduler with separate workers, failures, resume.

Every number a cluster run gives must equal the serial run's on the same machine (the same
code in another process), whatever happens to the workers. Everything listens on
127.0.0.1 only.
"""

import json
import os
import signal
import subprocess
import sys
import time
import types

from numpy.testing import assert_array_equal
import pytest
import yaml

import cluster_study
from flexarm_control import cli
from flexarm_control.cluster import ClusterError, open_client, parse_cluster, RunFailures
from flexarm_control.cluster import engine
from flexarm_control.cluster.loopback import scheduler_and_workers
from flexarm_control.experiments import flywheel, runner
from flexarm_control.experiments.execution import run_many
from flexarm_control.experiments import study as study_runner
from flexarm_control.experiments.study import (
    draw_figures, load_run_result, run_studies, run_study, StudyResult)

HERE = os.path.dirname(os.path.abspath(__file__))


def serial_rows():
    """Return the tiny study's rows, each run in this process (the reference)."""
    rows = {}
    for name, experiment in cluster_study.experiments().items():
        recording = runner.run_plain_loop(experiment)
        rows[name] = cluster_study.row(experiment, cluster_study.evaluate(experiment,
                                                                          recording))
    return rows


@pytest.fixture(scope='module')
def expected():
    return serial_rows()


@pytest.fixture(scope='module')
def local_client():
    with open_client('local:2') as client:
        yield client


def test_cluster_specs():
    assert parse_cluster('local') == ('local', os.cpu_count())
    assert parse_cluster('local:3') == ('local', 3)
    assert parse_cluster('tcp://127.0.0.1:8786') == ('address', 'tcp://127.0.0.1:8786')
    for bad in ('local:0', 'remote', 'tcp://host', '8786'):
        with pytest.raises(ClusterError):
            parse_cluster(bad)


def test_local_cluster_binds_loopback_with_one_thread_per_worker(local_client):
    info = local_client.scheduler_info()
    assert info['address'].startswith('tcp://127.0.0.1:')
    assert len(info['workers']) == 2
    for address, worker in info['workers'].items():
        assert address.startswith('tcp://127.0.0.1:')
        assert worker['nthreads'] == 1


@pytest.mark.skipif(engine.start_method() != 'forkserver', reason='no fork server here')
def test_local_workers_fork_from_a_server_that_imported_the_runs_modules():
    # Each spawned worker imported Dask, numpy and flexarm again (0.5-0.8 s of CPU each);
    # forked, a new worker has them before its first task.
    with open_client('local:1') as client:
        def on_worker(*call):
            ((_, value),) = client.run(*call).items()
            return value
        imported = on_worker(eval, f'[m for m in {engine.WORKER_MODULES!r} '
                                   'if m in __import__("sys").modules]')
        parent = on_worker(os.getppid)
        environment = on_worker(eval, '{k: __import__("os").environ.get(k) for k in '
                                      '("OMP_NUM_THREADS", "PYTHONHASHSEED")}')
        assert local_client_results_equal_serial(client)
    assert imported == list(engine.WORKER_MODULES)
    assert parent != os.getpid()  # not a child of this process (nor of a nanny here)
    # What Dask's nanny sets before it spawns a worker, the forked ones have too.
    seed = os.environ.get('PYTHONHASHSEED')
    assert environment == {'OMP_NUM_THREADS': os.environ.get('OMP_NUM_THREADS', '1'),
                           'PYTHONHASHSEED': '6640' if seed in (None, '0') else seed}


def test_the_fork_server_leaves_without_finalizing_and_only_it(tmp_path):
    # The server holds its command's stdout and stderr: a reader of them waited 0.5 s for
    # its interpreter's finalization after the command had exited. It now leaves once the
    # atexit handlers of what it imported (Dask's) have run. Started here by a command that
    # exits at once, the server imports the probe, sees its command gone, and ends.
    probe = tmp_path / 'probe.txt'
    here = os.path.dirname(os.path.abspath(__file__))
    env = {**os.environ, 'FLEXARM_PROBE_FILE': str(probe),
           'PYTHONPATH': os.pathsep.join([here, os.environ.get('PYTHONPATH', '')])}
    code = ('from multiprocessing import forkserver\n'
            'from flexarm_control.cluster import engine\n'
            'engine.start_worker_server(["fork_server_probe"])\n'
            'print(forkserver._forkserver._forkserver_pid)\n')
    started = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                             text=True, timeout=120)
    assert started.returncode == 0, started.stderr
    server = int(started.stdout)
    end = time.monotonic() + 120  # the server's imports, on a loaded machine
    while os.path.exists(f'/proc/{server}') and time.monotonic() < end:
        time.sleep(0.05)
    assert not os.path.exists(f'/proc/{server}')
    assert probe.read_text() == 'atexit\n'  # its handler ran, its objects were not finalized
    # Imported anywhere else, the module changes nothing: Ctrl-C raises, the exit is its own.
    code = ('import signal\nimport flexarm_control.cluster.worker_process\n'
            'assert signal.getsignal(signal.SIGINT) is signal.default_int_handler\n'
            'raise SystemExit(3)\n')
    assert subprocess.run([sys.executable, '-c', code], timeout=120).returncode == 3


def test_a_refused_study_leaves_no_process_behind(tmp_path):
    # Refused before its fork server starts: a pipe reader has its end with the command's.
    (tmp_path / 'study').mkdir()
    (tmp_path / 'study' / 'kept.txt').write_text('a result')
    with open(tmp_path / 'stderr.txt', 'w+', encoding='utf-8') as stderr:
        # A file, not a pipe: reading a pipe to its end would wait for the server too.
        command = subprocess.Popen(
            [sys.executable, '-m', 'flexarm_control.cli', 'study', 'cmm', '--plain',
             '--output', str(tmp_path / 'study')], stdout=subprocess.DEVNULL, stderr=stderr,
            start_new_session=True)
        try:
            assert command.wait(timeout=120) == 2
            with pytest.raises(ProcessLookupError):
                os.killpg(command.pid, 0)  # no fork server importing on in its group
        finally:
            try:
                os.killpg(command.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        stderr.seek(0)
        assert 'exists already' in stderr.read()
    assert (tmp_path / 'study' / 'kept.txt').read_text() == 'a result'


def local_client_results_equal_serial(client):
    """Return whether a tiny run on ``client`` gives the serial run's row."""
    experiment = cluster_study.experiments()[sorted(cluster_study.experiments())[0]]
    got = []
    run_many([experiment], lambda e, _, r: got.append(r), through_ros=False, cluster=client,
             progress=None, evaluate=cluster_study.evaluate)
    return cluster_study.evaluate(experiment, runner.run_plain_loop(experiment)) == got[0]


def test_the_fork_servers_environment_is_what_the_nanny_sets_before_it_spawns():
    import dask
    import distributed  # noqa: F401  (Dask's distributed.* defaults)
    wanted = {k: os.environ.get(k, str(v))
              for k, v in dask.config.get('distributed.nanny.pre-spawn-environ').items()}
    got = engine.pre_spawn_environment()
    assert got.pop('PYTHONHASHSEED') == os.environ.get('PYTHONHASHSEED', '6640')
    assert got == wanted and got['OPENBLAS_NUM_THREADS'] == '1'
    with dask.config.set({'distributed.nanny.pre-spawn-environ.FLEXARM_PROBE': 7}):
        assert engine.pre_spawn_environment()['FLEXARM_PROBE'] == '7'  # a user's setting


def test_worker_modules_of_studies():
    from flexarm_control.experiments import arm6, cmm, worker_modules
    wanted = ['flexarm_control.experiments.arm6', 'mujoco', 'flexarm_plants.mujoco_plant',
              'flexarm_control.experiments.cmm', 'matplotlib.pyplot']
    assert worker_modules(['arm6', 'cmm']) == wanted  # by name, nothing imported
    assert study_runner._worker_preload([arm6, cmm]) == wanted  # run_study's, the same
    # A study that is not registered (tests' tiny ones): its runs import what they need.
    assert study_runner._worker_preload([cluster_study, types.SimpleNamespace()]) == []
    assert worker_modules([]) == []


def _worker_settings(client):
    import dask
    keys = ('distributed.worker.profile.enabled', 'distributed.admin.tick.interval',
            'distributed.worker.memory.monitor-interval')
    return client.run(lambda: tuple(dask.config.get(k) for k in keys))


BATCH = (False, '1s', '1s')  # config/cluster/dask-batch.yaml


def test_the_workers_run_with_the_batch_settings(local_client):
    # No 10 ms stack sampling, no 20 ms watchdog ticks taken from the runs
    # (docs/cluster.md); Dask's defaults are (True, '20ms', '100ms').
    from flexarm_control.cluster.engine import batch_config
    assert [batch_config()[k] for k in ('distributed.worker.profile.enabled',
                                        'distributed.admin.tick.interval',
                                        'distributed.worker.memory.monitor-interval')] \
        == list(BATCH)
    assert set(_worker_settings(local_client).values()) == {BATCH}


def test_a_study_on_a_local_cluster_equals_the_serial_run(local_client, expected, tmp_path):
    result = run_study(cluster_study, str(tmp_path), through_ros=False, cluster=local_client,
                       progress=None)
    assert not result.failures and not result.resumed
    assert {r['name']: r for r in result.rows} == expected  # every number, exactly
    for name in expected:  # each run's result written as it completed
        assert json.loads((tmp_path / 'runs' / name / 'result.json').read_text())['row'] == \
            expected[name]
    assert json.loads((tmp_path / 'study.json').read_text())['rows'] == result.rows


def test_a_study_through_ros_equals_the_serial_plain_runs(local_client, expected, tmp_path):
    # run_study's ROS path: each run a lockstep graph of node processes in a worker, its
    # bag evaluated there and only its row sent back. Lockstep equals the plain loop to
    # rounding (test_ros_lockstep: samples to 1e-9), so the rows do too. ros_options
    # (the command line's --command-timeout) reach every run's simulator.
    result = run_study(cluster_study, str(tmp_path), through_ros=True, cluster=local_client,
                       progress=None, ros_options={'node_parameters': {
                           'plant_simulator': {'command_timeout': 7.5}}})
    assert not result.failures and not result.resumed
    rows = {r['name']: r for r in result.rows}
    assert set(rows) == set(expected)
    for name, row in expected.items():
        assert set(rows[name]) == set(row)
        for key, value in row.items():
            if isinstance(value, float):
                assert rows[name][key] == pytest.approx(value, rel=1e-9, abs=1e-12), (name, key)
            else:
                assert rows[name][key] == value
        assert list((tmp_path / 'runs' / name).glob('**/*.mcap')), name  # its bag
        simulator = yaml.safe_load(
            (tmp_path / 'runs' / name / 'params' / 'plant_simulator.yaml').read_text())
        assert simulator['plant_simulator']['ros__parameters']['command_timeout'] == 7.5


def _second_tiny_study():
    # The tiny study under another name, with two of its runs.
    names = sorted(cluster_study.experiments())[:2]
    module = types.SimpleNamespace(**{k: v for k, v in vars(cluster_study).items()
                                      if not k.startswith('__')})
    module.STUDY = 'tiny-b'
    module.experiments = lambda: {n: cluster_study.experiments()[n] for n in names}
    return module


def test_several_studies_run_on_one_cluster_each_as_it_runs_alone(expected, tmp_path,
                                                                  monkeypatch):
    from flexarm_control.cluster import engine
    started = []

    def counted(workers, batch=True, preload=(), start=engine.local_cluster):
        started.append(workers)
        return start(workers, batch, preload)
    monkeypatch.setattr(engine, 'local_cluster', counted)
    second = _second_tiny_study()
    seen = []
    results = run_studies([cluster_study, second], str(tmp_path), through_ros=False,
                          cluster='local:1', progress=None,
                          on_study=lambda name, result, seconds: seen.append(name))
    assert started == [1]  # one cluster for both studies
    assert list(results) == seen == ['tiny', 'tiny-b']
    assert {r['name']: r for r in results['tiny'].rows} == expected  # every number, exactly
    assert {r['name']: r for r in results['tiny-b'].rows} == \
        {n: expected[n] for n in sorted(expected)[:2]}
    for name, result in results.items():  # each study in its own folder, as run alone
        assert json.loads((tmp_path / name / 'study.json').read_text())['rows'] == result.rows
    with pytest.raises(ValueError, match='tiny named twice'):
        run_studies([cluster_study, cluster_study], str(tmp_path / 'again'))
    assert started == [1] and not (tmp_path / 'again').exists()  # refused before a start


def test_flexarm_study_with_several_studies_runs_them_together(tmp_path, monkeypatch, capsys):
    calls = []

    def fake_run_studies(names, output, on_study, **options):
        calls.append((names, output, options))
        for name in names:
            failures = [] if name == 'cmm' else ['flexible-arm-x: boom']
            on_study(name, StudyResult([{'name': 'r'}], failures, []), 1.25)
    monkeypatch.setattr(study_runner, 'run_studies', fake_run_studies)
    out = tmp_path / 'both'
    assert cli.main(['study', 'cmm', 'flexible-arm', 'cmm', '--plain', '--cluster',
                     'local:1', '--output', str(out)]) == 1  # a run failed
    (names, output, options), = calls
    assert names == ['cmm', 'flexible-arm'] and output == str(out)  # cmm once
    assert options['through_ros'] is False and options['cluster'] == 'local:1'
    assert options['ros_options'] == {'node_parameters': None}  # no --command-timeout
    calls.clear()
    assert cli.main(['study', 'cmm', 'flexible-arm', '--command-timeout', '12',
                     '--cluster', 'local:1', '--output', str(tmp_path / 'timed')]) == 1
    assert calls[0][2]['ros_options'] == {
        'node_parameters': {'plant_simulator': {'command_timeout': 12.0}}}
    captured = capsys.readouterr()
    assert f'study cmm: 1 runs (0 resumed, 0 failed) in 1.2 s wall; results in ' \
        f'{out / "cmm"}' in captured.out
    assert '2 studies in' in captured.out
    assert 'run failed: flexible-arm-x: boom' in captured.err


def test_resume_skips_the_runs_whose_results_exist(local_client, expected, tmp_path):
    run_study(cluster_study, str(tmp_path), through_ros=False, cluster=local_client,
              progress=None)
    kept = sorted(expected)[:2]
    for name in sorted(expected)[2:]:  # as if the study had been stopped after two runs
        for leftover in (tmp_path / 'runs' / name).iterdir():
            leftover.unlink()
    traces_before = {n: load_run_result(str(tmp_path / 'runs'), n)['traces'][n] for n in kept}
    result = run_study(cluster_study, str(tmp_path), through_ros=False, cluster=local_client,
                       progress=None, resume=True)
    assert sorted(result.resumed) == kept
    assert {r['name']: r for r in result.rows} == expected
    for name in kept:  # the figure data of the resumed runs came back too
        assert_array_equal(cluster_study.figures.last_traces[name], traces_before[name])


def test_a_failing_run_is_reported_and_the_rest_finish(local_client, tmp_path):
    good = cluster_study.experiments()
    bad = runner.Experiment(
        'bad-gain', next(iter(good.values())).plant_config,
        next(iter(good.values())).controller_config, next(iter(good.values())).trajectory,
        controller_overrides=(('joint1_controller', 'gains.position_kp', -1.0),))
    seen = {}
    failures = run_many(list(good.values()) + [bad],
                        lambda e, r, m: seen.__setitem__(e.name, m), through_ros=False,
                        cluster=local_client, progress=None, raise_failures=False)
    assert set(seen) == set(good)
    assert [f.name for f in failures] == ['bad-gain']
    assert 'position_kp' in failures[0].error and '\n' not in failures[0].error
    with pytest.raises(RunFailures, match='bad-gain'):
        run_many([bad], lambda *a: None, through_ros=False, cluster=local_client,
                 progress=None)


def test_a_killed_worker_has_its_run_done_elsewhere_with_the_same_numbers(tmp_path):
    # Runs long enough that one is in progress when the first completes; its worker is
    # then SIGKILLed. The nanny restarts it, the scheduler reruns the lost task.
    experiments = [flywheel.make_experiment(law, 'point_to_point', c, settle_time=0.2)
                   for law in ('pid', 'tarokh', 'dic') for c in (True, False)]
    expected = {e.name: runner.run_plain_loop(e).position for e in experiments}
    got, killed = {}, []
    with open_client('local:2') as client:
        def on_result(e, recording, _):
            got[e.name] = recording.position
            if killed:
                return
            busy = [w for w, keys in client.processing().items() if keys]
            if busy:
                pids = client.run(os.getpid, workers=[busy[0]])
                os.kill(pids[busy[0]], signal.SIGKILL)
                killed.append(busy[0])
        failures = run_many(experiments, on_result, through_ros=False, cluster=client,
                            progress=None)
        client.wait_for_workers(2, timeout=60)
        settings = _worker_settings(client)  # the restarted worker's too
    assert killed, 'no worker was busy when the first run completed'
    assert len(settings) == 2 and set(settings.values()) == {BATCH}
    assert not failures and set(got) == set(expected)
    for name in expected:
        assert_array_equal(got[name], expected[name], err_msg=name)


@pytest.fixture
def scheduler_and_two_workers(tmp_path):
    """``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1, as on two hosts."""
    with scheduler_and_workers(tmp_path, workers=2, pythonpath=[HERE]) as address:
        yield address


def test_a_study_on_a_separate_scheduler_equals_the_serial_run(
        scheduler_and_two_workers, expected, tmp_path):
    address = scheduler_and_two_workers
    assert address.startswith('tcp://127.0.0.1:')
    with open_client(address) as client:
        client.wait_for_workers(2, timeout=120)
        assert set(_worker_settings(client).values()) == {BATCH}  # through DASK_CONFIG
        result = run_study(cluster_study, str(tmp_path), through_ros=False, cluster=client,
                           progress=None)
    assert {r['name']: r for r in result.rows} == expected


def test_the_workers_draw_the_same_figures_as_this_process(local_client, tmp_path):
    jobs = [('three.png', cluster_study.bars_figure, ([1.0, 3.0, 2.0],)),
            ('two.png', cluster_study.bars_figure, ([2.0, 1.0],))]
    for folder in ('here', 'workers'):
        os.makedirs(tmp_path / folder)
    here = draw_figures(jobs, str(tmp_path / 'here'))
    there = draw_figures(jobs, str(tmp_path / 'workers'), local_client)
    assert [os.path.basename(p) for p in there] == ['three.png', 'two.png']
    for a, b in zip(here, there):
        with open(a, 'rb') as fa, open(b, 'rb') as fb:
            data = fb.read()
            assert data[:8] == b'\x89PNG\r\n\x1a\n' and data == fa.read()
    # Drawn there: the workers (which run no other figure in this module) loaded pyplot.
    assert any(local_client.run(lambda: 'matplotlib.pyplot' in __import__('sys').modules)
               .values())


def test_a_figure_that_fails_on_a_worker_raises_its_own_error_here(local_client, tmp_path):
    jobs = [('bars.png', cluster_study.bars_figure, ([1.0],)),
            ('broken.png', cluster_study.broken_figure, ())]
    with pytest.raises(KeyError, match='no run flywheel-pid-circle-coupled'):
        draw_figures(jobs, str(tmp_path), local_client)
    assert (tmp_path / 'bars.png').stat().st_size > 0
    assert not (tmp_path / 'broken.png').exists()


def test_flexarm_study_cli_refuses_a_bad_cluster_in_one_line(tmp_path, capsys):
    assert cli.main(['study', 'cmm', '--plain', '--cluster', 'everywhere', '--output',
                     str(tmp_path / 'x')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and '--cluster' in err[0]


def test_the_bar_asks_the_scheduler_for_running_tasks_at_most_twice_a_second(capsys):
    from flexarm_control.cluster.execution import TaskProgress
    asked = []

    def running():
        asked.append(1)
        return 2
    bar = TaskProgress(50, True, 'runs')
    for k in range(50):  # far faster than 2 per second
        bar.update(f'run-{k}', running)
    bar.close()
    assert len(asked) == 2  # the first task's and the last one's
    err = capsys.readouterr().err
    assert '50/50' in err and 'running=2' in err
    lines = []
    quiet = TaskProgress(3, lines.append)  # log lines show no running count: never asked
    for k in range(3):
        quiet.update(f'run-{k}', running)
    assert len(asked) == 2 and lines[-1].startswith('[3/3] run-2')


def test_a_task_error_is_taken_from_each_form_as_completed_gives():
    from flexarm_control.cluster.execution import _task_error
    error = ValueError('gain out of range')
    assert _task_error((ValueError, error, None)) is error  # an erred task
    cancelled = RuntimeError('cancelled')
    assert _task_error(cancelled) is cancelled              # a cancelled one
    assert 'without a result' in str(_task_error(None))


def _busy_interval(seconds):
    """Sleep; return this worker's pid and when the task ran (a task for the tests below)."""
    start = time.monotonic()
    time.sleep(seconds)
    return os.getpid(), start, time.monotonic()


def _intervals(client, in_flight):
    from flexarm_control.cluster import run_tasks
    got = {}
    run_tasks([(f'busy{i}', _busy_interval, (0.15,)) for i in range(4)],
              lambda index, result: got.__setitem__(index, result), cluster=client,
              progress=None, in_flight=in_flight)
    return [got[i] for i in range(4)]


def _overlapping(intervals):
    spans = sorted((start, end) for _, start, end in intervals)
    return sum(later[0] < earlier[1] for earlier, later in zip(spans, spans[1:]))


def test_tasks_in_flight_bound_what_the_cluster_holds(local_client):
    # One at a time: each task starts after the one before it has ended (the clocks are
    # the same machine's monotonic clock, read in the two workers).
    assert _overlapping(_intervals(local_client, 1)) == 0
    # One per worker thread: the two workers run side by side, never more than two at once.
    side_by_side = _intervals(local_client, 'threads')
    assert _overlapping(side_by_side) >= 1
    assert len({pid for pid, _, _ in side_by_side}) == 2
    for _, start, end in side_by_side:
        assert sum(s < end and start < e for _, s, e in side_by_side) <= 2


def test_ctrl_c_ends_a_study_and_its_local_workers_without_their_tracebacks(tmp_path):
    # Ctrl-C signals the terminal's whole foreground process group: the command closes the
    # cluster and exits 130; the workers forked for it ignore the signal, so they neither
    # print Dask's KeyboardInterrupt tracebacks nor outlive the command.
    command = subprocess.Popen(
        [sys.executable, '-m', 'flexarm_control.cli', 'study', 'cmm', '--plain', '--cluster',
         'local:2', '--output', str(tmp_path / 'study')], stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        first = command.stdout.readline()  # the first run's progress line: mid-study
        assert first.startswith('[1/'), first
        os.killpg(command.pid, signal.SIGINT)
        _, stderr = command.communicate(timeout=60)
    finally:
        if command.poll() is None:
            os.killpg(command.pid, signal.SIGKILL)
    assert command.returncode == 130, stderr
    assert 'Traceback' not in stderr and 'interrupted' in stderr
    end = time.monotonic() + 20
    while True:  # every process of the group (fork server, workers) ends
        try:
            os.killpg(command.pid, 0)
        except ProcessLookupError:
            break
        assert time.monotonic() < end, 'a process of the study outlived it'
        time.sleep(0.1)
