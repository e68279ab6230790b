"""
Run an experiment through the real ROS 2 nodes, in the process layout asked for.

Writes the experiment's resolved parameters (:func:`runner.resolved_parameters`), one
parameter file per node, and its reference (CSV) into ``<output>/params/``, starts the
nodes (the bag recorder, one ``joint_controller`` per joint, the trajectory publisher and
the plant simulator) with those files, waits for the work to end, then stops them (SIGINT,
so the recorder closes its bag cleanly) and returns the bag path. The work ends, in lockstep
with every node alive, once the recorder holds every expected message (``complete:``);
otherwise once the simulator's samples are acknowledged (``delivered:``, or its bounded wait
for a dead peer). No fixed wait follows: the recorder stops alone (first in lockstep; last
otherwise, once every publisher is gone, writing what its readers still hold), every other
process at the same moment. A recorder that ends before the run does fails the run, named.

Process layouts (:data:`LAYOUTS`; every result says which it used):

* ``isolated``: one process per node (fault isolation: a crashing law takes nothing else
  down; the fault-injection suite uses it);
* ``controllers``: the joint controllers share one process and executor, as ros2_control's
  controller_manager hosts its controllers; simulator and recorder have their own;
* ``shared``: every node in one process and executor (speed).

Each process is ``python -m <module>`` (a node alone) or the node container
(:mod:`flexarm_control.nodes.node_container`), so no ``ros2`` CLI is needed; under a real
ROS install the same nodes are ``ros2 run flexarm_control <node>`` with the same files.
The start is a handshake: the recorder publishes (latched) ``/bag_recorder/ready`` once it
has matched every publisher, and the simulator (``start_after``) starts only then, and only
once its own command input has matched its writers (``wait_for_command_publishers``); the
writers whose readers only they can see (the controllers' commands and states, the mux's
group command) hold their samples until those readers have matched
(``wait_for_subscribers``). In lockstep the recorder then reports ``complete:`` once it
holds every expected message; a real-time run ends on its duration and the recorder
reports what it kept.
"""

import ctypes
import ctypes.util
from dataclasses import dataclass
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time

import yaml

from flexarm_control.experiments.ros_run_options import (  # noqa: F401 (here as before)
    COMMAND_PATHS, LAYOUTS, MODES)
from flexarm_control.experiments.runner import (
    build_plant, initial_position, reference_trajectory, resolved_parameters, sample_count,
    SIMULATOR_NODE)
from flexarm_control.trajectories.trajectory_file import write_trajectory_csv

RECORDED_TOPICS = (
    ('/joint_states', 'sensor_msgs/msg/JointState'),
    ('/joint_commands', 'flexarm_msgs/msg/JointCommand'),
    ('/reference_trajectory', 'trajectory_msgs/msg/JointTrajectory'),
    ('/plant_simulator/true_state', 'sensor_msgs/msg/JointState'),
    # Every controller's resolved parameters (latched): what flexarm replay reads.
    ('/flexarm/node_parameters', 'std_msgs/msg/String'),
)
COUPLING_TORQUE = ('/coupling_torque', 'flexarm_msgs/msg/CouplingTorque')
RECORDER = 'bag_recorder'
TRAJECTORY_PUBLISHER = 'trajectory_publisher'
SCHEDULE_FILE = 'applied_commands.csv'

# executable (node kind) -> module run by ``python -m`` when the node has a process alone
MODULES = {
    'plant_simulator': 'flexarm_plants.nodes.plant_simulator',
    'joint_controller': 'flexarm_control.nodes.joint_controller',
    'trajectory_publisher': 'flexarm_control.nodes.trajectory_publisher',
    'bag_recorder': 'flexarm_control.nodes.bag_recorder',
    'command_mux': 'flexarm_control.nodes.command_mux',
}
# Per-joint command topics of the unstamped direct paths ({joint}: the joint's name).
DIRECT_TOPICS = {'float64_multi_array': '/{joint}_effort_controller/commands',
                 'float64': '/{joint}/effort_command'}
MUX = 'command_mux'
GROUP_COMMAND = ('/effort_controller/commands', 'std_msgs/msg/Float64MultiArray')
CONTAINER = 'flexarm_control.nodes.node_container'


class RunError(RuntimeError):
    """A node failed or the run did not finish; the message says which."""


_PR_SET_PDEATHSIG = 1
_LIVE = set()  # every node process started and not yet stopped (see stop_all)
_LIVE_LOCK = threading.Lock()


try:
    _prctl = ctypes.CDLL(ctypes.util.find_library('c'), use_errno=True).prctl
except (OSError, AttributeError):  # not Linux
    _prctl = None


def _start_child(fifo=None):
    """
    In the child before exec: die with the parent; with ``fifo`` (a sched_param), SCHED_FIFO.

    The policy is set before the interpreter starts, as ``chrt -f`` does, so every thread the
    process creates (the DDS library's receive threads among them) inherits it; a priority
    set later by a node reaches only its own thread. A refusal is seen by the parent
    (:func:`_fifo_refused`), not raised here. ``fifo`` is built before the fork: the child
    makes system calls only.
    """
    _die_with_parent()
    if fifo is not None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, fifo)
        except OSError:
            pass


def _fifo_refused(pid):
    """Whether process ``pid`` does not run under SCHED_FIFO (its start could not set it)."""
    try:
        return os.sched_getscheduler(pid) != os.SCHED_FIFO
    except OSError:
        return False  # already gone: its own error is reported


def _die_with_parent():
    """
    Ask, in the child before exec, for SIGTERM when the process that started it dies.

    Even a SIGKILLed ``flexarm run`` then leaves no node behind (the nodes stop cleanly on
    SIGTERM and the recorder closes its bag). Only a C call, resolved before the fork, runs
    in the child.
    """
    if _prctl is not None:
        _prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)


#: How long a node process may take to exit after SIGINT before it is killed, s.
STOP_TIMEOUT_S = 10.0
#: Exit codes of a crash (killed by the signal) that, in a node process's teardown after a
#: complete run, are reported without failing the run (the bag holds everything by then).
TEARDOWN_CRASHES = (-signal.SIGSEGV, -signal.SIGABRT, -signal.SIGBUS)


def stop_all(timeout=STOP_TIMEOUT_S):
    """Stop every node process this process started and has not stopped yet."""
    with _LIVE_LOCK:
        procs = list(_LIVE)
    for p in procs:
        p.interrupt()
    for p in procs:
        p.stop(timeout)


class _NodeProcess:
    """One process (a node, or several in the container), its output saved to a log file."""

    def __init__(self, name, cmd, env, log_dir, echo=None, priority=0):
        self.name = name
        self.hung = False
        self.log_path = os.path.join(log_dir, f'{name}.log')
        self._log = open(self.log_path, 'w', buffering=1)  # line by line: watchable
        fifo = os.sched_param(priority) if priority > 0 else None
        self.proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, bufsize=1,
                                     start_new_session=True,
                                     preexec_fn=lambda: _start_child(fifo))
        self._thread = threading.Thread(target=self._pump, args=(echo,), daemon=True)
        self._thread.start()
        # Only a whole object is live: stop_all() from a signal handler may run between
        # any two lines here (a child started before this line still gets SIGTERM when
        # this process exits, _start_child).
        with _LIVE_LOCK:
            _LIVE.add(self)

    def _pump(self, echo):
        for line in self.proc.stdout:
            self._log.write(line)
            if echo is not None:
                echo(self.name, line)
        self._log.flush()

    def interrupt(self):
        """Send SIGINT without waiting (see :meth:`stop`)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)

    def stop(self, timeout=STOP_TIMEOUT_S):
        """SIGINT, then SIGKILL after ``timeout`` (``hung`` is then True); return the exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.hung = True
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self._thread.join(timeout=2.0)
        if not self._log.closed:
            self._log.close()
        with _LIVE_LOCK:
            _LIVE.discard(self)
        return self.proc.returncode

    def tail(self, lines=15):
        try:
            with open(self.log_path) as f:
                return ''.join(f.readlines()[-lines:])
        except OSError:
            return ''


def _exit_status(code):
    """Say how a process ended: ``code 1``, ``killed by SIGKILL``."""
    if code is not None and code < 0:
        try:
            return f'killed by {signal.Signals(-code).name}'
        except ValueError:
            pass
    return f'code {code}'


def _exit_failure(p, code):
    """
    Say how node process ``p``'s exit failed after a complete run; None if it did not.

    The run stands either way (the bag holds everything by then). Seen: Fast DDS 2.14
    deadlocking in the participant's teardown while peers leave (rmw destroy_participant
    waits for a discovery callback that waits for a lock: 1 run in ~40 of a loaded
    machine, docs/integration.md), and once a controller aborting on heap corruption
    (glibc's malloc check) in its teardown, under load.
    """
    if p.hung:
        return f'did not exit within {STOP_TIMEOUT_S:g} s of SIGINT (killed)'
    if code in TEARDOWN_CRASHES:
        last = p.tail(1).strip()
        return f'crashed on its way out ({_exit_status(code)}{": " + last if last else ""})'
    return None


def _check_running(procs):
    """Raise RunError naming the first of ``procs`` that has exited, with its log's tail."""
    for p in procs:
        if p.proc.poll() is not None:
            raise RunError(f'{p.name} exited early ({_exit_status(p.proc.returncode)}):\n'
                           f'{p.tail()}')


def _recorder_lost(recorder, bag):
    """Return the error of a recorder that ended before the run did, or failed."""
    return (f'{recorder.name} ended before the run did ({_exit_status(recorder.proc.returncode)}):'
            f' the bag {bag} is incomplete\n{recorder.tail()}')


def process_groups(node_kinds, layout):
    """
    Split the nodes into processes.

    Parameters
    ----------
    node_kinds : dict
        ``{node name: executable}`` in start order.
    layout : {'isolated', 'controllers', 'shared'}
        See the module docstring.

    Returns
    -------
    list of list of str
        Node names per process.

    """
    if layout not in LAYOUTS:
        raise ValueError(f'layout must be one of {", ".join(LAYOUTS)} (got {layout!r})')
    names = list(node_kinds)
    if layout == 'shared':
        return [names]
    if layout == 'isolated':
        return [[n] for n in names]
    controllers = [n for n in names if node_kinds[n] == 'joint_controller']
    return [controllers] + [[n] for n in names if node_kinds[n] != 'joint_controller']


def _write_params(path, node, parameters):
    with open(path, 'w') as f:
        yaml.safe_dump({node: {'ros__parameters': parameters}}, f)
    return path


@dataclass
class RunPlan:
    """
    Everything a run through the nodes needs, as files.

    ``flexarm run`` and the experiment launch file both start what a plan names.

    Attributes
    ----------
    nodes : dict
        ``{node name: (executable, parameter file)}`` in start order (the recorder first,
        the simulator last).
    bag, log_dir, param_dir : str
        Where the bag, the logs (and the simulator's applied-command log) and the
        parameter files go.
    samples : int
        Samples the simulator publishes.
    mode : {'lockstep', 'realtime'}
        The simulator's stepping.

    """

    nodes: dict
    bag: str
    log_dir: str
    param_dir: str
    samples: int
    mode: str


def plan_run(experiment, output_dir, storage='mcap', mode='lockstep', controller_state=True,
             command_delay_samples=0, realtime_options=None, command_path='direct',
             record=True, node_parameters=None, overwrite=False):
    """
    Write the parameter files of a run of ``experiment`` and return its :class:`RunPlan`.

    See :func:`run_through_ros` for the parameters; ``record=False`` leaves the recorder
    out. The simulator starts only once the recorder says (latched
    ``/bag_recorder/ready``) that it has matched every publisher, so no sample can be
    lost to late discovery, however the nodes are started. The recorder finishes by
    itself: in lockstep once it holds every expected message, in real time after 1 s
    without one. ``node_parameters`` (``{node name: {parameter: value}}``) overrides what
    the plan gives a node (e.g. the trajectory publisher's ``publish_delay``).
    ``overwrite`` replaces an existing bag of ``output_dir``; without it that is refused.
    """
    if mode not in MODES:
        raise ValueError(f'mode must be one of {", ".join(MODES)} (got {mode!r})')
    if command_path not in COMMAND_PATHS:
        raise ValueError(f'command_path must be one of {", ".join(COMMAND_PATHS)} '
                         f'(got {command_path!r})')
    parameters = resolved_parameters(experiment)
    plant_parameters = dict(parameters[SIMULATOR_NODE])
    controllers = {node: dict(p, publish_controller_state=bool(controller_state),
                              qos_profile=mode)
                   for node, p in parameters.items() if node != SIMULATOR_NODE}
    plant, ts = build_plant(plant_parameters)
    traj = reference_trajectory(experiment, ts)
    n = sample_count(experiment, traj, ts)
    bag = os.path.join(output_dir, 'bag')
    log_dir = os.path.join(output_dir, 'logs')
    param_dir = os.path.join(output_dir, 'params')
    if os.path.lexists(bag):
        if not overwrite:
            raise RunError(f'{bag} exists already; choose another output folder or '
                           f'overwrite it')
        shutil.rmtree(bag) if os.path.isdir(bag) and not os.path.islink(bag) \
            else os.remove(bag)
    os.makedirs(log_dir, exist_ok=True)
    os.makedirs(param_dir, exist_ok=True)
    reference_file = os.path.join(param_dir, 'reference.csv')
    write_trajectory_csv(traj, reference_file)

    recorded = list(RECORDED_TOPICS)
    if plant.measure().coupling_torque is not None:
        recorded.append(COUPLING_TORQUE)
    if controller_state:
        recorded += [(f'/{node}/controller_state', 'flexarm_msgs/msg/ControllerState')
                     for node in controllers]
    if command_path == 'mux':
        recorded.append(GROUP_COMMAND)
        plant_parameters.update({'command_interface': 'float64_multi_array',
                                 'command_topic': GROUP_COMMAND[0],
                                 'command_joints': list(plant.joint_names)})
    elif command_path in DIRECT_TOPICS:
        recorded.remove(('/joint_commands', 'flexarm_msgs/msg/JointCommand'))
        plant_parameters.update({'command_interface': command_path,
                                 'command_topic': DIRECT_TOPICS[command_path]})
        for p in controllers.values():
            p.update(command_interface=command_path,
                     command_topic=DIRECT_TOPICS[command_path])
    # Publishers the recorder must have matched before the simulator may start (all of
    # them: a sample published before its reader matched the writer is lost, VOLATILE).
    # The simulator checks, in turn, that its own publishers have their subscribers.
    expected = {t: 1 for t, _ in recorded}
    expected['/joint_commands'] = len(controllers)
    expected['/flexarm/node_parameters'] = len(controllers)
    # Lockstep: messages the run must leave in the bag; the recorder is stopped only when
    # it has written them (under load it lags behind the simulator's end).
    counts = {t: n for t, _ in recorded}
    counts.update({'/joint_commands': n * len(controllers), '/reference_trajectory': 1,
                   '/flexarm/node_parameters': len(controllers)})
    # Discovery matches the two ends of a pair each on its own, and a sample sent before
    # both ends know each other is lost (VOLATILE). The recorder's handshake covers its own
    # readers; the simulator's command reader must have matched its writers (the
    # controllers, or the mux); and each command writer holds its samples until it has
    # matched its readers (the mux once answered sample 0 into nothing after both reader
    # gates had passed).
    plant_parameters['wait_for_command_publishers'] = (
        1 if command_path == 'mux' else len(controllers))
    commands_recorded = any(t == '/joint_commands' for t, _ in recorded)
    for p in controllers.values():
        p['wait_for_subscribers'] = 1 + int(record and commands_recorded)
        p['wait_for_state_subscribers'] = int(record and bool(controller_state))
    plant_parameters.update({
        'mode': mode, 'duration': (n - 1) * ts,
        'initial_position': list(initial_position(experiment, traj, plant.joint_names)),
        'wait_for_subscribers': len(controllers) + 1, 'wait_for_truth_subscribers': 1,
        'start_after': f'/{RECORDER}/ready', 'start_delay': 0.0,
        'command_delay_samples': int(command_delay_samples),
        'schedule_file': os.path.join(log_dir, SCHEDULE_FILE), **(realtime_options or {})})
    recorder = {
        'bag_path': bag, 'storage': storage, 'qos_profile': mode,
        'topics': [t for t, _ in recorded], 'types': [t for _, t in recorded],
        'expected_publishers': [expected.get(t, 0) for t, _ in recorded],
        'expected_messages': ([counts[t] for t, _ in recorded] if mode == 'lockstep'
                              else [0]),
        'idle_timeout': 0.0 if mode == 'lockstep' else 1.0}
    overrides = dict(node_parameters or {})
    known = set(controllers) | {SIMULATOR_NODE, RECORDER, TRAJECTORY_PUBLISHER, MUX}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise ValueError(f'node_parameters: no node {", ".join(unknown)} in this run '
                         f'(nodes: {", ".join(sorted(known))})')
    for node, p in controllers.items():
        p.update(overrides.get(node, {}))
    recorder.update(overrides.get(RECORDER, {}))
    nodes = {}
    if record:
        nodes[RECORDER] = ('bag_recorder', _write_params(
            os.path.join(param_dir, f'{RECORDER}.yaml'), RECORDER, recorder))
    else:
        plant_parameters.update({'wait_for_subscribers': len(controllers),
                                 'wait_for_truth_subscribers': 0, 'start_after': '',
                                 'start_delay': 1.0})
    plant_parameters.update(overrides.get(SIMULATOR_NODE, {}))
    controller_file = os.path.join(param_dir, 'controllers.yaml')
    with open(controller_file, 'w') as f:
        yaml.safe_dump({node: {'ros__parameters': p} for node, p in controllers.items()}, f)
    nodes.update({node: ('joint_controller', controller_file) for node in controllers})
    nodes[TRAJECTORY_PUBLISHER] = ('trajectory_publisher', _write_params(
        os.path.join(param_dir, f'{TRAJECTORY_PUBLISHER}.yaml'), TRAJECTORY_PUBLISHER,
        {'trajectory_file': reference_file, **overrides.get(TRAJECTORY_PUBLISHER, {})}))
    if command_path == 'mux':
        nodes[MUX] = ('command_mux', _write_params(
            os.path.join(param_dir, f'{MUX}.yaml'), MUX, {
                'joints': list(plant.joint_names), 'input_topic': '/joint_commands',
                'output_topic': GROUP_COMMAND[0], 'qos_profile': mode,
                # Lockstep waits for every joint (the simulator's own watchdog decides).
                'timeout': 30.0 if mode == 'lockstep' else 0.005,
                'wait_for_subscribers': 1 + int(record),  # the simulator, the recorder
                **overrides.get(MUX, {})}))
    nodes[SIMULATOR_NODE] = ('plant_simulator', _write_params(
        os.path.join(param_dir, f'{SIMULATOR_NODE}.yaml'), SIMULATOR_NODE,
        plant_parameters))
    return RunPlan(nodes, bag, log_dir, param_dir, n, mode)


def process_commands(plan, layout):
    """
    Return the command line of each process of ``plan`` in ``layout``.

    Returns
    -------
    list of (process name, node names, argv)
        ``argv`` without the interpreter: ``['-m', module, ...]``.

    """
    groups = process_groups({name: kind for name, (kind, _) in plan.nodes.items()}, layout)
    out = []
    for group in groups:
        files = []
        for name in group:
            if plan.nodes[name][1] not in files:
                files.append(plan.nodes[name][1])
        param_args = [a for path in files for a in ('--params-file', path)]
        if len(group) == 1:
            name = group[0]
            argv = ['-m', MODULES[plan.nodes[name][0]], '--ros-args', '-r',
                    f'__node:={name}'] + param_args
            process = name
        else:
            argv = ['-m', CONTAINER] + [f'{name}={plan.nodes[name][0]}' for name in group] \
                + ['--ros-args'] + param_args
            process = 'container' if layout == 'shared' else 'controllers'
        out.append((process, group, argv))
    return out


def run_through_ros(experiment, output_dir, storage='mcap', domain_id=None, timeout=900.0,
                    verbose=True, mode='lockstep', controller_state=True, layout='isolated',
                    command_delay_samples=0, realtime_options=None, on_start=None,
                    command_path='direct', allow_dead=(), node_parameters=None,
                    overwrite=False, extra_env=None, process_priority=0):
    """
    Run ``experiment`` through the ROS nodes; return the recorded bag's path.

    Parameters
    ----------
    experiment : flexarm_control.experiments.runner.Experiment
        What to run.
    output_dir : str
        Created if needed; receives ``bag/``, ``logs/`` (one per process, and the
        simulator's applied-command log ``applied_commands.csv``) and ``params/`` (the
        parameter files and reference CSV the nodes were started with).
    storage : {'mcap', 'sqlite3'}
        Bag storage plugin.
    domain_id : int, optional
        ROS_DOMAIN_ID for every process (isolates parallel runs).
    timeout : float
        Wall-clock limit for the simulation, s.
    verbose : bool
        Echo the simulator's progress lines.
    mode : {'lockstep', 'realtime'}
        Simulator stepping mode (and the QoS profile of every node).
    controller_state : bool
        Publish and record each controller's ``~/controller_state`` (internals, errors).
        Studies turn it off: two of the seven messages of a step, not needed for metrics.
    layout : {'isolated', 'controllers', 'shared'}
        Process layout (module docstring).
    command_delay_samples : int
        The simulator's computation delay (0: ideal; 1: a digital rig).
    realtime_options : dict, optional
        Extra simulator parameters for real time (``realtime_priority``, ``cpu_affinity``,
        ``switch_interval``, ``gc_mode``, ``realtime_timeout_samples``).
    on_start : callable(dict), optional
        Called with ``{process name: pid}`` once the recorder is ready, as the simulator
        starts (the profiler attaches py-spy to every process then).
    command_path : {'direct', 'mux', 'float64_multi_array', 'float64'}
        ``direct``: the controllers' JointCommands go to the simulator; ``mux``: through
        the command_mux into one std_msgs/Float64MultiArray on
        ``/effort_controller/commands``, which the simulator takes as a ros2_control
        group effort controller would (the ros2_control path, end to end);
        ``float64_multi_array`` / ``float64``: each controller publishes its joint's
        effort unstamped on its own topic (``/<joint>_effort_controller/commands`` /
        ``/<joint>/effort_command``), as to per-joint forward controllers.

    allow_dead : sequence of str
        Nodes whose process may die during the run (fault injection kills them); the run
        then does not wait for the recorder to hold every expected message.
    node_parameters : dict, optional
        ``{node name: {parameter: value}}`` over what the plan gives each node.
    overwrite : bool
        Replace an existing ``output_dir/bag`` (refused otherwise).
    extra_env : dict, optional
        Environment variables for every node process (a cluster task sets
        ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``).
    process_priority : int
        0..99: start every node process under SCHED_FIFO with this priority, as
        ``chrt -f`` would, except the recorder's own (it keeps the default scheduler).
        Real time on a loaded machine needs it: a priority set by a node after start-up
        does not reach the DDS threads that deliver its messages. Give the simulator's
        stepping thread a higher one (``realtime_options={'realtime_priority': ...}``).
        Where the OS refuses it, a notice is printed and the run goes on with the
        default scheduler.

    Raises
    ------
    RunError
        If a node exits with an error or the run exceeds ``timeout``; in lockstep with
        no node allowed to die, also if the simulator applied zero effort for a sample
        because no command came within its ``command_timeout`` (a starved controller:
        the run is then not the plain loop's, :func:`check_every_command_applied`).

    """
    if not (isinstance(process_priority, int) and 0 <= process_priority <= 99):
        raise ValueError(f'process_priority must be an integer 0..99 (got {process_priority!r})')
    plan = plan_run(experiment, output_dir, storage=storage, mode=mode,
                    controller_state=controller_state,
                    command_delay_samples=command_delay_samples,
                    realtime_options=realtime_options, command_path=command_path,
                    node_parameters=node_parameters, overwrite=overwrite)
    bag, log_dir = plan.bag, plan.log_dir
    env = dict(os.environ, **(extra_env or {}))
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')
    env['PYTHONUNBUFFERED'] = '1'

    events = {key: threading.Event() for key in ('ready', 'complete', 'done', 'delivered')}
    patterns = [('ready', f'[{RECORDER}]', 'ready:'),
                ('complete', f'[{RECORDER}]', 'complete:'),
                ('done', f'[{SIMULATOR_NODE}]', 'done:'),
                ('delivered', f'[{SIMULATOR_NODE}]', 'delivered:'),
                ('delivered', f'[{SIMULATOR_NODE}]', 'not every sample was acknowledged')]

    def echo(process, line):
        for key, logger, text in patterns:
            if logger in line and text in line:
                events[key].set()
        if verbose and ('progress' in line or 'done:' in line or 'realtime:' in line
                        or 'latency' in line or 'ERROR' in line or 'FATAL' in line):
            print(f'  [{process}] {line.rstrip()}', flush=True)

    procs = []
    by_node = {}
    try:
        for process, group, argv in process_commands(plan, layout):
            priority = 0 if group == [RECORDER] else process_priority
            proc = _NodeProcess(process, [sys.executable] + argv, env, log_dir, echo,
                                priority)
            if priority and _fifo_refused(proc.proc.pid):
                print(f'flexarm: SCHED_FIFO priority {priority} not permitted here; '
                      f'{process} runs with the default scheduler', file=sys.stderr,
                      flush=True)
            procs.append(proc)
            for name in group:
                by_node[name] = proc
        simulator, recorder = by_node[SIMULATOR_NODE], by_node[RECORDER]
        killed = {by_node[n] for n in allow_dead if n in by_node}
        ready_by = time.monotonic() + 120.0
        while not events['ready'].wait(0.05):
            _check_running(procs)
            if time.monotonic() > ready_by:
                raise RunError('the recorder did not match every publisher and hold every '
                               'latched message within 120 s:\n'
                               f'{recorder.tail()}')
        if on_start is not None:
            on_start({p.name: p.proc.pid for p in procs})
        # Lockstep with every node alive: the work is over once the recorder holds every
        # expected message (under load it lags behind the simulator's end). Otherwise (real
        # time, or a node allowed to die): once the simulator's samples are acknowledged
        # by every live subscriber (its own wait is bounded: ack_wait), so they are in
        # the recorder's reader caches; the recorder writes what is held when it stops.
        end = 'complete' if mode == 'lockstep' and not allow_dead else 'delivered'
        deadline = time.monotonic() + timeout
        done_at = None
        while not (events['done'].is_set() and events[end].is_set()):
            if simulator.proc.poll() is not None and not events['done'].is_set():
                raise RunError(f'plant_simulator exited early '
                               f'({_exit_status(simulator.proc.returncode)}):\n'
                               f'{simulator.tail()}')
            if simulator.proc.poll() is not None and end == 'delivered':
                break  # it said done and has exited: nothing of its own is owed any more
            if recorder.proc.poll() is not None and recorder not in killed and not (
                    recorder is simulator or events['complete'].is_set()
                    or (mode == 'realtime' and events['done'].is_set()
                        and recorder.proc.returncode == 0)):
                raise RunError(_recorder_lost(recorder, bag))
            # The simulator exits on its own once its samples are acknowledged; nothing
            # else may exit before the end.
            _check_running([p for p in procs if p not in killed and p is not recorder
                            and not (p is simulator and events['done'].is_set())])
            if time.monotonic() > deadline:
                raise RunError(f'the run did not finish within {timeout:.0f} s')
            if done_at is None and events['done'].is_set():
                done_at = time.monotonic()
            if done_at is not None and time.monotonic() > done_at + 60.0:
                what, p = (('the recorder to hold every message', recorder)
                           if end == 'complete' else ('the simulator to exit', simulator))
                raise RunError(f'the run did not end within 60 s of the simulation\'s end '
                               f'(waiting for {what}):\n{p.tail()}')
            events[end].wait(0.02)
        # Stop at once, all together where the recorder allows: it stops alone, first
        # when it holds everything (lockstep), else last, once every publisher is gone and
        # nothing more can reach it. A participant vanishing while the recorder tears down
        # its own crashed it once (SIGSEGV after the bag was closed, 1 run in ~150).
        others = [p for p in procs if p is not recorder]
        stages = [[recorder], others] if end == 'complete' else [others, [recorder]]
        for stage in stages:
            for p in stage:
                p.interrupt()
            for p in stage:
                code = p.stop()
                if p is recorder and code not in (0, -signal.SIGINT) and p not in killed:
                    raise RunError(_recorder_lost(recorder, bag))
                failure = None if p is recorder or p in killed else _exit_failure(p, code)
                if failure:
                    print(f'flexarm: {p.name} {failure} after the run was over; the bag is '
                          'complete', file=sys.stderr, flush=True)
                    continue
                if code not in (0, -signal.SIGINT) and p not in killed:
                    raise RunError(f'{p.name} failed ({_exit_status(code)}):\n{p.tail()}')
    finally:
        for p in procs:
            p.stop(timeout=5.0)
    if mode == 'lockstep' and not allow_dead:
        check_every_command_applied(simulator_summary(output_dir))
    return bag


def check_every_command_applied(summary):
    """
    Raise :class:`RunError` if a lockstep run's simulator zeroed a joint's effort.

    A lockstep sample waits ``command_timeout`` (wall time) for each joint's command and
    then applies zero effort, as a drive's watchdog would, so that a dead controller
    does not stall the others. With every controller alive that happens only when the
    machine starved one for longer; the run then differs from the plain loop (the plant
    took zero effort there) and its numbers must not be used as if it did not.
    """
    missed = {j: n for j, n in summary.get('missed_commands', {}).items() if n}
    if missed:
        raise RunError(
            f'the simulator applied zero effort for {sum(missed.values())} sample(s) ('
            + ', '.join(f'{j}: {n}' for j, n in missed.items())
            + '): no command came within its command_timeout (0.5 s of wall time unless '
            'set), so this lockstep run is not the plain loop\'s. The machine starved the '
            'controllers: run it again with less beside it (a study: --resume), or give the '
            'simulator more time (flexarm run/study --command-timeout 10; in Python '
            "run_through_ros(..., node_parameters={'plant_simulator': "
            "{'command_timeout': 10.0}})).")


def simulator_summary(output_dir):
    """
    Parse the simulator's end-of-run lines from the run's logs.

    Returns
    -------
    dict
        ``samples``, ``wall_s``, ``samples_per_s``, ``cpu_s`` (the simulator process's CPU
        time while stepping), ``missed_commands`` (``{joint: samples}`` given zero effort
        for want of a command in lockstep) and, where logged, ``latency_p50_ms``,
        ``latency_p99_ms``, ``latency_max_ms``, ``realtime_factor``, ``late_wakeups``,
        ``cpu_wait_ms`` (how long the stepping thread waited for a CPU) and ``steal_ms``
        (the hypervisor's steal over the real-time run, all CPUs).

    """
    text = ''
    log_dir = os.path.join(output_dir, 'logs')
    for name in sorted(os.listdir(log_dir)):
        if name.endswith('.log'):
            with open(os.path.join(log_dir, name)) as f:
                text += f.read()
    out = {}
    m = re.search(rf'\[{SIMULATOR_NODE}\]: done: (\d+) samples published in ([\d.]+) s wall'
                  r'([^\n]*)', text)
    if m is None:
        raise RunError(f'no end-of-run line from the simulator in {log_dir}')
    out['samples'], out['wall_s'] = int(m.group(1)), float(m.group(2))
    done_line = m.group(3)
    out['samples_per_s'] = out['samples'] / max(out['wall_s'], 1e-9)
    m = re.search(r'process CPU ([\d.]+) s', text)
    if m:
        out['cpu_s'] = float(m.group(1))
    m = re.search(r'missed commands \{([^}]*)\}', done_line)
    if m:
        out['missed_commands'] = {j: int(n) for j, n in re.findall(r"'([^']+)': (\d+)",
                                                                   m.group(1))}
    m = re.search(r'latency measurement->command: median ([\d.]+) ms, p99 ([\d.]+) ms, '
                  r'max ([\d.]+) ms', text)
    if m:
        out.update(latency_p50_ms=float(m.group(1)), latency_p99_ms=float(m.group(2)),
                   latency_max_ms=float(m.group(3)))
    m = re.search(r'realtime: factor ([\d.]+) \(simulated/wall\), late wake-ups (\d+)', text)
    if m:
        out.update(realtime_factor=float(m.group(1)), late_wakeups=int(m.group(2)))
    for key, pattern in (('cpu_wait_ms', 'stepping thread waited for a CPU'),
                         ('steal_ms', 'hypervisor steal')):
        m = re.search(rf'realtime: factor .*; {pattern} (\d+) ms', text)
        if m:
            out[key] = float(m.group(1))
    return out
