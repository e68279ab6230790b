"""
The clocks a reference and a measurement are put on, and a signal taken at other times.

Time is the header stamp (``stamp``) or the bag's receive time (``receive``);
:func:`choose_clock` falls back to the receive time for both topics where one cannot be
put on the stamp clock. :func:`missing_stamps` tells zero stamps that were not filled in
from a clock starting at zero, :func:`map_to_stamp_clock` puts receipt on the stamp clock
through the measured topic, and :func:`resample` takes a reference at the measurement
times (``hold`` or ``linear``). See :mod:`.alignment` for how they are used.
"""

import numpy as np

__all__ = ['INTERPOLATIONS', 'TIME_SOURCES', 'choose_clock', 'default_interp',
           'map_to_stamp_clock', 'missing_stamps', 'resample', 'series_times']

TIME_SOURCES = ('stamp', 'receive')
INTERPOLATIONS = ('hold', 'linear')


def default_interp(reference):
    """Return ``'linear'`` for a trajectory reference, ``'hold'`` for any other."""
    return 'linear' if reference.kind == 'trajectory' else 'hold'


def _stamp_problem(series):
    if series.kind == 'trajectory':
        return None  # a zero stamp there means "start on receipt"
    if series.stamp_ns is None:
        return f'{series.label} ({series.msgtype}) has no header stamp'
    if not np.any(series.stamp_ns):
        return f'the header stamps of {series.label} are all zero'
    return None


def choose_clock(reference, measured, time_source, notices):
    """Return the clock both topics are put on (a notice in ``notices`` if not the asked one)."""
    if time_source not in TIME_SOURCES:
        raise ValueError(f'time_source must be one of {", ".join(TIME_SOURCES)}, '
                         f'got {time_source!r}')
    if time_source == 'receive':
        return 'receive'
    problems = [p for p in (_stamp_problem(reference), _stamp_problem(measured)) if p]
    if problems:
        notices.append('; '.join(problems) + ': using the bag receive time for both topics '
                       '(as with --time receive)')
        return 'receive'
    return 'stamp'


def missing_stamps(stamp_ns):
    """
    Tell which zero stamps mean "not filled in".

    A clock that starts at zero (simulation time: sample 0 is stamped 0) is fine, so zero
    stamps before the first non-zero one count as real; a zero after it is a missing stamp.

    Parameters
    ----------
    stamp_ns : numpy.ndarray of int64
        Header stamps in receive order.

    Returns
    -------
    numpy.ndarray of bool

    """
    zero = stamp_ns == 0
    nonzero = np.flatnonzero(~zero)
    if nonzero.size:
        zero[:nonzero[0]] = False
    return zero


def series_times(series, time_source):
    """
    Return the time of every row of a (non-trajectory) series on one clock.

    Parameters
    ----------
    series : JointSeries
        The samples to time.
    time_source : {'stamp', 'receive'}
        Must be usable for ``series`` (see :func:`align`).

    Returns
    -------
    times : numpy.ndarray of int64, shape (n,)
        ns.
    valid : numpy.ndarray of bool, shape (n,)
        False for rows without a usable time (a zero stamp in a stamped topic).

    """
    if time_source == 'receive':
        return series.receive_ns, np.ones(series.samples, dtype=bool)
    return series.stamp_ns, ~missing_stamps(series.stamp_ns)


def map_to_stamp_clock(receive_ns, measured):
    """
    Put receive times on the stamp clock through the measured topic.

    Each receive time maps to the stamp of the first measurement received at or after it;
    after the last measurement, the last stamp plus the time since its receipt.

    Parameters
    ----------
    receive_ns : numpy.ndarray of int64
        Receive times, ns.
    measured : JointSeries or None
        The measured topic; without usable stamps the receive times are returned.

    Returns
    -------
    numpy.ndarray of int64

    """
    receive_ns = np.asarray(receive_ns, dtype=np.int64)
    if measured is None or measured.stamp_ns is None or not np.any(measured.stamp_ns):
        return receive_ns.copy()
    usable = ~missing_stamps(measured.stamp_ns)
    received = measured.receive_ns[usable]
    stamps = measured.stamp_ns[usable]
    if received.size > 1 and np.any(np.diff(received) < 0):
        order = np.argsort(received, kind='stable')
        received, stamps = received[order], stamps[order]
    index = np.searchsorted(received, receive_ns, side='left')
    after_end = index >= received.size
    mapped = stamps[np.minimum(index, received.size - 1)].copy()
    mapped[after_end] = stamps[-1] + (receive_ns[after_end] - received[-1])
    return mapped


def resample(reference_times, reference_values, times, interp):
    """
    Take a reference signal at other times.

    Parameters
    ----------
    reference_times : numpy.ndarray of int64, shape (m,)
        Ascending (equal times allowed: the last sample at a time wins).
    reference_values : numpy.ndarray, shape (m,) or (m, nj)
        Finite values (several joints sharing the reference times: one column each).
    times : numpy.ndarray of int64, shape (k,)
        Where to take the reference.
    interp : {'hold', 'linear'}
        Sample-and-hold or linear interpolation.

    Returns
    -------
    numpy.ndarray, shape (k,) or (k, nj)
        NaN before the first reference time; the last value after the last.

    """
    if interp not in INTERPOLATIONS:
        raise ValueError(f'interp must be one of {", ".join(INTERPOLATIONS)}, got {interp!r}')
    out = np.full(times.shape + reference_values.shape[1:], np.nan)
    if reference_times.size == 0:
        return out
    if interp == 'linear':
        last_at_time = np.append(reference_times[1:] != reference_times[:-1], True)
        reference_times = reference_times[last_at_time]
        reference_values = reference_values[last_at_time]
    index = np.searchsorted(reference_times, times, side='right') - 1
    inside = index >= 0
    every = bool(np.all(inside))
    before = index if every else index[inside]
    del index
    if interp == 'hold':
        if every:
            return reference_values[before]
        out[inside] = reference_values[before]
        return out
    after = np.minimum(before + 1, reference_times.size - 1)
    t_before = reference_times[before]
    span = (reference_times[after] - t_before).astype(np.float64)
    elapsed = ((times if every else times[inside]) - t_before).astype(np.float64)
    del t_before
    fraction = np.divide(elapsed, span, out=np.zeros_like(span), where=span > 0)
    del elapsed, span
    if reference_values.ndim == 2:
        fraction = fraction[:, None]
    # v_before + fraction * (v_after - v_before), in place (IEEE sums and products commute,
    # so the numbers are the same) to hold fewer temporaries of the size of the result.
    value = reference_values[after]
    v_before = reference_values[before]
    value -= v_before
    value *= fraction
    value += v_before
    if every:
        return value
    out[inside] = value
    return out
