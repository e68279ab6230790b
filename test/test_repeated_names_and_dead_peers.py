"""
Repeated joint names, dead peers at the end of a run, the real-time drive watchdog.

A joint named twice is refused everywhere; a dead peer does not hold up the finished run;
the real-time drive watchdog says when it starts and stops zeroing a joint.
"""

import copy
import json
import time

import bag_fixtures as bf
from node_graph import joint_states_to_commands, spin_until
import pytest
from rclpy.parameter import Parameter

from flexarm_control.cli import main
from flexarm_control.nodes.joint_controller import JointControllerNode
from flexarm_control.trajectories.goal import GoalFollower, repeated_names
from flexarm_plants.nodes import plant_simulator
from flexarm_plants.nodes.plant_simulator import DriveWatchdogLog, PlantSimulatorNode
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


# -- a joint named twice ------------------------------------------------------------------

def test_repeated_names():
    assert repeated_names(['a', 'b', 'a', 'a', 'b']) == ['a', 'b']
    assert repeated_names(['a', 'b']) == []


def test_goal_naming_a_joint_twice_is_refused():
    follower = GoalFollower('joint1', 'measured')
    with pytest.raises(ValueError, match='joint1 more than once'):
        follower.receive(['joint1', 'joint1'], [0.0, 1.0], [[0.0, 0.0], [1.0, 1.0]])
    follower.receive(['joint1', 'joint2'], [0.0, 1.0], [[0.0, 0.0], [1.0, 1.0]])


def test_controller_refuses_and_counts_joint_states_and_goals_naming_a_joint_twice(context):
    ctrl = JointControllerNode(context=context, parameter_overrides=[
        Parameter('hold_without_reference', value=True)])
    with joint_states_to_commands(context, ctrl) as (ex, pub, commands):
        for k, names in enumerate([['joint1', 'joint2'], ['joint1', 'joint1'],
                                   ['joint2', 'joint1', 'joint2'], ['joint1', 'joint2']]):
            msg = JointState(name=names, position=[0.1] * len(names),
                             velocity=[0.0] * len(names), effort=[0.0] * len(names))
            msg.header.stamp.nanosec = (k + 1) * 1_000_000
            pub.publish(msg)
        assert spin_until(ex, lambda: len(commands) >= 2 and ctrl.rejected >= 2)
        spin_until(ex, lambda: False, timeout=0.2)
        assert ctrl.rejected == 2
        assert [c.measurement_stamp.nanosec for c in commands] == [1_000_000, 4_000_000]
        goal = JointTrajectory(joint_names=['joint1', 'joint1'], points=[
            JointTrajectoryPoint(positions=[0.5, 0.6])])
        goal.points[0].time_from_start.sec = 1
        for _ in range(2):
            ctrl._on_reference(goal)
        assert ctrl.rejected == 4
        assert ctrl.goals._pending is None  # nothing of it taken


def _evaluate_json(bag, path, capsys, extra=()):
    assert main(['evaluate', str(bag), '--json', str(path)] + list(extra)) == 0
    return json.loads(path.read_text()), capsys.readouterr().err


def _metrics(doc):
    return {k: v for k, v in doc.items() if isinstance(v, dict) and 'rms' in v}


@pytest.mark.parametrize('rows', [[10, 11, 12, 13, 14], [0], [399]])
def test_evaluate_skips_measurements_naming_a_joint_twice(rows, tmp_path, capsys):
    scenario = bf.setpoint_scenario(samples=400)
    twice = copy.deepcopy(scenario.measured)
    for i in rows:
        t, message = twice.messages[i]
        message['name'] = [bf.JOINTS[0], bf.JOINTS[0], bf.JOINTS[2]]
    without = bf.Topic(scenario.measured.name, scenario.measured.msgtype,
                       [m for i, m in enumerate(scenario.measured.messages) if i not in rows])
    options = ['--reference', scenario.reference.name, '--measured', scenario.measured.name]
    expected, _ = _evaluate_json(bf.write_rosbags_bag(tmp_path / 'without', [
        scenario.reference, without]), tmp_path / 'a.json', capsys, options)
    got, notes = _evaluate_json(bf.write_rosbags_bag(tmp_path / 'twice', [
        scenario.reference, twice]), tmp_path / 'b.json', capsys, options)
    assert _metrics(got) == _metrics(expected) and _metrics(got)
    count = len(rows)
    assert f'{count} message{"s" if count > 1 else ""} naming a joint more than once ' \
        'skipped' in notes


def test_evaluate_skips_trajectories_naming_a_joint_twice(tmp_path, capsys):
    scenario = bf.trajectory_scenario()
    reference = copy.deepcopy(scenario.reference)
    t, first = reference.messages[0]
    bad = copy.deepcopy(first)
    bad['joint_names'] = [bad['joint_names'][0]] * len(bad['joint_names'])
    reference.messages.insert(1, (t + 1, bad))
    options = ['--reference', scenario.reference.name, '--measured', scenario.measured.name]
    expected, _ = _evaluate_json(bf.write_rosbags_bag(tmp_path / 'good', [
        scenario.reference, scenario.measured]), tmp_path / 'a.json', capsys, options)
    got, notes = _evaluate_json(bf.write_rosbags_bag(tmp_path / 'twice', [
        reference, scenario.measured]), tmp_path / 'b.json', capsys, options)
    assert _metrics(got) == _metrics(expected) and _metrics(got)
    assert '1 trajectory naming a joint more than once skipped' in notes


def test_evaluate_refuses_a_topic_whose_every_message_names_a_joint_twice(tmp_path,
                                                                          capsys):
    scenario = bf.setpoint_scenario(samples=50)
    for _, message in scenario.measured.messages:
        message['name'] = [bf.JOINTS[1]] * len(message['name'])
    bag = bf.write_rosbags_bag(tmp_path / 'all', [scenario.reference, scenario.measured])
    assert main(['evaluate', str(bag), '--reference', scenario.reference.name,
                 '--measured', scenario.measured.name]) == 1
    err = capsys.readouterr().err.strip()
    assert '\n' not in err and 'every message (50) names a joint more than once' in err


# -- a dead peer at the end ----------------------------------------------------------------

def test_ack_wait_is_bounded_once_a_peer_is_dead_and_in_real_time(context):
    sim = PlantSimulatorNode(context=context)
    try:
        limit, why = sim.ack_wait()
        assert limit == plant_simulator.ACK_WAIT_S and 'alive' in why
        sim.input.alive[1] = False
        limit, why = sim.ack_wait()
        assert limit == plant_simulator.DEAD_PEER_ACK_WAIT_S and 'joint2' in why
    finally:
        sim.destroy_node()
    rt = PlantSimulatorNode(context=context, parameter_overrides=[
        Parameter('mode', value='realtime')])
    try:
        assert rt.ack_wait()[0] == plant_simulator.DEAD_PEER_ACK_WAIT_S
    finally:
        rt.destroy_node()


class _NeverAcked:
    """A publisher one of whose subscribers died: its samples are never all acknowledged."""

    def __init__(self):
        self.asked = 0

    def wait_for_all_acked(self, timeout):
        self.asked += 1
        return False


def test_finished_waits_for_acknowledgements_only_as_long_as_ack_wait(context):
    sim = PlantSimulatorNode(context=context)
    try:
        never = _NeverAcked()
        sim._js_pub = sim._true_pub = never
        sim._coupling_pub = None
        sim.done = True
        sim.input.alive[1] = False  # joint2's controller is gone
        sim._done_at = time.monotonic()
        assert not sim.finished()  # the living still have their time
        sim._done_at = time.monotonic() - plant_simulator.DEAD_PEER_ACK_WAIT_S
        assert sim.finished() and never.asked == 2
        healthy = PlantSimulatorNode(context=context)
        try:
            healthy._js_pub = healthy._true_pub = _NeverAcked()
            healthy._coupling_pub = None
            healthy.done = True
            # A lagging recorder, every peer alive: a second is no reason to give up.
            healthy._done_at = time.monotonic() - 1.0
            assert not healthy.finished()
        finally:
            healthy.destroy_node()
    finally:
        sim.destroy_node()


class _Acked(_NeverAcked):
    """The recorder's publisher: every sample acknowledged."""

    def wait_for_all_acked(self, timeout):
        self.asked += 1
        return True

    def get_subscription_count(self):
        return 1


def test_finished_at_once_when_the_recorder_has_everything_and_a_peer_is_dead(context):
    sim = PlantSimulatorNode(context=context, parameter_overrides=[
        Parameter('wait_for_truth_subscribers', value=1)])
    try:
        sim._js_pub, sim._true_pub = _NeverAcked(), _Acked()  # the dead controller's topic
        sim._coupling_pub = None
        sim.done = True
        sim._done_at = time.monotonic()
        sim.input.alive[1] = True
        assert not sim.finished()  # every peer alive: the controllers are owed theirs too
        sim.input.alive[1] = False  # before the bound (DEAD_PEER_ACK_WAIT_S) is up
        assert sim.finished()  # joint2's controller is gone; the recorder has it all
    finally:
        sim.destroy_node()
    unrecorded = PlantSimulatorNode(context=context)  # no recorder to ask
    try:
        unrecorded._js_pub, unrecorded._true_pub = _NeverAcked(), _Acked()
        unrecorded._coupling_pub = None
        unrecorded.done = True
        unrecorded._done_at = time.monotonic()
        unrecorded.input.alive[1] = False
        assert not unrecorded.finished()
    finally:
        unrecorded.destroy_node()


# -- the real-time drive watchdog --------------------------------------------------------

class _Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def test_watchdog_notices_start_and_return_once_each():
    clock = _Clock()
    log = DriveWatchdogLog(['joint1', 'joint2'], timeout_samples=5, clock=clock)
    commanded = [True, True]
    assert log.update(0, [False, False], commanded) == []
    clock.now = 0.1
    (start,) = log.update(1, [False, True], commanded)
    assert start.startswith('joint2: no command within 5 samples at sample 1') and \
        'zero effort until commands return' in start
    for k in range(2, 50):  # still zeroed: nothing more
        clock.now += 0.1
        assert log.update(k, [False, True], commanded) == []
    (back,) = log.update(50, [False, False], commanded)
    assert back == ('joint2: commands again at sample 50; the drive watchdog had applied '
                    'zero effort for 49 samples')


def test_watchdog_notices_are_throttled_and_end_on_the_current_state():
    clock = _Clock()
    log = DriveWatchdogLog(['joint1'], timeout_samples=5, min_interval=1.0, clock=clock)
    notices = []
    for k in range(40):  # flapping every sample, 10 samples per 0.1 s
        clock.now = k * 0.01
        notices += log.update(k, [k % 2 == 1], [True])
    assert len(notices) == 1 and 'no command' in notices[0]  # the first start only
    clock.now = 1.5
    (latest,) = log.update(40, [False], [True])
    assert latest.startswith('joint1: commands again at sample 40') and \
        '(and 19 shorter stretches since the last notice)' in latest
    assert log.update(41, [False], [True]) == []


def test_watchdog_says_nothing_before_the_first_command():
    log = DriveWatchdogLog(['joint1'], timeout_samples=5, clock=_Clock())
    assert all(log.update(k, [True], [False]) == [] for k in range(10))
