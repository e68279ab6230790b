"""
The package as a ROS 2 user drives it.

Through ``ros2 run``, ``ros2 launch``, ``ros2 param``, ``ros2 lifecycle``,
``ros2 topic echo``.

These need the real ``ros2`` CLI and ``launch`` (a ROS 2 install, or
``bash ../shared/ros2-tools/install.sh`` into the venv, which ``.ci/run`` does where that
folder exists); without them every test here is skipped, saying so.
"""

import os
import shutil
import signal
import subprocess
import time

import numpy as np
from numpy.testing import assert_allclose
import pytest

from captured_process import CapturedProcess
from conftest import unique_domain_id

pytestmark = pytest.mark.skipif(
    shutil.which('ros2') is None or shutil.which('ros2') and subprocess.run(
        ['ros2', 'launch', '--help'], capture_output=True).returncode != 0,
    reason='the ros2 CLI and launch are not installed (a ROS 2 install, or bash '
           '../shared/ros2-tools/install.sh into the venv)')

EXECUTABLES = {  # ros2 run flexarm_control <executable> [args]: a line saying it is up
    'joint_controller': ([], 'active'),
    'plant_simulator': (['--ros-args', '-p', 'wait_for_subscribers:=1'], 'flywheel_rig ('),
    'trajectory_publisher': ([], 'published'),
    'bag_recorder': (['--ros-args', '-p', 'bag_path:={tmp}/bag'], 'recording'),
    'command_mux': (['--ros-args', '-p', 'joints:=[joint1,joint2]'], 'effort_controller'),
    'node_container': (['c=joint_controller', 't=trajectory_publisher'], 'published'),
    'trajectory_action': (['--ros-args', '-p', 'joints:=[joint1,joint2]'], 'serving'),
    'evaluator': None,  # needs a bag: tested below
    'flexarm': (['list'], None),
}


class Background(CapturedProcess):
    """A CLI command in its own process group (``ros2 run`` does not forward SIGINT)."""

    def __init__(self, args, env):
        super().__init__(args, env, own_group=True)

    def wait_for(self, text):
        while not any(text in line for line in self.lines):
            assert self.proc.poll() is None, ''.join(self.lines)
            time.sleep(0.05)


@pytest.fixture
def env():
    return {**os.environ, 'ROS_DOMAIN_ID': str(unique_domain_id()), 'PYTHONUNBUFFERED': '1'}


def ros2(env, verb, sub, *args, until=None, timeout=120):
    """
    Run ``ros2 <verb> <sub> ...`` without the CLI daemon (no process left behind).

    ``until(result)``: retried while it is False, since discovery of a new node takes a
    moment (bounded, so a real failure still fails).
    """
    cmd = ['ros2', verb, sub, '--no-daemon', '--spin-time', '1', *args]
    for _ in range(30):
        result = subprocess.run(cmd, capture_output=True, text=True, env=env,
                                timeout=timeout)
        found = 'Node not found' not in result.stderr
        if found and (until is None or until(result)):
            break
    return result


def _out(result):
    return result.stdout + result.stderr


def test_every_executable_is_listed():
    out = subprocess.run(['ros2', 'pkg', 'executables', 'flexarm_control'],
                         capture_output=True, text=True).stdout
    for name in EXECUTABLES:
        assert f'flexarm_control {name}' in out


def _has_control_msgs():
    try:
        import control_msgs.action  # noqa: F401
    except ImportError:
        return False
    return True


NO_CONTROL_MSGS = ('control_msgs is not installed (ros-jazzy-control-msgs, or bash '
                   '../shared/ros2-tools/install.sh)')


@pytest.mark.parametrize('name', [n for n, v in EXECUTABLES.items() if v])
def test_ros2_run_every_node(tmp_path, env, name):
    if name == 'trajectory_action' and not _has_control_msgs():
        pytest.skip(NO_CONTROL_MSGS)
    args, ready = EXECUTABLES[name]
    args = [a.format(tmp=tmp_path) for a in args]
    if ready is None:
        done = subprocess.run(['ros2', 'run', 'flexarm_control', name, *args],
                              capture_output=True, text=True, env=env, timeout=120)
        assert done.returncode == 0 and 'flywheel-pid-circle-coupled' in done.stdout
        return
    node = Background(['ros2', 'run', 'flexarm_control', name, *args], env)
    try:
        node.wait_for(ready)
    finally:
        code = node.stop()
    out = ''.join(node.lines)
    assert code == 0, out
    assert 'Traceback' not in out


def test_param_describe_set_accepted_and_refused(env):
    node = Background(['ros2', 'run', 'flexarm_control', 'joint_controller', '--ros-args',
                       '-r', '__node:=ctrl'], env)
    try:
        node.wait_for('active')
        describe = ros2(env, 'param', 'describe', '/ctrl', 'gains.position_kp',
                        until=lambda r: 'Type:' in r.stdout)
        assert 'Min value: 0.0' in describe.stdout and 'Type: double' in describe.stdout
        ok = ros2(env, 'param', 'set', '/ctrl', 'gains.position_kp', '30')  # an integer
        assert 'Set parameter successful' in ok.stdout, _out(ok)
        refused = ros2(env, 'param', 'set', '/ctrl', 'gains.position_kp', '--', '-5.0')
        assert 'Setting parameter failed' in _out(refused) and 'position_kp' in _out(refused)
        read_only = ros2(env, 'param', 'set', '/ctrl', 'joint_name', 'other')
        assert 'failed' in _out(read_only).lower()
        # The accepted value holds, the refused one did not replace it (each ros2 call takes
        # seconds: one get checks both).
        assert '30.0' in ros2(env, 'param', 'get', '/ctrl', 'gains.position_kp').stdout
    finally:
        assert node.stop() == 0


def test_lifecycle_set_and_get(env):
    node = Background(['ros2', 'run', 'flexarm_control', 'joint_controller', '--ros-args',
                       '-r', '__node:=ctrl', '-p', 'autostart:=false'], env)
    try:
        node.wait_for('cascaded_pid on')
        assert 'unconfigured' in ros2(env, 'lifecycle', 'get', '/ctrl',
                                      until=lambda r: r.returncode == 0).stdout
        for transition in ('configure', 'activate'):
            assert 'successful' in ros2(env, 'lifecycle', 'set', '/ctrl', transition).stdout
        assert ros2(env, 'lifecycle', 'get', '/ctrl').stdout.startswith('active')
        assert 'successful' in ros2(env, 'lifecycle', 'set', '/ctrl', 'deactivate').stdout
        assert ros2(env, 'lifecycle', 'get', '/ctrl').stdout.startswith('inactive')
    finally:
        assert node.stop() == 0


# The launch runs stop after this many simulated seconds (stop_after:=): every node, topic
# and the launch's own end are exercised; the full experiments run in test_ros_lockstep.
STOP_AFTER = 1.5


def _plain(name):
    import dataclasses
    from flexarm_control.experiments import get_experiment
    from flexarm_control.experiments.runner import run_plain_loop
    return run_plain_loop(dataclasses.replace(get_experiment(name), stop_after=STOP_AFTER))


def _assert_same_samples(bag, plain):
    from flexarm_control.evaluation.recording import read_recording
    ros = read_recording(str(bag))
    assert ros.samples == plain.samples
    assert_allclose(ros.position, plain.position, rtol=0, atol=1e-9)
    assert_allclose(ros.true_position, plain.true_position, rtol=0, atol=1e-9)
    if not np.all(np.isnan(ros.command)):
        assert_allclose(ros.command, plain.command, rtol=0, atol=1e-9)


@pytest.mark.parametrize('launch_file, args, experiment', [
    ('experiment.launch.py', ['experiment:=cmm-rigid-ptc-37.5'], 'cmm-rigid-ptc-37.5'),
    ('experiment.launch.py', ['experiment:=arm-gpi-omega1x-coulomb', 'layout:=controllers'],
     'arm-gpi-omega1x-coulomb'),
    ('flywheel_pid.launch.py', ['layout:=shared'], 'flywheel-pid-circle-coupled'),
])
def test_launch_runs_to_completion_with_the_plain_loop_samples(
        tmp_path, env, launch_file, args, experiment):
    done = subprocess.run(['ros2', 'launch', 'flexarm_control', launch_file, *args,
                           f'output:={tmp_path}', f'stop_after:={STOP_AFTER}'],
                          capture_output=True, text=True, env=env,
                          timeout=600)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert 'Traceback' not in done.stdout + done.stderr
    _assert_same_samples(tmp_path / 'bag', _plain(experiment))


def test_a_launch_whose_recorder_is_killed_fails_naming_it(tmp_path, env):
    # As ros2 launch says of any process that died, and then, since the bag is
    # incomplete, the launch fails (exit 1) instead of ending as a complete run would.
    import re
    run = Background(['ros2', 'launch', 'flexarm_control', 'experiment.launch.py',
                      'experiment:=flywheel-pid-circle-coupled', f'output:={tmp_path}',
                      'stop_after:=3'], env)
    try:
        run.wait_for('progress: sample 1000/')
        pid = re.search(r'bag_recorder-1\]: process started with pid \[(\d+)\]',
                        ''.join(run.lines)).group(1)
        os.kill(int(pid), signal.SIGKILL)
        run.proc.wait(300)
    finally:
        run.stop()
    out = ''.join(run.lines)
    assert run.proc.returncode == 1, out[-3000:]
    assert 'bag_recorder-1 ended before the run did (killed by SIGKILL)' in out, out[-3000:]
    assert 'Traceback' not in out


def test_topic_echo_of_the_group_command_path(tmp_path, env):
    # The ros2_control path: controllers -> command_mux -> Float64MultiArray, as a group
    # effort controller receives it; ros2 topic echo shows the message.
    # The echo subscribes first: the mux waits only for the run's own readers, so an echo
    # started beside the launch could come up after a short run's last command.
    topic = '/effort_controller/commands'
    echo = Background(['ros2', 'topic', 'echo', '--once', '--no-daemon', topic,
                       'std_msgs/msg/Float64MultiArray'], env)
    run = None
    try:
        info = ros2(env, 'topic', 'info', topic,
                    until=lambda r: 'Subscription count: 1' in r.stdout)
        assert 'Subscription count: 1' in info.stdout, _out(info)
        run = Background(['ros2', 'launch', 'flexarm_control', 'experiment.launch.py',
                          'experiment:=flywheel-pid-circle-coupled', 'command_path:=mux',
                          f'output:={tmp_path}', f'stop_after:={STOP_AFTER}'], env)
        echo.proc.wait(300)
        out = ''.join(echo.lines)
        assert 'data:' in out and 'layout:' in out, out
        run.proc.wait(600)
    finally:
        echo.stop()
        if run is not None:
            run.stop()
    assert run.proc.returncode == 0, ''.join(run.lines)[-3000:]
    _assert_same_samples(tmp_path / 'bag', _plain('flywheel-pid-circle-coupled'))


def test_joint_controllers_launch_for_any_robot_under_a_namespace(tmp_path, env):
    run = Background(['ros2', 'launch', 'flexarm_control', 'joint_controllers.launch.py',
                      'config:=flywheel_pid.yaml', 'namespace:=rig'], env)
    try:
        run.wait_for('joint2_controller]: cascaded_pid on joint2')
        kp = ros2(env, 'param', 'get', '/rig/joint1_controller', 'gains.velocity_kp',
                  until=lambda r: r.returncode == 0)
        assert '114.0' in kp.stdout, _out(kp)  # the file's gains, not the defaults
        topics = ros2(env, 'node', 'info', '/rig/joint1_controller',
                      until=lambda r: 'Subscribers' in r.stdout).stdout
        assert '/rig/joint_states' in topics and '/rig/joint_commands' in topics
    finally:
        assert run.stop() == 0


def _scores(bag):
    from flexarm_control.evaluation.pipeline import evaluate_bag
    return {name: (s.max, s.rms, s.ei)
            for name, s in evaluate_bag(str(bag)).result.signals.items()}


def test_the_same_launch_twice_gives_two_bags_each_scoring_as_the_plain_loop(tmp_path, env):
    # ros2 launch in one folder, twice, no output:= (as a user re-runs it): each launch
    # writes its own results/<experiment>-<time stamp>/, and each bag's metrics (the goal
    # timed from the recorded reference) are the plain loop's.
    from project_bags import write_project_bag
    for _ in range(2):
        done = subprocess.run(['ros2', 'launch', 'flexarm_control', 'flywheel_pid.launch.py',
                               'layout:=shared', f'stop_after:={STOP_AFTER}'], cwd=tmp_path,
                              capture_output=True, text=True, env=env, timeout=600)
        assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    bags = sorted(tmp_path.glob('results/flywheel-pid-circle-coupled-*/bag'))
    assert len(bags) == 2, bags
    expected = _scores(write_project_bag(tmp_path / 'plain', _plain(
        'flywheel-pid-circle-coupled')))
    for bag in bags:
        got = _scores(bag)
        assert set(got) == set(expected)
        for name in expected:  # lockstep = plain loop to 1e-9 per sample
            assert_allclose(got[name], expected[name], rtol=0, atol=1e-9,
                            err_msg=f'{bag} {name}')


def test_a_named_launch_output_that_exists_is_refused_in_one_line(tmp_path, env):
    (tmp_path / 'bag').mkdir()
    done = subprocess.run(['ros2', 'launch', 'flexarm_control', 'experiment.launch.py',
                           f'output:={tmp_path}'], capture_output=True, text=True, env=env,
                          timeout=300)
    out = done.stdout + done.stderr
    assert done.returncode != 0
    assert 'output:=' in out and 'overwrite:=true' in out and '--output' not in out, out
    assert 'Traceback' not in out


ARM6_POSE = '0.0, 0.7853981633974483, -3.141592653589793, 0.0, 0.7853981633974483, 0.0'


@pytest.mark.skipif(not _has_control_msgs(), reason=NO_CONTROL_MSGS)
def test_arm6_trajectory_launch_and_ros2_action_send_goal(env):
    # The demo in lockstep (mode:=lockstep: the simulator waits for every command, so the
    # result does not depend on the machine's load); the goal as a user types it.
    run = Background(['ros2', 'launch', 'flexarm_control', 'arm6_trajectory.launch.py',
                      'mode:=lockstep'], env)
    try:
        run.wait_for('serving /arm_controller/follow_joint_trajectory')
        run.wait_for('[plant_simulator]: started')
        target = [p + d for p, d in zip(map(float, ARM6_POSE.split(',')),
                                        (0.3, -0.2, 0.3, 0.2, -0.2, 0.3))]
        goal = ('{trajectory: {joint_names: [joint1, joint2, joint3, joint4, joint5, joint6], '
                f'points: [{{positions: {target}, time_from_start: {{sec: 2}}}}]}}}}')
        sent = subprocess.run(['ros2', 'action', 'send_goal', '--feedback',
                               '/arm_controller/follow_joint_trajectory',
                               'control_msgs/action/FollowJointTrajectory', goal],
                              capture_output=True, text=True, env=env, timeout=300)
        out = _out(sent)
        assert 'Goal accepted' in out, out
        assert 'Feedback:' in out and 'desired:' in out, out[-3000:]
        assert 'Goal finished with status: SUCCEEDED' in out, out[-3000:]
        rejected = subprocess.run(['ros2', 'action', 'send_goal',
                                   '/arm_controller/follow_joint_trajectory',
                                   'control_msgs/action/FollowJointTrajectory',
                                   '{trajectory: {joint_names: [elbow], points: '
                                   '[{positions: [0.0], time_from_start: {sec: 1}}]}}'],
                                  capture_output=True, text=True, env=env, timeout=300)
        assert 'Goal was rejected' in _out(rejected), _out(rejected)
    finally:
        code = run.stop()
    assert code == 0, ''.join(run.lines)[-3000:]
