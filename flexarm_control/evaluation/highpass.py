"""
The chattering index's Butterworth high-pass, designed and run without importing scipy.signal.

Importing scipy.signal costs a process 0.9 s (it loads scipy.stats; measured 2026-12-22 on
the project's 2-core machine). Every worker of a study paid it before its first evaluation,
on the study's critical path, for two functions. Here they are without it:

* :func:`butter_highpass` is ``scipy.signal.butter(order, cutoff, 'highpass', fs=fs,
  output='sos')``, computed by scipy's steps: the analog prototype's poles, the high-pass
  transform, the prewarped bilinear transform, and the sections paired as ``zpk2sos``
  pairs them (conjugate poles; the poles nearest the unit circle last; the gain in the
  first section);
* :func:`sosfilt` is ``scipy.signal.sosfilt``'s recursion: transposed direct form II,
  in C (``_sosfilt.c``, built by ``setup.py`` where a C compiler is present), or scipy's
  own where it was not built;
* :func:`sosfiltfilt` is ``scipy.signal.sosfiltfilt`` with its defaults: odd extension by
  three times the taps, initial states from the step response's steady state.

They agree with scipy.signal to rounding: ``test/test_highpass.py`` compares coefficients
(relative 1e-13), the recursion (bit for bit where it is compiled) and the zero-phase
filter (1e-13 of the signal's scale).
"""

import cmath
import functools
import math

import numpy as np

__all__ = ['BACKEND', 'butter_highpass', 'sosfilt', 'sosfiltfilt', 'sosfiltfilt_min_length']

try:
    from flexarm_control.evaluation import _sosfilt as _compiled
except ImportError:  # no C compiler at build time: scipy.signal's recursion (same sums)
    _compiled = None
#: ``'compiled'`` (the C extension) or ``'scipy'`` (scipy.signal.sosfilt, imported on use).
BACKEND = 'scipy' if _compiled is None else 'compiled'


@functools.lru_cache(maxsize=64)
def butter_highpass(order, cutoff_hz, sampling_hz):
    """
    Return a digital Butterworth high-pass as second-order sections.

    Parameters
    ----------
    order : int
        Filter order, >= 1.
    cutoff_hz : float
        Cut-off (-3 dB) frequency, Hz, in (0, sampling_hz / 2).
    sampling_hz : float
        Sampling frequency, Hz.

    Returns
    -------
    numpy.ndarray, shape (ceil(order / 2), 6)
        Rows ``b0 b1 b2 1 a1 a2`` (read-only), as ``scipy.signal.butter(...,
        output='sos')`` returns them.

    Raises
    ------
    ValueError
        On an order below 1 or a cut-off outside (0, Nyquist).

    """
    order = int(order)
    if order < 1:
        raise ValueError(f'order must be >= 1, got {order}')
    if not 0.0 < cutoff_hz < 0.5 * sampling_hz:
        raise ValueError(f'cutoff {cutoff_hz:g} Hz must lie in (0, {0.5 * sampling_hz:g}) Hz')
    # scipy normalises to fs = 2 (Wn in half-cycles per sample) and prewarps.
    fs = 2.0
    warped = 2.0 * fs * math.tan(math.pi * (2.0 * cutoff_hz / sampling_hz) / fs)
    prototype = [-cmath.exp(1j * math.pi * m / (2 * order)) for m in range(-order + 1, order, 2)]
    analog = [warped / p for p in prototype]          # high-pass: s -> warped / s
    gain = (1.0 / _product(-p for p in prototype)).real  # zeros: `order` of them at s = 0
    fs2 = 2.0 * fs
    poles = [(fs2 + p) / (fs2 - p) for p in analog]   # bilinear; the zeros go to z = 1
    gain *= (_product(fs2 for _ in analog) / _product(fs2 - p for p in analog)).real
    # zpk2sos ('nearest' pairing): one pole of each conjugate pair and the real ones; an
    # odd order gets a pole and a zero at z = 0 to make pairs.
    remaining = [p for p in poles if p.imag >= 0.0] + ([0j] if order % 2 else [])
    zeros = [1.0] * order + ([0.0] if order % 2 else [])
    sections = []
    while remaining:  # the pole nearest the unit circle first; its section goes last
        first = remaining.pop(min(range(len(remaining)),
                                  key=lambda i: abs(1.0 - abs(remaining[i]))))
        if first.imag != 0.0:
            second = first.conjugate()
        else:  # the other real pole nearest the unit circle
            reals = [i for i, p in enumerate(remaining) if p.imag == 0.0]
            second = remaining.pop(min(reals, key=lambda i: abs(abs(remaining[i]) - 1.0)))
        pair = [zeros.pop(min(range(len(zeros)), key=lambda i: abs(zeros[i] - first)))
                for _ in range(2)]  # the two zeros nearest the first pole (all are real)
        sections.append((1.0, -pair[1] - pair[0], pair[0] * pair[1],
                         1.0, (-second - first).real, (first * second).real))
    sos = np.array(sections[::-1], dtype=float)
    sos[0, :3] *= gain
    sos.setflags(write=False)
    return sos


def _product(values):
    out = 1.0 + 0.0j
    for v in values:
        out *= v
    return out


def sosfilt(sos, x, zi=None):
    """
    Filter a 1-D signal by second-order sections (``scipy.signal.sosfilt``).

    Parameters
    ----------
    sos : array_like, shape (sections, 6)
        Rows ``b0 b1 b2 1 a1 a2``.
    x : array_like, shape (n,)
        The signal.
    zi : array_like, shape (sections, 2), optional
        Initial state (default zeros).

    Returns
    -------
    y : numpy.ndarray, shape (n,)
        The filtered signal.
    zf : numpy.ndarray, shape (sections, 2)
        The final state.

    """
    sos = np.ascontiguousarray(sos, dtype=float)
    y = np.array(x, dtype=float)  # a copy: the recursion runs in place
    state = (np.zeros((sos.shape[0], 2)) if zi is None else np.array(zi, dtype=float))
    if _compiled is None:
        from scipy.signal import sosfilt as scipy_sosfilt
        return scipy_sosfilt(sos.copy(), y, zi=state)  # its Cython wants sos writable
    _compiled.sosfilt(sos, y, state)
    return y, state


def _steady_state(sos):
    """``scipy.signal.sosfilt_zi``: each section's state for a unit step's steady state."""
    zi = np.empty((sos.shape[0], 2))
    scale = 1.0
    for s, (b0, b1, b2, _, a1, a2) in enumerate(sos.tolist()):
        # lfilter_zi's explicit solution of zi = A zi + B for a second-order section.
        first, second = b1 - a1 * b0, b2 - a2 * b0
        z0 = (first + second) / (1.0 + a1 + a2)
        zi[s] = scale * z0, scale * ((1.0 + a1) * z0 - first)
        scale *= (b0 + b1 + b2) / (1.0 + a1 + a2)
    return zi


def sosfiltfilt_min_length(sos):
    """Return the fewest samples :func:`sosfiltfilt` takes (its padding is 3 x the taps)."""
    sos = np.asarray(sos)
    trailing_zeros = min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    taps = 2 * sos.shape[0] + 1 - trailing_zeros
    return 3 * taps + 1


def sosfiltfilt(sos, x):
    """
    Filter a 1-D signal forward and backward: zero phase (``scipy.signal.sosfiltfilt``).

    Parameters
    ----------
    sos : array_like, shape (sections, 6)
        Rows ``b0 b1 b2 1 a1 a2``.
    x : array_like, shape (n,)
        The signal; ``n >= sosfiltfilt_min_length(sos)``.

    Returns
    -------
    numpy.ndarray, shape (n,)

    Raises
    ------
    ValueError
        On a signal shorter than :func:`sosfiltfilt_min_length`.

    """
    sos = np.ascontiguousarray(sos, dtype=float)
    x = np.asarray(x, dtype=float)
    edge = sosfiltfilt_min_length(sos) - 1
    if x.shape[0] <= edge:
        raise ValueError(f'the signal must be longer than the padding, {edge} samples')
    # Odd extension: a 180-degree rotation of the signal about each end point.
    ext = np.concatenate((2.0 * x[0] - x[edge:0:-1], x, 2.0 * x[-1] - x[-2:-(edge + 2):-1]))
    zi = _steady_state(sos)
    y, _ = sosfilt(sos, ext, zi * ext[0])
    y, _ = sosfilt(sos, y[::-1], zi * y[-1])
    return y[::-1][edge:-edge]
