"""
Benchmark: the latency the command_mux adds between the controllers and a group controller.

Both measured in the same run, each peer in its own process, real-time QoS:

* baseline: a relay process that takes each 2-joint set of JointCommands and answers with
  one Float64MultiArray as soon as both are in (a minimal hand-written mux on the same
  executor loop: no checks, no watchdog, no bookkeeping);
* command_mux: the real node, in its own process, doing the same with its checks.

A client publishes the two joints' commands of a stamp, waits for the array, and sends
the next stamp. Reports p50/p99 round trips of both and the difference (what the node's
checks and bookkeeping cost on the path).

Usage: ``python benchmarks/mux_latency.py [--round-trips 3000] [--json F]``
"""

import argparse
import os
import subprocess
import sys
import time

from _report import add_json_option, parse_args_or_run_peer, print_table, write_json
import numpy as np

JOINTS = ('joint1', 'joint2')


def relay_main():
    """The baseline peer: two JointCommands in, one Float64MultiArray out."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from flexarm_control.ros_interface import qos
    from flexarm_control.ros_interface.node_main import spin_nodes
    from flexarm_control.ros_interface.wire_format import (
        decode_joint_command, encode_float64_multi_array)
    from flexarm_msgs.msg import JointCommand
    from std_msgs.msg import Float64MultiArray
    rclpy.init()
    node = rclpy.create_node('relay')
    pub = node.create_publisher(Float64MultiArray, 'effort_controller/commands',
                                qos.REALTIME_DATA)
    got = {}

    def on_command(data):
        msg = decode_joint_command(data)
        got[msg.joint_name] = msg.effort
        if len(got) == len(JOINTS):
            pub.publish(encode_float64_multi_array([got[j] for j in JOINTS]))
            got.clear()
    node.create_subscription(JointCommand, 'joint_commands', on_command,
                             qos.REALTIME_FAN_IN, raw=True)
    try:
        spin_nodes([node])  # the executor loop every flexarm node runs
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def measure(peer_cmd, round_trips, env):
    """Start the peer, run the client; return the round-trip times, s."""
    import rclpy
    from flexarm_control.ros_interface import qos
    from flexarm_control.ros_interface.node_main import make_executor
    from flexarm_control.ros_interface.wire_format import encode_joint_command
    from flexarm_msgs.msg import JointCommand
    from std_msgs.msg import Float64MultiArray
    peer = subprocess.Popen(peer_cmd, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=int(env['ROS_DOMAIN_ID']))
    node = rclpy.create_node('client', context=context)
    executor = make_executor('events', context=context)
    executor.add_node(node)
    got = []
    node.create_subscription(Float64MultiArray, 'effort_controller/commands', got.append,
                             qos.REALTIME_FAN_IN, raw=True)
    pub = node.create_publisher(JointCommand, 'joint_commands', qos.REALTIME_FAN_IN)
    try:
        end = time.monotonic() + 60.0
        while (pub.get_subscription_count() == 0 or
               node.count_publishers('effort_controller/commands') == 0) \
                and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        time.sleep(1.0)
        rtt = np.empty(round_trips)
        for k in range(round_trips):
            t0 = time.perf_counter()
            for j in JOINTS:
                pub.publish(encode_joint_command(0, 0, j, 0.5, 0, (k + 1) * 1000))
            while not got:
                executor.spin_once(timeout_sec=1.0)
            got.clear()
            rtt[k] = time.perf_counter() - t0
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        peer.terminate()
        peer.wait(10)
    return rtt


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--round-trips', type=int, default=3000)
    add_json_option(parser)
    args = parse_args_or_run_peer(parser, '--relay', relay_main)
    from flexarm_control.experiments.domains import hold_domain_id
    env = dict(os.environ, ROS_DOMAIN_ID=str(hold_domain_id()))
    results = {}
    for name, cmd in (
            ('baseline relay', [sys.executable, __file__, '--relay']),
            ('command_mux', [sys.executable, '-m', 'flexarm_control.nodes.command_mux',
                             '--ros-args', '-p', 'joints:=[joint1,joint2]',
                             '-p', 'timeout:=1.0'])):
        print(f'{name} ...', flush=True)
        rtt = measure(cmd, args.round_trips, env) * 1e3
        results[name] = {'p50_ms': float(np.percentile(rtt, 50)),
                         'p99_ms': float(np.percentile(rtt, 99)),
                         'round_trips_per_s': float(len(rtt) / rtt.sum() * 1e3)}
    base, mux = results['baseline relay'], results['command_mux']
    results['added_p50_ms'] = mux['p50_ms'] - base['p50_ms']
    results['added_p99_ms'] = mux['p99_ms'] - base['p99_ms']
    print()
    print_table(('path', 'round trip p50 (ms)', 'p99 (ms)', 'round trips/s'),
                ((name, f"{results[name]['p50_ms']:.3f}", f"{results[name]['p99_ms']:.3f}",
                  f"{results[name]['round_trips_per_s']:.0f}")
                 for name in ('baseline relay', 'command_mux')))
    print(f"\ncommand_mux adds {results['added_p50_ms'] * 1e3:.0f} us (p50), "
          f"{results['added_p99_ms'] * 1e3:.0f} us (p99) over the minimal relay")
    write_json(args.json, results)
    return 0


if __name__ == '__main__':
    sys.exit(main())
