"""
Open-loop replay: what a law would have commanded on the measurements a bag recorded.

:func:`replay_law` reads a bag (the one reader, :mod:`.bag_source`), finds the law and
gains that recorded it (the controllers' resolved parameters on
:data:`~flexarm_control.ros_interface.node_parameters.PARAMETERS_TOPIC`) or takes another
law and gains, and feeds it the recorded measurements sample by sample exactly as the
``joint_controller`` node does: goals of ``/reference_trajectory`` taken on receipt and
followed by :class:`~flexarm_control.trajectories.goal.GoalFollower`, the
``/joint_states`` sample of the joint (velocity and effort where it carries them), the
strain-gauge torque of the same stamp (``/coupling_torque``, or the JointState effort)
for a law that uses it, friction compensation from the model the bag carries. The
commands are compared with the recorded ``/joint_commands`` (matched by joint and
``measurement_stamp``): a run replayed through its own law and gains gives its commands
exactly (``max_abs_command_difference`` 0).
"""

from dataclasses import dataclass, field
import json
import math
import os
import tempfile

import numpy as np

from flexarm_control.evaluation.bag_source import open_bag
from flexarm_control.evaluation.errors import BagError
from flexarm_control.evaluation.joint_series import read_series
from flexarm_control.evaluation.recording import (
    _CommandBuilder, _commands, COMMANDS_TOPIC, COUPLING_TORQUE_TOPIC, JOINT_STATES_TOPIC,
    REFERENCE_TOPIC)
from flexarm_control.ros_interface.node_parameters import parse_parameters, PARAMETERS_TOPIC
from flexarm_control.provenance import provenance
from flexarm_control.timing import stamp_to_seconds

__all__ = ['JointReplay', 'ReplayResult', 'recorded_parameters', 'replay_law',
           'replay_command', 'write_replay_json', 'plot_replay']


@dataclass
class JointReplay:
    """
    One joint replayed through a law.

    Attributes
    ----------
    joint, controller_type, parameters_from : str
        The joint, the law, where its gains came from (``bag``, a file, ``defaults``).
    stamps_ns : numpy.ndarray of int64, shape (N,)
        Measurement stamps of the joint's samples.
    recorded, replayed : numpy.ndarray, shape (N,)
        The recorded command answering each sample and the replayed one (NaN: none).
    gains : dict

    """

    joint: str
    controller_type: str
    parameters_from: str
    stamps_ns: np.ndarray
    recorded: np.ndarray
    replayed: np.ndarray
    gains: dict = field(default_factory=dict)

    @property
    def compared(self):
        """Return the mask of samples with both a recorded and a replayed command."""
        return np.isfinite(self.recorded) & np.isfinite(self.replayed)

    @property
    def difference(self):
        """Return ``replayed - recorded`` (NaN where either is missing)."""
        return self.replayed - self.recorded

    def summary(self):
        """Return the JSON-serialisable comparison."""
        both = self.compared
        diff = self.difference[both]
        return {
            'controller_type': self.controller_type,
            'parameters_from': self.parameters_from,
            'gains': self.gains,
            'samples': int(self.stamps_ns.size),
            'compared': int(both.sum()),
            'recorded_missing': int(np.count_nonzero(~np.isfinite(self.recorded))),
            'replayed_missing': int(np.count_nonzero(~np.isfinite(self.replayed))),
            'max_abs_command_difference': float(np.max(np.abs(diff))) if diff.size else None,
            'rms_command_difference': (float(np.sqrt(np.mean(diff ** 2))) if diff.size
                                       else None),
            'max_abs_recorded_command': (float(np.max(np.abs(self.recorded[both])))
                                         if diff.size else None),
        }


@dataclass
class ReplayResult:
    """Every replayed joint of one bag, and what the user should know."""

    bag: str
    joints: dict
    notices: list = field(default_factory=list)

    def to_json_dict(self):
        """Return the JSON-serialisable result."""
        return {'bag': self.bag, 'joints': {j: r.summary() for j, r in self.joints.items()},
                'notices': list(self.notices)}


def recorded_parameters(source):
    """
    Return the node parameters a bag recorded.

    Returns
    -------
    dict
        Fully qualified node name to ``(parameters, files, messages)``: the last message
        of each node, and how many it published (more than one: parameters changed
        during the run).

    """
    if PARAMETERS_TOPIC not in source.topics:
        return {}
    decode = source.deserializer(source.topics[PARAMETERS_TOPIC].msgtype)
    out = {}
    for _, block in source.blocks([PARAMETERS_TOPIC]):
        for payload in block.payloads():
            try:
                node, parameters, files = parse_parameters(decode(payload).data)
            except ValueError:
                continue
            count = out[node][2] + 1 if node in out else 1
            out[node] = (parameters, files, count)
    return out


def _file_section(path, joint):
    import yaml
    try:
        with open(path, encoding='utf-8') as f:
            loaded = yaml.safe_load(f) or {}
        # Sections keyed by name, fully qualified name or wildcard ('/**' left out).
        doc = {str(key).rsplit('/', 1)[-1]: section for key, section in dict(loaded).items()
               if key != '/**'}
    except OSError as exc:
        raise ValueError(f'--params {path}: {exc.strerror}') from None
    except (yaml.YAMLError, TypeError, ValueError):
        raise ValueError(f'--params {path}: not a ROS parameter file') from None
    sections = {node: s.get('ros__parameters', {}) for node, s in doc.items()
                if isinstance(s, dict)}
    for node, params in sections.items():
        if params.get('joint_name') == joint:
            return node, dict(params)
    if len(sections) == 1:
        node, params = next(iter(sections.items()))
        if 'joint_name' not in params:
            return node, dict(params)
    raise ValueError(f'--params {path}: no section with joint_name: {joint} (sections: '
                     f'{", ".join(sections) or "none"})')


def _law_parameters(recorded, joint, controller, params_file, notices):
    """Return (parameters, files, where from) of the law to replay on ``joint``."""
    from flexarm_control.controllers import CONTROLLER_TYPES
    if controller is not None and controller not in CONTROLLER_TYPES:
        raise ValueError(f'--controller must be one of {", ".join(CONTROLLER_TYPES)} '
                         f'(got {controller!r})')
    mine = {node: entry for node, entry in recorded.items()
            if entry[0].get('joint_name') == joint}
    if len(mine) > 1:
        raise BagError(f'the bag records several controllers of joint {joint}: '
                       f'{", ".join(mine)}')
    base, files, origin = None, {}, None
    if mine:
        node, (base, files, count) = next(iter(mine.items()))
        base, origin = dict(base), f'bag ({node})'
        if count > 1:
            notices.append(f'{node} published its parameters {count} times (changed during '
                           'the run): replaying with the last ones')
    if params_file:
        _, params = _file_section(params_file, joint)
        merged = dict(base or {})
        merged.update(params)
        merged.setdefault('joint_name', joint)
        return merged, {}, os.fspath(params_file)
    if base is None:
        if controller is None:
            raise BagError(f'the bag records no controller parameters for joint {joint} '
                           f'(no {PARAMETERS_TOPIC} message of it); give --controller TYPE '
                           'and --params FILE')
        notices.append(f'{joint}: no recorded parameters; {controller} with its default '
                       'gains (give --params)')
        return {'joint_name': joint, 'controller_type': controller}, {}, 'defaults'
    if controller is not None and controller != base.get('controller_type'):
        notices.append(f'{joint}: recorded with {base.get("controller_type")}; replaying '
                       f'{controller} with its default gains (give --params for others), '
                       'the recorded sample time, limits and friction compensation')
        base = {k: v for k, v in base.items() if k != 'gains'}
        base['controller_type'] = controller
        return base, files, 'defaults'
    return base, files, origin


def _build_law(parameters, files, sample_time, workdir):
    from flexarm_control.controllers import make_controller
    friction = parameters.get('friction_compensation_file', '') or ''
    if friction and friction in files:
        # The model the run used, as the bag carries it (the path may not exist here).
        local = os.path.join(workdir, 'friction_model.yaml')
        with open(local, 'w', encoding='utf-8') as f:
            f.write(files[friction])
        friction = local
    elif friction and not os.path.isfile(friction):
        raise BagError(f'friction_compensation_file {friction} is neither in the bag nor '
                       'on this machine')
    try:
        law = make_controller(parameters['controller_type'], dict(parameters.get('gains', {})),
                              sample_time, friction, parameters.get('limits'))
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{parameters["controller_type"]}: {exc}') from None
    law.reset()  # as the node's activation does
    return law


def _goal_arrays(points, nj):
    """Read a goal as the node does: times (s), positions, velocities, accelerations."""
    times = np.array([stamp_to_seconds(*divmod(int(p[0]), 1_000_000_000)) for p in points])
    out = []
    for position, name in ((1, 'positions'), (2, 'velocities'), (4, 'accelerations')):
        rows = [np.asarray(p[position], dtype=float) for p in points]
        if name != 'positions' and not any(r.size for r in rows):
            out.append(None)
            continue
        if any(r.size != nj for r in rows):
            raise ValueError(f'a point has {name} of another length than joint_names')
        out.append(np.array(rows, dtype=float))
    return times, out[0], out[1], out[2]


def _replay_joint(law, parameters, joint, states, goals, torque):
    """Run the node's measurement path on every sample; returns the commands (N,)."""
    from flexarm_control.controllers import (
        InvalidMeasurement, JointMeasurement, ReferenceSample)
    from flexarm_control.trajectories.goal import GoalFollower
    names = list(states.names)
    if joint not in names:
        raise BagError(f'joint {joint!r} is not in {JOINT_STATES_TOPIC} (it names '
                       f'{", ".join(names)})')
    j = names.index(joint)
    follower = GoalFollower(joint, parameters.get('goal_start', 'measured'))
    hold = bool(parameters.get('hold_without_reference', False))
    uses_torque = bool(getattr(law, 'uses_coupling_torque', False))
    factor = float(parameters.get('torque_sign', 1.0)) * float(parameters.get('torque_scale',
                                                                              1.0))
    source = parameters.get('torque_source', 'coupling_torque')
    position = states.position[:, j].tolist()
    velocity = (states.velocity[:, j].tolist() if states.velocity is not None
                else [math.nan] * len(position))
    effort = (states.effort[:, j].tolist() if states.effort is not None
              else [math.nan] * len(position))
    stamps = states.stamp_ns.tolist()
    receive = states.receive_ns
    goal_order = [] if goals is None else list(range(len(goals.messages)))
    goal_receive = [] if goals is None else [int(m[0]) for m in goals.messages]
    out = np.full(len(stamps), np.nan)
    next_goal, last_ns, hold_position, pending = 0, -1, None, None
    limits = law.limits

    def take_goal(g):
        _, stamp_ns, goal_names, points = goals.messages[g]
        try:
            times, pos, vel, acc = _goal_arrays(points, len(goal_names))
            limits.check_reference(pos, vel, acc)
            follower.receive(list(goal_names), times, pos, vel, acc, stamp_ns=int(stamp_ns))
        except ValueError:
            return False  # the node ignores the goal (and logs it)
        return True

    def answer(k):
        nonlocal hold_position
        reference = follower.reference(stamps[k], position[k])
        if reference is None:
            if not hold:
                return 'pending'
            if hold_position is None:
                hold_position = position[k]
            reference = ReferenceSample(hold_position)
        else:
            reference = ReferenceSample(*reference)
        measurement = JointMeasurement(position=position[k], velocity=velocity[k],
                                       effort=effort[k], coupling_torque=torque_of(k))
        try:
            out[k] = law.update(reference, measurement).effort
        except InvalidMeasurement:
            return 'rejected'
        return 'answered'

    def torque_of(k):
        if not uses_torque:
            return math.nan
        if source == 'joint_state_effort':
            return effort[k] * factor
        return torque.get(stamps[k], math.nan)

    for k in range(len(stamps)):
        while next_goal < len(goal_order) and goal_receive[next_goal] <= receive[k]:
            if take_goal(goal_order[next_goal]) and pending is not None:
                pending, waiting = None, pending
                if answer(waiting) == 'answered':
                    last_ns = stamps[waiting]
            next_goal += 1
        if stamps[k] <= last_ns:
            continue  # a repeated or older stamp: the node answers nothing new
        if uses_torque and source != 'joint_state_effort' and stamps[k] not in torque:
            continue  # the node waits for the torque of this stamp; none came
        state = answer(k)
        if state == 'pending':
            pending = k
        elif state == 'answered':
            last_ns = stamps[k]
    return out


def _torque_table(series, joint, factor):
    if series is None or joint not in series.names:
        return {}
    column = list(series.names).index(joint)
    values = (series.position[:, column] * factor).tolist()
    return dict(zip(series.stamp_ns.tolist(), values))


def replay_law(bag_path, joints, controller=None, params_file=None):
    """
    Replay a bag's measurements through a law, joint by joint, open loop.

    Parameters
    ----------
    bag_path : str or os.PathLike
        A bag with ``/joint_states``, ``/reference_trajectory`` and (to compare)
        ``/joint_commands``; the recorded parameters come from ``/flexarm/node_parameters``.
    joints : sequence of str
        Joints to replay.
    controller : str, optional
        A ``controller_type``; default the one that recorded the joint.
    params_file : str, optional
        ROS parameter file with the section of the joint's controller (its gains etc.).

    Returns
    -------
    ReplayResult

    Raises
    ------
    BagError
        Missing bag or topic, unknown joint, no parameters for a joint.
    ValueError
        Bad controller type, parameter file or gains.

    """
    notices = []
    path = os.fspath(bag_path)
    with open_bag(path) as source:
        if JOINT_STATES_TOPIC not in source.topics:
            source.topic(JOINT_STATES_TOPIC)  # one-line error listing the topics
        recorded = recorded_parameters(source)
        requests = [(JOINT_STATES_TOPIC, 'measured', ('velocity', 'effort'))]
        has_reference = REFERENCE_TOPIC in source.topics
        has_torque = COUPLING_TORQUE_TOPIC in source.topics
        if has_reference:
            requests.append((REFERENCE_TOPIC, 'reference', ()))
        if has_torque:
            requests.append((COUPLING_TORQUE_TOPIC + ':torque', 'measured', ()))
        commands = None
        if COMMANDS_TOPIC in source.topics:
            commands = _CommandBuilder(source, COMMANDS_TOPIC)
            requests.append(commands)
        else:
            notices.append(f'the bag has no {COMMANDS_TOPIC}: nothing to compare with')
        found = read_series(source, requests)
        notices += [n for n in source.notices if n not in notices]
    states = found[0]
    goals = found[1].goals if has_reference else None
    torque_series = found[1 + has_reference] if has_torque else None
    for joint in joints:
        if joint not in states.names:
            raise BagError(f'joint {joint!r} is not in {JOINT_STATES_TOPIC} (it names '
                           f'{", ".join(states.names)})')
    recorded_commands = _commands(commands, tuple(states.names), states.stamp_ns)
    result = {}
    with tempfile.TemporaryDirectory(prefix='flexarm-replay-') as workdir:
        for joint in joints:
            parameters, files, origin = _law_parameters(recorded, joint, controller,
                                                        params_file, notices)
            if 'controller_type' not in parameters:
                raise ValueError(f'{joint}: the parameters name no controller_type')
            if controller is not None:
                parameters['controller_type'] = controller
            sample_time = float(parameters.get('sample_time', 0.001))
            law = _build_law(parameters, files, sample_time, workdir)
            uses_torque = bool(getattr(law, 'uses_coupling_torque', False))
            factor = float(parameters.get('torque_sign', 1.0)) * float(
                parameters.get('torque_scale', 1.0))
            torque = {}
            if uses_torque and parameters.get('torque_source', 'coupling_torque') != \
                    'joint_state_effort':
                if parameters.get('torque_source', 'coupling_torque') != 'coupling_torque':
                    raise BagError(f'{joint}: torque_source {parameters["torque_source"]} '
                                   'is not replayed (coupling_torque or joint_state_effort)')
                torque = _torque_table(torque_series, joint, factor)
                if not torque:
                    raise BagError(f'{parameters["controller_type"]} needs the torque of '
                                   f'{joint}, and the bag has no {COUPLING_TORQUE_TOPIC} '
                                   'of it')
            if goals is None and not parameters.get('hold_without_reference', False):
                notices.append(f'no {REFERENCE_TOPIC}: the law answers nothing (the node '
                               'waits for a reference)')
            replayed = _replay_joint(law, parameters, joint, states, goals, torque)
            j = list(states.names).index(joint)
            result[joint] = JointReplay(joint, parameters['controller_type'], origin,
                                        states.stamp_ns.copy(), recorded_commands[:, j].copy(),
                                        replayed, dict(parameters.get('gains', {})))
    return ReplayResult(path, result, notices)


def write_replay_json(result, path):
    """Write :meth:`ReplayResult.to_json_dict` to ``path``."""
    with open(path, 'w', encoding='utf-8') as f:
        json.dump({**result.to_json_dict(), 'provenance': provenance()}, f, indent=2)


def plot_replay(joint_replay, path):
    """Plot the recorded and replayed commands and their difference into a PNG."""
    from flexarm_control.evaluation.report import headless_pyplot, save_figure
    plt = headless_pyplot()
    from flexarm_control.evaluation.metrics import seconds_since
    r = joint_replay
    t = seconds_since(r.stamps_ns, r.stamps_ns[0]) if r.stamps_ns.size else np.zeros(0)
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
    top.plot(t, r.recorded, label='recorded', linewidth=1.5)
    top.plot(t, r.replayed, '--', label=f'replayed ({r.controller_type})', linewidth=1.0)
    top.set_ylabel('command')
    top.legend(loc='best')
    top.set_title(f'{r.joint}: recorded vs replayed command')
    bottom.plot(t, r.difference, linewidth=1.0)
    bottom.set_ylabel('replayed - recorded')
    bottom.set_xlabel('time since the first sample [s]')
    save_figure(fig, path, dpi=100)


def replay_command(args):
    """``flexarm replay``: print the comparison, write JSON and plots; return 0."""
    result = replay_law(args.bag, args.joint, args.controller, args.params)
    for notice in result.notices:
        print(f'note: {notice}')
    print(f'{"joint":<10} {"law":<14} {"gains from":<24} {"compared":>8} '
          f'{"max |diff|":>12} {"RMS diff":>12}')
    for joint, replay in result.joints.items():
        s = replay.summary()
        fmt = (lambda v: 'n/a' if v is None else f'{v:.6g}')
        print(f'{joint:<10} {s["controller_type"]:<14} {s["parameters_from"]:<24} '
              f'{s["compared"]:>8} {fmt(s["max_abs_command_difference"]):>12} '
              f'{fmt(s["rms_command_difference"]):>12}')
    if args.json:
        write_replay_json(result, args.json)
        print(f'comparison written to {args.json}')
    plot = args.plot
    if plot is None and args.json:
        plot = os.path.join(os.path.dirname(os.path.abspath(args.json)), 'replay.png')
    if plot:
        root, ext = os.path.splitext(plot)
        for joint, replay in result.joints.items():
            target = plot if len(result.joints) == 1 else f'{root}_{joint}{ext or ".png"}'
            plot_replay(replay, target)
            print(f'plot written to {target}')
    return 0
