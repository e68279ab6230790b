"""
Replay throughput: the bag player at an unlimited rate, the reader, the live evaluator.

Writes a 1 kHz JointState bag (6 joints, 30 s by default, plus one reference
trajectory), then measures in the same run:

* the offline reader: ``BagSource.ordered_batches`` over every topic (messages/s), the
  player's read path (``Playback.messages``: one Python step per message) and the full
  offline evaluation (``evaluate_bag``);
* the streaming core alone (no ROS, decoding included): the batches the live evaluator
  scores (``decode_joint_states`` + ``StreamingEvaluator.add_measurements``, 500 at a
  time) and, for comparison, one message at a time (``add_measurement``);
* a bare rclpy publish loop of the bag's raw JointStates into a subscriber (own
  process) that only counts them: the ceiling of publishing through DDS on this machine
  now, until every message was acknowledged;
* ``bag_player`` at rate 0 (as fast as possible, lossless: keep-all, reliable) in this
  process into a live ``evaluator`` in its own process: messages/s from the first publish
  until every message was acknowledged, and the messages/s the live evaluator took (first
  to last measurement); its final statistics are compared with the offline evaluation.

Run in the environment: ``python benchmarks/replay_throughput.py [--seconds 30]
[--json F]``; ``--json`` writes ``player_msgs_per_s``, ``live_evaluator_msgs_per_s``,
``streaming_core_msgs_per_s``, ``reader_msgs_per_s`` and the other figures.
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _report import add_json_option, print_table, write_json  # noqa: E402

#: Measurements the live evaluator scores together (its batch_size default).
BATCH = 500


def write_bag(path, seconds, joints=6):
    from rosbags.rosbag2 import Writer
    from flexarm_control.evaluation.typestore import flexarm_typestore
    store = flexarm_typestore()
    t = store.types
    names = [f'j{i}' for i in range(joints)]
    n = int(seconds * 1000)
    with Writer(path, version=9) as writer:
        ref = writer.add_connection('/reference_trajectory',
                                    'trajectory_msgs/msg/JointTrajectory', typestore=store)
        js = writer.add_connection('/joint_states', 'sensor_msgs/msg/JointState',
                                   typestore=store)
        points = [t['trajectory_msgs/msg/JointTrajectoryPoint'](
            positions=np.sin(np.arange(joints) + k * 0.1), velocities=np.zeros(joints),
            accelerations=np.zeros(joints), effort=np.zeros(0),
            time_from_start=t['builtin_interfaces/msg/Duration'](
                sec=k // 10, nanosec=(k % 10) * 10 ** 8))
            for k in range(int(seconds * 10) + 1)]
        header = t['std_msgs/msg/Header'](stamp=t['builtin_interfaces/msg/Time'](
            sec=0, nanosec=0), frame_id='')
        writer.write(ref, 1, store.serialize_cdr(t['trajectory_msgs/msg/JointTrajectory'](
            header=header, joint_names=names, points=points),
            'trajectory_msgs/msg/JointTrajectory'))
        for k in range(n):
            stamp = t['builtin_interfaces/msg/Time'](sec=k // 1000, nanosec=(k % 1000) * 10 ** 6)
            msg = t['sensor_msgs/msg/JointState'](
                header=t['std_msgs/msg/Header'](stamp=stamp, frame_id=''), name=names,
                position=np.sin(np.arange(joints) + k * 1e-3) + 1e-4,
                velocity=np.zeros(joints), effort=np.cos(np.arange(joints) + k * 1e-2))
            writer.write(js, 1_000_000 + k * 1_000_000, store.serialize_cdr(
                msg, 'sensor_msgs/msg/JointState'))
    return n + 1


def _goal_points(message):
    return [(int(p.time_from_start.sec) * 10 ** 9 + int(p.time_from_start.nanosec),
             p.positions, p.velocities, p.effort, p.accelerations) for p in message.points]


def streaming_core(bag, batched):
    """Return messages/s of the streaming core fed the bag (decoding included)."""
    from flexarm_control.evaluation.bag_source import open_bag
    from flexarm_control.evaluation.joint_state_batch import decode_joint_states
    from flexarm_control.evaluation.streaming_metrics import StreamingEvaluator
    from flexarm_control.ros_interface.wire_format import decode_joint_state
    from flexarm_control.timing import stamp_to_ns
    stream = StreamingEvaluator()
    with open_bag(bag) as source:
        decode = source.deserializer('trajectory_msgs/msg/JointTrajectory')
        batches = list(source.ordered_batches(['/reference_trajectory', '/joint_states']))
    total = sum(t.size for t, _, _ in batches)
    pending = []

    def flush():
        for run in decode_joint_states(pending):
            stream.add_measurements(run.stamps_ns, run.names, run.position,
                                    run.effort if run.effort.shape[1] else None)
        pending.clear()

    t0 = time.perf_counter()
    for _, which, payloads in batches:
        for w, payload in zip(which.tolist(), payloads):
            if w == 0:
                flush()
                goal = decode(payload)
                stream.add_goal(0, goal.joint_names, _goal_points(goal))
            elif batched:
                pending.append(payload)
                if len(pending) >= BATCH:
                    flush()
            else:
                s = decode_joint_state(payload)
                stream.add_measurement(stamp_to_ns(s.sec, s.nanosec), s.names, s.position,
                                       s.effort)
    flush()
    stream.finish()
    return total / (time.perf_counter() - t0)


# A subscriber that only counts (EventsExecutor, raw): the ceiling a publisher meets.
_SINK = """
import sys, rclpy
from sensor_msgs.msg import JointState
from flexarm_control.ros_interface import qos
from flexarm_control.ros_interface.node_main import make_executor
rclpy.init()
node = rclpy.create_node('replay_bench_sink')
count = [0]
def take(data):
    count[0] += 1
node.create_subscription(JointState, '/joint_states', take, qos.LOCKSTEP_DATA, raw=True)
executor = make_executor('events')
executor.add_node(node)
while count[0] < int(sys.argv[1]):
    executor.spin_once(timeout_sec=0.1)
"""


def publish_ceiling(bag):
    """Return messages/s of a bare rclpy publish loop (raw) into a counting subscriber."""
    import rclpy
    from rclpy.duration import Duration
    from sensor_msgs.msg import JointState
    from flexarm_control.evaluation.playback import open_playback
    from flexarm_control.experiments.domains import hold_domain_id
    from flexarm_control.ros_interface import qos
    with open_playback(bag, ['/joint_states']) as playback:
        payloads = [payload for _, _, payload in playback.messages()]
    domain = hold_domain_id()
    sink = subprocess.Popen([sys.executable, '-c', _SINK, str(len(payloads))],
                            env=dict(os.environ, ROS_DOMAIN_ID=str(domain)))
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        node = rclpy.create_node('replay_bench_publisher', context=ctx)
        publisher = node.create_publisher(JointState, '/joint_states', qos.LOCKSTEP_DATA)
        while publisher.get_subscription_count() < 1:
            time.sleep(0.01)
        time.sleep(0.5)
        t0 = time.perf_counter()
        for payload in payloads:
            while True:
                try:
                    publisher.publish(payload)
                    break
                except Exception:  # noqa: B902 - history full: the sink lags, retry
                    continue
        publisher.wait_for_all_acked(Duration(seconds=120))
        rate = len(payloads) / (time.perf_counter() - t0)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
        sink.wait(timeout=120)
    return rate


def live_replay(bag, total):
    """Play the bag (this process) into a live evaluator (its own process)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from flexarm_control.evaluation.results import load_results
    from flexarm_control.experiments.domains import hold_domain_id
    from flexarm_control.nodes.bag_player import BagPlayerNode
    domain = hold_domain_id()
    results = os.path.join(os.path.dirname(bag), 'live.json')
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    live_proc = subprocess.Popen(
        [sys.executable, '-m', 'flexarm_control.nodes.evaluator', '--ros-args', '-p',
         'mode:=live', '-p', 'idle_timeout:=2.0', '-p', 'metrics_rate:=0.0', '-p',
         f'save_results:={results}'], env=env, stdout=subprocess.DEVNULL,
        stderr=open(os.environ.get('REPLAY_BENCH_LOG', os.devnull), 'w'))
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        player = BagPlayerNode(context=ctx, parameter_overrides=[
            Parameter('bag_path', value=bag), Parameter('rate', value=0.0),
            Parameter('wait_for_subscribers', value=1),
            Parameter('wait_topic', value='/joint_states')])
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(player)
        while not player.finished():
            executor.spin_once(timeout_sec=0.05)
        figures = {'player_msgs_per_s': player.published / player.acknowledged_seconds,
                   'player_publish_loop_msgs_per_s': player.published / player.play_seconds,
                   'player_retried_publishes': sum(p.failures
                                                   for p in player._topic_publishers)}
        player.close()
        player.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
        live_proc.wait(timeout=600)
    record = load_results(results)
    settings = record.get('settings', {})
    received = int(settings.get('measurements', 0))
    figures['live_evaluator_msgs_per_s'] = received / max(
        float(settings.get('arrival_seconds', 0.0)), 1e-9)
    figures['live_measurements_not_received'] = total - 1 - received
    return figures, record


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=30.0)
    add_json_option(parser)
    args = parser.parse_args()
    from flexarm_control.evaluation.bag_source import open_bag
    from flexarm_control.evaluation.pipeline import evaluate_bag
    from flexarm_control.evaluation.playback import open_playback
    with tempfile.TemporaryDirectory() as tmp:
        bag = os.path.join(tmp, 'bag')
        total = write_bag(bag, args.seconds)
        names = ['/joint_states', '/reference_trajectory']
        t0 = time.perf_counter()
        with open_bag(bag) as source:
            count = sum(t.size for t, _, _ in source.ordered_batches(names))
        figures = {'messages': total, 'reader_msgs_per_s': count / (time.perf_counter() - t0)}
        t0 = time.perf_counter()
        with open_playback(bag) as playback:
            count = sum(1 for _ in playback.messages())
        figures['playback_read_msgs_per_s'] = count / (time.perf_counter() - t0)
        t0 = time.perf_counter()
        offline = evaluate_bag(bag, kinematics='none').result
        figures['offline_evaluation_msgs_per_s'] = total / (time.perf_counter() - t0)
        figures['streaming_core_msgs_per_s'] = streaming_core(bag, batched=True)
        figures['streaming_core_per_message_msgs_per_s'] = streaming_core(bag, batched=False)
        figures['publish_ceiling_msgs_per_s'] = publish_ceiling(bag)
        live, record = live_replay(bag, total)
        figures.update(live)
        differences = [abs(record['signals'][joint][key] - getattr(stats, key))
                       / max(abs(getattr(stats, key)), 1e-300)
                       for joint, stats in offline.signals.items()
                       for key in ('max', 'rms', 'ei', 'mean', 'std')]
        figures['live_vs_offline_max_relative_difference'] = max(differences)
    print(f'bag: {total} messages (1 kHz JointState, 6 joints, {args.seconds:g} s)\n')
    f = figures
    print_table(('path', 'messages/s', 'note'), [
        ('offline reader (ordered_batches, every topic)', f'{f["reader_msgs_per_s"]:,.0f}',
         'baseline'),
        ('player read path (Playback.messages)', f'{f["playback_read_msgs_per_s"]:,.0f}', ''),
        ('offline evaluation (evaluate_bag)', f'{f["offline_evaluation_msgs_per_s"]:,.0f}', ''),
        ('streaming core, batches of 500 (no ROS)', f'{f["streaming_core_msgs_per_s"]:,.0f}',
         'decoding included'),
        ('streaming core, one message at a time',
         f'{f["streaming_core_per_message_msgs_per_s"]:,.0f}', 'decoding included'),
        ('bare rclpy publish loop (raw) into a counting subscriber',
         f'{f["publish_ceiling_msgs_per_s"]:,.0f}', 'the transport\'s ceiling, this run'),
        ('bag_player, rate unlimited, until acknowledged', f'{f["player_msgs_per_s"]:,.0f}',
         f'publish loop alone {f["player_publish_loop_msgs_per_s"]:,.0f}; '
         f'{f["player_retried_publishes"]} publishes retried (history full)'),
        ('live evaluator (own process), fed by the player',
         f'{f["live_evaluator_msgs_per_s"]:,.0f}',
         f'{f["live_measurements_not_received"]} of {total - 1} not received; statistics '
         f'vs offline: max relative difference '
         f'{f["live_vs_offline_max_relative_difference"]:.1e}'),
    ])
    write_json(args.json, figures)


if __name__ == '__main__':
    main()
