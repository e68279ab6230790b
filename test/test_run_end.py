"""
The end of a run through the nodes: prompt, and a dead recorder fails it.

What the end waits for is asserted, never how long it takes: no fixed sleep on the path,
each stage's processes signalled together before any is waited for, the recorder alone
(first in lockstep, once it holds every message; last in real time, once every publisher
is gone), the recorder writing what its readers still hold, node processes skipping the
interpreter's final collections. ``benchmarks/run_end_timing.py`` measures the times.
"""

import contextlib
import dataclasses
import os
import signal
import struct
import subprocess
import sys
import threading
import time

import pytest
import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosbags.rosbag2 import Reader

from conftest import unique_domain_id
from flexarm_control.experiments import get_experiment, ros_run
from flexarm_control.experiments.ros_run import RECORDER, run_through_ros, RunError
from flexarm_control.nodes.bag_recorder import BagRecorderNode
from flexarm_control.ros_interface import qos
from sensor_msgs.msg import JointState

EXPERIMENT = 'flywheel-pid-circle-coupled'


def _short_experiment(seconds):
    return dataclasses.replace(get_experiment(EXPERIMENT), stop_after=seconds)


def test_node_processes_skip_the_final_collections():
    # Registered once at exit, however often run_nodes ran; an earlier exit handler (run
    # after it: last in, first out) sees the collector frozen.
    code = ('import atexit, gc\n'
            'atexit.register(lambda: print("frozen", gc.get_freeze_count() > 0))\n'
            'from flexarm_control.ros_interface import node_main\n'
            'node_main._exit_without_final_collections()\n'
            'node_main._exit_without_final_collections()\n'
            'print("registered", node_main._AT_EXIT.count(gc.freeze))\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout
    assert out.split('\n')[:2] == ['registered 1', 'frozen True'], out


@contextlib.contextmanager
def _recorder_fed(context, bag, messages, **parameters):
    """
    Yield (recorder, executor) once a publisher has matched it and sent ``messages`` states.

    The recorder records ``/joint_states`` into ``bag`` with ``parameters``; state k has
    position k and stamp k ns. Both nodes are destroyed after.
    """
    recorder = BagRecorderNode(context=context, parameter_overrides=[
        Parameter('bag_path', value=str(bag)), Parameter('topics', value=['/joint_states']),
        Parameter('types', value=['sensor_msgs/msg/JointState'])] + [
        Parameter(name, value=value) for name, value in parameters.items()])
    helper = rclpy.create_node('publisher', context=context)
    pub = helper.create_publisher(JointState, '/joint_states', qos.LOCKSTEP_DATA)
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(recorder)
    ex.add_node(helper)
    try:
        while pub.get_subscription_count() == 0:
            ex.spin_once(timeout_sec=0.05)
        ex.remove_node(recorder)  # its callbacks run only where the test spins them
        for k in range(messages):
            msg = JointState(name=['joint1'], position=[float(k)])
            msg.header.stamp.nanosec = k
            pub.publish(msg)
        # Acknowledged: every message is in the recorder's reader cache.
        assert pub.wait_for_all_acked(Duration(seconds=60))
        yield recorder, ex
    finally:
        helper.destroy_node()
        recorder.destroy_node()


def test_recorder_writes_what_its_readers_hold_when_it_stops(context, tmp_path):
    bag = tmp_path / 'bag'
    with _recorder_fed(context, bag, 50) as (recorder, _):
        assert recorder.counts['/joint_states'] == 0  # none taken yet
        recorder.close()
    with Reader(bag) as reader:
        assert reader.message_count == 50


def _mcap_chunks(path):
    """Count the Chunk records (op 0x06) of an mcap file."""
    data = path.read_bytes()
    offset, chunks = 8, 0  # after the magic
    while offset + 9 <= len(data) - 8:
        op, length = data[offset], struct.unpack_from('<Q', data, offset + 1)[0]
        chunks += op == 0x06
        offset += 9 + length
    return chunks


def test_recorder_closes_its_mcap_chunk_every_chunk_messages(context, tmp_path):
    # A chunk's close indexes its messages in the recorder's executor: bounded by a count,
    # not only by flush_period (60 s here), so the pause it makes stays short.
    bag = tmp_path / 'bag'
    with _recorder_fed(context, bag, 100, flush_period=60.0, chunk_messages=20) as (
            recorder, ex):
        ex.add_node(recorder)
        deadline = time.monotonic() + 60
        while recorder.counts['/joint_states'] < 100 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        assert recorder.counts['/joint_states'] == 100
        recorder.close()
    (mcap,) = bag.glob('*.mcap')
    assert _mcap_chunks(mcap) == 5  # 100 messages, 20 a chunk; the default would give 1
    with Reader(bag) as reader:
        stamps = [stamp for _, stamp, _ in reader.messages()]
    assert len(stamps) == 100 and stamps == sorted(stamps)


class _Timeline:
    """What the end of a run did, in order: signals, waits, sleeps."""

    def __init__(self, monkeypatch):
        self.calls = []
        interrupt, stop = ros_run._NodeProcess.interrupt, ros_run._NodeProcess.stop
        sleep = time.sleep

        def on_interrupt(proc):
            self.calls.append(('interrupt', proc.name, time.time()))
            interrupt(proc)

        def on_stop(proc, timeout=10.0):
            self.calls.append(('stop', proc.name, time.time()))
            return stop(proc, timeout)

        def on_sleep(seconds):
            # ros_run's own sleeps (subprocess's wait polls with sleeps of its own)
            caller = sys._getframe(1).f_globals.get('__name__')
            if caller == ros_run.__name__:
                self.calls.append(('sleep', threading.current_thread().name, seconds))
            sleep(seconds)
        monkeypatch.setattr(ros_run._NodeProcess, 'interrupt', on_interrupt)
        monkeypatch.setattr(ros_run._NodeProcess, 'stop', on_stop)
        monkeypatch.setattr(ros_run.time, 'sleep', on_sleep)

    def stages(self):
        """Split the end into stages: the names interrupted, then the names waited for."""
        out = []
        for kind, name, _ in self.calls:
            if kind == 'sleep':
                continue
            if kind == 'interrupt' and (not out or out[-1][1]):
                out.append(([], []))
            if out:
                out[-1][0 if kind == 'interrupt' else 1].append(name)
        return out


def _stamp(out, logger, text):
    import re
    for name in os.listdir(out / 'logs'):
        if name.endswith('.log'):
            m = re.search(rf'\[INFO\] \[([\d.]+)\] \[{logger}\]: {text}',
                          (out / 'logs' / name).read_text())
            if m:
                return float(m.group(1))
    raise AssertionError(f'no "{text}" line of {logger} in {out}/logs')


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_the_end_signals_each_stage_together_and_sleeps_nowhere(tmp_path, monkeypatch,
                                                                mode):
    timeline = _Timeline(monkeypatch)
    run_through_ros(_short_experiment(1.0), str(tmp_path), domain_id=unique_domain_id(),
                    verbose=False, mode=mode, controller_state=False)
    assert [c for c in timeline.calls if c[0] == 'sleep'] == []
    others = {'joint1_controller', 'joint2_controller', 'trajectory_publisher',
              'plant_simulator'}
    # The first stages are the end itself, the rest the clean-up that finds all stopped.
    first, second = timeline.stages()[:2]
    if mode == 'lockstep':  # the recorder alone, first: it holds everything
        assert first == ([RECORDER], [RECORDER])
        assert set(second[0]) == others and set(second[1][:len(others)]) == others
        end = _stamp(tmp_path, RECORDER, 'complete:')
    else:  # everything else together, then the recorder, which takes what is left
        assert set(first[0]) == others and set(first[1]) == others
        assert second[0] == [RECORDER] and second[1][0] == RECORDER
        end = _stamp(tmp_path, 'plant_simulator', 'delivered:')
    interrupts = [t for kind, _, t in timeline.calls if kind == 'interrupt']
    # Not before the work ended (the log stamps and time.time(): the same system clock).
    assert _stamp(tmp_path, 'plant_simulator', 'done:') <= min(interrupts)
    assert end <= min(interrupts)


def test_a_killed_recorder_fails_the_run_naming_it(tmp_path):
    log = tmp_path / 'logs' / 'plant_simulator.log'

    def kill_recorder(pids):
        def watch():
            while 'progress: sample 1000/' not in (log.read_text() if log.exists() else ''):
                time.sleep(0.01)
            os.kill(pids[RECORDER], signal.SIGKILL)
        threading.Thread(target=watch, daemon=True).start()
    with pytest.raises(RunError, match=r'bag_recorder ended before the run did \(killed by '
                                       r'SIGKILL\): the bag .* is incomplete'):
        run_through_ros(_short_experiment(3.0), str(tmp_path), domain_id=unique_domain_id(),
                        verbose=False, mode='lockstep', controller_state=False,
                        on_start=kill_recorder)
    assert ros_run._LIVE == set()  # every other node process stopped
