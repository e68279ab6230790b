"""
Fault injection through real node processes (one process per node, each run on its own
ROS domain): what happens to the rig when things go wrong, measured.

Scenarios (``--only NAME`` runs one; ``--quick`` shortens every one):

* ``kill-lockstep``: joint2's controller SIGKILLed mid-run in lockstep. Joint1's error
  next to its healthy run (the plain loop, which lockstep equals); joint2's drive at zero
  effort from how many samples after the death; lockstep throughput before and after.
* ``kill-realtime``: the same on the wall clock: joint1 next to a healthy real-time run;
  joint2 at zero effort within its real-time timeout.
* ``malformed``: 10,000 malformed messages (random bytes, truncated and bit-flipped
  messages, NaN/inf/1e300 values, ragged arrays, unknown joints) on every input topic
  (JointState, CouplingTorque and JointTrajectory to a controller, JointCommand to the
  simulator and the mux) while good samples flow; crashes and non-finite values published
  are counted on every output.
* ``slow-subscriber``: in real time, a subscriber taking 150 ms per message on every output
  topic for the whole run: no crash, and the command path's latency next to a run without.
* ``recorder-kill``: the recorder SIGKILLed at sample 30,000 of a real-time run: the share of the
  simulator's samples still readable from the bag.
* ``sigterm-run``: SIGTERM to ``flexarm run``: node processes left afterwards.
* ``sigint``: 20 SIGINT shutdowns of every node executable: tracebacks.

Prints the reliability table (the README's) and writes ``--json``.

Usage: ``python benchmarks/fault_injection.py [--quick] [--only NAME ...] [--json F]``
"""

import argparse
import json
import math
import os
import random
import signal
import subprocess
import sys
import threading
import time

from _report import add_keep_option, parse_args_or_run_peer, RunFolders
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
EXPERIMENT = 'flywheel-pid-circle-coupled'


#: Every run's folder; removed at the end unless --keep.
FOLDERS = RunFolders()


def _domain():
    from flexarm_control.experiments.domains import hold_domain_id
    return hold_domain_id()


def _kill_when(log_path, text, pid, sig=signal.SIGKILL, done=None):
    """Kill ``pid`` once ``text`` appears in ``log_path``; record the moment."""
    def watch():
        while True:
            try:
                with open(log_path) as f:
                    if text in f.read():
                        break
            except OSError:
                pass
            time.sleep(0.01)
        os.kill(pid, sig)
        if done is not None:
            done['at'] = time.monotonic()
    threading.Thread(target=watch, daemon=True).start()


def _progress_rates(log_path, kill_sample):
    """Samples/s before and after ``kill_sample`` from the simulator's progress lines."""
    import re
    points = []
    with open(log_path) as f:
        for line in f:
            m = re.search(r'\[INFO\] \[([\d.]+)\] \[plant_simulator\]: progress: sample (\d+)',
                          line)
            if m:
                points.append((float(m.group(1)), int(m.group(2))))
    before = [p for p in points if p[1] <= kill_sample]
    after = [p for p in points if p[1] > kill_sample + 500]  # past the dead-joint waits
    rate = (lambda ps: (ps[-1][1] - ps[0][1]) / (ps[-1][0] - ps[0][0])
            if len(ps) >= 2 and ps[-1][0] > ps[0][0] else math.nan)
    return rate(before), rate(after)


def _end_after_done(out, ended_at):
    """Return the wall seconds from the simulator's ``done:`` line to the run's end."""
    import re
    with open(os.path.join(out, 'logs', 'plant_simulator.log')) as f:
        m = re.search(r'\[INFO\] \[([\d.]+)\] \[plant_simulator\]: done:', f.read())
    return ended_at - float(m.group(1)) if m else math.nan


def _joint_errors(recording):
    ref = recording.reference_position()
    err = np.abs(ref - recording.true_position[:, :ref.shape[1]])
    # Real time: the recorder keeps what it can (latest-only QoS); a sample it missed is a
    # NaN row, left out.
    return np.nanmax(err, axis=0), np.sqrt(np.nanmean(err ** 2, axis=0))


def kill_controller(mode, quick):
    """A controller SIGKILLed mid-run (lockstep or real time)."""
    from flexarm_control.experiments import flywheel
    from flexarm_control.evaluation.recording import read_recording
    from flexarm_control.experiments.ros_run import run_through_ros, SCHEDULE_FILE
    from flexarm_control.experiments.runner import run_plain_loop
    from flexarm_plants.nodes.plant_simulator import read_schedule
    e = flywheel.make_experiment('pid', 'circle', True, settle_time=0.5 if quick else 4.0)
    out = FOLDERS.new(f'fault-kill-{mode}-')
    kill_sample = 2000
    killed = {}

    def arm(pids):
        _kill_when(os.path.join(out, 'logs', 'plant_simulator.log'),
                   f'progress: sample {kill_sample}/', pids['joint2_controller'],
                   done=killed)
    bag = run_through_ros(e, out, domain_id=_domain(), verbose=False, mode=mode,
                          layout='isolated', controller_state=False, on_start=arm,
                          allow_dead=('joint2_controller',))
    ended_at = time.time()
    rec = read_recording(bag)
    healthy = run_plain_loop(e) if mode == 'lockstep' else read_recording(
        run_through_ros(e, FOLDERS.new('fault-healthy-'), domain_id=_domain(),
                        verbose=False, mode=mode, layout='isolated',
                        controller_state=False))
    _, answered, efforts = read_schedule(os.path.join(out, 'logs', SCHEDULE_FILE))
    last = int(np.max(np.nonzero(answered[:, 1] >= 0)[0]))  # joint2's last applied command
    zero_after = efforts[last + 1:, 1]
    max_err, rms = _joint_errors(rec)
    h_max, h_rms = _joint_errors(healthy)
    result = {
        'mode': mode, 'layout': 'isolated', 'killed_after_sample': last,
        'joint1_max_error_rad': float(max_err[0]), 'joint1_rms_error_rad': float(rms[0]),
        'healthy_joint1_max_error_rad': float(h_max[0]),
        'healthy_joint1_rms_error_rad': float(h_rms[0]),
        'joint1_rms_change': float(rms[0] / h_rms[0] - 1.0),
        'dead_joint_zero_effort_samples': int(zero_after.size),
        'dead_joint_nonzero_after_death': int(np.count_nonzero(zero_after)),
        'samples': int(answered.shape[0]),
        'end_after_done_s': _end_after_done(out, ended_at)}
    if mode == 'lockstep':
        before, after = _progress_rates(os.path.join(out, 'logs', 'plant_simulator.log'),
                                        kill_sample)
        result.update(steps_per_s_before=before, steps_per_s_after=after,
                      throughput_after_over_before=after / before)
    return result


# -- malformed input ----------------------------------------------------------------------
def _garbage(rng, good):
    """One malformed message: random bytes, a truncated or a bit-flipped good one."""
    kind = rng.randrange(3)
    if kind == 0:
        return bytes([0, 1, 0, 0]) + bytes(rng.randrange(256)
                                           for _ in range(rng.randrange(0, 120)))
    data = bytearray(rng.choice(good))
    if kind == 1:
        return bytes(data[:rng.randrange(len(data))])
    for _ in range(rng.randint(1, 6)):
        data[rng.randrange(len(data))] = rng.randrange(256)
    return bytes(data)


def _bad_values(rng):
    return rng.choice([math.nan, math.inf, -math.inf, 1e300, -1e300, 1e308])


def malformed(quick):
    """Malformed messages on every input topic while good samples flow."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from flexarm_control.ros_interface import qos
    from flexarm_control.ros_interface.wire_format import (
        decode_float64_multi_array, decode_joint_command, encode_joint_command,
        encode_joint_state, encode_named_values)
    from flexarm_msgs.msg import ControllerState, CouplingTorque, JointCommand
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    count = 1000 if quick else 10000
    domain = _domain()
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain)}
    procs = {
        'controller': subprocess.Popen(
            [sys.executable, '-m', 'flexarm_control.nodes.joint_controller', '--ros-args',
             '-r', '__node:=ctrl', '-p', 'joint_name:=arm', '-p',
             'controller_type:=two_stage_gpi', '-p', 'hold_without_reference:=true',
             '-p', 'qos_profile:=realtime'],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT),
        'mux': subprocess.Popen(
            [sys.executable, '-m', 'flexarm_control.nodes.command_mux', '--ros-args',
             '-p', 'joints:=[arm,joint2]', '-p', 'input_topic:=mux_in'],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT),
        'simulator': subprocess.Popen(
            [sys.executable, '-m', 'flexarm_plants.nodes.plant_simulator', '--ros-args',
             '-p', 'mode:=realtime', '-p', 'command_topic:=sim_in', '-p',
             'joint_states_topic:=sim_states'],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)}
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('fault_injector', context=context)
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    non_finite = {'commands': 0, 'controller_state': 0, 'group_command': 0}
    received = {k: 0 for k in non_finite}

    def check(kind, values):
        received[kind] += 1
        non_finite[kind] += sum(not math.isfinite(v) for v in values)
    node.create_subscription(JointCommand, 'joint_commands',
                             lambda d: check('commands', [decode_joint_command(d).effort]),
                             qos.REALTIME_FAN_IN, raw=True)
    node.create_subscription(
        ControllerState, '/ctrl/controller_state',
        lambda m: check('controller_state', [m.effort, m.effort_unsaturated, m.reference,
                                             m.measured, *m.internal_values]),
        qos.REALTIME_FAN_IN)
    node.create_subscription(Float64MultiArray, 'effort_controller/commands',
                             lambda d: check('group_command', decode_float64_multi_array(d)),
                             qos.REALTIME_FAN_IN, raw=True)
    pubs = {
        'JointState': node.create_publisher(JointState, 'joint_states', qos.REALTIME_FAN_IN),
        'CouplingTorque': node.create_publisher(CouplingTorque, 'coupling_torque',
                                                qos.REALTIME_FAN_IN),
        'JointTrajectory': node.create_publisher(JointTrajectory, 'reference_trajectory',
                                                 qos.REFERENCE),
        'JointCommand (mux)': node.create_publisher(JointCommand, 'mux_in',
                                                    qos.REALTIME_FAN_IN),
        'JointCommand (simulator)': node.create_publisher(JointCommand, 'sim_in',
                                                          qos.REALTIME_FAN_IN),
    }
    end = time.monotonic() + 60
    while any(p.get_subscription_count() == 0 for p in pubs.values()) and \
            time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    rng = random.Random(1)
    traj = JointTrajectory(joint_names=['arm'], points=[JointTrajectoryPoint(
        positions=[0.1], time_from_start=__import__('builtin_interfaces.msg', fromlist=[
            'Duration']).Duration(sec=1))])
    good = {
        'JointState': [encode_joint_state(0, 1000, ['arm'], [0.01], [0.0], [0.0])],
        'CouplingTorque': [encode_named_values(0, 1000, ['arm'], [0.1])],
        'JointTrajectory': [bytes(serialize_message(traj))],
        'JointCommand (mux)': [encode_joint_command(0, 0, 'arm', 0.5, 0, 1000)],
        'JointCommand (simulator)': [encode_joint_command(0, 0, 'joint1', 0.5, 0, 1000)]}
    sent = {k: 0 for k in pubs}
    k = 0
    for i in range(count):
        for name, pub in pubs.items():
            if rng.random() < 0.5:
                data = _garbage(rng, good[name])
            else:  # well formed, bad values
                v = _bad_values(rng)
                data = {
                    'JointState': lambda: encode_joint_state(
                        0, (i + 2) * 1000, rng.choice([['arm'], ['other'], ['arm', 'x']]),
                        [v], rng.choice([[v], [], [1.0, 2.0]]), []),
                    'CouplingTorque': lambda: encode_named_values(
                        0, (i + 2) * 1000, rng.choice([['arm'], ['arm', 'b']]), [v]),
                    'JointTrajectory': lambda: bytes(serialize_message(JointTrajectory(
                        joint_names=rng.choice([['arm'], [], ['arm', 'arm']]),
                        points=[JointTrajectoryPoint(positions=[v] * rng.randint(0, 2))]))),
                    'JointCommand (mux)': lambda: encode_joint_command(
                        0, 0, rng.choice(['arm', 'zz', '']), v, 0, (i + 2) * 1000),
                    'JointCommand (simulator)': lambda: encode_joint_command(
                        0, 0, rng.choice(['joint1', 'zz']), v, rng.randint(-5, 5),
                        rng.randint(0, 10 ** 9)),
                }[name]()
            pub.publish(data)
            sent[name] += 1
        # Good samples in between: the controller keeps answering finite commands.
        if i % 10 == 0:
            k += 1
            pubs['JointState'].publish(encode_joint_state(1, k * 1000, ['arm'], [0.01],
                                                          [0.0], [0.0]))
            pubs['CouplingTorque'].publish(encode_named_values(1, k * 1000, ['arm'], [0.1]))
        ex.spin_once(timeout_sec=0)
    end = time.monotonic() + 2.0
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    alive = {name: p.poll() is None for name, p in procs.items()}
    for p in procs.values():
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    codes = {name: p.wait(30) for name, p in procs.items()}
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    return {'messages_per_topic': count, 'sent': sent, 'outputs_received': received,
            'non_finite_published': non_finite, 'alive_at_end': alive,
            'exit_codes': codes, 'crashes': sum(not a for a in alive.values())}


# -- slow subscriber ---------------------------------------------------------------------
SLOW_TOPICS = [('/joint_states', 'sensor_msgs.msg', 'JointState'),
               ('/plant_simulator/true_state', 'sensor_msgs.msg', 'JointState'),
               ('/joint_commands', 'flexarm_msgs.msg', 'JointCommand'),
               ('/joint1_controller/controller_state', 'flexarm_msgs.msg', 'ControllerState'),
               ('/joint2_controller/controller_state', 'flexarm_msgs.msg', 'ControllerState'),
               ('/clock', 'rosgraph_msgs.msg', 'Clock'),
               ('/diagnostics', 'diagnostic_msgs.msg', 'DiagnosticArray')]


def slow_subscriber_main():
    """A node taking 150 ms per message on every output topic (reliable, keep-last)."""
    import importlib
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    rclpy.init()
    node = rclpy.create_node('slow_subscriber')
    for topic, module, name in SLOW_TOPICS:
        cls = getattr(importlib.import_module(module), name)
        node.create_subscription(cls, topic, lambda m: time.sleep(0.15),
                                 QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    try:
        rclpy.spin(node)
    except (Exception, KeyboardInterrupt):  # SIGINT: done
        pass


def slow_subscriber(quick):
    from flexarm_control.experiments import flywheel
    from flexarm_control.experiments.ros_run import run_through_ros, simulator_summary
    seconds = 10.0 if quick else 60.0
    e = flywheel.make_experiment('pid', 'circle', True, settle_time=seconds - 4.0)
    results = {}
    for slow in (False, True):
        out = FOLDERS.new(f'fault-slow-{slow}-')
        domain = _domain()
        peer = None
        if slow:
            peer = subprocess.Popen([sys.executable, __file__, '--slow-subscriber'],
                                    env={**os.environ, 'ROS_DOMAIN_ID': str(domain)})
            time.sleep(3.0)
        try:
            run_through_ros(e, out, domain_id=domain, verbose=False, mode='realtime',
                            layout='isolated', controller_state=True)
            s = simulator_summary(out)
            results['with_slow_subscriber' if slow else 'without'] = {
                'latency_p50_ms': s.get('latency_p50_ms'),
                'latency_p99_ms': s.get('latency_p99_ms'),
                'realtime_factor': s.get('realtime_factor'), 'crash': False}
        except Exception as exc:  # a crash is the result
            results['with_slow_subscriber' if slow else 'without'] = {'crash': str(exc)}
        finally:
            if peer is not None:
                peer.send_signal(signal.SIGINT)
                peer.wait(30)
    results['seconds'] = seconds
    return results


# -- recorder killed ---------------------------------------------------------------------
def recorder_kill(quick):
    from flexarm_control.experiments import flywheel
    from flexarm_control.experiments.ros_run import run_through_ros
    seconds = 8.0 if quick else 40.0
    kill_after = 5.0 if quick else 30.0
    e = flywheel.make_experiment('pid', 'circle', True, settle_time=seconds - 4.0)
    out = FOLDERS.new('fault-recorder-')

    kill_sample = int(round(kill_after / 0.001))

    def arm(pids):
        # At the simulator's own count (the real-time factor may be below 1): every
        # sample up to kill_sample was published when the recorder dies.
        _kill_when(os.path.join(out, 'logs', 'plant_simulator.log'),
                   f'progress: sample {kill_sample}/', pids['bag_recorder'])
    try:
        run_through_ros(e, out, domain_id=_domain(), verbose=False, mode='realtime',
                        layout='isolated', controller_state=False, on_start=arm,
                        allow_dead=('bag_recorder',))
    except Exception as exc:
        return {'crash': str(exc)}
    ended_at = time.time()
    from flexarm_control.evaluation.recording import read_recording
    rec = read_recording(os.path.join(out, 'bag'))
    expected = kill_sample
    return {'killed_after_s': kill_after, 'samples_published_before_kill': expected,
            'samples_readable': int(rec.samples),
            'readable_fraction': min(1.0, rec.samples / expected),
            'end_after_done_s': _end_after_done(out, ended_at)}


# -- signals ------------------------------------------------------------------------------
def sigterm_run(quick):
    sys.path.insert(0, os.path.join(HERE, '..', 'test'))
    from test_shutdown import _processes_mentioning
    out = FOLDERS.new('fault-sigterm-')
    proc = subprocess.Popen([sys.executable, '-m', 'flexarm_control.cli', 'run', EXPERIMENT,
                             '--output', out, '--domain-id', str(_domain())],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    while len(_processes_mentioning(os.path.join(out, 'params'))) < 5:
        time.sleep(0.1)
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    code = proc.wait(120)
    time.sleep(2.0)
    return {'exit_code': code, 'node_processes_left': len(_processes_mentioning(out))}


def sigint_shutdowns(quick):
    sys.path.insert(0, os.path.join(HERE, '..', 'test'))
    from test_shutdown import NODES, start, stop
    import pathlib
    runs = 0
    tracebacks = 0
    bad_exits = 0
    names = list(NODES)
    total = 10 if quick else 20
    for i in range(total):
        tmp = pathlib.Path(FOLDERS.new('fault-sigint-'))
        proc, lines, up, reader = start(names[i % len(names)], tmp, _domain())
        while not up.wait(0.1):
            if proc.poll() is not None:
                break
        stop(proc, reader, [signal.SIGINT])
        runs += 1
        out = ''.join(lines)
        tracebacks += 'Traceback' in out
        bad_exits += proc.returncode != 0
    return {'shutdowns': runs, 'tracebacks': tracebacks, 'non_zero_exits': bad_exits}


SCENARIOS = {
    'kill-lockstep': lambda q: kill_controller('lockstep', q),
    'kill-realtime': lambda q: kill_controller('realtime', q),
    'malformed': malformed,
    'slow-subscriber': slow_subscriber,
    'recorder-kill': recorder_kill,
    'sigterm-run': sigterm_run,
    'sigint': sigint_shutdowns,
}


def table(results):
    rows = []
    r = results.get('kill-lockstep')
    if r:
        rows.append(('controller SIGKILLed, lockstep',
                     f"joint1 RMS {r['joint1_rms_change'] * 100:+.2f} % vs healthy; dead joint "
                     f"at zero effort for all {r['dead_joint_zero_effort_samples']} later "
                     f"samples ({r['dead_joint_nonzero_after_death']} non-zero); throughput "
                     f"after/before {r['throughput_after_over_before']:.2f} "
                     f"({r['steps_per_s_before']:.0f} -> {r['steps_per_s_after']:.0f} "
                     f"steps/s); every process ended {r['end_after_done_s']:.1f} s after "
                     "the simulator's done:"))
    r = results.get('kill-realtime')
    if r:
        rows.append(('controller SIGKILLed, real time',
                     f"joint1 RMS {r['joint1_rms_change'] * 100:+.1f} % vs a healthy real-time "
                     f"run; dead joint at zero effort ({r['dead_joint_nonzero_after_death']} "
                     'non-zero samples after its last command); every process ended '
                     f"{r['end_after_done_s']:.1f} s after the simulator's done:"))
    r = results.get('malformed')
    if r:
        rows.append((f"{r['messages_per_topic']} malformed messages per input topic",
                     f"{r['crashes']} crashes; non-finite values published: "
                     f"{sum(r['non_finite_published'].values())}"))
    r = results.get('slow-subscriber')
    if r:
        a, b = r.get('without', {}), r.get('with_slow_subscriber', {})
        rows.append((f"slow subscriber (150 ms/message) on every output, real time, "
                     f"{r['seconds']:.0f} s",
                     f"crash: {b.get('crash')}; latency p50/p99 {a.get('latency_p50_ms')}/"
                     f"{a.get('latency_p99_ms')} ms without, {b.get('latency_p50_ms')}/"
                     f"{b.get('latency_p99_ms')} ms with"))
    r = results.get('recorder-kill')
    if r and 'readable_fraction' in r:
        rows.append((f"recorder SIGKILLed at sample {r['samples_published_before_kill']} "
                     "(real time)",
                     f"{r['readable_fraction'] * 100:.1f} % of the samples readable; every "
                     f"process ended {r['end_after_done_s']:.1f} s after the simulator's "
                     'done:'))
    r = results.get('sigterm-run')
    if r:
        rows.append(('SIGTERM to flexarm run', f"exit {r['exit_code']}, "
                     f"{r['node_processes_left']} node processes left"))
    r = results.get('sigint')
    if r:
        rows.append((f"{r['shutdowns']} SIGINT shutdowns", f"{r['tracebacks']} tracebacks, "
                     f"{r['non_zero_exits']} non-zero exits"))
    lines = ['| fault | measured |', '|---|---|'] + [f'| {a} | {b} |' for a, b in rows]
    return '\n'.join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--quick', action='store_true')
    parser.add_argument('--only', nargs='+', choices=list(SCENARIOS))
    parser.add_argument('--json')
    add_keep_option(parser)
    args = parse_args_or_run_peer(parser, '--slow-subscriber', slow_subscriber_main)
    FOLDERS.keep = args.keep
    results = {}
    for name in args.only or list(SCENARIOS):
        print(f'{name} ...', flush=True)
        t0 = time.monotonic()
        try:
            results[name] = SCENARIOS[name](args.quick)
        finally:
            FOLDERS.clean()
        print(f'  {json.dumps(results[name], default=str)} ({time.monotonic() - t0:.0f} s)',
              flush=True)
    print()
    print(table(results))
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(results, f, indent=2, default=str)
    return 0


if __name__ == '__main__':
    sys.exit(main())
