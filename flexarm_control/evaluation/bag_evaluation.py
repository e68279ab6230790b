"""
Evaluate a recorded run (a bag or a plain-loop :class:`Recording`) the same way.

:func:`evaluate_recording` is the one place that turns a :class:`Recording` into an
:class:`EvaluationResult`; :func:`evaluate_bag` reads the bag, calls it and writes the
reports. A bag of a lockstep ROS run and the plain loop of the same experiment therefore
give the same numbers.
"""

import os

import numpy as np

from flexarm_control.evaluation.bag_reader import BagError, read_recording, REFERENCE_TOPIC
from flexarm_control.evaluation.evaluate import evaluate_tracking
from flexarm_control.evaluation.report import (
    plot_tracking, write_csv, write_json, write_markdown)

__all__ = ['evaluate_bag', 'evaluate_recording', 'write_reports', 'KINEMATICS',
           'EFFORT_UNIT', 'REPORT_FILES']

#: Accepted values of ``kinematics`` (``None`` means ``'none'``).
KINEMATICS = ('scara', 'none')
#: Unit of the JointState effort column of the flywheel rig (drive torque test point).
EFFORT_UNIT = 'N·m'
#: Files written by :func:`evaluate_bag` into ``output_dir``.
REPORT_FILES = ('metrics.csv', 'metrics.json', 'metrics.md', 'tracking.png')


def _forward_kinematics(kinematics):
    if kinematics is None or kinematics == 'none':
        return None
    if kinematics == 'scara':
        # Imported here: the experiments package pulls in the plant models.
        from flexarm_control.experiments.flywheel import forward_kinematics
        return forward_kinematics()
    raise ValueError(f'kinematics must be one of {", ".join(KINEMATICS)} or None '
                     f'(got {kinematics!r})')


def _recorded_effort(recording):
    """Return the effort matrix, or None when the bag carried no effort at all."""
    effort = np.asarray(recording.effort, dtype=float)
    if effort.size == 0 or np.all(np.isnan(effort)):
        return None
    return effort


def evaluate_recording(recording, chattering_cutoff_hz=20.0, kinematics='scara'):
    """
    Compute the tracking metrics of one recording.

    Parameters
    ----------
    recording : Recording
        Must carry a reference trajectory.
    chattering_cutoff_hz : float
        High-pass cut-off of the chattering index.
    kinematics : {'scara', 'none'} or None
        ``'scara'`` adds the end-effector ``'path'`` signal using
        :func:`flexarm_control.experiments.flywheel.forward_kinematics`; the reference path
        is the forward kinematics of the reference trajectory's own positions.

    Returns
    -------
    EvaluationResult
        Joint errors ``reference - measured`` (rad), the path error (mm) with kinematics,
        and the chattering index of the recorded effort (torque test point) per joint.

    Raises
    ------
    ValueError
        No reference trajectory, an unknown ``kinematics``, or data evaluate_tracking
        refuses (e.g. non-finite positions).

    """
    fk = _forward_kinematics(kinematics)
    reference_position = recording.reference_position()
    reference_path = None
    if fk is not None:
        trajectory = recording.reference
        order = [list(trajectory.joint_names).index(j) for j in recording.joint_names]
        reference_path = fk(np.asarray(trajectory.positions)[:, order])
    return evaluate_tracking(
        recording.times, recording.joint_names, recording.position, reference_position,
        effort=_recorded_effort(recording), forward_kinematics=fk,
        reference_path=reference_path, chattering_cutoff_hz=chattering_cutoff_hz,
        effort_unit=EFFORT_UNIT)


def write_reports(result, recording, output_dir, title=''):
    """
    Write metrics.csv, metrics.json, metrics.md and tracking.png into ``output_dir``.

    Parameters
    ----------
    result : EvaluationResult
        Metrics of ``recording`` (from :func:`evaluate_recording`).
    recording : Recording
        Source of the efforts drawn under the error plots.
    output_dir : str or os.PathLike
        Created if missing.
    title : str
        Heading of the Markdown file and the figure.

    Returns
    -------
    dict of str to str
        File name to written path.

    """
    os.makedirs(output_dir, exist_ok=True)
    paths = {name: os.path.join(os.fspath(output_dir), name) for name in REPORT_FILES}
    write_csv(result, paths['metrics.csv'])
    write_json(result, paths['metrics.json'])
    write_markdown(result, paths['metrics.md'], title=title)
    units = {name: stats.unit for name, stats in result.signals.items()}
    effort = _recorded_effort(recording)
    # No time window is applied, so the effort rows line up with result.times.
    efforts = {} if effort is None else {
        name: effort[:, j] for j, name in enumerate(recording.joint_names)}
    plot_tracking(result.times, result.error_series, units, efforts, result.chattering_unit,
                  paths['tracking.png'], title=title)
    return paths


def evaluate_bag(bag_path, output_dir=None, chattering_cutoff_hz=20.0, kinematics='scara',
                 title=''):
    """
    Read a bag, evaluate it and optionally write the reports.

    Parameters
    ----------
    bag_path : str or os.PathLike
        rosbag2 directory written by the recorder.
    output_dir : str or os.PathLike, optional
        Where to write metrics.csv, metrics.json, metrics.md and tracking.png.
    chattering_cutoff_hz : float
        High-pass cut-off of the chattering index.
    kinematics : {'scara', 'none'} or None
        See :func:`evaluate_recording`.
    title : str
        Heading of the Markdown report and the figure.

    Returns
    -------
    result : EvaluationResult
    recording : Recording

    Raises
    ------
    BagError
        The bag cannot be read or has no reference trajectory.
    ValueError
        Bad ``kinematics`` or data evaluate_tracking refuses.

    """
    _forward_kinematics(kinematics)  # refuse a bad value before reading a large bag
    recording = read_recording(bag_path)
    if recording.reference is None:
        raise BagError(f'bag {os.fspath(bag_path)!r} has no reference trajectory on '
                       f'{REFERENCE_TOPIC}')
    result = evaluate_recording(recording, chattering_cutoff_hz=chattering_cutoff_hz,
                                kinematics=kinematics)
    if output_dir:
        write_reports(result, recording, output_dir, title=title)
    return result, recording
