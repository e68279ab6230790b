"""
Benchmark: what the executor and the message form cost, two nodes in one process.

A 2-joint sensor_msgs/JointState goes back and forth between two nodes of one process
(one echoes every ping as a pong), 5,000 round trips per case, all cases in the same run:

* executor: ``rclpy.executors.SingleThreadedExecutor`` or
  ``rclpy.experimental.EventsExecutor`` (driven by ``spin_once(timeout_sec=...)``, as
  flexarm's spin loop does);
* message form: Python message objects (rclpy serializes and deserializes each one) or raw
  CDR bytes (``raw=True`` subscriptions, bytes published: what flexarm's hot path does
  with its own encoder, ``ros_interface/wire_format.py``).

Prints round trips/s, CPU per round trip and every case's ratio to the first (single,
objects), plus the per-call cost of (de)serialization and construction.

Usage: ``python benchmarks/executor_pingpong.py [--round-trips 5000] [--json F]``
"""

import argparse
import sys
import time
import timeit

from _report import add_json_option, print_table, write_json


def ping_pong(kind, raw, round_trips):
    """Return (round trips/s, CPU us per round trip) of one case."""
    import rclpy
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from flexarm_control.ros_interface import qos
    from flexarm_control.ros_interface.node_main import make_executor
    context = rclpy.context.Context()
    rclpy.init(context=context)
    try:
        a = rclpy.create_node('ping', context=context)
        b = rclpy.create_node('pong', context=context)
        profile = qos.LOCKSTEP_DATA
        ping = a.create_publisher(JointState, 'ping', profile)
        pong = b.create_publisher(JointState, 'pong', profile)
        b.create_subscription(JointState, 'ping', pong.publish, profile, raw=raw)
        got = []
        a.create_subscription(JointState, 'pong', got.append, profile, raw=raw)
        executor = make_executor(kind, context=context)
        executor.add_node(a)
        executor.add_node(b)
        while ping.get_subscription_count() == 0 or pong.get_subscription_count() == 0:
            executor.spin_once(timeout_sec=0.05)
        msg = JointState(name=['joint1', 'joint2'], position=[0.0, 0.0], velocity=[0.0, 0.0],
                         effort=[0.0, 0.0])
        data = serialize_message(msg) if raw else msg
        cpu, wall = time.process_time(), time.perf_counter()
        for _ in range(round_trips):
            ping.publish(data)
            while not got:
                executor.spin_once(timeout_sec=1.0)
            got.clear()
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        executor.shutdown()
        return round_trips / wall, cpu / round_trips * 1e6
    finally:
        rclpy.try_shutdown(context=context)


def conversion_costs(n=20000):
    """Return the per-call cost (us) of serializing, deserializing, constructing."""
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    from flexarm_control.ros_interface.wire_format import JointStateEncoder

    def make():
        return JointState(name=['joint1', 'joint2'], position=[0.0, 0.0],
                          velocity=[0.0, 0.0], effort=[0.0, 0.0])
    msg = make()
    data = serialize_message(msg)
    encoder = JointStateEncoder(['joint1', 'joint2'])
    return {
        'construct JointState': timeit.timeit(make, number=n) / n * 1e6,
        'serialize_message': timeit.timeit(lambda: serialize_message(msg), number=n) / n * 1e6,
        'deserialize_message': timeit.timeit(lambda: deserialize_message(data, JointState),
                                             number=n) / n * 1e6,
        'flexarm JointStateEncoder.encode': timeit.timeit(
            lambda: encoder.encode(1, 0, [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]),
            number=n) / n * 1e6,
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--round-trips', type=int, default=5000)
    add_json_option(parser)
    args = parser.parse_args()
    cases = []
    for kind in ('single', 'events'):
        for raw in (False, True):
            rate, cpu = ping_pong(kind, raw, args.round_trips)
            cases.append({'executor': kind, 'message': 'raw bytes' if raw else 'objects',
                          'round_trips_per_s': rate, 'cpu_us_per_round_trip': cpu})
            print(f'{kind:6s} {cases[-1]["message"]:9s}: {rate:8.0f} round trips/s, '
                  f'{cpu:6.0f} us CPU each', flush=True)
    base = cases[0]['round_trips_per_s']
    for c in cases:
        c['ratio_to_single_objects'] = c['round_trips_per_s'] / base
    print()
    print_table(('executor', 'message', 'round trips/s', 'CPU us / round trip', 'ratio'),
                ((c['executor'], c['message'], f"{c['round_trips_per_s']:.0f}",
                  f"{c['cpu_us_per_round_trip']:.0f}", f"{c['ratio_to_single_objects']:.2f}")
                 for c in cases))
    costs = conversion_costs()
    print()
    print_table(('per call', 'us'), ((name, f'{us:.1f}') for name, us in costs.items()))
    write_json(args.json, {'round_trips': args.round_trips, 'cases': cases,
                           'conversion_us': costs})
    return 0


if __name__ == '__main__':
    sys.exit(main())
