"""
One experiment definition, two ways to run it: the plain-Python loop and the ROS nodes.

An :class:`Experiment` names a plant configuration and a controller configuration (YAML
files in ``config/``, the same ones the nodes take with ``--params-file``), a reference
trajectory and the parameter overrides that make this run differ from the files (e.g. the
spring removed, another gain). :func:`resolved_parameters` applies the overrides once; the
plain loop (:func:`run_plain_loop`) builds the plant and controller classes from the result,
and :func:`flexarm_control.experiments.ros_run.run_through_ros` writes the same result into
parameter files for the node processes. Both then step with the same sample clock, so they
give the same samples (the lockstep tests assert it to 1e-9 for every study).
"""

from dataclasses import dataclass, field
import copy
import functools
import itertools
import math
import operator
from typing import Callable, Optional

import numpy as np
import yaml

from flexarm_control.config_files import config_dir, config_path  # noqa: F401 (re-exported)
from flexarm_control.controllers import (
    InvalidMeasurement, JointMeasurement, make_controller, ReferenceSample)
from flexarm_control.evaluation.recording import Recording
from flexarm_control.realtime import paused_gc
from flexarm_control.timing import sample_time_ns, sample_times, transported_seconds
from flexarm_control.trajectories import SampledTrajectory
from flexarm_plants.plant_interface import get_plant, params_from_dict, sample_accessors

SIMULATOR_NODE = 'plant_simulator'


@dataclass(frozen=True)
class Experiment:
    """
    One run of a study.

    Attributes
    ----------
    name : str
        Unique name, e.g. ``flywheel-dic-circle-coupled``.
    plant_config : str
        YAML file (in ``config/`` or a path) with a ``plant_simulator`` section:
        ``plant`` (a key of :data:`flexarm_plants.plant_interface.PLANTS`), ``sample_time``
        and ``rig`` (the plant's parameter dataclass fields).
    controller_config : str
        YAML file with one section per controller node: ``joint_name``,
        ``controller_type``, ``sample_time``, ``gains`` and optionally
        ``friction_compensation_file``.
    trajectory : callable
        ``trajectory(sample_time) -> SampledTrajectory``: the reference, named by the
        plant's joints.
    settle_time : float
        Time recorded after the trajectory ends, s.
    plant_overrides : tuple of (str, value)
        Simulator parameters replacing the file's, e.g. ``(('rig.coupled', False),)``.
    controller_overrides : tuple of (str, str, value)
        ``(node, parameter, value)``, e.g. ``(('joint1_controller', 'gains.k', 2.0),)``.
    initial_position : tuple of float, optional
        Initial joint positions; default the reference at t = 0.
    stop_after : float, optional
        End the run after this many seconds (simulated) instead of at the end of the
        trajectory plus settle time: a shorter check of the same experiment.
    study : str
        The study the experiment belongs to.
    info : dict
        What the study's tables group by (controller, trajectory, speed, ...).

    """

    name: str
    plant_config: str
    controller_config: str
    trajectory: Callable[[float], SampledTrajectory]
    settle_time: float = 0.5
    plant_overrides: tuple = ()
    controller_overrides: tuple = ()
    initial_position: Optional[tuple] = None
    study: str = ''
    stop_after: Optional[float] = None
    info: dict = field(default_factory=dict, compare=False, hash=False)


def lookup(table, name):
    """Return ``table[name]`` of an experiment registry (ValueError listing the names)."""
    if name not in table:
        raise ValueError(f'unknown experiment {name!r}; valid: {", ".join(sorted(table))}')
    return table[name]


def _set_dotted(params, dotted, value):
    """Set ``a.b.c`` in a nested parameter mapping (creating levels as needed)."""
    keys = dotted.split('.')
    level = params
    for key in keys[:-1]:
        level = level.setdefault(key, {})
    level[keys[-1]] = list(value) if isinstance(value, tuple) else value


def node_sections(doc):
    """
    Return a ROS parameter file's node sections keyed by plain node name.

    A file may key a section by the node's name (``joint1_controller``), its fully
    qualified name (``/arm/joint1_controller``) or a wildcard (``/**/joint1_controller``,
    which matches the node in any namespace); ``/**`` (every node) is left out.
    """
    out = {}
    for key, section in (doc or {}).items():
        if key == '/**':
            continue
        out[str(key).rsplit('/', 1)[-1]] = section
    return out


def write_every_node_params(path, parameters):
    """Write a ROS parameter file giving every node (``/**``) ``parameters``; return ``path``."""
    with open(path, 'w') as f:
        yaml.safe_dump({'/**': {'ros__parameters': dict(parameters)}}, f)
    return path


@functools.lru_cache(maxsize=64)
def _parsed_sections(text):
    # Keyed by the file's text: a study resolves the same two files for every run (their
    # YAML parsing was 3 % of a plain flywheel study's CPU); an edited file is parsed again.
    return node_sections(yaml.safe_load(text))


def _node_sections(path):
    """Return the file's ``{node: section}`` (shared: callers copy what they change)."""
    with open(path) as f:
        return _parsed_sections(f.read())


def _section(path, node):
    doc = _node_sections(path)
    if node not in doc or 'ros__parameters' not in doc[node]:
        raise ValueError(f'{path} has no {node}: ros__parameters section')
    return copy.deepcopy(doc[node]['ros__parameters'])


def resolved_parameters(experiment):
    """
    Return the parameters of every node of the run, overrides applied.

    Returns
    -------
    dict
        ``{node name: ros__parameters mapping}``: ``plant_simulator`` and one entry per
        controller node.

    Raises
    ------
    ValueError
        A missing section, an override of an unknown node, or two controllers of a joint.

    """
    plant = _section(config_path(experiment.plant_config), SIMULATOR_NODE)
    for name, value in experiment.plant_overrides:
        _set_dotted(plant, name, value)
    path = config_path(experiment.controller_config)
    doc = _node_sections(path)
    controllers = {node: copy.deepcopy(section['ros__parameters'])
                   for node, section in doc.items()}
    for node, name, value in experiment.controller_overrides:
        if node not in controllers:
            raise ValueError(f'override for {node}, which {path} does not define '
                             f'(it has {", ".join(controllers)})')
        _set_dotted(controllers[node], name, value)
    joints = [p['joint_name'] for p in controllers.values()]
    if len(set(joints)) != len(joints):
        raise ValueError(f'{path}: more than one controller for a joint ({joints})')
    return {SIMULATOR_NODE: plant, **controllers}


def build_plant(plant_parameters, initial_position=None):
    """
    Build the plant model the simulator node would build from the same parameters.

    Returns
    -------
    (plant, sample_time)

    """
    model_cls, params_cls = get_plant(plant_parameters['plant'])
    sample_time = float(plant_parameters['sample_time'])
    params = params_from_dict(params_cls, plant_parameters.get('rig', {}))
    if initial_position is None:
        return model_cls(params, sample_time), sample_time
    return model_cls(params, sample_time, initial_position=tuple(initial_position)), sample_time


def as_transported(trajectory):
    """Round the trajectory's times to whole ns, exactly as a JointTrajectory carries them."""
    times = transported_seconds(trajectory.times)
    return SampledTrajectory(trajectory.joint_names, times, trajectory.positions,
                             trajectory.velocities, trajectory.accelerations)


def reference_trajectory(experiment, sample_time):
    """Return the experiment's reference, as the controllers receive it."""
    return as_transported(experiment.trajectory(sample_time))


def sample_count(experiment, trajectory, sample_time):
    """Return the sample count: trajectory plus settle time (or stop_after), ends included."""
    seconds = trajectory.duration + experiment.settle_time
    if experiment.stop_after is not None:
        seconds = min(seconds, experiment.stop_after)
    return int(round(seconds / sample_time)) + 1


def initial_position(experiment, trajectory, joint_names):
    """Return the initial joint positions: the experiment's, else the reference at 0."""
    if experiment.initial_position is not None:
        return tuple(float(v) for v in experiment.initial_position)
    start, _, _ = trajectory.sample(0.0)
    order = [list(trajectory.joint_names).index(j) for j in joint_names]
    return tuple(float(start[i]) for i in order)


def controller_laws(parameters, joint_names, sample_time):
    """Return one law per joint (plant order) from the resolved controller parameters."""
    by_joint = {}
    for node, p in parameters.items():
        if node == SIMULATOR_NODE:
            continue
        cts = float(p.get('sample_time', sample_time))
        if not math.isclose(cts, sample_time, rel_tol=0, abs_tol=1e-12):
            raise ValueError(f'{node}: controller sample_time {cts} != plant {sample_time}')
        try:
            by_joint[p['joint_name']] = make_controller(
                p['controller_type'], dict(p.get('gains', {})), sample_time,
                p.get('friction_compensation_file', ''), p.get('limits'))
        except ValueError as exc:
            raise ValueError(f'{node}: {exc}') from None
    missing = [j for j in joint_names if j not in by_joint]
    if missing:
        raise ValueError(f'no controller for {", ".join(missing)}')
    return [by_joint[j] for j in joint_names]


def delay_schedule(samples, joints, command_delay_samples):
    """
    Return the applied-command schedule of a constant computation delay.

    ``m[k, j] = k - d`` (``-1`` before the first command arrives: zero effort).

    Returns
    -------
    numpy.ndarray
        Integer array (samples, joints).

    """
    d = _delay(command_delay_samples)
    m = np.arange(samples, dtype=np.int64) - d
    m[m < 0] = -1
    return np.repeat(m[:, None], joints, axis=1)


def _delay(value):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f'command_delay_samples must be an integer >= 0 (got {value!r})')
    return int(value)


def _checked_schedule(schedule, n, nj):
    m = np.asarray(schedule)
    if m.shape != (n, nj) or not np.issubdtype(m.dtype, np.integer):
        raise ValueError(f'command_schedule must be an integer array of shape ({n}, {nj}) '
                         f'(samples, joints); got {m.dtype} {m.shape}')
    k = np.arange(n)[:, None]
    bad = (m < -1) | (m > k)
    if np.any(bad):
        row, col = np.argwhere(bad)[0]
        raise ValueError(f'command_schedule[{row}, {col}] = {m[row, col]}: must be -1 (none) '
                         f'or a measurement index 0..{row} (no command from the future)')
    return m.astype(np.int64)


def _checked_efforts(efforts, n, nj):
    u = np.asarray(efforts, dtype=float)
    if u.shape != (n, nj) or not np.all(np.isfinite(u)):
        raise ValueError(f'applied_efforts must be a finite array of shape ({n}, {nj}) '
                         f'(samples, joints); got {u.shape}')
    return u


# Without the cyclic collector: a run makes ~10 tuples a sample and no cycles, and in a study
# worker's heap (110k objects) the collector's walks made a flywheel run 40 % slower.
@paused_gc()
def run_plain_loop(experiment, progress=None, command_delay_samples=0, command_schedule=None,
                   applied_efforts=None):
    """
    Run an experiment without ROS: the same classes, the same clock, one loop.

    At sample k the plant is measured, every law computes its command from that
    measurement (``Recording.command[k]``, what the controllers publish), and the plant is
    stepped over [k, k+1] with the *applied* efforts (``Recording.applied_command[k]``):
    by default the commands of sample k itself (the ideal lockstep), otherwise as a
    computation delay or an applied-command schedule says, or a replayed effort array.

    Parameters
    ----------
    experiment : Experiment
        What to run.
    progress : callable(k, n), optional
        Called every 1000 samples.
    command_delay_samples : int
        ``d >= 0``: the command computed from measurement k acts over [k+d, k+d+1]; before
        the first command arrives the applied effort is zero (``d = 0``: lockstep).
    command_schedule : array_like of int (n, joints), optional
        For each sample k and joint j the index ``m[k, j]`` of the measurement whose
        command acts over [k, k+1] (``-1``: none, zero effort; ``0 <= m[k, j] <= k``).
        The delay ``d`` is ``m[k, j] = k - d`` (:func:`delay_schedule`). Exclusive with a
        non-zero ``command_delay_samples``.
    applied_efforts : array_like (n, joints), optional
        Step the plant with these efforts instead of the laws' outputs (the plant alone,
        e.g. to reproduce a real-time run from the efforts its simulator applied). The
        laws still run on the measurements, so ``command`` is what they would publish.
        Exclusive with the two options above.

    Returns
    -------
    Recording
        Sensor samples, commands, applied commands (and their schedule), ground truth and
        (where the plant has strain gauges) the coupling torque, exactly as a lockstep ROS
        run records them.

    Raises
    ------
    ValueError
        On a schedule or effort array of the wrong shape or with impossible entries, or
        two of the exclusive options at once.

    """
    delay = _delay(command_delay_samples)
    if sum(x is not None for x in (command_schedule, applied_efforts)) + (delay > 0) > 1:
        raise ValueError('give at most one of command_delay_samples > 0, command_schedule '
                         'and applied_efforts')
    parameters = resolved_parameters(experiment)
    plant_parameters = parameters[SIMULATOR_NODE]
    probe, ts = build_plant(plant_parameters)  # the instance names the joints
    joint_names = tuple(probe.joint_names)
    traj = reference_trajectory(experiment, ts)
    plant, _ = build_plant(plant_parameters, initial_position(experiment, traj, joint_names))
    laws = controller_laws(parameters, joint_names, ts)
    column = [list(traj.joint_names).index(j) for j in joint_names]
    n = sample_count(experiment, traj, ts)
    ts_ns = sample_time_ns(ts)
    nj = len(joint_names)
    sense, true_values, truth_names = sample_accessors(plant)
    replay = None
    if applied_efforts is not None:
        replay = _checked_efforts(applied_efforts, n, nj)
        schedule = None
    elif command_schedule is not None:
        schedule = _checked_schedule(command_schedule, n, nj)
    else:
        schedule = delay_schedule(n, nj, delay)
    # The reference at every sample at once: sample_many is elementwise, so these are the
    # values sample(t) gives one by one; as Python floats (cheaper in the laws' scalar code).
    times = sample_times(n, ts_ns)
    ref_pos, ref_vel, ref_acc = traj.sample_many(times)
    # ReferenceSample(...) through the tuple constructor, as the measurements below (half
    # the time of the NamedTuple's own __new__, 2 ms of a flywheel run).
    references = [map(tuple.__new__, itertools.repeat(ReferenceSample), zip(
        ref_pos[:, c].tolist(), ref_vel[:, c].tolist(), ref_acc[:, c].tolist()))
        for c in column]
    reference_rows = list(zip(*references))  # sample k: each joint's reference
    updates = [law.update for law in laws]
    sensed_rows, true_rows, commands, applied_rows = [], [], [], []
    plan = None if schedule is None else schedule.tolist()
    lockstep = replay is None and delay == 0 and command_schedule is None
    replay_rows = None if replay is None else replay.tolist()
    step = plant.step
    nan = math.nan
    joints = range(nj)
    # JointMeasurement(...) through the tuple constructor: the NamedTuple's own __new__ is
    # a Python lambda around it, a tenth of the loop's time here.
    measurement_of, new_tuple = JointMeasurement, tuple.__new__
    for k in range(n):
        sensed = sense()
        sensed_rows.append(sensed)
        true_rows.append(true_values())
        position, velocity, effort, coupling = sensed
        reference = reference_rows[k]
        command = []
        for j in joints:
            measurement = new_tuple(measurement_of, (
                float(position[j]), nan if velocity is None else float(velocity[j]),
                nan if effort is None else float(effort[j]),
                nan if coupling is None else float(coupling[j])))
            try:
                command.append(updates[j](reference[j], measurement).effort)
            except InvalidMeasurement:
                command.append(0.0)  # as the simulator's watchdog would apply
        commands.append(command)
        if lockstep:
            applied = command
        elif replay_rows is not None:
            applied = replay_rows[k]
        else:
            applied = [commands[m][j] if m >= 0 else 0.0 for j, m in enumerate(plan[k])]
        applied_rows.append(applied)
        step(applied)
        if progress is not None and k % 1000 == 0:
            progress(k, n)
    rows = dict(zip(('position', 'velocity', 'effort', 'coupling'), zip(*sensed_rows)))
    rows.update(zip(('true_position', 'true_velocity', 'true_effort'), zip(*true_rows)))

    def table(name, width=nj):
        values = rows[name]
        missing = sum(map(operator.is_, values, itertools.repeat(None)))  # arrays: no ==
        if missing == n:
            return None
        if not missing:
            return np.fromiter(itertools.chain.from_iterable(values), dtype=float,
                               count=n * width).reshape(n, width)
        out = np.full((n, width), np.nan)
        for k, v in enumerate(values):
            if v is not None:
                out[k] = v
        return out

    nt = len(truth_names)
    recorded = {name: table(name) for name in ('position', 'velocity', 'effort')}
    for name in ('velocity', 'effort'):
        if recorded[name] is None:
            recorded[name] = np.full((n, nj), np.nan)
    return Recording(
        joint_names=joint_names, times=times, reference=traj, reference_start=0.0,
        truth_names=truth_names, coupling_torque=table('coupling'),
        true_position=table('true_position', nt), true_velocity=table('true_velocity', nt),
        true_effort=table('true_effort', nt), command=np.array(commands, dtype=float),
        applied_command=np.array(applied_rows, dtype=float), command_schedule=schedule,
        **recorded)
