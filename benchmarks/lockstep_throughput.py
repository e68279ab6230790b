"""
Benchmark: lockstep steps/s of the 2-joint rig in each process layout, vs a naive baseline.

Measured in the same run, on the same machine:

* baseline: a naive rclpy ping-pong across two processes (one publishes a 2-joint
  sensor_msgs/JointState, an echo process answers it, the first calls ``rclpy.spin_once``
  of a SingleThreadedExecutor until the answer arrives, then sends the next: one round trip
  per step, like one controller in lockstep);
* flexarm: the flagship experiment (PID on the coupled circle, 4501 samples) through the
  ROS nodes, its simulator waiting each sample for the commands of both joint controllers
  while the recorder writes every message to the bag, in each process layout:
  ``isolated`` (one process per node), ``controllers`` (the two controllers share one),
  ``shared`` (all nodes in one process and executor).

Reports steps/s, the process CPU per step and the ratio to the baseline for each layout.

Usage: ``python benchmarks/lockstep_throughput.py [--layouts shared isolated]
[--round-trips 3000] [--json F] [--keep]`` (``--keep``: keep each run's folder)
"""

import argparse
import os
import subprocess
import sys
import time

from _report import (
    add_json_option, add_keep_option, parse_args_or_run_peer, print_table, run_folder,
    write_json)
import numpy as np

LAYOUTS = ('shared', 'controllers', 'isolated')


def echo_main():
    """Echo every JointState on /ping back on /pong (the baseline's peer)."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from sensor_msgs.msg import JointState
    from flexarm_control.ros_interface import qos
    rclpy.init()
    node = rclpy.create_node('pingpong_echo')
    pub = node.create_publisher(JointState, '/pong', qos.LOCKSTEP_DATA)
    node.create_subscription(JointState, '/ping', pub.publish, qos.LOCKSTEP_DATA)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def baseline(round_trips, env):
    """Run the naive ping-pong; return (round trips/s, p50 ms, p99 ms)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from flexarm_control.ros_interface import qos
    echo = subprocess.Popen([sys.executable, __file__, '--echo'], env=env)
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=int(env['ROS_DOMAIN_ID']))
    node = rclpy.create_node('pingpong_client', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    got = []
    node.create_subscription(JointState, '/pong', got.append, qos.LOCKSTEP_DATA)
    pub = node.create_publisher(JointState, '/ping', qos.LOCKSTEP_DATA)
    try:
        end = time.monotonic() + 30.0
        while (pub.get_subscription_count() == 0 or node.count_publishers('/pong') == 0) \
                and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        time.sleep(0.5)
        rtt = np.empty(round_trips)
        msg = JointState(name=['joint1', 'joint2'], position=[0.0, 0.0],
                         velocity=[0.0, 0.0], effort=[0.0, 0.0])
        t_start = time.perf_counter()
        for k in range(round_trips):
            msg.header.stamp.nanosec = k
            t0 = time.perf_counter()
            pub.publish(msg)
            while not got:
                executor.spin_once(timeout_sec=1.0)
            got.clear()
            rtt[k] = time.perf_counter() - t0
        total = time.perf_counter() - t_start
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        echo.terminate()
        echo.wait(10)
    return round_trips / total, np.percentile(rtt, 50) * 1e3, np.percentile(rtt, 99) * 1e3


def lockstep(layout, domain_id, keep=False):
    """Run the flagship experiment through ROS in ``layout``; return the simulator summary."""
    from flexarm_control.experiments import get_experiment
    from flexarm_control.experiments.ros_run import run_through_ros, simulator_summary
    with run_folder(f'flexarm-bench-{layout}-', keep) as out:
        run_through_ros(get_experiment('flywheel-pid-circle-coupled'), out,
                        domain_id=domain_id, verbose=False, layout=layout,
                        controller_state=False)
        return simulator_summary(out)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--round-trips', type=int, default=3000)
    parser.add_argument('--layouts', nargs='+', default=list(LAYOUTS), choices=LAYOUTS)
    add_json_option(parser)
    add_keep_option(parser)
    args = parse_args_or_run_peer(parser, '--echo', echo_main)
    from flexarm_control.experiments.domains import hold_domain_id
    domain = hold_domain_id()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    print('baseline: naive rclpy ping-pong across two processes (SingleThreadedExecutor, '
          'spin_once until the answer) ...', flush=True)
    rate, p50, p99 = baseline(args.round_trips, env)
    results = {'baseline': {'round_trips_per_s': rate, 'round_trip_p50_ms': p50,
                            'round_trip_p99_ms': p99, 'round_trips': args.round_trips},
               'layouts': []}
    for layout in args.layouts:
        print(f'flexarm: lockstep rig, layout {layout} ...', flush=True)
        s = lockstep(layout, domain, args.keep)
        cpu = s.get('cpu_s')
        results['layouts'].append({
            'layout': layout, 'lockstep_steps_per_s': s['samples_per_s'],
            'baseline_round_trips_per_s': rate, 'ratio': s['samples_per_s'] / rate,
            'samples': s['samples'], 'wall_s': s['wall_s'],
            'simulator_process_cpu_us_per_step': (None if cpu is None
                                                  else cpu / s['samples'] * 1e6),
            'recorder': True, 'joints': 2})
    print()
    print(f'naive ping-pong: {rate:.0f} round trips/s (p50 {p50:.2f} ms, p99 {p99:.2f} ms)')
    print()
    print_table(('layout', 'lockstep steps/s', 'ratio to ping-pong',
                 'simulator process CPU per step'),
                ((r['layout'], f"{r['lockstep_steps_per_s']:.0f}", f"{r['ratio']:.2f}",
                  '-' if r['simulator_process_cpu_us_per_step'] is None
                  else f"{r['simulator_process_cpu_us_per_step']:.0f} us")
                 for r in results['layouts']))
    write_json(args.json, results)
    return 0


if __name__ == '__main__':
    sys.exit(main())
