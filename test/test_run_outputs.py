"""
What a run leaves behind: a bag that records what the run did, fresh folders, provenance.

* The recorder says "ready" (and so lets the simulator start) only once it holds every
  latched message it records, not when their publishers have merely matched: a reference
  that reached the recorder after the first sample started the goal late in the bag (the
  goal of a zero-stamp reference starts on receipt), which scored a correct run 5,000x
  worse and made ``flexarm replay`` differ in one run of seven.
* Unnamed outputs are timestamped, so the same command twice is normal; a named output that
  exists is refused in one line naming the knob (``--output``), unless ``--overwrite``.
* Every results JSON says which code, Python, numpy and SIMD dispatch made it.
"""

import dataclasses
import glob
import json
import os
import time

from numpy.testing import assert_allclose
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from std_msgs.msg import Bool
from trajectory_msgs.msg import JointTrajectory

from conftest import unique_domain_id
from flexarm_control import cli
from flexarm_control.evaluation.law_replay import replay_law
from flexarm_control.evaluation.pipeline import evaluate_bag
from flexarm_control.evaluation.recording import read_recording
from flexarm_control.experiments import get_experiment
from flexarm_control.experiments.output_folder import (
    output_folder, OutputFolderError, STAMP_FORMAT)
from flexarm_control.experiments.ros_run import run_through_ros
from flexarm_control.experiments.runner import resolved_parameters, run_plain_loop
from flexarm_control.nodes.bag_recorder import BagRecorderNode
from flexarm_control.ros_interface import qos
from project_bags import write_project_bag

EXPERIMENT = 'flywheel-pid-circle-coupled'
# Lockstep runs equal the plain loop sample by sample to 1e-9 (test_ros_lockstep); the
# metrics of the two bags then agree to that, far below the 0.2 rad a late goal gives.
LOCKSTEP_ATOL = 1e-9


def test_recorder_is_ready_only_once_it_holds_every_latched_message(context, tmp_path):
    recorder = BagRecorderNode(context=context, parameter_overrides=[
        Parameter('bag_path', value=str(tmp_path / 'bag')),
        Parameter('topics', value=['/reference_trajectory', '/joint_states']),
        Parameter('types', value=['trajectory_msgs/msg/JointTrajectory',
                                  'sensor_msgs/msg/JointState']),
        Parameter('expected_publishers', value=[1, 0])])
    peer = rclpy.create_node('peer', context=context)
    ready = []
    peer.create_subscription(Bool, '/bag_recorder/ready', lambda m: ready.append(m.data),
                             qos.REFERENCE)
    publisher = peer.create_publisher(JointTrajectory, '/reference_trajectory', qos.REFERENCE)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(recorder)
    executor.add_node(peer)
    try:
        # The publisher matches at once; without its message the recorder must not say
        # ready however long it waits (here long enough to have matched many times over).
        end = time.monotonic() + 30.0
        while recorder._recorded[0][1].get_publisher_count() < 1:
            assert time.monotonic() < end, 'the latched publisher never matched'
            executor.spin_once(timeout_sec=0.01)
        for _ in range(100):  # 100 ready checks (every 50 ms): 5 s
            executor.spin_once(timeout_sec=0.05)
        assert True not in ready, 'ready said before the latched reference was held'
        publisher.publish(JointTrajectory(joint_names=['joint1']))
        end = time.monotonic() + 30.0
        while True not in ready:
            assert time.monotonic() < end, 'never ready after the reference came'
            executor.spin_once(timeout_sec=0.01)
        assert recorder.counts['/reference_trajectory'] == 1
    finally:
        executor.shutdown()
        recorder.close()
        recorder.destroy_node()
        peer.destroy_node()


def _short(seconds=0.5):
    return dataclasses.replace(get_experiment(EXPERIMENT), stop_after=seconds)


def _scores(bag):
    signals = evaluate_bag(str(bag)).result.signals
    return {name: (s.max, s.rms, s.ei) for name, s in signals.items()}


def test_a_late_reference_still_gives_the_plain_loop_bag_and_an_exact_replay(tmp_path):
    experiment = _short()
    bag = run_through_ros(experiment, str(tmp_path / 'ros'), domain_id=unique_domain_id(),
                          layout='shared', verbose=False,
                          node_parameters={'trajectory_publisher': {'publish_delay': 2.0}})
    recording = read_recording(bag)
    plain = run_plain_loop(experiment)
    assert recording.reference_start <= recording.times[0]
    plain_bag = write_project_bag(tmp_path / 'plain', plain)
    ros, expected = _scores(bag), _scores(plain_bag)
    assert set(ros) == set(expected)
    for name in expected:
        assert_allclose(ros[name], expected[name], rtol=0, atol=LOCKSTEP_ATOL, err_msg=name)
    replay = replay_law(bag, list(plain.joint_names))
    for joint, result in replay.joints.items():
        summary = result.summary()
        assert summary['compared'] == plain.samples, joint
        assert summary['max_abs_command_difference'] == 0.0, (joint, summary)


def test_the_same_run_twice_writes_two_timestamped_folders(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    for _ in range(2):
        assert cli.main(['run', EXPERIMENT, '--plain', '--stop-after', '0.2']) == 0
    folders = sorted(glob.glob(os.path.join('results', f'{EXPERIMENT}-*')))
    assert len(folders) == 2, folders
    for folder in folders:
        stamp = os.path.basename(folder)[len(EXPERIMENT) + 1:][:15]
        time.strptime(stamp, STAMP_FORMAT)  # the one format everywhere


def test_a_named_output_that_exists_is_refused_naming_the_flag(tmp_path, capsys):
    out = tmp_path / 'run'
    out.mkdir()
    (out / 'bag').mkdir()
    argv = ['run', EXPERIMENT, '--plain', '--stop-after', '0.2', '--output', str(out)]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and '--output' in err[0] and '--overwrite' in err[0], err
    assert cli.main(argv + ['--overwrite']) == 0
    (tmp_path / 'file').write_text('x')
    assert cli.main(argv[:-1] + [str(tmp_path / 'file')]) == 2
    assert 'is a file, not a folder' in capsys.readouterr().err


def test_output_folder_names_the_knob_of_the_interface_in_use(tmp_path):
    named = tmp_path / 'out'
    named.mkdir()
    (named / 'x').write_text('')
    with pytest.raises(OutputFolderError, match=r'output:=.*overwrite:=true'):
        output_folder(str(named), 'exp', knob='output:=', overwrite_knob='overwrite:=true')
    assert output_folder(str(named), 'exp', resume=True) == str(named)
    empty = tmp_path / 'empty'
    empty.mkdir()
    assert output_folder(str(empty), 'exp') == str(empty)  # an empty folder is fine
    import datetime
    now = datetime.datetime(2026, 12, 17, 9, 30, 0)
    first = output_folder(None, 'exp', parent=str(tmp_path), now=now)
    second = output_folder(None, 'exp', parent=str(tmp_path), now=now)
    assert os.path.basename(first) == 'exp-20261217-093000'
    assert os.path.basename(second) == 'exp-20261217-093000-2'


def test_results_json_record_where_they_came_from(tmp_path):
    metrics = tmp_path / 'metrics.json'
    assert cli.main(['run', EXPERIMENT, '--plain', '--stop-after', '0.2', '--output',
                     str(tmp_path / 'run'), '--json', str(metrics)]) == 0
    origin = json.loads(metrics.read_text())['provenance']
    import numpy
    assert origin['numpy'] == numpy.__version__
    assert origin['python'].count('.') == 2
    simd = origin['numpy_simd']
    assert simd['baseline'] and set(simd) >= {'found', 'not_found'}
    assert origin['code'].get('git_commit') or origin['code'].get('package_version')
    # The evaluator's own outputs too (results.json of `flexarm evaluate`).
    bag = write_project_bag(tmp_path / 'bag', run_plain_loop(_short(0.2)),
                            parameters=resolved_parameters(_short(0.2)))
    saved = tmp_path / 'saved.json'
    assert cli.main(['evaluate', str(bag), '--save-results', str(saved)]) == 0
    assert json.loads(saved.read_text())['provenance']['numpy_simd'] == simd


@pytest.mark.parametrize('value', ['-1', '99', 'high'])
def test_a_priority_out_of_range_is_refused_naming_the_flag(value, capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(['run', EXPERIMENT, '--priority', value])
    assert exit_info.value.code == 2
    assert '--priority' in capsys.readouterr().err


def test_flexarm_run_drives_the_plant_through_the_command_mux(tmp_path, capsys):
    # The ros2_control path from the command line: the bag holds the group commands, and
    # the lockstep samples are the plain loop's.
    from flexarm_control.evaluation.recording import count_messages
    out = tmp_path / 'mux'
    assert cli.main(['run', EXPERIMENT, '--command-path', 'mux', '--layout', 'shared',
                     '--stop-after', '0.2', '--domain-id', str(unique_domain_id()),
                     '--output', str(out)]) == 0
    assert 'commands via mux' in capsys.readouterr().out
    bag = str(out / 'bag')
    assert count_messages(bag)['/effort_controller/commands'] == 201
    ros, plain = read_recording(bag), run_plain_loop(_short(0.2))
    assert ros.samples == plain.samples == 201
    assert_allclose(ros.position, plain.position, rtol=0, atol=LOCKSTEP_ATOL)
