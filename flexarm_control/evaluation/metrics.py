"""
The one metrics module: error statistics, chattering index, path error, the result type.

Every function here works on plain NumPy arrays, so the same numbers come out whether the
data came from a rosbag, a CSV file or a simulation loop. :func:`score` turns aligned
samples (:class:`~flexarm_control.evaluation.alignment.AlignedJoints`) into an
:class:`EvaluationResult`; :func:`evaluate_tracking` does the same for plain arrays.
"""

from dataclasses import dataclass, field
import math
from typing import Callable, Optional, Sequence

import numpy as np

from .errors import BagError
from .highpass import butter_highpass, sosfiltfilt, sosfiltfilt_min_length
from .path_error import clean_polyline, path_distance, signed_path_distance

__all__ = [
    'ErrorStats', 'EvaluationResult', 'error_statistics', 'chattering_index', 'score',
    'evaluate_tracking', 'error_in_steps', 'seconds_since', 'EI_MAX_RATIO', 'PATH_SIGNAL',
    'CHATTERING_KEY', 'ENCODER_STEP_RAD', 'PATH_SCALE', 'PATH_UNIT',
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

#: Largest possible ratio e.i. / max|e| for any data: ``(1 + sqrt(10)) / 2``.
#: mean + 3 std of a variable in [0, M] is maximised by a two-point
#: distribution on {0, M} with P(M) = p, giving M (p + 3 sqrt(p (1 - p))),
#: whose maximum over p is M (1 + sqrt(1 + 3**2)) / 2 ~= 2.0811 M.
EI_MAX_RATIO = (1.0 + math.sqrt(10.0)) / 2.0


@dataclass(frozen=True)
class ErrorStats:
    """
    Summary statistics of one error signal.

    Attributes
    ----------
    max : float
        Maximum absolute error, ``max|e|``.
    rms : float
        Root mean square, ``sqrt(mean(e**2))``.
    ei : float
        Error index ``mean|e| + 3 std|e|`` (population std, ``ddof=0``).
    mean : float
        Mean of the signed error.
    std : float
        Standard deviation of the signed error (population, ``ddof=0``).
    unit : str
        Unit of all the values above (after scaling).
    samples : int
        Number of samples used.

    """

    max: float
    rms: float
    ei: float
    mean: float
    std: float
    unit: str
    samples: int

    def to_dict(self) -> dict:
        """
        Return the statistics as a plain, JSON-serialisable dictionary.

        Returns
        -------
        dict
            Keys ``max, rms, ei, mean, std, unit, samples``.

        """
        return {
            'max': self.max,
            'rms': self.rms,
            'ei': self.ei,
            'mean': self.mean,
            'std': self.std,
            'unit': self.unit,
            'samples': self.samples,
        }


def _finite_1d(values, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=float).ravel()
    if array.size == 0:
        raise ValueError(f'{name} is empty')
    if not np.all(np.isfinite(array)):
        raise ValueError(f'{name} contains non-finite values (NaN or inf)')
    return array


def error_statistics(error, unit: str, scale: float = 1.0) -> ErrorStats:
    """
    Compute max, RMS, error index, mean and std of an error signal.

    Parameters
    ----------
    error : array_like
        Error samples ``e = reference - measured`` (flattened if not 1-D).
    unit : str
        Unit of ``scale * error``, stored in the result.
    scale : float, optional
        Factor applied to the error before any statistic, e.g. ``1000`` to
        report metres in millimetres. Default 1.

    Returns
    -------
    ErrorStats
        ``max = max|e|``, ``rms = sqrt(mean(e**2))``,
        ``ei = mean|e| + 3 std|e|`` and ``mean``/``std`` of the signed
        error. Both standard deviations use the population convention
        (``ddof=0``). Note ``ei <= (1 + sqrt(10)) / 2 * max ~= 2.0811 max``.

    Raises
    ------
    ValueError
        If ``error`` is empty or contains NaN/inf, or ``scale`` is not finite.

    """
    if not math.isfinite(scale):
        raise ValueError(f'scale must be finite, got {scale!r}')
    scaled_error = _finite_1d(error, 'error') * float(scale)
    abs_error = np.abs(scaled_error)
    return ErrorStats(
        max=float(abs_error.max()),
        rms=float(np.sqrt(np.mean(scaled_error ** 2))),
        ei=float(abs_error.mean() + 3.0 * abs_error.std(ddof=0)),
        mean=float(scaled_error.mean()),
        std=float(scaled_error.std(ddof=0)),
        unit=str(unit),
        samples=int(scaled_error.size),
    )


def chattering_index(signal, sample_time: float, cutoff_hz: float = 20.0,
                     order: int = 2) -> float:
    """
    Mean absolute value of the high-pass filtered control signal.

    The paper does not state a cut-off. The default of 20 Hz is chosen
    because the reference motions last 4-6 s and their spectral content lies
    below about 5 Hz; anything at or above 20 Hz in the torque is therefore
    generated by the controller (switching, noise amplification), which is
    what the index is meant to measure. A zero-phase Butterworth filter
    (``scipy.signal.butter(..., output='sos')`` + ``sosfiltfilt``, computed by
    :mod:`.highpass` without importing scipy.signal) is used so that no
    phase lag distorts the residual.

    Parameters
    ----------
    signal : array_like
        Control signal samples (e.g. joint torque), 1-D, uniformly sampled.
    sample_time : float
        Sampling period in seconds.
    cutoff_hz : float, optional
        High-pass cut-off frequency in Hz; must be in (0, Nyquist).
        Default 20.
    order : int, optional
        Butterworth filter order (applied forward and backward, so the
        effective magnitude response is squared). Default 2.

    Returns
    -------
    float
        ``mean(|highpass(signal)|)``, in the unit of ``signal``.

    Raises
    ------
    ValueError
        On invalid sample time, cut-off at/above Nyquist, non-finite data, or
        a signal too short for ``sosfiltfilt``'s edge padding.

    """
    samples = _finite_1d(signal, 'signal')
    if not (math.isfinite(sample_time) and sample_time > 0.0):
        raise ValueError(f'sample_time must be positive and finite, got {sample_time!r}')
    if int(order) != order or order < 1:
        raise ValueError(f'order must be a positive integer, got {order!r}')
    sampling_hz = 1.0 / sample_time
    nyquist_hz = 0.5 * sampling_hz
    if not (0.0 < cutoff_hz < nyquist_hz):
        raise ValueError(
            f'cutoff_hz={cutoff_hz} must lie in (0, Nyquist={nyquist_hz:g} Hz) '
            f'for sample_time={sample_time:g} s')
    sos = butter_highpass(int(order), float(cutoff_hz), float(sampling_hz))
    min_length = sosfiltfilt_min_length(sos)
    if samples.size < min_length:
        raise ValueError(
            f'signal has {samples.size} samples; zero-phase filtering with an '
            f'order-{order} Butterworth needs at least {min_length}')
    high_passed = sosfiltfilt(sos, samples)
    return float(np.mean(np.abs(high_passed)))


@dataclass
class EvaluationResult:
    """
    Metrics of one run.

    Attributes
    ----------
    signals : dict of str to ErrorStats
        One entry per joint and ``'path'`` (unit ``'mm'``) when kinematics were given.
    chattering : dict of str to float
        Joint name to chattering index, in ``chattering_unit``.
    chattering_unit : str
        Unit of the effort signal, e.g. ``'N·m'``.
    chattering_cutoff_hz : float
        High-pass cut-off used for the chattering index.
    samples : int
        Number of samples in the evaluation window.
    times : numpy.ndarray
        Times of the evaluation window, s since the first reference (for plotting).
    error_series : dict of str to numpy.ndarray
        Error time series in the units of ``signals`` (for plotting).
    effort_times : numpy.ndarray
        Times of ``effort_series``, s on the axis of ``times`` (for plotting).
    effort_series : dict of str to numpy.ndarray
        The effort the chattering index was computed from, per joint (for plotting).

    """

    signals: dict
    chattering: dict
    chattering_unit: str
    chattering_cutoff_hz: float
    samples: int
    times: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False,
                              compare=False)
    error_series: dict = field(default_factory=dict, repr=False, compare=False)
    effort_times: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False,
                                     compare=False)
    effort_series: dict = field(default_factory=dict, repr=False, compare=False)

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


def seconds_since(times_ns, origin_ns):
    """
    Return ``times_ns - origin_ns`` in s, as a stamp's ``sec + nanosec * 1e-9``.

    Converting whole seconds and nanoseconds separately is how the project turns stamps
    into seconds (:func:`flexarm_control.timing.stamp_to_seconds`); for a clock starting
    at 0 the result is bit-identical to the times the simulation loop used.
    """
    elapsed = np.asarray(times_ns, dtype=np.int64) - np.int64(origin_ns)
    sec, nanosec = np.divmod(elapsed, 1_000_000_000)
    return sec.astype(np.float64) + nanosec.astype(np.float64) * 1e-9


def _path_error(forward_kinematics, measured, reference, reference_path=None):
    """
    Distance (mm) of the measured tool points to the reference path.

    Planar points: signed (left of the direction of travel positive); 3-D points: the
    distance itself (a side is defined in a plane only).
    """
    points = np.asarray(forward_kinematics(measured), dtype=float)
    path = forward_kinematics(reference) if reference_path is None else reference_path
    if points.ndim == 2 and points.shape[1] == 3:
        return PATH_SCALE * path_distance(points, path)
    return PATH_SCALE * signed_path_distance(points, clean_polyline(path))


def _chattering(times_s, values, names, cutoff_hz, notices):
    """Chattering index per joint of effort samples (NaN samples left out per joint)."""
    chattering = {}
    finite = np.isfinite(values)
    shared = float(np.median(np.diff(times_s))) if times_s.size >= 3 else None
    for j, joint in enumerate(names):
        usable = finite[:, j]
        every = bool(np.all(usable))
        joint_times = times_s if every else times_s[usable]
        joint_values = values[:, j] if every else values[usable, j]
        if joint_times.size < 3:
            notices.append(f'chattering index of {joint}: only {joint_times.size} effort '
                           'samples')
            continue
        sample_time = shared if every else float(np.median(np.diff(joint_times)))
        try:
            chattering[joint] = chattering_index(joint_values, sample_time,
                                                 cutoff_hz=cutoff_hz)
        except ValueError as exc:
            notices.append(f'chattering index of {joint} skipped: {exc}')
    return chattering


def score(aligned, unit='rad', effort_times_ns=None, effort=None, cutoff_hz=20.0,
          effort_unit='N·m', forward_kinematics=None, notices=None):
    """
    Compute the metrics of aligned samples.

    Parameters
    ----------
    aligned : AlignedJoints
        Reference and measurement at the measurement times.
    unit : str
        Unit of the compared values (and errors).
    effort_times_ns : numpy.ndarray of int64, optional
        Times of the effort samples on the aligned clock, ascending.
    effort : numpy.ndarray, shape (n, nj), optional
        Effort of the evaluated joints for the chattering index (NaN where missing).
    cutoff_hz : float
        High-pass cut-off of the chattering index, Hz.
    effort_unit : str
        Unit of the effort signal.
    forward_kinematics : callable, optional
        ``q (K, n) -> points (K, 2 or 3)`` in m (its ``joint_count`` n, default 2; see
        :mod:`~.kinematics`): adds the end-effector path error (mm) over the
        rows where every joint has a sample; the reference path is the forward kinematics
        of the reference at those rows.
    notices : list, optional
        Receives notices (skipped chattering or path error).

    Returns
    -------
    EvaluationResult

    Raises
    ------
    ValueError
        ``forward_kinematics`` with a number of joints other than its ``joint_count``.

    """
    notices = [] if notices is None else notices
    error = aligned.error
    signals, series = {}, {}
    for j, joint in enumerate(aligned.joint_names):
        usable = np.isfinite(error[:, j])
        if not np.any(usable):
            raise BagError(f'joint {joint!r} has no measurement inside the reference')
        signals[joint] = error_statistics(error[usable, j] if not np.all(usable)
                                          else error[:, j], unit)
        series[joint] = error[:, j]
    if forward_kinematics is not None:
        needed = getattr(forward_kinematics, 'joint_count', 2)
        if len(aligned.joint_names) != needed:
            label = getattr(forward_kinematics, 'label', 'scara')
            raise ValueError(f'the {label} kinematics needs exactly {needed} joints, got '
                             f'{len(aligned.joint_names)}; choose them with --joints')
        rows = np.all(np.isfinite(error), axis=1)
        try:
            path_error = _path_error(forward_kinematics, aligned.measured[rows],
                                     aligned.reference[rows])
            signals[PATH_SIGNAL] = error_statistics(path_error, PATH_UNIT)
            full = np.full(rows.size, np.nan)
            full[rows] = path_error
            series[PATH_SIGNAL] = full
        except ValueError as exc:
            notices.append(f'no path error: {exc}')
    chattering, effort_seconds, effort_series = {}, np.zeros(0), {}
    if effort is not None and effort_times_ns is not None and len(effort_times_ns):
        # Ascending times: the window is a slice (views, no copies).
        lo = int(np.searchsorted(effort_times_ns, aligned.t0_ns, side='left'))
        hi = int(np.searchsorted(effort_times_ns, aligned.times_ns[-1], side='right'))
        times_ns, values = effort_times_ns[lo:hi], effort[lo:hi]
        if times_ns.size:
            seconds = seconds_since(times_ns, times_ns[0])
            chattering = _chattering(seconds, values, aligned.joint_names, cutoff_hz, notices)
            effort_seconds = seconds_since(times_ns, aligned.t0_ns)
            effort_series = {joint: values[:, j] for j, joint in enumerate(aligned.joint_names)
                             if joint in chattering}
    return EvaluationResult(
        signals=signals, chattering=chattering, chattering_unit=str(effort_unit),
        chattering_cutoff_hz=float(cutoff_hz), samples=int(aligned.times_ns.size),
        times=seconds_since(aligned.times_ns, aligned.t0_ns), error_series=series,
        effort_times=effort_seconds, effort_series=effort_series)


def _as_matrix(values, name: str, rows: int, columns: int) -> np.ndarray:
    matrix = np.asarray(values, dtype=float)
    if matrix.ndim == 1 and columns == 1:
        matrix = matrix[:, None]
    if matrix.shape != (rows, columns):
        raise ValueError(f'{name} must have shape ({rows}, {columns}), got {matrix.shape}')
    if not np.all(np.isfinite(matrix)):
        raise ValueError(f'{name} contains non-finite values')
    return matrix


def evaluate_tracking(times, joint_names: Sequence[str], measured_position,
                      reference_position, effort=None, sample_time: Optional[float] = None,
                      forward_kinematics: Optional[Callable] = None, reference_path=None,
                      chattering_cutoff_hz: float = 20.0, effort_unit: str = 'N·m',
                      start_time=None, end_time=None) -> EvaluationResult:
    """
    Evaluate joint and end-effector tracking of arrays already on one time axis.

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
        ``forward_kinematics(reference_position)`` over all samples (the path is a
        geometric object; the window only selects the points evaluated), consecutive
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
    mask = np.ones(count, dtype=bool)
    if start_time is not None:
        mask &= time_array >= start_time
    if end_time is not None:
        mask &= time_array <= end_time
    if not np.any(mask):
        raise ValueError(f'no samples in time window [{start_time}, {end_time}]')
    window_times = time_array[mask]
    joint_error = reference[mask] - measured[mask]
    errors = {name: joint_error[:, j] for j, name in enumerate(names)}
    signals = {name: error_statistics(errors[name], 'rad') for name in names}
    if forward_kinematics is not None:
        errors[PATH_SIGNAL] = _path_error(forward_kinematics, measured[mask], reference,
                                          reference_path)
        signals[PATH_SIGNAL] = error_statistics(errors[PATH_SIGNAL], PATH_UNIT)
    elif reference_path is not None:
        raise ValueError('reference_path needs forward_kinematics for the measured points')
    chattering, efforts = {}, None
    if effort is not None:
        efforts = _as_matrix(effort, 'effort', count, len(names))[mask]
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
        signals=signals, chattering=chattering, chattering_unit=str(effort_unit),
        chattering_cutoff_hz=float(chattering_cutoff_hz), samples=int(window_times.size),
        times=window_times, error_series=errors,
        effort_times=window_times if efforts is not None else np.zeros(0),
        effort_series={} if efforts is None else {n: efforts[:, j]
                                                  for j, n in enumerate(names)})
