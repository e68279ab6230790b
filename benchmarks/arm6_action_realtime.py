"""
Benchmark: does this machine hold the arm6 trajectory demo in real time at a sample time?

Starts what ``launch/arm6_trajectory.launch.py`` starts, in real time: the PUMA 560
simulator (``mode: realtime``, ``--seconds`` simulated seconds), the six controllers in one
process (the gains of ``config/arm6_<law>_<T>ms.yaml``, designed at ``--sample-time`` by
``python -m flexarm_control.experiments.arm6_tuning`` into a temporary folder if the file is
not in ``config/``) and ``trajectory_action``; an rclpy ActionClient sends 2 s moves of
all six joints back and forth the whole time. Reports what the simulator logs at the end
(real-time factor, late wake-ups, late commands and watchdog zero efforts per joint,
measurement-to-command latency) and the goals' results.

Usage: ``python benchmarks/arm6_action_realtime.py [--sample-time 0.01] [--seconds 30]
[--law pid] [--json F]`` (needs control_msgs).
"""

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time

from _report import add_json_option, add_keep_option, RunFolders, write_json

JOINTS = [f'joint{i}' for i in range(1, 7)]
STEP = [0.4, -0.3, 0.4, 0.3, -0.3, 0.5]


#: The run's folder; removed at the end unless --keep.
FOLDERS = RunFolders()


def _controllers_file(law, ts, folder):
    from flexarm_control.experiments import arm6_tuning
    from flexarm_control.experiments.runner import config_dir
    name = arm6_tuning.config_name(law, ts)
    path = os.path.join(config_dir(), name)
    if os.path.exists(path):
        return path
    return arm6_tuning.write_configs([law], folder, ts)[0]


def _start(cmd, env):
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=env)
    lines = []
    threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True).start()
    return proc, lines


def _goal(start, sign, duration=2.0, points=21):
    from control_msgs.action import FollowJointTrajectory
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    msg = JointTrajectory(joint_names=list(JOINTS))
    for k in range(points):
        s = k / (points - 1)
        p = JointTrajectoryPoint()
        shape = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
        p.positions = [a + sign * d * shape for a, d in zip(start, STEP)]
        p.velocities = [sign * d * (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / duration
                        for d in STEP] if k < points - 1 else [0.0] * 6
        sec, nsec = divmod(int(round(s * duration * 1e9)), 1_000_000_000)
        p.time_from_start.sec, p.time_from_start.nanosec = sec, nsec
        msg.points.append(p)
    return FollowJointTrajectory.Goal(trajectory=msg)


def run(sample_time, seconds, law):
    """Run once; return the measurements as a dict."""
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.executors import SingleThreadedExecutor
    from control_msgs.action import FollowJointTrajectory
    from flexarm_control.experiments.domains import reserved_domain_id
    from flexarm_control.experiments.runner import config_path, write_every_node_params
    from flexarm_control.trajectories.arm6 import NOMINAL_POSE
    folder = FOLDERS.new('arm6-action-rt-')
    with reserved_domain_id() as domain:
        env = {**os.environ, 'ROS_DOMAIN_ID': str(domain), 'PYTHONUNBUFFERED': '1'}
        overrides = write_every_node_params(
            os.path.join(folder, 'overrides.yaml'),
            {'use_sim_time': True, 'qos_profile': 'realtime', 'hold_without_reference': True})
        py = [sys.executable, '-m']
        procs = {
            'controllers': _start(py + ['flexarm_control.nodes.node_container'] + [
                f'{j}_controller=joint_controller' for j in JOINTS] + [
                '--ros-args', '--params-file', _controllers_file(law, sample_time, folder),
                '--params-file', overrides], env),
            'action': _start(py + [
                'flexarm_control.nodes.trajectory_action', '--ros-args',
                '-r', '__node:=arm_controller', '-p', 'use_sim_time:=true',
                '-p', f'joints:=[{",".join(JOINTS)}]', '-p', 'constraints.goal_time:=1.0'],
                env),
            'simulator': _start(py + [
                'flexarm_plants.nodes.plant_simulator', '--ros-args',
                '--params-file', config_path('arm6_plant.yaml'),
                '-p', f'sample_time:={sample_time}', '-p', 'mode:=realtime',
                '-p', f'duration:={seconds}',
                '-p', f'initial_position:=[{",".join(map(str, NOMINAL_POSE))}]',
                '-p', 'wait_for_subscribers:=6', '-p', 'exit_when_done:=true'], env),
        }
        context = rclpy.context.Context()
        rclpy.init(context=context, domain_id=domain)
        node = rclpy.create_node('benchmark_client', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        client = ActionClient(node, FollowJointTrajectory,
                              '/arm_controller/follow_joint_trajectory')
        results, position, sign = [], list(NOMINAL_POSE), 1.0
        started = time.monotonic()

        def spin_until(done, limit):
            end = time.monotonic() + limit
            while not done() and time.monotonic() < end and procs['simulator'][0].poll() is None:
                executor.spin_once(timeout_sec=0.01)
            return done()
        try:
            spin_until(client.server_is_ready, 120)
            time.sleep(1.0)
            while procs['simulator'][0].poll() is None:
                accepted = client.send_goal_async(_goal(position, sign))
                if not spin_until(accepted.done, 30):
                    break
                handle = accepted.result()
                if not handle.accepted:
                    results.append('rejected')
                    spin_until(lambda: False, 1.0)
                    continue
                done = handle.get_result_async()
                if not spin_until(done.done, 30):
                    break
                results.append(done.result().result.error_code)
                position = [a + sign * d for a, d in zip(position, STEP)]
                sign = -sign
            procs['simulator'][0].wait(120)
        finally:
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown(context=context)
            for proc, _ in procs.values():
                if proc.poll() is None:
                    proc.send_signal(signal.SIGINT)
                    proc.wait(60)
        wall = time.monotonic() - started
    log = ''.join(procs['simulator'][1])
    out = {'sample_time': sample_time, 'seconds': seconds, 'law': law, 'wall': wall,
           'goals': results, 'load_average': os.getloadavg()}
    m = re.search(r'realtime: factor ([\d.]+) .*late wake-ups (\d+), max lateness ([\d.]+) ms;'
                  r' late commands (\{[^}]*\}); zero effort by the watchdog (\{[^}]*\})', log)
    if m:
        out.update(factor=float(m.group(1)), late_wakeups=int(m.group(2)),
                   max_lateness_ms=float(m.group(3)), late_commands=eval(m.group(4)),
                   watchdog_zero_effort=eval(m.group(5)))
    m = re.search(r'median ([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms \((\d+) commands', log)
    if m:
        out.update(latency_median_ms=float(m.group(1)), latency_p99_ms=float(m.group(2)),
                   latency_max_ms=float(m.group(3)), commands=int(m.group(4)))
    out['rejections'] = [line.split('goal rejected: ', 1)[1].strip()
                         for line in procs['action'][1] if 'goal rejected: ' in line]
    out['aborts'] = [line.split('goal aborted: ', 1)[1].strip()
                     for line in procs['action'][1] if 'goal aborted: ' in line]
    m = re.search(r'done: (\d+) samples published', log)
    out['samples'] = int(m.group(1)) if m else None
    return out


def main(argv=None):
    """Run the benchmark and print (and optionally write) the result."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--sample-time', type=float, default=0.01)
    parser.add_argument('--seconds', type=float, default=30.0)
    parser.add_argument('--law', default='pid', choices=['pid', 'tarokh', 'dic', 'ddic'])
    add_json_option(parser)
    add_keep_option(parser)
    args = parser.parse_args(argv)
    FOLDERS.keep = args.keep
    try:
        out = run(args.sample_time, args.seconds, args.law)
    finally:
        FOLDERS.clean()
    print(json.dumps(out, indent=1))
    write_json(args.json, out, announce=False)
    return 0


if __name__ == '__main__':
    sys.exit(main())
