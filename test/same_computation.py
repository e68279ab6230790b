"""
How closely two computations of one run must agree when only their arithmetic differs.

Two backends of the plant kernels (numba and plain Python), or the current plants and those
of an older commit, run the same model with the same inputs on one machine; what can differ
is the order of floating-point operations (e.g. a matrix product summed in index order
instead of by BLAS). Such a difference starts at one ulp and grows only as the dynamics
amplify it, which ``data/study_sensitivity.json`` measured for every study: ten times the
largest spread is 1e-9 of a signal's magnitude or less, except where Coulomb friction decides
stick or slip on a rounding (the flexible arm: three digits of its tip errors,
``docs/reproduction.md``, "How many digits hold on another machine").
"""

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal

#: Agreement of each signal, relative to its largest magnitude (and elementwise).
RTOL = 1e-9
#: The same for runs with Coulomb friction: its stick/slip switch amplifies one ulp to
#: 1.6e-3 of the tip's largest error (measured); 2e-2 of each signal's magnitude holds it.
COULOMB_RTOL = 2e-2


def assert_same_computation(actual, expected, label, rtol=RTOL):
    """
    Assert two arrays (or two Nones) of one run agree to ``rtol`` of their magnitude.

    NaN must be NaN in both (a missing sensor stays missing); the tolerance is
    ``rtol * (|expected| + max |expected|)`` elementwise, so a signal crossing zero is
    compared at its own scale.
    """
    assert (actual is None) == (expected is None), label
    if expected is None:
        return
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, label
    assert_array_equal(np.isnan(actual), np.isnan(expected), err_msg=f'{label} (NaN)')
    finite = expected[np.isfinite(expected)]
    scale = float(np.max(np.abs(finite))) if finite.size else 0.0
    assert_allclose(actual, expected, rtol=rtol, atol=rtol * scale, equal_nan=True,
                    err_msg=label)
