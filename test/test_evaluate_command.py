"""``flexarm evaluate`` / ``flexarm results`` on the command line: outputs, merging, errors."""

import csv
import io
import json

import bag_fixtures as bf
import numpy as np
from numpy.testing import assert_allclose
import pytest

from flexarm_control.cli import main
from flexarm_control.evaluation import pipeline
from flexarm_control.evaluation.progress import reading_bar

REFERENCE = '/position_setpoints'
MEASURED = '/joint_states'
PNG = b'\x89PNG\r\n\x1a\n'


@pytest.fixture(scope='module')
def scenario():
    return bf.setpoint_scenario()


@pytest.fixture(scope='module')
def bag(scenario, tmp_path_factory):
    return bf.write_rosbags_bag(tmp_path_factory.mktemp('cli') / 'setpoints',
                                [scenario.reference, scenario.measured])


@pytest.fixture(scope='module')
def trajectory_bag(tmp_path_factory):
    scenario = bf.trajectory_scenario()
    return bf.write_mcap_file(tmp_path_factory.mktemp('cli') / 'traj' / 'traj.mcap',
                              [scenario.reference, scenario.measured]), scenario


def one_line_failure(capsys, argv, code=1):
    assert main(argv) == code
    captured = capsys.readouterr()
    error = captured.err.strip()
    assert error.startswith('flexarm:') and '\n' not in error and 'Traceback' not in error
    return error


def test_report_tables_plots_and_results_file(bag, scenario, tmp_path, capsys):
    out = tmp_path / 'report'
    files = {name: tmp_path / name for name in ('m.json', 'm.csv', 'm.md', 'run.json')}
    assert main(['evaluate', str(bag), '--reference', REFERENCE, '--measured', MEASURED,
                 '--json', str(files['m.json']), '--csv', str(files['m.csv']),
                 '--markdown', str(files['m.md']), '--output', str(out),
                 '--save-results', str(files['run.json']), '--label', 'run A']) == 0
    captured = capsys.readouterr()
    for text in ('stamp clock', 'hold (default for this reference)', 'matched by name',
                 'population std (ddof=0)', 'numpy fast path', 'shoulder', 'chattering'):
        assert text in captured.out, text
    assert 'left out 4 measurements' in captured.err
    metrics = json.loads(files['m.json'].read_text())
    for j, joint in enumerate(bf.JOINTS):
        error = scenario.expected_error[:, j]
        assert_allclose(metrics[joint]['rms'], np.sqrt(np.mean(error ** 2)), rtol=1e-9)
        assert_allclose(metrics[joint]['max'], np.abs(error).max(), rtol=1e-9)
        assert metrics[joint]['unit'] == 'rad'
    assert set(metrics['chattering_index']) >= set(bf.JOINTS)
    with open(files['m.csv'], newline='') as stream:
        rows = {row['name']: row for row in csv.DictReader(stream) if row['kind'] == 'error'}
    assert_allclose(float(rows['elbow']['ei']), metrics['elbow']['ei'], rtol=1e-12)
    assert '| shoulder | rad |' in files['m.md'].read_text()
    record = json.loads(files['run.json'].read_text())
    assert record['format'] == 'flexarm-evaluation-results' and record['label'] == 'run A'
    assert record['settings']['std_convention'] == 'population (ddof=0)'
    assert record['signals']['wrist']['rms'] == metrics['wrist']['rms']
    for name in ('metrics.csv', 'metrics.json', 'metrics.md', 'results.json'):
        assert (out / name).stat().st_size > 0
    for name in ('tracking.png', 'error_histogram.png'):
        assert (out / name).read_bytes()[:8] == PNG


def test_results_of_several_runs_merge_into_one_table(bag, trajectory_bag, tmp_path, capsys):
    trajectory_path, _ = trajectory_bag
    runs = [
        (bag, ['--reference', REFERENCE, '--measured', MEASURED, '--label', 'set-points']),
        (trajectory_path, ['--reference', '/arm_controller/joint_trajectory',
                           '--measured', MEASURED, '--label', 'trajectory']),
        (bag, ['--reference', REFERENCE, '--measured', MEASURED, '--joints', 'wrist',
               '--label', 'set-points']),
    ]
    files = []
    for index, (path, options) in enumerate(runs):
        files.append(tmp_path / f'run{index}.json')
        assert main(['evaluate', str(path), *options, '--save-results', str(files[-1])]) == 0
    capsys.readouterr()
    out_csv, out_md, out_json = tmp_path / 'all.csv', tmp_path / 'all.md', tmp_path / 'all.json'
    assert main(['results', *map(str, files), '--metric', 'rms,max,chattering',
                 '--csv', str(out_csv), '--markdown', str(out_md), '--json', str(out_json)]) == 0
    table = capsys.readouterr().out
    for text in ('rms', 'max', 'chattering index', 'set-points', 'trajectory', 'set-points (2)',
                 'shoulder [rad]'):
        assert text in table, text
    records = [json.loads(f.read_text()) for f in files]
    with open(out_csv, newline='') as stream:
        rows = list(csv.DictReader(stream))
    by_key = {(row['run'], row['signal']): row for row in rows}
    assert len(rows) == 3 + 3 + 1
    assert_allclose(float(by_key[('trajectory', 'elbow')]['rms']),
                    records[1]['signals']['elbow']['rms'], rtol=1e-12)
    assert float(by_key[('set-points (2)', 'wrist')]['max']) == records[2]['signals']['wrist'][
        'max']
    assert '### rms' in out_md.read_text()
    assert [run['label'] for run in json.loads(out_json.read_text())['runs']] == [
        'set-points', 'trajectory', 'set-points (2)']


def test_results_errors(tmp_path, capsys):
    bad = tmp_path / 'bad.json'
    bad.write_text('{"something": 1}')
    assert 'not a flexarm results file' in one_line_failure(capsys, ['results', str(bad)])
    assert 'does not exist' in one_line_failure(capsys, ['results', str(tmp_path / 'no.json')])
    assert 'unknown metric' in one_line_failure(
        capsys, ['results', str(bad), '--metric', 'median'], code=2)


def test_errors_users_hit_are_one_line(bag, tmp_path, capsys):
    base = ['evaluate', str(bag)]
    error = one_line_failure(capsys, base + ['--reference', '/nope', '--measured', MEASURED])
    assert 'no topic /nope' in error and REFERENCE in error
    error = one_line_failure(capsys, base + ['--reference', REFERENCE, '--measured', MEASURED,
                                             '--joints', 'knee'])
    assert "'knee'" in error
    one_line_failure(capsys, base + ['--reference', REFERENCE], code=2)
    error = one_line_failure(capsys, base + ['--joints', 'shoulder'])  # the project defaults
    assert 'not a flexarm recording' in error and '--reference TOPIC' in error
    error = one_line_failure(capsys, ['evaluate', str(tmp_path / 'missing'), '--reference',
                                      REFERENCE, '--measured', MEASURED])
    assert 'does not exist' in error
    cut = tmp_path / 'cut.mcap'
    (mcap,) = bag.glob('*.mcap')
    cut.write_bytes(mcap.read_bytes()[:5000])
    error = one_line_failure(capsys, ['evaluate', str(cut), '--reference', REFERENCE,
                                      '--measured', MEASURED])
    assert 'truncated or was not closed' in error and 'nothing to evaluate' in error
    error = one_line_failure(capsys, base + ['--reference', REFERENCE, '--measured', MEASURED,
                                             '--kinematics', 'delta'])
    assert 'kinematics' in error


def test_internal_errors_are_one_line_unless_debugging(bag, monkeypatch, capsys):
    def broken(*args, **kwargs):
        raise RuntimeError('boom')
    monkeypatch.setattr(pipeline, 'evaluate_bag', broken)
    argv = ['evaluate', str(bag), '--reference', REFERENCE, '--measured', MEASURED]
    assert 'internal error (RuntimeError: boom)' in one_line_failure(capsys, argv)
    monkeypatch.setenv('FLEXARM_DEBUG', '1')
    with pytest.raises(RuntimeError, match='boom'):
        main(argv)


def test_flexarm_bags_take_the_project_defaults(tmp_path, monkeypatch, capsys):
    """Without topic options a bag is a flexarm recording: its topics and kinematics."""
    names = ('joint1', 'joint2')
    stamps = bf.MEASURED_PERIOD_NS * np.arange(400, dtype=np.int64)  # sim time from 0
    points = 10_000_000 * np.arange(41, dtype=np.int64)
    values = bf.reference_position(points * 1e-9)[:, :2] + np.array([0.3, 1.2])
    target = np.column_stack([np.interp(stamps, points, values[:, j]) for j in range(2)])
    measured = target - bf.tracking_error(stamps * 1e-9)[:, :2]
    effort = bf.effort_signal(stamps * 1e-9)[:, :2]
    trajectory = {'header': bf.header(0), 'joint_names': list(names),
                  'points': [bf.point(values[i], from_start_ns=points[i])
                             for i in range(points.size)]}
    bag = bf.write_rosbags_bag(tmp_path / 'run_bag', [
        bf.Topic('/reference_trajectory', bf.JOINT_TRAJECTORY, [(10, trajectory)]),
        bf.Topic(MEASURED, bf.JOINT_STATE, [
            (1000 + int(ns), bf.joint_state(ns, names, measured[k], (), effort[k]))
            for k, ns in enumerate(stamps)])])
    calls = []
    real = pipeline.evaluate_bag

    def spy(path, **kwargs):
        calls.append(kwargs)
        return real(path, **kwargs)
    monkeypatch.setattr(pipeline, 'evaluate_bag', spy)
    assert main(['evaluate', str(bag), '--cutoff', '30']) == 0
    out = capsys.readouterr().out
    assert calls[0]['cutoff_hz'] == 30.0 and 'reference' not in calls[0]
    assert '/reference_trajectory' in out and 'path' in out and 'chattering joint1' in out
    assert main(['evaluate', str(bag), '--kinematics', 'none']) == 0
    assert calls[1]['kinematics'] == 'none'
    assert '\npath ' not in capsys.readouterr().out


def test_bag_without_project_topics_says_how_to_name_them(bag, capsys):
    error = one_line_failure(capsys, ['evaluate', str(bag)])
    assert '--reference TOPIC --measured TOPIC' in error


def test_list_topics(bag, capsys):
    assert main(['evaluate', str(bag), '--list-topics']) == 0
    out = capsys.readouterr().out
    assert 'mcap, 1 file(s), rosbag2 v9' in out
    for topic in (REFERENCE, MEASURED):
        line = next(row for row in out.splitlines() if row.startswith(topic))
        assert 'sensor_msgs/msg/JointState' in line and 'joint states' in line


def test_progress_bar():
    stream = io.StringIO()
    with reading_bar(200, 'reading /x', stream=stream, enabled=True) as bar:
        bar.update(100)
        assert bar.render().startswith('reading /x:  50%|') and '100/200' in bar.render()
        assert 'msgs' in bar.render()
    drawn = stream.getvalue()
    assert drawn.startswith('\rreading /x:') and drawn.endswith('\r')  # erased when done
    quiet = io.StringIO()
    bar = reading_bar(10 ** 7, stream=quiet)  # not a terminal: never drawn
    bar.update(10 ** 6)
    bar.close()
    assert quiet.getvalue() == '' and not bar.enabled and bar.done == 10 ** 6


def test_progress_flag_draws_on_stderr(bag, capsys):
    assert main(['evaluate', str(bag), '--reference', REFERENCE, '--measured', MEASURED,
                 '--progress']) == 0
    assert f'\rreading {REFERENCE}, {MEASURED}:' in capsys.readouterr().err
