"""
The sample clock's array forms give the scalar functions' bits.

The plain loop takes its sample times and the transported reference times from
:func:`~flexarm_control.timing.sample_times` and
:func:`~flexarm_control.timing.transported_seconds`; the lockstep ROS run takes them one at a
time from ``stamp_to_seconds`` of the stamps. lockstep == plain loop needs them bit-equal.
"""

import numpy as np
from numpy.testing import assert_array_equal

from flexarm_control.timing import (
    sample_stamp, sample_times, seconds_to_stamp, stamp_to_seconds, transported_seconds)


def test_sample_times_are_the_stamps_seconds_bit_for_bit():
    for ts_ns in (1_000_000, 250_000, 4_000_000, 333_333, 10_000_000):
        n = 20_000
        expected = [stamp_to_seconds(*sample_stamp(k, ts_ns)) for k in range(n)]
        got = sample_times(n, ts_ns)
        assert got.dtype == np.float64 and got.shape == (n,)
        assert_array_equal(got, expected)
        assert got.tolist() == expected  # and the same as Python floats


def test_transported_seconds_round_as_a_stamp_does():
    rng = np.random.default_rng(7)
    seconds = np.concatenate((
        rng.uniform(0.0, 120.0, 20_000), rng.uniform(-5.0, 0.0, 1_000),
        np.arange(0, 10_000) * 1e-3,                    # a 1 kHz grid, not exact in binary
        (np.arange(0, 2_000) + 0.5) * 1e-9,             # half-ns ties: half to even
        [0.0, -0.0, 1e-10, 3.0000000005, 86_400.0 * 30]))
    expected = [stamp_to_seconds(*seconds_to_stamp(t)) for t in seconds.tolist()]
    assert transported_seconds(seconds).tolist() == expected
