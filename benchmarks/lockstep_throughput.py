"""
Benchmark: lockstep steps/s of the 2-joint rig vs a naive rclpy ping-pong baseline.

Both are measured in the same run, on the same machine, each peer in its own process:

* baseline: one process publishes a sensor_msgs/JointState, an echo process answers it,
  the first calls ``rclpy.spin_once`` until the answer arrives, then sends the next
  (a round trip per step, like one controller in lockstep);
* flexarm: ``flexarm run`` of the flagship experiment, whose simulator waits each sample
  for the commands of two controller processes while the recorder writes the bag.

Reports round trips/s with p50/p99 round-trip times, lockstep samples/s, and the ratio.

Usage: ``python benchmarks/lockstep_throughput.py [--round-trips 3000]``
"""

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time

import numpy as np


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
    from sensor_msgs.msg import JointState
    from flexarm_control.ros_interface import qos
    echo = subprocess.Popen([sys.executable, __file__, '--echo'], env=env)
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    rclpy.init()
    node = rclpy.create_node('pingpong_client')
    got = []
    node.create_subscription(JointState, '/pong', got.append, qos.LOCKSTEP_DATA)
    pub = node.create_publisher(JointState, '/ping', qos.LOCKSTEP_DATA)
    try:
        end = time.monotonic() + 30.0
        while (pub.get_subscription_count() == 0 or node.count_publishers('/pong') == 0) \
                and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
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
                rclpy.spin_once(node, timeout_sec=1.0)
            got.clear()
            rtt[k] = time.perf_counter() - t0
        total = time.perf_counter() - t_start
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        echo.terminate()
        echo.wait(10)
    return round_trips / total, np.percentile(rtt, 50) * 1e3, np.percentile(rtt, 99) * 1e3


def lockstep(env):
    """Run the flagship experiment through ROS; return (samples, samples/s)."""
    out = tempfile.mkdtemp(prefix='flexarm-bench-')
    subprocess.run([sys.executable, '-m', 'flexarm_control.cli', 'run',
                    'flywheel-pid-circle-coupled', '--output', out,
                    '--domain-id', env['ROS_DOMAIN_ID']], env=env, check=True,
                   stdout=subprocess.DEVNULL)
    with open(os.path.join(out, 'logs', 'plant_simulator.log')) as f:
        m = re.search(r'done: (\d+) samples published in ([\d.]+) s wall', f.read())
    samples, wall = int(m.group(1)), float(m.group(2))
    return samples, samples / wall


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--round-trips', type=int, default=3000)
    parser.add_argument('--echo', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.echo:
        echo_main()
        return
    env = dict(os.environ, ROS_DOMAIN_ID=str(150 + os.getpid() % 50))
    print('baseline: naive rclpy ping-pong (publish, spin_once until the answer) ...')
    rate, p50, p99 = baseline(args.round_trips, env)
    print('flexarm: lockstep rig, 2 controller processes + recorder ...')
    samples, steps = lockstep(env)
    print()
    print('| measurement | value |')
    print('|---|---|')
    print(f'| naive ping-pong round trips/s | {rate:.0f} |')
    print(f'| naive ping-pong round trip p50 / p99 | {p50:.2f} / {p99:.2f} ms |')
    print(f'| lockstep rig steps/s ({samples} samples, 2 joints, recorder on) | {steps:.0f} |')
    print(f'| ratio lockstep / naive | {steps / rate:.2f} |')


if __name__ == '__main__':
    main()
