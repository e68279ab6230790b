"""
Sample clock shared by the ROS nodes and the plain-Python loop (no ROS).

Sample k is stamped ``k*Ts`` as an integer number of nanoseconds, and seconds are always
recovered from (sec, nanosec) by :func:`stamp_to_seconds`: the lockstep ROS run and the
plain loop then feed bit-identical times to the controllers.
"""


def sample_time_ns(sample_time):
    """Return Ts in integer nanoseconds, refusing times that are not whole ns."""
    ns = int(round(sample_time * 1e9))
    if ns <= 0 or abs(ns - sample_time * 1e9) > 1e-3:
        raise ValueError(f'sample_time must be a positive whole number of ns (got {sample_time})')
    return ns


def sample_stamp(k, ts_ns):
    """Return (sec, nanosec) of sample k."""
    return divmod(k * ts_ns, 1_000_000_000)


def stamp_to_seconds(sec, nanosec):
    """Convert a (sec, nanosec) stamp to float seconds, the one way the project does it."""
    return sec + nanosec * 1e-9


def seconds_to_stamp(seconds):
    """Round float seconds to a (sec, nanosec) stamp."""
    return divmod(int(round(seconds * 1e9)), 1_000_000_000)


def stamp_to_ns(sec, nanosec):
    """Convert a (sec, nanosec) stamp to integer nanoseconds."""
    return sec * 1_000_000_000 + nanosec


def sample_times(count, ts_ns):
    """
    Return the seconds of samples ``0 .. count - 1`` as a numpy array.

    Elementwise ``stamp_to_seconds(*sample_stamp(k, ts_ns))``, bit for bit (the same integer
    division and the same two float operations), without a Python call per sample.
    """
    import numpy as np
    return _ns_to_seconds(np.arange(count, dtype=np.int64) * int(ts_ns))


def transported_seconds(seconds):
    """
    Return float seconds rounded to whole-ns stamps and back, as a numpy array.

    Elementwise ``stamp_to_seconds(*seconds_to_stamp(t))``, bit for bit: numpy's rint
    rounds half to even as Python's round does (exact below 2**53 ns, 104 days).
    """
    import numpy as np
    return _ns_to_seconds(np.rint(np.asarray(seconds, dtype=float) * 1e9).astype(np.int64))


def _ns_to_seconds(ns):
    import numpy as np
    sec, nanosec = np.divmod(ns, 1_000_000_000)  # floor division, as Python's divmod
    return sec.astype(float) + nanosec.astype(float) * 1e-9
