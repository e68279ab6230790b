"""
Put a reference and a measurement on the same time axis, joint by joint.

The reference is taken at each measurement's time:

``hold``
    sample-and-hold: the latest reference at or before the measurement (what a drive does
    with a set-point stream); default for every reference that is not a trajectory.
``linear``
    linear interpolation between the reference samples around the measurement (the
    straight line a trajectory controller follows between points); default for
    ``JointTrajectory`` references.

After the last reference sample the last value is held in both modes (a finished trajectory
stays at its final point). Measurements before the first reference are left out and counted.

Time is the header stamp (``stamp``, default: the instant the sample was taken) or the bag's
receive time (``receive``). A topic without a header, or whose stamps are all zero, cannot be
put on the stamp clock; then both topics use the receive time, so they stay on one clock, and
a notice says so. Single zero stamps after non-zero ones are missing stamps: those messages
are left out (counted in a notice); zero stamps at the start are a clock starting at zero.

``JointTrajectory`` references are goals, executed as ros2_control's
joint_trajectory_controller executes them (:func:`goal_reference`): a goal starts at its
header stamp, or on receipt when the stamp is zero (on the stamp clock, receipt is the stamp
of the first measurement received at or after it); it replaces the rest of the previous
goal from then on and is followed from the state at that moment (the measured position by
default, the previous reference with ``goal_from='reference'``, as the controller's
``interpolate_from_desired_state``) to its first point, then from point to point. A goal
stamped before it was received starts on receipt: its points already in the past are
skipped (the reference joins the goal where it is at that moment), and a goal that ended
before it was received is ignored, as the controller rejects it.

Joints are matched by name. When a topic names no joints (``*MultiArray`` commands, numbers,
empty ``name`` arrays) its columns are matched by index and a notice says so.
"""
from dataclasses import dataclass, field

import numpy as np

from flexarm_control.evaluation.clocks import (choose_clock, default_interp, INTERPOLATIONS,
                                               map_to_stamp_clock, missing_stamps, resample,
                                               series_times, TIME_SOURCES)
from flexarm_control.evaluation.errors import BagError
from flexarm_control.evaluation.goal_reference import goal_reference, GOAL_STARTS
# streaming_metrics takes one goal's value from here.
from flexarm_control.evaluation.goal_reference import goal_value as _goal_value  # noqa: F401

__all__ = ['AlignedJoints', 'GOAL_STARTS', 'INTERPOLATIONS', 'TIME_SOURCES', 'align',
           'default_interp', 'goal_reference', 'match_joints', 'missing_stamps', 'resample',
           'series_times', 'map_to_stamp_clock', 'align_effort']


@dataclass
class AlignedJoints:
    """
    Reference and measurement at the measurement times.

    Attributes
    ----------
    joint_names : tuple of str
    times_ns : numpy.ndarray of int64, shape (K,)
        Measurement times on the chosen clock, ns, ascending.
    t0_ns : int
        Time of the first reference sample; reports count seconds from it.
    measured, reference : numpy.ndarray, shape (K, nj)
        Values; NaN where a joint has no sample in that row.
    time_source : {'stamp', 'receive'}
        The clock actually used (after any fallback).
    interp : {'hold', 'linear'}
    matching : {'name', 'index'}
    reference_label, measured_label : str
    left_out : int
        Measurement rows before the first reference.
    reference_end_ns : int
        Time of the last reference sample.
    goals : dict or None
        For trajectory references: how the goals were executed (:func:`goal_reference`).
    nan_left_out : dict of str to int
        Per joint, measurements left out because the measured value is NaN.
    notices : list of str

    """

    joint_names: tuple
    times_ns: np.ndarray
    t0_ns: int
    measured: np.ndarray
    reference: np.ndarray
    time_source: str
    interp: str
    matching: str
    reference_label: str
    measured_label: str
    left_out: int = 0
    reference_end_ns: int = 0
    goals: dict = None
    nan_left_out: dict = field(default_factory=dict)
    notices: list = field(default_factory=list)

    @property
    def seconds(self):
        """Return the measurement times in s since the first reference sample."""
        return (self.times_ns - self.t0_ns) * 1e-9

    @property
    def error(self):
        """Return ``reference - measured``, (K, nj), NaN where either is missing."""
        return self.reference - self.measured


def _names(series, override, notices, what):
    if override:
        names = tuple(override)
        if len(names) != series.position.shape[1]:
            raise BagError(f'--{what}-names gives {len(names)} names, {series.label} carries '
                           f'{series.position.shape[1]} columns')
        if series.names and tuple(series.names) != names:
            notices.append(f'{series.label}: joint names {list(series.names)} replaced by '
                           f'--{what}-names')
        return names
    return tuple(series.names)


def match_joints(reference, measured, joints=None, reference_names=None, measured_names=None):
    """
    Decide which column of each topic is which joint.

    Parameters
    ----------
    reference, measured : JointSeries
        The two topics' samples.
    joints : sequence of str, optional
        Joints to evaluate, in this order; default: every joint both topics carry, in the
        measured topic's order. When neither topic names its columns, ``joints`` names them
        (one name per column).
    reference_names, measured_names : sequence of str, optional
        Names for the columns of a topic (needed only to match unnamed columns by name).

    Returns
    -------
    names : tuple of str
    reference_columns, measured_columns : list of int
    matching : {'name', 'index'}
    notices : list of str

    Raises
    ------
    BagError
        A requested joint is missing, no joint is common, or unnamed column counts differ.

    """
    notices = []
    ref_names = _names(reference, reference_names, notices, 'reference')
    meas_names = _names(measured, measured_names, notices, 'measured')
    if ref_names and meas_names:
        if joints:
            for joint in joints:
                for series, names in ((reference, ref_names), (measured, meas_names)):
                    if joint not in names:
                        raise BagError(f'joint {joint!r} is not in {series.label} '
                                       f'(it names {", ".join(names)})')
            selected = list(joints)
        else:
            selected = [n for n in meas_names if n in ref_names]
            if not selected:
                raise BagError(f'{reference.label} and {measured.label} have no joint name in '
                               f'common ({", ".join(ref_names)} vs {", ".join(meas_names)}); '
                               'give --reference-names/--measured-names to match by index')
            only_ref = [n for n in ref_names if n not in meas_names]
            only_meas = [n for n in meas_names if n not in ref_names]
            if only_ref or only_meas:
                parts = []
                if only_ref:
                    parts.append(f'only in {reference.label}: {", ".join(only_ref)}')
                if only_meas:
                    parts.append(f'only in {measured.label}: {", ".join(only_meas)}')
                notices.append('joints left out (' + '; '.join(parts) + ')')
        return (tuple(selected), [ref_names.index(n) for n in selected],
                [meas_names.index(n) for n in selected], 'name', notices)
    width_ref, width_meas = reference.position.shape[1], measured.position.shape[1]
    if width_ref != width_meas:
        raise BagError(f'cannot match joints by index: {reference.label} carries {width_ref} '
                       f'values, {measured.label} {width_meas}; give --joints with '
                       '--reference-names/--measured-names')
    unnamed = [s.label for s, n in ((reference, ref_names), (measured, meas_names)) if not n]
    named = reference.label if ref_names else measured.label if meas_names else None
    columns = list(range(width_ref))
    if named is None and joints:
        if len(joints) != width_ref:
            raise BagError(f'--joints gives {len(joints)} names for the {width_ref} unnamed '
                           f'columns of {" and ".join(unnamed)} (one name per column)')
        names = tuple(joints)
        source = '--joints'
    else:
        names = ref_names or meas_names or tuple(f'joint_{i}' for i in range(width_ref))
        source = f'the names of {named}' if named else 'joint_0, joint_1, ... (name them ' \
            'with --joints)'
        if joints:
            missing = [j for j in joints if j not in names]
            if missing:
                raise BagError(f'joint {missing[0]!r} unknown (joints: {", ".join(names)})')
            columns = [names.index(j) for j in joints]
            names = tuple(joints)
    notices.append(f'{" and ".join(unnamed)} name no joints: columns matched by index '
                   f'(column i is joint i; names from {source})')
    return tuple(names), columns, columns, 'index', notices


def _seconds(ns):
    return f'{ns * 1e-9:.6f}'


def _columns(matrix, columns):
    """Pick columns; the matrix itself (no copy) when they are all of them in order."""
    if list(columns) == list(range(matrix.shape[1])):
        return matrix
    return matrix[:, list(columns)]


def align(reference, measured, joints=None, interp=None, time_source='stamp',
          reference_names=None, measured_names=None, goal_from='measured'):
    """
    Take the reference at every measurement time, joint by joint.

    Parameters
    ----------
    reference, measured : JointSeries
        The two topics' samples; ``measured`` must not be a trajectory.
    joints : sequence of str, optional
        See :func:`match_joints`.
    interp : {'hold', 'linear'}, optional
        Default :func:`default_interp` of the reference.
    time_source : {'stamp', 'receive'}
        Requested clock (see the module description for the fallback).
    reference_names, measured_names : sequence of str, optional
        See :func:`match_joints`.
    goal_from : {'measured', 'reference'}
        Trajectory references: what a new goal starts from (:func:`goal_reference`).

    Returns
    -------
    AlignedJoints

    Raises
    ------
    BagError
        Joint matching fails, or no measurement falls at or after the first reference
        (no overlap in time).

    """
    if measured.kind == 'trajectory':
        raise BagError(f'{measured.label} is a trajectory; a trajectory can only be the '
                       'reference')
    interp = interp or default_interp(reference)
    if interp not in INTERPOLATIONS:
        raise ValueError(f'interp must be one of {", ".join(INTERPOLATIONS)}, got {interp!r}')
    if goal_from not in GOAL_STARTS:
        raise ValueError(f'goal_from must be one of {", ".join(GOAL_STARTS)}, got {goal_from!r}')
    notices = []
    clock = choose_clock(reference, measured, time_source, notices)
    names, ref_columns, meas_columns, matching, match_notices = match_joints(
        reference, measured, joints, reference_names, measured_names)
    notices += match_notices

    meas_times, meas_valid = series_times(measured, clock)
    if clock == 'stamp':
        zero = int(np.count_nonzero(~meas_valid))
        if zero:
            notices.append(f'{measured.label}: left out {zero} messages with a zero stamp')
    if np.all(meas_valid) and (meas_times.size < 2 or np.all(np.diff(meas_times) >= 0)):
        times = meas_times
        measured_values = _columns(measured.position, meas_columns)
    else:
        rows = np.flatnonzero(meas_valid)
        rows = rows[np.argsort(meas_times[rows], kind='stable')]
        times = meas_times[rows]
        measured_values = measured.position[rows][:, meas_columns]

    goals = None
    if reference.kind == 'trajectory':
        resampled, goals = goal_reference(reference, ref_columns, clock, measured, times,
                                          measured_values, interp, goal_from)
        if goals['first_ns'] is None:
            raise BagError(f'{reference.label}: none of its {goals["goals"]} goals can be '
                           f'executed ({_reasons(goals)})')
        for j, joint in enumerate(names):
            if not np.any(np.isfinite(reference.position[:, ref_columns[j]])):
                raise BagError(f'{reference.label} carries no position of joint {joint!r}')
        t0, reference_end = goals['first_ns'], goals['end_ns']
        if goals['rejected']:
            notices.append(f'{reference.label}: {goals["rejected"]} of {goals["goals"]} goals '
                           f'ignored, as joint_trajectory_controller rejects them '
                           f'({_reasons(goals)})')
    else:
        ref_times, ref_valid = series_times(reference, clock)
        if clock == 'stamp':
            zero = int(np.count_nonzero(~ref_valid))
            if zero:
                notices.append(f'{reference.label}: left out {zero} messages with a zero '
                               'stamp')
        order = np.flatnonzero(ref_valid)
        order = order[np.argsort(ref_times[order], kind='stable')]
        ref_times = ref_times[order]
        ref_values = reference.position[order][:, ref_columns]
        finite = np.isfinite(ref_values)
        if ref_times.size and np.all(finite):
            # Every joint has every reference sample: one search for all of them.
            resampled = resample(ref_times, ref_values, times, interp)
            t0, reference_end = int(ref_times[0]), int(ref_times[-1])
        else:
            resampled = np.full(measured_values.shape, np.nan)
            first_ref, last_ref = [], []
            for j in range(len(names)):
                usable = finite[:, j]
                if not np.any(usable):
                    raise BagError(f'{reference.label} carries no value of joint '
                                   f'{names[j]!r}')
                first_ref.append(int(ref_times[usable][0]))
                last_ref.append(int(ref_times[usable][-1]))
                resampled[:, j] = resample(ref_times[usable], ref_values[usable, j], times,
                                           interp)
            t0, reference_end = min(first_ref), max(last_ref)
    finite_measured = np.isfinite(measured_values)
    has_measurement = np.any(finite_measured, axis=1)
    evaluable = np.any(np.isfinite(resampled), axis=1)
    if not np.any(evaluable & has_measurement):
        meas_span = (f'[{_seconds(times[0])}, {_seconds(times[-1])}] s' if times.size
                     else 'no usable times')
        raise BagError(f'no overlap in time ({clock} clock): the reference {reference.label} '
                       f'starts at {_seconds(t0)} s, the measurement {measured.label} spans '
                       f'{meas_span}; try --time receive if the two use different clocks')
    left_out = int(np.count_nonzero(has_measurement & ~evaluable & (times < t0)))
    if left_out:
        notices.append(f'left out {left_out} measurements of {measured.label} before the first '
                       'reference')
    # A NaN measurement of one joint leaves that joint's sample out, not the row; a row
    # without any measured value is left out (both counted).
    nan_left_out = {}
    for j, joint in enumerate(names):
        missing = int(np.count_nonzero(~finite_measured[:, j] & np.isfinite(resampled[:, j])))
        if missing:
            nan_left_out[joint] = missing
    if nan_left_out:
        notices.append(f'left out measurements of {measured.label} whose value is NaN: '
                       + ', '.join(f'{count} of {joint}' for joint, count in nan_left_out.items()))
    keep = evaluable & has_measurement
    if not np.all(keep):
        times, measured_values, resampled = times[keep], measured_values[keep], resampled[keep]
        finite_measured = finite_measured[keep]
    finite_reference = np.isfinite(resampled)
    if not np.all(finite_measured & finite_reference):
        resampled = np.where(finite_measured, resampled, np.nan)
        measured_values = np.where(finite_reference, measured_values, np.nan)
    if times[0] > reference_end:
        notices.append(f'every measurement comes after the last reference sample '
                       f'({_seconds(reference_end)} s), compared with the held last value; '
                       'do the topics share a clock? (--time receive)')
    if goals is not None and goals['superseded']:
        notices.append(f'{reference.label}: {goals["superseded"]} of {goals["accepted"]} goals '
                       'were superseded (replaced by the next goal before their last point); '
                       'each is followed until the next one starts, as '
                       'joint_trajectory_controller does')
    return AlignedJoints(
        joint_names=names, times_ns=times, t0_ns=int(t0), measured=measured_values,
        reference=resampled, time_source=clock, interp=interp, matching=matching,
        reference_label=reference.label, measured_label=measured.label, left_out=left_out,
        reference_end_ns=int(reference_end), goals=goals, nan_left_out=nan_left_out,
        notices=notices)


def _reasons(goals):
    return ', '.join(f'{count} {reason}' for reason, count in goals['rejected_reasons'].items())


def align_effort(effort, aligned, measured):
    """
    Put an effort signal on the aligned clock and joints (for the chattering index).

    Parameters
    ----------
    effort : JointSeries
        The effort source (its ``effort``; numeric arrays: their values).
    aligned : AlignedJoints
        The aligned reference and measurement.
    measured : JointSeries
        The measured series: maps unnamed effort columns (by index, to its joint order) and
        unstamped effort times (receive time on the stamp clock).

    Returns
    -------
    times_ns : numpy.ndarray of int64, shape (n,) or None
        Ascending; None when the source carries no finite effort.
    values : numpy.ndarray, shape (n, nj) or None
        Effort of each evaluated joint, NaN where the source has none.
    notices : list of str

    """
    notices = []
    signal = effort.signal('effort')
    if signal is None or not np.any(np.isfinite(signal)):
        what = 'no effort' if signal is None else 'only NaN efforts'
        notices.append(f'{effort.label} carries {what}: no chattering index')
        return None, None, notices
    clock = aligned.time_source
    if clock == 'stamp' and (effort.stamp_ns is None or not np.any(effort.stamp_ns)):
        times = map_to_stamp_clock(effort.receive_ns, measured)
        valid = np.ones(times.size, dtype=bool)
        notices.append(f'{effort.label} has no stamps: its receive times are mapped to '
                       'the stamp clock through the measured topic')
    else:
        times, valid = series_times(effort, clock)
    if effort.names:
        columns = [effort.names.index(n) if n in effort.names else -1
                   for n in aligned.joint_names]
        missing = [n for n, c in zip(aligned.joint_names, columns) if c < 0]
        if missing:
            notices.append(f'{effort.label} has no effort of {", ".join(missing)}')
    else:
        order = list(measured.names) if measured.names else list(aligned.joint_names)
        columns = [order.index(n) if n in order and order.index(n) < signal.shape[1] else -1
                   for n in aligned.joint_names]
        if effort is not measured:
            notices.append(f'{effort.label} names no joints: effort columns matched by '
                           'index to the measured joints')
    if np.all(valid) and (times.size < 2 or np.all(np.diff(times) >= 0)) and list(
            columns) == list(range(signal.shape[1])):
        return times, signal, notices  # the signal as it is: no copy
    rows = np.flatnonzero(valid)
    if rows.size > 1 and np.any(np.diff(times[rows]) < 0):
        rows = rows[np.argsort(times[rows], kind='stable')]
    values = np.full((rows.size, len(columns)), np.nan)
    for j, c in enumerate(columns):
        if c >= 0:
            values[:, j] = signal[rows, c]
    return times[rows], values, notices
