"""
Tracking evaluation of one experiment run from plain arrays.

:func:`evaluate_tracking` only needs time-stamped arrays, so a rosbag reader
and a plain simulation loop produce identical :class:`EvaluationResult`
numbers for identical data.
"""

from dataclasses import dataclass, field
import math
from typing import Callable, Optional, Sequence

import numpy as np

from .metrics import chattering_index, error_statistics, ErrorStats
from .path_error import clean_polyline, signed_path_distance

__all__ = [
    'EvaluationResult', 'evaluate_tracking', 'tracking_errors', 'error_in_steps',
    'PATH_SIGNAL', 'CHATTERING_KEY', 'ENCODER_STEP_RAD',
]

#: Key of the end-effector path error signal.
PATH_SIGNAL = 'path'
#: Key of the chattering block in :meth:`EvaluationResult.to_json_dict`.
CHATTERING_KEY = 'chattering_index'
#: Default encoder resolution in rad per step.
ENCODER_STEP_RAD = math.pi * 1e-5
#: Scale from metres to the reported path-error unit.
PATH_SCALE = 1000.0
PATH_UNIT = 'mm'


@dataclass
class EvaluationResult:
    """
    Metrics of one run.

    Attributes
    ----------
    signals : dict of str to ErrorStats
        One entry per joint (unit ``'rad'``) and ``'path'`` (unit ``'mm'``)
        when kinematics were given.
    chattering : dict of str to float
        Joint name to chattering index, in ``chattering_unit``.
    chattering_unit : str
        Unit of the effort signal, e.g. ``'N·m'``.
    chattering_cutoff_hz : float
        High-pass cut-off used for the chattering index.
    samples : int
        Number of samples in the evaluation window.
    times : numpy.ndarray
        Time stamps of the evaluation window (for plotting; not compared).
    error_series : dict of str to numpy.ndarray
        Error time series in the units of ``signals`` (for plotting).

    """

    signals: dict[str, ErrorStats]
    chattering: dict[str, float]
    chattering_unit: str
    chattering_cutoff_hz: float
    samples: int
    times: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False,
                              compare=False)
    error_series: dict = field(default_factory=dict, repr=False, compare=False)

    def to_json_dict(self) -> dict:
        """
        Return a JSON-serialisable summary.

        Returns
        -------
        dict
            ``{signal: {"max", "rms", "ei", "unit", "mean", "std"}, ...,
            "chattering_index": {joint: value, ..., "unit": ...,
            "cutoff_hz": ...}}``.

        """
        summary = {}
        for name, stats in self.signals.items():
            summary[name] = {
                'max': stats.max, 'rms': stats.rms, 'ei': stats.ei,
                'unit': stats.unit, 'mean': stats.mean, 'std': stats.std,
            }
        chattering = {name: float(value) for name, value in self.chattering.items()}
        chattering['unit'] = self.chattering_unit
        chattering['cutoff_hz'] = float(self.chattering_cutoff_hz)
        summary[CHATTERING_KEY] = chattering
        return summary


def error_in_steps(error, step: float = ENCODER_STEP_RAD) -> np.ndarray:
    """
    Convert a joint error in rad to encoder steps.

    Parameters
    ----------
    error : array_like
        Joint error in rad.
    step : float, optional
        Encoder resolution in rad per step, default ``pi * 1e-5``.

    Returns
    -------
    numpy.ndarray
        ``error / step`` (float, not rounded).

    """
    if not (math.isfinite(step) and step > 0.0):
        raise ValueError(f'step must be positive and finite, got {step!r}')
    return np.asarray(error, dtype=float) / step


def _as_matrix(values, name: str, rows: int, columns: int) -> np.ndarray:
    matrix = np.asarray(values, dtype=float)
    if matrix.ndim == 1 and columns == 1:
        matrix = matrix[:, None]
    if matrix.shape != (rows, columns):
        raise ValueError(f'{name} must have shape ({rows}, {columns}), got {matrix.shape}')
    if not np.all(np.isfinite(matrix)):
        raise ValueError(f'{name} contains non-finite values')
    return matrix


def _time_window(times: np.ndarray, start_time, end_time) -> np.ndarray:
    mask = np.ones(times.shape, dtype=bool)
    if start_time is not None:
        mask &= times >= start_time
    if end_time is not None:
        mask &= times <= end_time
    if not np.any(mask):
        raise ValueError(f'no samples in time window [{start_time}, {end_time}]')
    return mask


def tracking_errors(times, joint_names: Sequence[str], measured_position,
                    reference_position, forward_kinematics: Optional[Callable] = None,
                    reference_path=None, start_time=None, end_time=None):
    """
    Compute the error time series used by :func:`evaluate_tracking`.

    Parameters
    ----------
    times : array_like, shape (N,)
        Sample times in seconds, non-decreasing.
    joint_names : sequence of str
        Names of the ``nj`` joints.
    measured_position, reference_position : array_like, shape (N, nj)
        Joint positions in rad.
    forward_kinematics : callable, optional
        Maps joint positions ``(K, nj)`` to end-effector points ``(K, 2)``
        in metres. Enables the ``'path'`` signal.
    reference_path : array_like, shape (M, 2), optional
        Reference path vertices in metres. Defaults to
        ``forward_kinematics(reference_position)`` over *all* samples (the
        path is a geometric object; the time window only selects which
        actual points are evaluated), with consecutive duplicates dropped.
    start_time, end_time : float, optional
        Inclusive evaluation window.

    Returns
    -------
    window_times : numpy.ndarray, shape (K,)
        Times inside the window.
    errors : dict of str to numpy.ndarray
        ``reference - measured`` per joint in rad, and the signed path error
        in mm (positive = actual point left of the direction of travel).
    units : dict of str to str
        Unit of every error signal.
    mask : numpy.ndarray of bool, shape (N,)
        Samples inside the window.

    """
    time_array = np.asarray(times, dtype=float).ravel()
    if time_array.size == 0:
        raise ValueError('times is empty')
    if not np.all(np.isfinite(time_array)) or np.any(np.diff(time_array) < 0):
        raise ValueError('times must be finite and non-decreasing')
    names = [str(name) for name in joint_names]
    if len(set(names)) != len(names):
        raise ValueError(f'joint names must be unique, got {names}')
    if PATH_SIGNAL in names or CHATTERING_KEY in names:
        raise ValueError(f'joint names must not be {PATH_SIGNAL!r} or {CHATTERING_KEY!r}')
    count = time_array.size
    measured = _as_matrix(measured_position, 'measured_position', count, len(names))
    reference = _as_matrix(reference_position, 'reference_position', count, len(names))
    mask = _time_window(time_array, start_time, end_time)

    joint_error = reference[mask] - measured[mask]
    errors = {name: joint_error[:, j] for j, name in enumerate(names)}
    units = {name: 'rad' for name in names}
    if forward_kinematics is not None:
        actual_points = np.asarray(forward_kinematics(measured[mask]), dtype=float)
        if reference_path is None:
            reference_path = forward_kinematics(reference)
        polyline = clean_polyline(reference_path)
        errors[PATH_SIGNAL] = PATH_SCALE * signed_path_distance(actual_points, polyline)
        units[PATH_SIGNAL] = PATH_UNIT
    elif reference_path is not None:
        raise ValueError('reference_path needs forward_kinematics for the measured points')
    return time_array[mask], errors, units, mask


def evaluate_tracking(times, joint_names: Sequence[str], measured_position,
                      reference_position, effort=None, sample_time: Optional[float] = None,
                      forward_kinematics: Optional[Callable] = None, reference_path=None,
                      chattering_cutoff_hz: float = 20.0, effort_unit: str = 'N·m',
                      start_time=None, end_time=None) -> EvaluationResult:
    """
    Evaluate joint and end-effector tracking of one run.

    Parameters
    ----------
    times : array_like, shape (N,)
        Sample times in seconds, non-decreasing.
    joint_names : sequence of str
        Joint names, used as signal keys.
    measured_position, reference_position : array_like, shape (N, nj)
        Joint positions in rad; the error is ``reference - measured``.
    effort : array_like, shape (N, nj), optional
        Joint efforts (torques) for the chattering index.
    sample_time : float, optional
        Sampling period for the chattering filter; defaults to the median
        time step inside the window.
    forward_kinematics : callable, optional
        ``q (K, 2) -> points (K, 2)`` in metres; enables the ``'path'``
        signal (reported in mm).
    reference_path : array_like, shape (M, 2), optional
        Reference path polyline in metres; default
        ``forward_kinematics(reference_position)`` with consecutive
        duplicate vertices dropped.
    chattering_cutoff_hz : float, optional
        High-pass cut-off of the chattering index, default 20 Hz.
    effort_unit : str, optional
        Unit of ``effort``, default ``'N·m'``.
    start_time, end_time : float, optional
        Inclusive evaluation window in seconds.

    Returns
    -------
    EvaluationResult
        Statistics per signal (population std, ``ddof=0``) and chattering
        index per joint.

    """
    window_times, errors, units, mask = tracking_errors(
        times, joint_names, measured_position, reference_position,
        forward_kinematics=forward_kinematics, reference_path=reference_path,
        start_time=start_time, end_time=end_time)
    signals = {name: error_statistics(series, units[name]) for name, series in errors.items()}

    chattering = {}
    if effort is not None:
        names = [str(name) for name in joint_names]
        efforts = _as_matrix(effort, 'effort', mask.size, len(names))[mask]
        if sample_time is None:
            if window_times.size < 2:
                raise ValueError('need at least two samples to infer sample_time')
            sample_time = float(np.median(np.diff(window_times)))
        if not sample_time > 0.0:
            raise ValueError(f'sample_time must be positive, got {sample_time!r}')
        for j, name in enumerate(names):
            chattering[name] = chattering_index(efforts[:, j], sample_time,
                                                cutoff_hz=chattering_cutoff_hz)
    return EvaluationResult(
        signals=signals,
        chattering=chattering,
        chattering_unit=str(effort_unit),
        chattering_cutoff_hz=float(chattering_cutoff_hz),
        samples=int(window_times.size),
        times=window_times,
        error_series=errors,
    )
