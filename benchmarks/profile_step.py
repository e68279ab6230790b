"""
Profile: where the time of a lockstep step (or a real-time sample) goes, in every process.

Runs an experiment through the ROS nodes in the chosen process layout and attaches py-spy
(pinned in requirements.lock) to every node process as the simulator starts, so start-up
is not sampled. Native frames are included, so the time spent in the executor's C++ code,
the message conversion and the DDS library is told apart from the Python callbacks. Every
sample of every process is put into one category (first match, most specific first) and
the table gives each category's share of all CPU samples and its CPU time per step.

Usage::

    python benchmarks/profile_step.py [--layout isolated|controllers|shared]
        [--mode lockstep|realtime] [--experiment NAME] [--rate 1000] [--json F]
        [--output DIR | --keep]
"""

import argparse
import collections
import json
import os
import signal
import subprocess
import sys
import threading

from _report import add_keep_option, RunFolders

# (category, substrings of a frame; a sample belongs to the first category any of whose
# substrings occurs in one of its frames, searched from the leaf outwards)
CATEGORIES = [
    ('logging', ('rclpy/impl/rcutils_logger', 'rcutils_log', 'logging_rosout')),
    ('recorder (bag writing)', ('rosbags/', 'bag_recorder.py', 'mcap')),
    ('trajectory sampling', ('flexarm_control/trajectories/',)),
    ('control law', ('flexarm_control/controllers/',)),
    ('plant model', ('flexarm_plants/flywheel_rig', 'flexarm_plants/flexible_arm',
                     'flexarm_plants/cmm_axis', 'flexarm_plants/mujoco')),
    ('message (de)serialization', ('convert_from_py', 'convert_to_py', 'serialize',
                                   'deserialize', 'rosidl', '__init__ (sensor_msgs',
                                   '__init__ (flexarm_msgs', 'msg/_', 'array.array')),
    ('DDS (Fast DDS, rmw)', ('libfastrtps', 'libfastdds', 'librmw', 'eprosima',
                             'libfastcdr', 'rmw_fastrtps')),
    ('publish (rclpy)', ('Publisher.publish', 'publishing.py')),
    ('node callbacks (flexarm)', ('flexarm_plants/nodes/', 'flexarm_control/nodes/',
                                  'command_input.py', 'flexarm_control/ros_interface/')),
    ('executor', ('executor', 'Executor', 'spin_once', 'libstdc++', 'libc.so', 'libpthread',
                  'context.py', '_rclpy_pybind11')),
]


def categorize(stack):
    """
    Return the category of one sampled stack (frames root-first, ';'-separated).

    The frame nearest the leaf that matches any category decides (a libc call made by
    the DDS library is DDS time); within a frame the first category in the list wins.
    """
    for frame in reversed(stack.split(';')):
        for name, needles in CATEGORIES:
            if any(n in frame for n in needles):
                return name
    return 'other Python'


def aggregate(raw_files, steps):
    """Aggregate py-spy raw outputs; return rows (category, share, us per step) and total."""
    counts = collections.Counter()
    total = 0
    for path, rate in raw_files:
        if not os.path.exists(path):
            continue
        with open(path) as f:
            for line in f:
                stack, _, n = line.rstrip('\n').rpartition(' ')
                if not n.isdigit():
                    continue
                n = int(n)
                counts[categorize(stack)] += n / rate
                total += n / rate
    rows = [(name, secs / total if total else 0.0, secs / steps * 1e6)
            for name, secs in counts.most_common()]
    return rows, total


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--layout', default='shared',
                        choices=['isolated', 'controllers', 'shared'])
    parser.add_argument('--mode', default='lockstep', choices=['lockstep', 'realtime'])
    parser.add_argument('--experiment', default='flywheel-pid-circle-coupled')
    parser.add_argument('--rate', type=int, default=1000, help='py-spy samples/s')
    parser.add_argument('--native', action='store_true',
                        help='sample native frames too (executor, DDS, conversion in C++); '
                        'slows the processes down while sampling')
    parser.add_argument('--controller-state', action='store_true',
                        help='publish and record ~/controller_state too')
    parser.add_argument('--json', help='write the table as JSON')
    parser.add_argument('--output', help='run folder, kept (default: a temporary one, '
                        'removed at the end unless --keep)')
    add_keep_option(parser)
    args = parser.parse_args()

    from flexarm_control.experiments import get_experiment
    from flexarm_control.experiments.domains import hold_domain_id
    from flexarm_control.experiments.ros_run import run_through_ros, simulator_summary
    experiment = get_experiment(args.experiment)
    folders = RunFolders(args.keep)
    out = args.output or folders.new('flexarm-profile-')
    spies = []
    raw = []

    def attach(pids):
        for name, pid in pids.items():
            path = os.path.join(out, f'profile-{name}.txt')
            raw.append((path, args.rate))
            spies.append(subprocess.Popen(
                ['py-spy', 'record', '--pid', str(pid), '--rate', str(args.rate),
                 '--format', 'raw', '--output', path]
                + (['--native'] if args.native else ['--nonblocking']),
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))

    done = threading.Event()

    def stop_spies():
        for spy in spies:
            if spy.poll() is None:
                spy.send_signal(signal.SIGINT)
        for spy in spies:
            try:
                spy.wait(30)
            except subprocess.TimeoutExpired:
                spy.kill()
        done.set()

    try:
        run_through_ros(experiment, out, domain_id=hold_domain_id(), verbose=False,
                        mode=args.mode, layout=args.layout,
                        controller_state=args.controller_state, on_start=attach)
    finally:
        stop_spies()
    summary = simulator_summary(out)
    rows, total = aggregate(raw, summary['samples'])
    folders.clean()
    print(f'{args.experiment}, {args.mode}, layout {args.layout}: {summary["samples"]} '
          f'samples in {summary["wall_s"]:.2f} s ({summary["samples_per_s"]:.0f} steps/s); '
          f'{total:.2f} CPU s sampled in all processes ({total / summary["samples"] * 1e6:.0f}'
          f' us per step)')
    print()
    print('| category | share | CPU us per step |')
    print('|---|---|---|')
    for name, share, per_step in rows:
        print(f'| {name} | {share * 100:.1f} % | {per_step:.0f} |')
    if args.json:
        with open(args.json, 'w') as f:
            json.dump({'experiment': args.experiment, 'mode': args.mode,
                       'layout': args.layout, **summary,
                       'cpu_s_sampled': total,
                       'categories': [{'category': n, 'share': s, 'cpu_us_per_step': u}
                                      for n, s, u in rows]}, f, indent=2)
    return 0


if __name__ == '__main__':
    sys.exit(main())
