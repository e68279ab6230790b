"""
Planar geometric paths parametrised by arc length ``s`` in ``[0, length]``.

Each path provides ``point(s)``, the unit ``tangent(s)``, the derivatives
``first_derivative(s) = dp/ds`` and ``second_derivative(s) = d2p/ds2`` and the
signed ``curvature(s)``, so that a motion law ``s(t)`` gives::

    pd  = p'(s) * sd
    pdd = p'(s) * sdd + p''(s) * sd**2

All methods are vectorised: ``s`` of shape ``(...)`` gives ``(..., 2)``
(``(...)`` for curvature).  ``s`` is not clipped; values outside
``[0, length]`` extrapolate the same formula.
"""

import numpy as np


def _as_point(value, name):
    value = np.asarray(value, dtype=float)
    if value.shape != (2,) or not np.all(np.isfinite(value)):
        raise ValueError(f'{name} must be a finite (x, y) pair, got {value!r}')
    return value


def _as_arc_length(s):
    return np.asarray(s, dtype=float)


class LinePath:
    """
    Straight segment from ``start`` to ``end``.

    Parameters
    ----------
    start, end : array_like, shape (2,)
        End points in metres; must differ.

    """

    def __init__(self, start, end):
        self.start = _as_point(start, 'start')
        self.end = _as_point(end, 'end')
        self._delta = self.end - self.start
        self.length = float(np.hypot(*self._delta))
        if self.length <= 0.0:
            raise ValueError('start and end must differ (length must be > 0)')
        self._direction = self._delta / self.length

    def point(self, s):
        """Point at arc length ``s``, shape ``(..., 2)``."""
        # Interpolate by s/length so that s == length lands on `end` to 1 ulp.
        fraction = _as_arc_length(s)[..., np.newaxis] / self.length
        return self.start + fraction * self._delta

    def tangent(self, s):
        """Return the unit tangent, constant along the line, shape ``(..., 2)``."""
        s = _as_arc_length(s)
        return np.broadcast_to(self._direction, s.shape + (2,)).copy()

    def first_derivative(self, s):
        """Return ``dp/ds`` (equals the unit tangent), shape ``(..., 2)``."""
        return self.tangent(s)

    def second_derivative(self, s):
        """Return ``d2p/ds2 = 0``, shape ``(..., 2)``."""
        return np.zeros(_as_arc_length(s).shape + (2,))

    def curvature(self, s):
        """Signed curvature, identically 0, shape ``(...)``."""
        return np.zeros(_as_arc_length(s).shape)


class CirclePath:
    """
    One full turn around a circle, starting and ending at the same point.

    Parameters
    ----------
    centre : array_like, shape (2,)
        Centre in metres.
    diameter : float
        Diameter in metres, > 0.
    start_angle : float
        Polar angle (rad) of the start point seen from the centre, measured
        from the +x axis.
    counter_clockwise : bool, optional
        Direction of travel.  Default ``True``.

    Notes
    -----
    With radius ``R``, direction ``sigma = +1`` (ccw) or ``-1`` (cw) and
    ``phi(s) = start_angle + sigma * s / R``::

        p(s)   = centre + R (cos phi, sin phi)
        p'(s)  = sigma (-sin phi, cos phi)
        p''(s) = -(cos phi, sin phi) / R

    """

    def __init__(self, centre, diameter, start_angle, counter_clockwise=True):
        self.centre = _as_point(centre, 'centre')
        diameter = float(diameter)
        if not np.isfinite(diameter) or diameter <= 0.0:
            raise ValueError(f'diameter must be finite and > 0, got {diameter!r}')
        start_angle = float(start_angle)
        if not np.isfinite(start_angle):
            raise ValueError(f'start_angle must be finite, got {start_angle!r}')
        self.diameter = diameter
        self.radius = 0.5 * diameter
        self.start_angle = start_angle
        self.counter_clockwise = bool(counter_clockwise)
        self._sign = 1.0 if self.counter_clockwise else -1.0
        self.length = float(np.pi * diameter)

    def angle(self, s):
        """Polar angle ``phi(s)`` seen from the centre, shape ``(...)``."""
        return self.start_angle + self._sign * _as_arc_length(s) / self.radius

    def point(self, s):
        """Point at arc length ``s``, shape ``(..., 2)``."""
        phi = self.angle(s)
        return self.centre + self.radius * np.stack((np.cos(phi), np.sin(phi)), axis=-1)

    def tangent(self, s):
        """Return the unit tangent in the direction of travel, shape ``(..., 2)``."""
        phi = self.angle(s)
        return self._sign * np.stack((-np.sin(phi), np.cos(phi)), axis=-1)

    def first_derivative(self, s):
        """Return ``dp/ds`` (equals the unit tangent), shape ``(..., 2)``."""
        return self.tangent(s)

    def second_derivative(self, s):
        """Return ``d2p/ds2``, pointing at the centre, magnitude ``1/R``."""
        phi = self.angle(s)
        return -np.stack((np.cos(phi), np.sin(phi)), axis=-1) / self.radius

    def curvature(self, s):
        """Signed curvature ``sigma / R`` (positive when turning left)."""
        return np.full(_as_arc_length(s).shape, self._sign / self.radius)
