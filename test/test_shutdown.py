"""Clean shutdown: SIGINT/SIGTERM, once or twice, stop every node with exit 0, no traceback."""

import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from conftest import unique_domain_id

# executable module, extra arguments, a log line that says the node is up
NODES = {
    'joint_controller': ('flexarm_control.nodes.joint_controller', [], 'cascaded_pid on'),
    'plant_simulator': ('flexarm_plants.nodes.plant_simulator',
                        ['-p', 'wait_for_subscribers:=1'], 'flywheel_rig ('),
    'trajectory_publisher': ('flexarm_control.nodes.trajectory_publisher', [], 'published'),
    'bag_recorder': ('flexarm_control.nodes.bag_recorder', ['-p', 'bag_path:={bag}'],
                     'recording'),
    'node_container': ('flexarm_control.nodes.node_container',
                       ['s=plant_simulator', 'c=joint_controller', 't=trajectory_publisher'],
                       'published'),
}
SIGNALS = {'SIGINT': [signal.SIGINT], 'SIGTERM': [signal.SIGTERM],
           'SIGINT twice': [signal.SIGINT, signal.SIGINT],
           'SIGTERM then SIGINT': [signal.SIGTERM, signal.SIGINT]}


def start(name, tmp_path, domain, more_ros_args=()):
    module, extra, ready = NODES[name]
    extra = [a.format(bag=tmp_path / 'bag') for a in extra] + list(more_ros_args)
    container_args = [a for a in extra if '=' in a and not a.startswith('-') and ':=' not in a]
    ros_args = [a for a in extra if a not in container_args]
    cmd = [sys.executable, '-m', module] + container_args + (
        ['--ros-args'] + ros_args if ros_args else [])
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, 'ROS_DOMAIN_ID': str(domain),
                                 'PYTHONUNBUFFERED': '1'})
    lines = []
    up = threading.Event()

    def pump():
        for line in proc.stdout:
            lines.append(line)
            if ready in line:
                up.set()
    reader = threading.Thread(target=pump, daemon=True)
    reader.start()
    return proc, lines, up, reader


def stop(proc, reader, signals):
    for sig in signals:
        proc.send_signal(sig)
        time.sleep(0.05)
    try:
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    reader.join(timeout=10)


@pytest.mark.parametrize('how', list(SIGNALS))
@pytest.mark.parametrize('name', list(NODES))
def test_signals_stop_nodes_cleanly(tmp_path, name, how):
    proc, lines, up, reader = start(name, tmp_path, unique_domain_id())
    try:
        # No wall-clock bound on the start that load could break: the process either comes
        # up (the line) or exits (the reader ends).
        while not up.wait(0.1):
            assert proc.poll() is None, ''.join(lines)
    finally:
        stop(proc, reader, SIGNALS[how])
    out = ''.join(lines)
    assert proc.returncode == 0, out
    assert 'Traceback' not in out and 'KeyboardInterrupt' not in out, out


def _processes_mentioning(text):
    """Return the pids of processes whose command line mentions ``text``."""
    pids = []
    for pid in os.listdir('/proc'):
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            with open(f'/proc/{pid}/cmdline', 'rb') as f:
                if text.encode() in f.read():
                    pids.append(int(pid))
        except OSError:
            pass
    return pids


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGINT, signal.SIGKILL])
def test_flexarm_run_leaves_no_node_process_behind(tmp_path, sig):
    out = tmp_path / 'run'
    proc = subprocess.Popen(
        [sys.executable, '-m', 'flexarm_control.cli', 'run', 'flywheel-pid-circle-coupled',
         '--output', str(out), '--domain-id', str(unique_domain_id())],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env={**os.environ, 'PYTHONUNBUFFERED': '1'},
        # As a shell without job control starts a background command: SIGINT ignored.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    try:
        # Wait until every node process is up (their parameter files name the folder).
        while len(_processes_mentioning(str(out / 'params'))) < 5:
            assert proc.poll() is None, proc.stdout.read()
            time.sleep(0.1)
        proc.send_signal(sig)
        output = proc.communicate(timeout=120)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
    # The nodes stop on the forwarded signal, or on SIGTERM from the kernel when their
    # parent is gone (SIGKILL); either way none is left.
    end = time.monotonic() + 60
    while _processes_mentioning(str(out)) and time.monotonic() < end:
        time.sleep(0.1)
    assert _processes_mentioning(str(out)) == []
    if sig != signal.SIGKILL:
        assert proc.returncode == 130, output


def _recovered_messages(bag, storage):
    """Count the messages a reader finds in a bag whose recorder was killed."""
    if storage == 'sqlite3':
        import sqlite3
        (db,) = list(bag.glob('*.db3'))
        with sqlite3.connect(db) as conn:
            return conn.execute('SELECT COUNT(*) FROM messages').fetchone()[0]
    from mcap.exceptions import McapError
    from mcap.records import Message
    from mcap.stream_reader import StreamReader
    (path,) = list(bag.glob('*.mcap'))
    count = 0
    with open(path, 'rb') as f:
        try:
            for record in StreamReader(f).records:
                count += isinstance(record, Message)
        except (McapError, EOFError, ValueError):
            pass  # the unfinished tail: no summary, no footer
    return count


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_killed_recorder_leaves_a_readable_bag(tmp_path, storage):
    # A recorder SIGKILLed loses at most its last flush period (0.5 s by default): killed
    # 0.8 s after 3 s of a 1 kHz publisher, its bag holds (nearly) every message.
    import rclpy
    from flexarm_control.ros_interface import qos
    from sensor_msgs.msg import JointState
    domain = unique_domain_id()
    bag = tmp_path / 'bag'
    proc, lines, up, reader = start('bag_recorder', tmp_path, domain,
                                    ['-p', f'storage:={storage}'])  # its topic: /joint_states
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('publisher', context=context)
    pub = node.create_publisher(JointState, '/joint_states', qos.LOCKSTEP_DATA)
    try:
        while not up.wait(0.1) or pub.get_subscription_count() == 0:
            assert proc.poll() is None, ''.join(lines)
        msg = JointState(name=['joint1'], position=[0.0])
        sent = 0
        start_time = time.monotonic()
        while time.monotonic() - start_time < 3.0:
            msg.header.stamp.nanosec = sent
            pub.publish(msg)
            sent += 1
            time.sleep(0.001)
        # Let the last flush period pass, then kill it outright.
        time.sleep(0.8)
        proc.kill()
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    reader.join(timeout=10)
    assert _recovered_messages(bag, storage) >= 0.95 * sent


def test_a_node_whose_exit_hangs_after_a_complete_run_is_killed_and_the_run_stands(
        tmp_path, monkeypatch, capsys):
    # Fast DDS 2.14 can deadlock in a participant's teardown while its peers leave (the
    # trajectory publisher, 1 run in ~40 of a loaded machine): the run's data is complete,
    # so the process is killed with a notice and the run is not failed for it.
    from flexarm_control.evaluation.recording import read_recording
    from flexarm_control.experiments import flywheel, ros_run
    from flexarm_control.experiments.runner import run_plain_loop
    stop, interrupt = ros_run._NodeProcess.stop, ros_run._NodeProcess.interrupt
    hanging = 'trajectory_publisher'

    def hanging_stop(self, timeout=ros_run.STOP_TIMEOUT_S):
        # SIGINT and no time to exit: as if it had not exited in time.
        return stop(self, timeout=0.0 if self.name == hanging else timeout)
    monkeypatch.setattr(ros_run._NodeProcess, 'stop', hanging_stop)
    monkeypatch.setattr(ros_run._NodeProcess, 'interrupt',
                        lambda self: None if self.name == hanging else interrupt(self))
    e = flywheel.make_experiment('pid', 'point_to_point', True, settle_time=0.2)
    bag = ros_run.run_through_ros(e, str(tmp_path), domain_id=unique_domain_id(),
                                  timeout=300, verbose=False, layout='controllers',
                                  controller_state=False)
    assert 'trajectory_publisher did not exit' in capsys.readouterr().err
    assert read_recording(bag).samples == run_plain_loop(e).samples


def test_a_node_that_crashes_on_its_way_out_after_a_complete_run_is_reported_and_the_run_stands(
        tmp_path, monkeypatch, capsys):
    # Seen once under load: a controller aborted on heap corruption (glibc) in its DDS
    # teardown after the run. The bag is complete: a notice names it, the run stands.
    # A node that dies before the end still fails the run ("exited early", ros_run).
    from flexarm_control.evaluation.recording import read_recording
    from flexarm_control.experiments import flywheel, ros_run
    from flexarm_control.experiments.runner import run_plain_loop
    interrupt = ros_run._NodeProcess.interrupt
    crashing = 'joint1_controller'

    def crash_on_interrupt(self):
        if self.name == crashing:
            self.proc.send_signal(signal.SIGABRT)  # as abort() in its teardown
        else:
            interrupt(self)
    monkeypatch.setattr(ros_run._NodeProcess, 'interrupt', crash_on_interrupt)
    e = flywheel.make_experiment('pid', 'point_to_point', True, settle_time=0.2)
    bag = ros_run.run_through_ros(e, str(tmp_path), domain_id=unique_domain_id(),
                                  timeout=300, verbose=False, layout='isolated',
                                  controller_state=False)
    err = capsys.readouterr().err
    assert 'joint1_controller crashed on its way out' in err and 'SIGABRT' in err, err
    assert read_recording(bag).samples == run_plain_loop(e).samples


# A node whose teardown never ends and holds the GIL meanwhile, as Fast DDS 2.14's
# participant deadlock does (ctypes.PyDLL calls keep the GIL): nothing in Python can end it.
_HUNG_TEARDOWN = '''
import ctypes, sys
import rclpy.node
from flexarm_control.ros_interface import node_main

class Finished(rclpy.node.Node):
    def __init__(self):
        super().__init__('hung_teardown')
    def finished(self):
        return True
    def close(self):
        print('closed', flush=True)
    def destroy_node(self):
        print('destroying', flush=True)
        ctypes.PyDLL(None).sleep(120)

node_main.TEARDOWN_DEADLINE_S = float(sys.argv[1])
sys.exit(node_main.run_node(Finished, 'hung_teardown', args=[]))
'''


def test_a_node_whose_teardown_hangs_holding_the_gil_ends_itself_with_its_stacks():
    env = {**os.environ, 'ROS_DOMAIN_ID': str(unique_domain_id())}
    # The bound is 2 s here; without it the run would outlast the 60 s timeout (120 s).
    done = subprocess.run([sys.executable, '-c', _HUNG_TEARDOWN, '2.0'], env=env,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 1, done.stderr[-2000:]
    assert done.stdout.split() == ['closed', 'destroying']  # close() ran before the bound
    assert 'Timeout' in done.stderr and 'in destroy_node' in done.stderr, done.stderr[-2000:]
