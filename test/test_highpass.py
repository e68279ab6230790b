"""
The chattering filter without scipy.signal's import equals scipy.signal's.

:mod:`flexarm_control.evaluation.highpass` designs the Butterworth high-pass and runs the
forward-backward filter itself (scipy.signal cost every study worker 0.9 s to import); here
scipy.signal is the reference it must match: the sections to rounding (relative 1e-13,
measured 6.8e-16), the recursion bit for bit where the C extension is built (the same
operations in the same order), the zero-phase filter to 1e-13 of the signal's scale (the
steady-state initial conditions are solved in closed form, where scipy calls
``linalg.solve``).
"""

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
import pytest

from flexarm_control.evaluation import highpass

sps = pytest.importorskip('scipy.signal')

#: (cut-off, sampling) pairs, Hz: the index's 20 Hz at the rigs' rates, and cut-offs near
#: Nyquist, where scipy pairs the padded zero of an odd order with a complex pole.
DESIGNS = [(20.0, 1000.0), (20.0, 250.0), (3.0, 100.0), (30.0, 100.0), (45.0, 100.0),
           (49.9, 100.0)]


@pytest.mark.parametrize('order', range(1, 9))
@pytest.mark.parametrize('cutoff_hz, sampling_hz', DESIGNS)
def test_the_sections_are_scipys(order, cutoff_hz, sampling_hz):
    ours = highpass.butter_highpass(order, cutoff_hz, sampling_hz)
    theirs = sps.butter(order, cutoff_hz, btype='highpass', fs=sampling_hz, output='sos')
    assert ours.shape == theirs.shape
    assert_array_equal(ours == 0.0, theirs == 0.0)  # the same zeros paired in each section
    assert_allclose(ours, theirs, rtol=1e-13, atol=0)


def test_the_sections_are_read_only_and_the_design_is_checked():
    sos = highpass.butter_highpass(2, 20.0, 1000.0)
    with pytest.raises(ValueError):
        sos[0, 0] = 1.0
    with pytest.raises(ValueError, match='cutoff'):
        highpass.butter_highpass(2, 500.0, 1000.0)
    with pytest.raises(ValueError, match='order'):
        highpass.butter_highpass(0, 20.0, 1000.0)


@pytest.mark.parametrize('order', [1, 2, 3, 4])
def test_the_recursion_is_scipys(order):
    sos = sps.butter(order, 20.0, btype='highpass', fs=1000.0, output='sos')
    x = np.random.default_rng(order).normal(size=4000)
    zi = np.random.default_rng(10 + order).normal(size=(sos.shape[0], 2))
    y, zf = highpass.sosfilt(sos, x, zi)
    expected, expected_zf = sps.sosfilt(sos, x, zi=zi)
    if highpass.BACKEND == 'compiled':
        assert_array_equal(y, expected)
        assert_array_equal(zf, expected_zf)
    else:
        assert_allclose(y, expected, rtol=0, atol=1e-13)
    assert zi[0, 0] == np.random.default_rng(10 + order).normal(size=(sos.shape[0], 2))[0, 0]


@pytest.mark.parametrize('order', [1, 2, 3, 5])
@pytest.mark.parametrize('cutoff_hz, sampling_hz', DESIGNS)
def test_the_zero_phase_filter_is_scipys(order, cutoff_hz, sampling_hz):
    rng = np.random.default_rng(order)
    x = np.cumsum(rng.normal(size=3000)) + 5.0  # a drift and an offset: edges matter
    sos = highpass.butter_highpass(order, cutoff_hz, sampling_hz)
    expected = sps.sosfiltfilt(sos.copy(), x)  # scipy's Cython wants it writable
    assert_allclose(highpass.sosfiltfilt(sos, x), expected, rtol=0,
                    atol=1e-13 * np.max(np.abs(x)))


def test_the_shortest_signal_is_scipys_too():
    sos = highpass.butter_highpass(2, 20.0, 1000.0)
    n = highpass.sosfiltfilt_min_length(sos)
    x = np.linspace(0.0, 1.0, n) ** 2
    assert_allclose(highpass.sosfiltfilt(sos, x), sps.sosfiltfilt(sos.copy(), x), rtol=0,
                    atol=1e-15)
    with pytest.raises(ValueError, match='longer than the padding'):
        highpass.sosfiltfilt(sos, x[:-1])
    with pytest.raises(ValueError):
        sps.sosfiltfilt(sos.copy(), x[:-1])


def test_without_the_extension_scipy_runs_the_recursion(monkeypatch):
    # A machine without a C compiler: the same results through scipy.signal.sosfilt.
    sos = highpass.butter_highpass(2, 20.0, 1000.0)
    x = np.random.default_rng(3).normal(size=2000)
    compiled = highpass.sosfiltfilt(sos, x)
    monkeypatch.setattr(highpass, '_compiled', None)
    assert_allclose(highpass.sosfiltfilt(sos, x), compiled, rtol=0, atol=1e-15)
    y, zf = highpass.sosfilt(sos, x, np.ones((1, 2)))
    expected, expected_zf = sps.sosfilt(sos.copy(), x, zi=np.ones((1, 2)))
    assert_array_equal(y, expected)
    assert_array_equal(zf, expected_zf)
