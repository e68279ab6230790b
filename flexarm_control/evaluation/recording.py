"""
The samples of one run, whatever produced them (a bag or the plain-Python loop).

:func:`read_recording` reads a bag the project's recorder wrote through the one reader
(:mod:`.bag_source`, the numpy fast path): ``/joint_states`` (the sample clock),
``/joint_commands`` (one ``flexarm_msgs/msg/JointCommand`` per joint per sample, matched to
its sample by ``measurement_stamp``), ``/reference_trajectory``, the simulator's ground
truth and ``/coupling_torque``. Stamps become seconds as
:func:`flexarm_control.timing.stamp_to_seconds` computes them, so the times are
bit-identical to the ones the simulation loop used. :func:`recording_series` turns a
:class:`Recording` into the series the evaluation pipeline aligns and scores.
"""

from dataclasses import dataclass, field
from typing import Optional, Tuple

import numpy as np

from flexarm_control.evaluation.bag_source import open_bag
from flexarm_control.evaluation.cdr_decode import decode_fixed, LayoutVaries
from flexarm_control.evaluation.errors import BagError, one_line
from flexarm_control.evaluation.joint_series import Goals, JointSeries, read_series
from flexarm_control.evaluation.metrics import seconds_since
from flexarm_control.trajectories import SampledTrajectory

__all__ = ['Recording', 'read_recording', 'count_messages', 'recording_series',
           'JOINT_STATES_TOPIC', 'COMMANDS_TOPIC', 'REFERENCE_TOPIC', 'TRUE_STATE_TOPIC',
           'COUPLING_TORQUE_TOPIC']

JOINT_STATES_TOPIC = '/joint_states'
COMMANDS_TOPIC = '/joint_commands'
REFERENCE_TOPIC = '/reference_trajectory'
TRUE_STATE_TOPIC = '/plant_simulator/true_state'
COUPLING_TORQUE_TOPIC = '/coupling_torque'


@dataclass
class Recording:
    """
    Joint samples of one run.

    Attributes
    ----------
    joint_names : tuple of str
    times : ndarray (N,)
        Measurement stamps, s.
    position, velocity, effort : ndarray (N, nj)
        What /joint_states carried: encoder position (rad), tacho velocity (rad/s), drive
        torque test point (N·m).
    command : ndarray (N, nj)
        The command answering each sample (NaN where none arrived).
    reference : SampledTrajectory or None
        The reference trajectory, and ``reference_start`` its start time in s.
    truth_names : tuple of str or None
        Coordinates of the simulator's ground truth (the joints, or e.g. ``motor``/``tip``).
    true_position, true_velocity, true_effort : ndarray (N, len(truth_names)) or None
        Ground truth from the simulator, where recorded (NaN where a sample has none).
    coupling_torque : ndarray (N, nj) or None
        Strain-gauge torque of each joint (``/coupling_torque``), where the plant has one.
    applied_command : ndarray (N, nj) or None
        The effort the plant was stepped with over [k, k+1] (after a computation delay or
        schedule; equal to ``command`` in the ideal lockstep), where known.
    command_schedule : ndarray of int (N, nj) or None
        Index of the measurement whose command was applied over [k, k+1] (-1: none, zero
        effort), where known.
    notices : list of str
        How the bag was read (e.g. an unclosed recording scanned).

    """

    joint_names: Tuple[str, ...]
    times: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    command: np.ndarray
    reference: Optional[SampledTrajectory] = None
    reference_start: float = 0.0
    true_position: Optional[np.ndarray] = None
    truth_names: Optional[Tuple[str, ...]] = None
    true_velocity: Optional[np.ndarray] = None
    true_effort: Optional[np.ndarray] = None
    coupling_torque: Optional[np.ndarray] = None
    applied_command: Optional[np.ndarray] = None
    command_schedule: Optional[np.ndarray] = None
    notices: list = field(default_factory=list)

    def truth(self, name, quantity='position'):
        """Return one ground-truth column (N,) by coordinate name, e.g. ``'tip'``."""
        if self.truth_names is None or name not in self.truth_names:
            raise ValueError(f'the recording has no ground truth for {name!r} '
                             f'(it has {self.truth_names})')
        return getattr(self, f'true_{quantity}')[:, self.truth_names.index(name)]

    @property
    def samples(self):
        return len(self.times)

    def reference_position(self):
        """Return the reference positions at the measurement times, (N, nj), our joint order."""
        if self.reference is None:
            raise ValueError('the recording has no reference trajectory')
        pos, _, _ = self.reference.sample_many(self.times - self.reference_start)
        order = [list(self.reference.joint_names).index(j) for j in self.joint_names]
        return pos[:, order]


def count_messages(bag_path):
    """
    Count the messages of every topic of a bag.

    Parameters
    ----------
    bag_path : str or os.PathLike
        rosbag2 directory (or a single .mcap/.db3 file).

    Returns
    -------
    dict of str to int
        Topic name to message count (from the storage's index or by counting).

    Raises
    ------
    BagError
        If the bag does not exist or cannot be opened.

    """
    with open_bag(bag_path) as source:
        counts = {}
        for name, info in source.topics.items():
            if info.count is None:
                counts[name] = sum(len(block) for _, block in source.blocks([name]))
            else:
                counts[name] = info.count
        return counts


class _CommandBuilder:
    """Collects ``(receive, joint name, effort, measurement stamp)`` of JointCommand blocks."""

    def __init__(self, source, topic):
        self.source, self.topic = source, topic
        self.parts = []
        self.types = None

    def feed(self, block):
        if not len(block):
            return
        if self.types is None:
            self.types = self.source.message_types(block.msgtype)
        try:
            columns = decode_fixed(block, self.types)
            names = columns.string_values('joint_name')
            effort = columns.numeric('effort').astype(np.float64)
            stamp = (columns.numeric('measurement_stamp.sec').astype(np.int64) * 1_000_000_000
                     + columns.numeric('measurement_stamp.nanosec').astype(np.int64))
        except (LayoutVaries, KeyError):
            decode = self.source.deserializer(block.msgtype)
            try:
                messages = [decode(payload) for payload in block.payloads()]
            except Exception as exc:  # rosbags raises several kinds on bad bytes
                raise BagError(f'{self.topic}: a message cannot be decoded as {block.msgtype}: '
                               f'it is truncated or corrupt ({one_line(exc, 160)})') from None
            names = [str(m.joint_name) for m in messages]
            effort = np.array([float(m.effort) for m in messages])
            stamp = np.array([int(m.measurement_stamp.sec) * 1_000_000_000
                              + int(m.measurement_stamp.nanosec) for m in messages],
                             dtype=np.int64)
        self.parts.append((block.log_time, names, effort, stamp))

    def finish(self):
        return self


def _sample_index(stamps_ns, wanted):
    """Row of each wanted stamp in the strictly increasing ``stamps_ns``; -1 where none."""
    index = np.searchsorted(stamps_ns, wanted)
    inside = index < stamps_ns.size
    found = np.full(wanted.shape, -1, dtype=np.int64)
    hit = inside.copy()
    hit[inside] = stamps_ns[index[inside]] == wanted[inside]
    found[hit] = index[hit]
    return found


def _commands(builder, joint_names, stamps_ns):
    command = np.full((stamps_ns.size, len(joint_names)), np.nan)
    if builder is None or not builder.parts:
        return command
    receive = np.concatenate([p[0] for p in builder.parts])
    names = [n for p in builder.parts for n in p[1]]
    effort = np.concatenate([p[2] for p in builder.parts])
    stamp = np.concatenate([p[3] for p in builder.parts])
    order = np.argsort(receive, kind='stable')
    column_of = {name: j for j, name in enumerate(joint_names)}
    column = np.array([column_of.get(n, -1) for n in names], dtype=np.int64)[order]
    row = _sample_index(stamps_ns, stamp[order])
    effort = effort[order]
    usable = (column >= 0) & (row >= 0)
    keys = row[usable] * len(joint_names) + column[usable]
    # Keep the first answer: it is the one the lockstep simulator applied.
    _, first = np.unique(keys, return_index=True)
    picked = np.flatnonzero(usable)[first]
    command[row[picked], column[picked]] = effort[picked]
    return command


def _matched(series, stamps_ns, names):
    """Put a stamped series on the samples by stamp (the last message of a stamp wins)."""
    rows = _sample_index(stamps_ns, series.stamp_ns)
    usable = np.flatnonzero(rows >= 0)
    # The last message of each sample: unique on the reversed order keeps the last one.
    _, last = np.unique(rows[usable][::-1], return_index=True)
    picked = usable[::-1][last]
    out = []
    for values in (series.position, series.velocity, series.effort):
        matrix = np.full((stamps_ns.size, len(names)), np.nan)
        if values is not None:
            columns = [list(series.names).index(n) if n in series.names else -1 for n in names]
            for j, c in enumerate(columns):
                if c >= 0:
                    matrix[rows[picked], j] = values[picked, c]
        out.append(matrix)
    return out


def _choose_goal(series, first_receive_ns):
    """Pick the last goal received at or before the first measurement, else the first one."""
    received = series.goals.receive_ns
    before = np.flatnonzero(received <= first_receive_ns)
    return int(before[-1]) if before.size else 0


def _trajectory(series, goal, joint_names, first_time, topic):
    """Convert one goal; returns (SampledTrajectory, start time in s)."""
    _, stamp_ns, names, points = series.goals.messages[goal]
    missing = [joint for joint in joint_names if joint not in names]
    if missing:
        raise BagError(f'{topic} has no joint {", ".join(missing)} (it names {list(names)})')
    if not points:
        raise BagError(f'{topic} has no points')
    nj = len(names)

    def field_of(point, index, attribute, position):
        values = point[position]
        if values.size == 0 and attribute != 'positions':
            return np.zeros(nj)  # JointTrajectory allows leaving derivatives out
        if values.size != nj:
            raise BagError(f'{topic} point {index} has {values.size} {attribute} '
                           f'for {nj} joints')
        return values

    times = seconds_since(np.array([p[0] for p in points], dtype=np.int64), 0)
    arrays = [np.array([field_of(p, i, attribute, position) for i, p in enumerate(points)])
              for attribute, position in (('positions', 1), ('velocities', 2),
                                          ('accelerations', 4))]
    try:
        trajectory = SampledTrajectory(names, times, *arrays)
    except ValueError as exc:
        raise BagError(f'{topic} is not a usable trajectory: {exc}') from None
    # A zero stamp means "start at the first measurement" (0 in lockstep runs).
    start = first_time if stamp_ns == 0 else float(seconds_since(np.array([stamp_ns]), 0)[0])
    return trajectory, start


def read_recording(bag_path, joint_states_topic=JOINT_STATES_TOPIC,
                   commands_topic=COMMANDS_TOPIC, reference_topic=REFERENCE_TOPIC,
                   true_state_topic=TRUE_STATE_TOPIC,
                   coupling_torque_topic=COUPLING_TORQUE_TOPIC):
    """
    Read one run from a bag the project's recorder wrote.

    Parameters
    ----------
    bag_path : str or os.PathLike
        rosbag2 directory (mcap or sqlite3 storage) or a single .mcap/.db3 file.
    joint_states_topic : str
        ``sensor_msgs/msg/JointState`` samples; required. The joint order of the
        recording is the order in which the joints first appear.
    commands_topic : str
        ``flexarm_msgs/msg/JointCommand``; matched to samples by
        (``joint_name``, ``measurement_stamp``). Optional.
    reference_topic : str
        ``trajectory_msgs/msg/JointTrajectory``; the last message received before the
        first measurement is used (the first one if none was). Optional.
    true_state_topic, coupling_torque_topic : str
        The simulator's ground truth and the strain-gauge torque, matched to the samples
        by stamp. Optional.

    Returns
    -------
    Recording
        ``times`` are ``stamp_to_seconds(header.stamp)``; ``command`` and the ground truth
        are NaN where no message answered a sample (``true_position`` is None without
        ground truth); velocity/effort columns are NaN where the JointState left the field
        empty. ``reference_start`` is the reference's header stamp, or ``times[0]`` when
        that stamp is zero.

    Raises
    ------
    BagError
        Missing bag or ``joint_states_topic`` (the message lists the topics present), no
        samples, inconsistent messages, or a corrupt bag.

    """
    with open_bag(bag_path) as source:
        if joint_states_topic not in source.topics:
            present = sorted(source.topics)
            raise BagError(f'bag has no {joint_states_topic} topic; topics present: '
                           f'{", ".join(present) if present else "none"}')
        requests = [(joint_states_topic, 'measured', ('velocity', 'effort'))]
        optional = {}
        for key, topic, role in (('truth', true_state_topic, 'measured'),
                                 ('coupling', coupling_torque_topic + ':torque', 'measured'),
                                 ('reference', reference_topic, 'reference')):
            name = topic.split(':')[0]
            if name in source.topics and source.topics[name].count != 0:
                optional[key] = len(requests)
                requests.append((topic, role, ('velocity', 'effort')))
        commands = None
        if commands_topic in source.topics:
            commands = _CommandBuilder(source, commands_topic)
            requests.append(commands)
        found = read_series(source, requests)
        notices = list(source.notices)
    states = found[0]
    joint_names = tuple(states.names)
    if not joint_names:
        raise BagError(f'first {joint_states_topic} message names no joints')
    stamps = states.stamp_ns
    backwards = np.flatnonzero(np.diff(stamps) <= 0)
    times = seconds_since(stamps, 0)
    if backwards.size:
        k = int(backwards[0]) + 1
        raise BagError(f'{joint_states_topic} stamps are not strictly increasing (message {k}: '
                       f'{times[k]!r} s after {times[k - 1]!r} s)')
    nan = np.full(states.position.shape, np.nan)
    arrays = {'position': states.position,
              'velocity': states.velocity if states.velocity is not None else nan.copy(),
              'effort': states.effort if states.effort is not None else nan.copy()}
    reference, reference_start = None, 0.0
    if 'reference' in optional:
        series = found[optional['reference']]
        if series.kind != 'trajectory':
            raise BagError(f'{reference_topic} ({series.msgtype}) is not a JointTrajectory')
        goal = _choose_goal(series, int(states.receive_ns.min()))
        reference, reference_start = _trajectory(series, goal, joint_names, float(times[0]),
                                                 reference_topic)
    truth = {}
    if 'truth' in optional:
        series = found[optional['truth']]
        rows = _sample_index(stamps, series.stamp_ns)
        if np.any(rows >= 0):
            names = tuple(series.names)
            position, velocity, effort = _matched(series, stamps, names)
            truth = {'truth_names': names, 'true_position': position,
                     'true_velocity': velocity, 'true_effort': effort}
    coupling = None
    if 'coupling' in optional:
        series = found[optional['coupling']]
        coupling, _, _ = _matched(series, stamps, joint_names)
    return Recording(joint_names=joint_names, times=times, command=_commands(
        commands, joint_names, stamps), reference=reference, reference_start=reference_start,
        coupling_torque=coupling, notices=notices, **truth, **arrays)


def recording_series(recording):
    """
    Return the reference and measured series of a :class:`Recording`.

    The measured series is ``/joint_states`` as the recording holds it (one clock: stamps
    and receive times are the sample times); the reference is one goal, the recording's
    trajectory starting at ``reference_start`` (as the bag's reference with its stamp).

    Returns
    -------
    reference, measured : JointSeries

    Raises
    ------
    ValueError
        The recording has no reference trajectory.

    """
    if recording.reference is None:
        raise ValueError('the recording has no reference trajectory')
    stamps = np.rint(np.asarray(recording.times, dtype=float) * 1e9).astype(np.int64)
    effort = np.asarray(recording.effort, dtype=float)
    measured = JointSeries(
        '/joint_states', 'sensor_msgs/msg/JointState', '', 'state',
        tuple(recording.joint_names), stamps, stamps, np.asarray(recording.position, float),
        np.asarray(recording.velocity, dtype=float),
        None if effort.size == 0 or np.all(np.isnan(effort)) else effort, decoder='plain loop')
    trajectory = recording.reference
    offsets = np.rint(np.asarray(trajectory.times) * 1e9).astype(np.int64)
    start_ns = int(round(recording.reference_start * 1e9))
    count = offsets.size
    # A zero stamp starts on receipt, at the first sample: what the recorder's bag says.
    stamp = 0 if start_ns == int(stamps[0]) else start_ns
    goals = Goals(np.array([stamp], dtype=np.int64), stamps[:1].copy(),
                  np.zeros(1, dtype=np.int64), np.array([count], dtype=np.int64))
    reference = JointSeries(
        '/reference_trajectory', 'trajectory_msgs/msg/JointTrajectory', '', 'trajectory',
        tuple(trajectory.joint_names), np.full(count, stamps[0]),
        np.full(count, stamp, dtype=np.int64), np.asarray(trajectory.positions, dtype=float),
        np.asarray(trajectory.velocities, dtype=float), None, offset_ns=offsets,
        message_index=np.zeros(count, dtype=np.int64), goals=goals, decoder='plain loop')
    return reference, measured
