"""Bag replay: the player, live evaluation, and measurements replayed through a law."""

import json
import time

import numpy as np
from numpy.testing import assert_allclose
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

import bag_fixtures as bf
from flexarm_control import cli
from flexarm_control.evaluation.bag_source import open_bag
from flexarm_control.evaluation.errors import BagError
from flexarm_control.evaluation.law_replay import replay_law
from flexarm_control.evaluation.pipeline import evaluate_bag
from flexarm_control.evaluation.playback import open_playback, recorded_qos
from flexarm_control.evaluation.recording import read_recording
from flexarm_control.evaluation.streaming_metrics import StreamingEvaluator
from flexarm_control.experiments.runner import resolved_parameters, run_plain_loop
from flexarm_control.ros_interface.wire_format import decode_joint_state
from flexarm_control.timing import stamp_to_ns
from project_bags import _flat, write_project_bag
from replay_helpers import LAW_EXPERIMENTS, short_experiment

KEYS = ('max', 'rms', 'ei', 'mean', 'std')


@pytest.fixture(scope='module')
def law_bags(tmp_path_factory):
    """One short plain-loop run per law, written as the recorder writes a run."""
    out = tmp_path_factory.mktemp('laws')
    bags = {}
    for law, name in LAW_EXPERIMENTS.items():
        experiment = short_experiment(name)
        recording = run_plain_loop(experiment)
        bags[law] = (write_project_bag(out / law, recording,
                                       parameters=resolved_parameters(experiment)),
                     experiment, recording)
    return bags


# -- open loop: a law on recorded measurements --------------------------------------------

@pytest.mark.parametrize('law', list(LAW_EXPERIMENTS))
def test_replay_through_the_recording_law_gives_its_commands_exactly(law_bags, law):
    bag, _, recording = law_bags[law]
    result = replay_law(bag, list(recording.joint_names))
    commanded = []
    for joint, replay in result.joints.items():
        summary = replay.summary()
        assert replay.controller_type == law
        assert summary['parameters_from'].startswith('bag')
        assert summary['compared'] == recording.samples, summary
        assert summary['max_abs_command_difference'] == 0.0
        commanded.append(summary['max_abs_recorded_command'])
    assert max(commanded) > 0.0  # the law did command something


def test_replay_through_other_gains_or_law_differs(law_bags, tmp_path):
    # The comparison can fail: other gains, or another law, command something else.
    bag, experiment, recording = law_bags['dic']
    params = resolved_parameters(experiment)
    node = next(n for n, p in params.items() if p.get('joint_name') == 'joint1')
    gains = dict(params[node]['gains'])
    first = sorted(gains)[0]
    gains[first] = float(gains[first]) * 1.5
    import yaml
    path = tmp_path / 'gains.yaml'
    path.write_text(yaml.safe_dump({node: {'ros__parameters': {'gains': gains}}}))
    changed = replay_law(bag, ['joint1'], params_file=str(path)).joints['joint1'].summary()
    assert changed['max_abs_command_difference'] > 0.0
    other = replay_law(bag, ['joint1'], controller='cascaded_pid')
    summary = other.joints['joint1'].summary()
    assert summary['parameters_from'] == 'defaults'
    assert np.isfinite(summary['rms_command_difference'])
    assert summary['max_abs_command_difference'] > 0.0
    assert any('default gains' in n for n in other.notices)


def test_replay_command_writes_json_and_plot(law_bags, tmp_path, capsys):
    bag, _, _ = law_bags['two_stage_gpi']
    target = tmp_path / 'replay.json'
    assert cli.main(['replay', str(bag), '--joint', 'arm', '--json', str(target)]) == 0
    data = json.loads(target.read_text())
    assert data['joints']['arm']['max_abs_command_difference'] == 0.0
    assert data['joints']['arm']['controller_type'] == 'two_stage_gpi'
    assert (tmp_path / 'replay.png').stat().st_size > 1000
    assert 'arm' in capsys.readouterr().out


@pytest.mark.parametrize('argv, message', [
    (['replay', '{missing}', '--joint', 'joint1'], 'does not exist'),
    (['replay', '{bag}', '--joint', 'elbow'], "joint 'elbow'"),
    (['replay', '{bag}', '--joint', 'joint1', '--controller', 'nope'], '--controller'),
    (['play', '{missing}'], 'does not exist'),
    (['play', '{bag}', '--topics', '/nope'], 'no topic /nope'),
    (['play', '{truncated}'], 'truncated'),
])
def test_bad_input_is_one_line(law_bags, tmp_path, capsys, argv, message):
    bag = law_bags['cascaded_pid'][0]
    data = (bag / 'cascaded_pid.mcap').read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:20])
    names = {'missing': tmp_path / 'none', 'bag': bag, 'truncated': cut}
    assert cli.main([a.format(**names) for a in argv]) == 1
    err = capsys.readouterr().err.strip()
    assert message in err and '\n' not in err and 'Traceback' not in err


def test_replay_without_recorded_parameters_needs_a_controller(tmp_path):
    recording = run_plain_loop(short_experiment('flywheel-tarokh-circle-coupled', 0.1))
    bag = write_project_bag(tmp_path / 'bag', recording)
    with pytest.raises(BagError, match='--controller'):
        replay_law(bag, ['joint1'])


# -- the reader's player side ---------------------------------------------------------------

def test_ordered_batches_merge_every_topic_in_receive_order(law_bags):
    bag = law_bags['two_stage_gpi'][0]
    with open_bag(bag) as source:
        names = sorted(source.topics)
        times = np.concatenate([t for t, _, _ in source.ordered_batches(names)])
        total = sum(source.topics[n].count for n in names)
    assert times.size == total
    assert np.all(np.diff(times) >= 0)


def test_recorded_qos_is_combined_as_ros2_bag_play_does():
    reliable_latched = ('- history: 1\n  depth: 1\n  reliability: 1\n  durability: 1\n'
                        '  deadline: {sec: 0, nsec: 0}\n  lifespan: {sec: 0, nsec: 0}\n'
                        '  liveliness: 1\n  liveliness_lease_duration: {sec: 0, nsec: 0}\n'
                        '  avoid_ros_namespace_conventions: false\n')
    best_effort = reliable_latched.replace('reliability: 1', 'reliability: 2').replace(
        'durability: 1', 'durability: 2').replace('depth: 1', 'depth: 7')
    assert recorded_qos([reliable_latched]) == recorded_qos([reliable_latched])
    got = recorded_qos([reliable_latched])
    assert (got.reliable, got.transient_local, got.depth, got.source) == (True, True, 1, 'bag')
    mixed = recorded_qos([reliable_latched, best_effort])
    assert (mixed.reliable, mixed.transient_local, mixed.depth) == (False, False, 7)
    assert recorded_qos([], latched=True).transient_local


def test_player_reads_the_qos_a_bag_records(tmp_path):
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.metadata import parse_qos
    from flexarm_control.evaluation.typestore import flexarm_typestore
    store = flexarm_typestore()
    offered = parse_qos([{'history': 1, 'depth': 1, 'reliability': 2, 'durability': 1,
                          'deadline': {'sec': 0, 'nsec': 0},
                          'lifespan': {'sec': 0, 'nsec': 0}, 'liveliness': 1,
                          'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
                          'avoid_ros_namespace_conventions': False}])
    for storage in ('mcap', 'sqlite3'):
        from rosbags.rosbag2 import StoragePlugin
        path = tmp_path / storage
        with Writer(path, version=9, storage_plugin=getattr(StoragePlugin,
                                                            storage.upper())) as w:
            conn = w.add_connection('/map_like', 'std_msgs/msg/String', typestore=store,
                                    offered_qos_profiles=offered)
            w.write(conn, 1, store.serialize_cdr(store.types['std_msgs/msg/String'](
                data='x'), 'std_msgs/msg/String'))
        with open_playback(path) as playback:
            (topic,) = playback.topics
            assert topic.qos.source == 'bag', storage
            assert (topic.qos.reliable, topic.qos.transient_local) == (False, True), storage


# -- streaming metrics without ROS ----------------------------------------------------------

def _feed(bag, reference='/reference_trajectory', cutoff=20.0):
    stream = StreamingEvaluator(cutoff_hz=cutoff)
    with open_bag(bag) as source:
        kind = source.topics[reference].msgtype
        decode = source.deserializer(kind)
        for _, which, payloads in source.ordered_batches([reference, '/joint_states']):
            for w, payload in zip(which.tolist(), payloads):
                if w == 0 and kind.endswith('JointTrajectory'):
                    m = decode(payload)
                    points = [(int(p.time_from_start.sec) * 10 ** 9
                               + int(p.time_from_start.nanosec), p.positions, p.velocities,
                               p.effort, p.accelerations) for p in m.points]
                    stream.add_goal(stamp_to_ns(m.header.stamp.sec, m.header.stamp.nanosec),
                                    m.joint_names, points)
                    continue
                s = decode_joint_state(payload)
                if w == 0:
                    stream.add_setpoint(stamp_to_ns(s.sec, s.nanosec), s.names, s.position)
                else:
                    stream.add_measurement(stamp_to_ns(s.sec, s.nanosec), s.names,
                                           s.position, s.effort or None)
    return stream.finish()


def _assert_equal_statistics(live, offline, joints):
    for joint in joints:
        for key in KEYS:
            assert_allclose(getattr(live.signals[joint], key),
                            getattr(offline.signals[joint], key), rtol=1e-9, atol=1e-15,
                            err_msg=f'{joint}.{key}')
        assert live.signals[joint].samples == offline.signals[joint].samples


@pytest.mark.parametrize('law', ['cascaded_pid', 'two_stage_gpi', 'ptc'])
def test_streaming_metrics_equal_the_offline_evaluation(law_bags, law):
    bag, _, recording = law_bags[law]
    offline = evaluate_bag(bag).result
    live = _feed(bag)
    _assert_equal_statistics(live, offline, recording.joint_names)
    assert 'path' not in live.signals  # offline only (needs the whole reference path)


def test_streaming_set_points_equal_the_offline_evaluation(tmp_path):
    scenario = bf.setpoint_scenario()
    path = tmp_path / 'setpoints.mcap'
    bf.write_mcap_file(path, [scenario.reference, scenario.measured])
    offline = evaluate_bag(path, reference='/position_setpoints',
                           measured='/joint_states').result
    live = _feed(path, reference='/position_setpoints')
    _assert_equal_statistics(live, offline, bf.JOINTS)


def test_causal_chattering_is_one_forward_pass_of_the_offline_filter():
    from scipy import signal as sps
    from flexarm_control.evaluation.streaming_metrics import CausalChattering
    u = np.random.default_rng(1).normal(size=3000)
    chattering = CausalChattering(20.0)
    for k, value in enumerate(u):
        chattering.add(k * 1_000_000, value)
    sos = sps.butter(2, 20.0, btype='highpass', fs=1000.0, output='sos')
    assert_allclose(chattering.value(), np.mean(np.abs(sps.sosfilt(sos, u))), rtol=1e-12)


def test_causal_chattering_differs_from_zero_phase_by_a_bounded_amount(law_bags):
    # The live index filters forward only (order 2, not an effective 4, plus a start-up
    # transient): the same order of magnitude as offline, not the same number.
    bag, _, _ = law_bags['cascaded_pid']
    offline = evaluate_bag(bag).result.chattering
    live = _feed(bag).chattering
    for joint, value in offline.items():
        assert value > 0
        ratio = live[joint] / value
        print(f'chattering {joint}: live {live[joint]:.6g}, offline {value:.6g} '
              f'(live / offline {ratio:.3f})')
        assert 0.5 < ratio < 2.0


# -- through ROS ------------------------------------------------------------------------------

def _spin_until(executor, done, timeout):
    deadline = time.monotonic() + timeout
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
    return done()


def _player(ctx, bag, **params):
    from flexarm_control.nodes.bag_player import BagPlayerNode
    overrides = [Parameter('bag_path', value=str(bag)), Parameter('start_delay', value=0.3)]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return BagPlayerNode(context=ctx, parameter_overrides=overrides)


def _live_evaluator(ctx, **params):
    from flexarm_control.nodes.evaluator import Evaluator
    overrides = [Parameter('mode', value='live'), Parameter('idle_timeout', value=1.0)]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return Evaluator(context=ctx, parameter_overrides=overrides)


def _close(executor, nodes):
    for node in nodes:
        if hasattr(node, 'close'):
            node.close()
        executor.remove_node(node)
        node.destroy_node()


def test_project_bag_replayed_into_the_live_evaluator_equals_offline(
        context, law_bags, tmp_path):
    bag, _, recording = law_bags['cascaded_pid']
    report = tmp_path / 'live.json'
    evaluator = _live_evaluator(context, json=str(report))
    player = _player(context, bag, topics=['/joint_states', '/reference_trajectory'],
                     wait_for_subscribers=1, wait_topic='/joint_states')
    executor = SingleThreadedExecutor(context=context)
    for node in (evaluator, player):
        executor.add_node(node)
    try:
        assert _spin_until(executor, evaluator.finished, 25.0), 'live evaluation did not end'
        live = evaluator.live.result
        offline = evaluate_bag(bag).result
        _assert_equal_statistics(live, offline, recording.joint_names)
        assert evaluator.live.lost_estimate == 0
        assert evaluator.metrics.source == 'live'
        assert list(evaluator.metrics.signal_names) == list(recording.joint_names)
        written = json.loads(report.read_text())
        assert_allclose(written['joint1']['rms'], offline.signals['joint1'].rms, rtol=1e-9)
    finally:
        _close(executor, [player, evaluator])


def test_third_party_bag_replays_and_evaluates_live(context, tmp_path):
    # Written by the mcap library (not rosbags, not this project's recorder).
    scenario = bf.setpoint_scenario(samples=400)
    path = tmp_path / 'third_party.mcap'
    bf.write_mcap_file(path, [scenario.reference, scenario.measured])
    evaluator = _live_evaluator(context, reference='/position_setpoints',
                                measured='/joint_states')
    player = _player(context, path, wait_for_subscribers=1, wait_topic='/joint_states',
                     rate=2.0)
    executor = SingleThreadedExecutor(context=context)
    for node in (evaluator, player):
        executor.add_node(node)
    try:
        assert _spin_until(executor, evaluator.finished, 25.0), 'live evaluation did not end'
        offline = evaluate_bag(path, reference='/position_setpoints',
                               measured='/joint_states').result
        _assert_equal_statistics(evaluator.live.result, offline, bf.JOINTS)
    finally:
        _close(executor, [player, evaluator])


@pytest.mark.parametrize('rate', [1.0, 10.0])
def test_player_follows_the_recorded_timing(context, law_bags, rate):
    from sensor_msgs.msg import JointState
    from flexarm_control.ros_interface import qos
    bag, _, recording = law_bags['ptc']
    arrivals = []
    listener = rclpy.create_node('listener', context=context)
    listener.create_subscription(JointState, '/joint_states',
                                 lambda m: arrivals.append((time.monotonic(), stamp_to_ns(
                                     m.header.stamp.sec, m.header.stamp.nanosec))),
                                 qos.LOCKSTEP_DATA)
    player = _player(context, bag, topics=['/joint_states'], rate=rate,
                     wait_for_subscribers=1)
    executor = SingleThreadedExecutor(context=context)
    for node in (listener, player):
        executor.add_node(node)
    try:
        assert _spin_until(executor, lambda: player.finished() and len(arrivals) >= len(
            recording.times), 30.0)
        stamps = [s for _, s in arrivals]
        assert stamps == sorted(stamps) and len(stamps) == recording.samples
        with open_bag(bag) as source:
            log = source.read('/joint_states').log_time
        due = (log - log[0]) * 1e-9 / rate
        arrived = np.array([a for a, _ in arrivals]) - arrivals[0][0]
        error = arrived - due
        stats = player.timing.summary()
        print(f'rate {rate:g}: arrival - due: median {np.median(error) * 1e3:.3f} ms, '
              f'max {error.max() * 1e3:.3f} ms; player publish - due: mean '
              f'{stats["mean_error_s"] * 1e3:.3f} ms, max late {stats["max_late_s"] * 1e3:.3f} '
              'ms')
        # Holds under any load: a message is never published before it is due, so the
        # playback never takes less time than the bag (divided by the rate).
        assert stats['max_early_s'] == 0.0
        assert arrived[-1] >= due[-1] - 2e-3
    finally:
        _close(executor, [player, listener])


def test_player_at_an_unlimited_rate_loses_nothing_and_keeps_the_recorded_order(
        context, law_bags):
    # Rate 0 takes the publish-only loop: every message of every topic, byte for byte, in
    # the order the bag holds them (keep-all, reliable), and the rate it reached is known.
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory
    from flexarm_control.ros_interface import qos
    bag, _, _ = law_bags['cascaded_pid']
    topics = {'/joint_states': JointState, '/reference_trajectory': JointTrajectory}
    with open_bag(bag) as source:
        expected = {name: [bytes(source.read(name).payload(k))
                           for k in range(len(source.read(name)))] for name in topics}
    received = {name: [] for name in topics}
    listener = rclpy.create_node('listener', context=context)
    for name, cls in topics.items():
        listener.create_subscription(
            cls, name, received[name].append,
            qos.LOCKSTEP_DATA if name == '/joint_states' else qos.REFERENCE, raw=True)
    player = _player(context, bag, topics=list(topics), rate=0.0, wait_for_subscribers=1,
                     wait_topic='/joint_states')
    executor = SingleThreadedExecutor(context=context)
    for node in (listener, player):
        executor.add_node(node)
    try:
        assert _spin_until(executor, lambda: player.finished() and all(
            len(received[n]) >= len(expected[n]) for n in topics), 30.0)
        for name in topics:
            assert received[name] == expected[name], name
        assert player.published == sum(len(v) for v in expected.values())
        assert player.acknowledged_seconds >= player.play_seconds > 0
    finally:
        _close(executor, [player, listener])


def test_clock_from_the_bag_drives_a_use_sim_time_node(context, law_bags):
    from rosgraph_msgs.msg import Clock as ClockMsg
    bag, _, _ = law_bags['pi']
    sim = rclpy.create_node('sim_time_user', context=context, parameter_overrides=[
        Parameter('use_sim_time', value=True)])
    seen = []
    sim.create_subscription(ClockMsg, '/clock', lambda m: seen.append(m), 10)
    player = _player(context, bag, topics=['/joint_states'], publish_clock=True, rate=4.0,
                     linger=1.0)
    executor = SingleThreadedExecutor(context=context)
    for node in (sim, player):
        executor.add_node(node)
    try:
        with open_bag(bag) as source:
            log = source.read('/joint_states').log_time
        last = int(log[-1])
        assert _spin_until(executor, lambda: sim.get_clock().now().nanoseconds == last, 20.0)
        values = [stamp_to_ns(m.clock.sec, m.clock.nanosec) for m in seen]
        assert values == sorted(values) and values[0] >= int(log[0])
    finally:
        _close(executor, [player, sim])


@pytest.mark.parametrize('law', list(LAW_EXPERIMENTS))
def test_replay_through_ros_reproduces_the_recorded_commands(context, law_bags, tmp_path,
                                                             law):
    # bag_player -> joint_controller (one per joint) -> bag_recorder, in lockstep with the
    # bag's samples: the controllers command exactly what the recording says.
    from flexarm_control.nodes.bag_recorder import BagRecorderNode
    from flexarm_control.nodes.joint_controller import JointControllerNode
    from flexarm_control.experiments.runner import SIMULATOR_NODE
    bag, experiment, recording = law_bags[law]
    params = {n: p for n, p in resolved_parameters(experiment).items() if n != SIMULATOR_NODE}
    controllers = [JointControllerNode(node_name=node, context=context, parameter_overrides=[
        Parameter(k, value=v) for k, v in _flat(p).items()]) for node, p in params.items()]
    out = tmp_path / 'replayed'
    topics = ['/joint_states', '/joint_commands']
    recorder = BagRecorderNode(context=context, parameter_overrides=[
        Parameter('bag_path', value=str(out)), Parameter('topics', value=topics),
        Parameter('types', value=['sensor_msgs/msg/JointState',
                                  'flexarm_msgs/msg/JointCommand']),
        Parameter('expected_publishers', value=[1, len(controllers)]),
        Parameter('expected_messages', value=[recording.samples,
                                              recording.samples * len(controllers)])])
    played = ['/joint_states', '/reference_trajectory']
    if recording.coupling_torque is not None:
        played.append('/coupling_torque')
    player = _player(context, bag, topics=played, rate=0.0, lockstep_topic='/joint_states',
                     lockstep_replies=len(controllers), wait_for_subscribers=len(controllers) + 1,
                     start_after='/bag_recorder/ready')
    executor = SingleThreadedExecutor(context=context)
    nodes = controllers + [recorder, player]
    for node in nodes:
        executor.add_node(node)
    try:
        assert _spin_until(executor, lambda: player.finished() and recorder.finished(), 25.0)
        assert player.missing_replies == 0
        recorder.close()
        replayed = read_recording(out)
        assert replayed.samples == recording.samples
        assert np.array_equal(replayed.command, recording.command)
    finally:
        _close(executor, nodes)
