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

Runs ``--rounds`` rounds (default 3), each the ping-pong then every layout, so that a
layout's ratio is taken against the ping-pong of its own round: on this VM the ping-pong
moved between 1,600 and 4,800 round trips/s from one minute to the next while the
layouts moved less, so one ping-pong for the whole run made the ratio follow the window.
Reports, for each layout, the median over the rounds of its steps/s, of its ratio to its
round's ping-pong and of the simulator process's CPU per step, and every round's ratio.

Usage: ``python benchmarks/lockstep_throughput.py [--layouts shared isolated]
[--rounds 3] [--round-trips 3000] [--json F] [--keep]`` (``--keep``: keep each run's
folder)
"""

import argparse
import os
import statistics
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


def _median(values):
    return statistics.median(values) if values else None


def measure_round(layouts, round_trips, env, domain, keep):
    """Run the ping-pong, then each layout; return the round's baseline and layout rows."""
    print('baseline: naive rclpy ping-pong across two processes (SingleThreadedExecutor, '
          'spin_once until the answer) ...', flush=True)
    rate, p50, p99 = baseline(round_trips, env)
    rows = []
    for layout in layouts:
        print(f'flexarm: lockstep rig, layout {layout} ...', flush=True)
        s = lockstep(layout, domain, keep)
        cpu = s.get('cpu_s')
        rows.append({
            'layout': layout, 'lockstep_steps_per_s': s['samples_per_s'],
            'baseline_round_trips_per_s': rate, 'ratio': s['samples_per_s'] / rate,
            'samples': s['samples'], 'wall_s': s['wall_s'],
            'simulator_process_cpu_us_per_step': (None if cpu is None
                                                  else cpu / s['samples'] * 1e6),
            'recorder': True, 'joints': 2})
    return {'round_trips_per_s': rate, 'round_trip_p50_ms': p50, 'round_trip_p99_ms': p99,
            'round_trips': round_trips}, rows


def summarize(rounds):
    """
    Return the medians over ``rounds`` (a list of (baseline, layout rows)) in the JSON form.

    ``baseline`` and each of ``layouts`` keep the keys of a one-round run, with the median
    of the rounds as the value (a layout's ``ratio`` is the median of its per-round ratios,
    each against its own round's ping-pong); ``ratio_per_round`` and
    ``steps_per_s_per_round`` list every round, and ``rounds`` has each round whole.
    """
    baselines = [b for b, _ in rounds]
    base = {key: _median([b[key] for b in baselines])
            for key in ('round_trips_per_s', 'round_trip_p50_ms', 'round_trip_p99_ms')}
    base['round_trips'] = baselines[0]['round_trips']
    layouts = []
    for i, first in enumerate(rounds[0][1]):
        rows = [layout_rows[i] for _, layout_rows in rounds]
        cpus = [r['simulator_process_cpu_us_per_step'] for r in rows
                if r['simulator_process_cpu_us_per_step'] is not None]
        layouts.append({
            'layout': first['layout'],
            'lockstep_steps_per_s': _median([r['lockstep_steps_per_s'] for r in rows]),
            'baseline_round_trips_per_s': _median(
                [r['baseline_round_trips_per_s'] for r in rows]),
            'ratio': _median([r['ratio'] for r in rows]),
            'samples': first['samples'], 'wall_s': _median([r['wall_s'] for r in rows]),
            'simulator_process_cpu_us_per_step': _median(cpus),
            'recorder': True, 'joints': first['joints'],
            'ratio_per_round': [r['ratio'] for r in rows],
            'steps_per_s_per_round': [r['lockstep_steps_per_s'] for r in rows]})
    return {'baseline': base, 'layouts': layouts, 'rounds': [
        {'baseline': b, 'layouts': rows} for b, rows in rounds]}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--round-trips', type=int, default=3000)
    parser.add_argument('--rounds', type=int, default=3,
                        help='rounds of ping-pong then every layout (default 3)')
    parser.add_argument('--layouts', nargs='+', default=list(LAYOUTS), choices=LAYOUTS)
    add_json_option(parser)
    add_keep_option(parser)
    args = parse_args_or_run_peer(parser, '--echo', echo_main)
    if args.rounds < 1 or args.round_trips < 1:
        parser.error('--rounds and --round-trips take a whole number of at least 1')
    from flexarm_control.experiments.domains import hold_domain_id
    domain = hold_domain_id()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    rounds = []
    for k in range(args.rounds):
        rounds.append(measure_round(args.layouts, args.round_trips, env, domain, args.keep))
        base, rows = rounds[-1]
        print(f'round {k + 1}/{args.rounds}: ping-pong {base["round_trips_per_s"]:.0f}; '
              + ', '.join(f'{r["layout"]} {r["lockstep_steps_per_s"]:.0f} '
                          f'({r["ratio"]:.2f})' for r in rows), flush=True)
    results = summarize(rounds)
    base = results['baseline']
    print()
    print(f'naive ping-pong, median of {args.rounds} rounds: '
          f'{base["round_trips_per_s"]:.0f} round trips/s (each round: '
          + ' / '.join(f'{b["round_trips_per_s"]:.0f}' for b, _ in rounds)
          + f'; p50 {base["round_trip_p50_ms"]:.2f} ms, p99 {base["round_trip_p99_ms"]:.2f} ms)')
    print()
    print_table(('layout', 'lockstep steps/s (median)', 'ratio to its round\'s ping-pong '
                 '(median; each round)', 'simulator process CPU per step (median)'),
                ((r['layout'], f"{r['lockstep_steps_per_s']:.0f}",
                  f"{r['ratio']:.2f}; " + ' / '.join(f'{x:.2f}' for x in r['ratio_per_round']),
                  '-' if r['simulator_process_cpu_us_per_step'] is None
                  else f"{r['simulator_process_cpu_us_per_step']:.0f} us")
                 for r in results['layouts']))
    write_json(args.json, results)
    return 0


if __name__ == '__main__':
    sys.exit(main())
