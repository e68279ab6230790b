"""
Scalar motion laws ``s(t)`` that move from 0 to ``distance`` in ``duration``.

Both profiles are rest-to-rest: velocity is zero at ``t = 0`` and
``t = duration``.  Outside ``[0, duration]`` the position is held at the
nearest end and velocity and acceleration are exactly zero.

``BangBangProfile``
    Constant acceleration ``+a`` for the first half, ``-a`` for the second
    half, ``a = 4 * distance / duration**2``.  Velocity is continuous
    (triangular), acceleration is discontinuous at ``0``, ``T/2`` and ``T``.

``TrapezoidalAccelerationProfile``
    Jerk-limited "double-S" law: the *acceleration* is a trapezoid during
    the acceleration phase of length ``Ta = accel_fraction * T`` (jerk ramps
    of length ``Tj = jerk_fraction * Ta`` at both sides of a constant
    acceleration plateau), then a cruise at constant velocity, then the
    mirror image decelerating.  Position, velocity and acceleration are
    continuous; the jerk is piecewise constant with values ``{+J, 0, -J}``.
"""

import numpy as np


def _check_finite(name, value):
    value = float(value)
    if not np.isfinite(value):
        raise ValueError(f'{name} must be a finite real number, got {value!r}')
    return value


def _check_positive(name, value):
    value = _check_finite(name, value)
    if value <= 0.0:
        raise ValueError(f'{name} must be > 0, got {value!r}')
    return value


def _check_fraction(name, value):
    value = _check_finite(name, value)
    if not 0.0 < value <= 0.5:
        raise ValueError(f'{name} must lie in (0, 0.5], got {value!r}')
    return value


def _as_time_array(t):
    t = np.asarray(t, dtype=float)
    if np.any(np.isnan(t)):
        raise ValueError('t must not contain NaN')
    return t


class _RestToRestProfile:
    """A motion law over ``[0, duration]``, held at its ends outside it."""

    def evaluate(self, t):
        """
        Evaluate the profile.

        Parameters
        ----------
        t : float or array_like
            Time(s) in seconds; values outside ``[0, duration]`` hold the end.

        Returns
        -------
        s, sd, sdd : numpy.ndarray
            Position, velocity and acceleration, each shaped like ``t``.

        """
        t = _as_time_array(t)
        s, sd, sdd = self._evaluate_within(np.clip(t, 0.0, self.duration))
        outside = (t < 0.0) | (t > self.duration)
        sd = np.where(outside, 0.0, sd)
        sdd = np.where(outside, 0.0, sdd)
        return s, sd, sdd

    def _evaluate_within(self, tc):
        """Return ``s, sd, sdd`` at times ``tc`` already clipped to ``[0, duration]``."""
        raise NotImplementedError


class BangBangProfile(_RestToRestProfile):
    """
    Rest-to-rest bang-bang (minimum-time, acceleration-limited) motion law.

    Parameters
    ----------
    distance : float
        Signed travel ``s(T) - s(0)``; any finite value (zero gives a
        stationary profile).
    duration : float
        Motion time ``T > 0`` in seconds.

    Notes
    -----
    The acceleration is ``+a`` on ``[0, T/2)``, ``-a`` on ``[T/2, T]`` and
    ``0`` outside ``[0, T]``, with ``a = 4 * distance / T**2``.  The peak
    velocity ``2 * distance / T`` is reached at ``T/2``.

    """

    def __init__(self, distance, duration):
        self.distance = _check_finite('distance', distance)
        self.duration = _check_positive('duration', duration)

    @property
    def peak_acceleration(self):
        """Signed acceleration magnitude ``4 * distance / T**2``."""
        return 4.0 * self.distance / self.duration ** 2

    @property
    def peak_velocity(self):
        """Signed velocity at ``T/2``: ``2 * distance / T``."""
        return 2.0 * self.distance / self.duration

    def _evaluate_within(self, tc):
        big_t = self.duration
        accel = self.peak_acceleration
        first_half = tc < 0.5 * big_t
        # Second half is written in time-to-go so that s(T) == distance exactly.
        time_to_go = big_t - tc
        s = np.where(first_half, 0.5 * accel * tc ** 2,
                     self.distance - 0.5 * accel * time_to_go ** 2)
        sd = np.where(first_half, accel * tc, accel * time_to_go)
        sdd = np.where(first_half, accel, -accel)
        return s, sd, sdd


class TrapezoidalAccelerationProfile(_RestToRestProfile):
    """
    Rest-to-rest jerk-limited ("double-S") motion law.

    Parameters
    ----------
    distance : float
        Signed travel ``s(T) - s(0)``; any finite value.
    duration : float
        Motion time ``T > 0`` in seconds.
    accel_fraction : float, optional
        Length of the acceleration phase (and of the deceleration phase) as a
        fraction of ``T``, in ``(0, 0.5]``.  ``0.5`` removes the cruise.
        Default ``0.25``.
    jerk_fraction : float, optional
        Length of each jerk ramp as a fraction of the acceleration phase, in
        ``(0, 0.5]``.  ``0.5`` gives a triangular acceleration.  Default
        ``1/3`` (ramp, plateau and ramp of equal length).

    Notes
    -----
    With ``Ta = accel_fraction * T`` and ``Tj = jerk_fraction * Ta``::

        peak_velocity     V = distance / (T - Ta)
        peak_acceleration A = V / (Ta - Tj)
        peak_jerk         J = A / Tj

    """

    def __init__(self, distance, duration, accel_fraction=0.25, jerk_fraction=1.0 / 3.0):
        self.distance = _check_finite('distance', distance)
        self.duration = _check_positive('duration', duration)
        self.accel_fraction = _check_fraction('accel_fraction', accel_fraction)
        self.jerk_fraction = _check_fraction('jerk_fraction', jerk_fraction)
        self.accel_time = self.accel_fraction * self.duration
        self.jerk_time = self.jerk_fraction * self.accel_time

    @property
    def peak_velocity(self):
        """Signed cruise velocity ``distance / (T - Ta)``."""
        return self.distance / (self.duration - self.accel_time)

    @property
    def peak_acceleration(self):
        """Signed plateau acceleration ``V / (Ta - Tj)``."""
        return self.peak_velocity / (self.accel_time - self.jerk_time)

    @property
    def peak_jerk(self):
        """Signed jerk magnitude of the ramps, ``A / Tj``."""
        return self.peak_acceleration / self.jerk_time

    def _acceleration_phase(self, tau):
        """Evaluate the acceleration phase at ``tau`` in ``[0, Ta]``."""
        t_a, t_j = self.accel_time, self.jerk_time
        jerk, accel, vel = self.peak_jerk, self.peak_acceleration, self.peak_velocity
        # Phase 1: jerk ramp up.
        s1 = jerk * tau ** 3 / 6.0
        v1 = 0.5 * jerk * tau ** 2
        a1 = jerk * tau
        # Phase 2: constant acceleration plateau.
        u = tau - t_j
        v_j = 0.5 * jerk * t_j ** 2
        s_j = jerk * t_j ** 3 / 6.0
        s2 = s_j + v_j * u + 0.5 * accel * u ** 2
        v2 = v_j + accel * u
        a2 = np.full_like(tau, accel)
        # Phase 3: jerk ramp down, written in time left to Ta (mirror of phase 1).
        w = t_a - tau
        s3 = 0.5 * vel * t_a - vel * w + jerk * w ** 3 / 6.0
        v3 = vel - 0.5 * jerk * w ** 2
        a3 = jerk * w
        phase1 = tau < t_j
        phase2 = (~phase1) & (tau < t_a - t_j)
        s = np.where(phase1, s1, np.where(phase2, s2, s3))
        sd = np.where(phase1, v1, np.where(phase2, v2, v3))
        sdd = np.where(phase1, a1, np.where(phase2, a2, a3))
        return s, sd, sdd

    def _evaluate_within(self, tc):
        big_t, t_a, vel = self.duration, self.accel_time, self.peak_velocity
        # Acceleration phase evaluated directly, deceleration phase by symmetry
        # in time-to-go, so s(0) == 0 and s(T) == distance exactly.
        s_up, v_up, a_up = self._acceleration_phase(np.minimum(tc, t_a))
        s_dn, v_dn, a_dn = self._acceleration_phase(np.minimum(big_t - tc, t_a))
        s_cruise = 0.5 * vel * t_a + vel * (tc - t_a)
        accelerating = tc <= t_a
        decelerating = tc >= big_t - t_a
        s = np.where(accelerating, s_up,
                     np.where(decelerating, self.distance - s_dn, s_cruise))
        sd = np.where(accelerating, v_up, np.where(decelerating, v_dn, vel))
        sdd = np.where(accelerating, a_up, np.where(decelerating, -a_dn, 0.0))
        return s, sd, sdd
