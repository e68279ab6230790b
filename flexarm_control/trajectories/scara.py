"""
Planar two-link (SCARA) kinematics used to turn Cartesian paths into joints.

Conventions
-----------
``q1`` is the shoulder angle measured from the base x axis, ``q2`` the elbow
angle of link 2 relative to link 1 (both counter-clockwise positive)::

    x = l1 cos q1 + l2 cos(q1 + q2)
    y = l1 sin q1 + l2 sin(q1 + q2)

The inverse kinematics has two branches, selected by ``elbow``:

``'down'``
    ``q2 >= 0``.  Seen from the base towards the tool, the elbow lies on the
    clockwise (right-hand) side of the base-to-tool line.
``'up'``
    ``q2 <= 0``; the mirror image.

The arm is singular where ``sin q2 == 0`` (fully stretched or folded); the
branches only meet there, so a path that keeps ``|l1 - l2| < r < l1 + l2``
stays on one branch.

"""

import numpy as np

ELBOW_BRANCHES = ('down', 'up')


class ScaraKinematics:
    """
    Forward/inverse kinematics and Jacobian of a planar two-link arm.

    Parameters
    ----------
    link_lengths : tuple of float, optional
        ``(l1, l2)`` in metres, both > 0.  Default ``(0.33, 0.33)``.
    elbow : {'down', 'up'}, optional
        IK branch: ``'down'`` returns ``q2 >= 0``, ``'up'`` returns
        ``q2 <= 0``.  Default ``'down'``.

    """

    def __init__(self, link_lengths=(0.33, 0.33), elbow='down'):
        lengths = np.asarray(link_lengths, dtype=float)
        if lengths.shape != (2,) or not np.all(np.isfinite(lengths)) or np.any(lengths <= 0):
            raise ValueError(
                f'link_lengths must be two finite lengths > 0, got {link_lengths!r}')
        if elbow not in ELBOW_BRANCHES:
            raise ValueError(f'elbow must be one of {ELBOW_BRANCHES}, got {elbow!r}')
        self.link_lengths = (float(lengths[0]), float(lengths[1]))
        self.elbow = elbow
        self._elbow_sign = 1.0 if elbow == 'down' else -1.0

    @property
    def reach(self):
        """Return ``(r_min, r_max) = (|l1 - l2|, l1 + l2)`` in metres."""
        l1, l2 = self.link_lengths
        return abs(l1 - l2), l1 + l2

    def forward(self, q):
        """
        Tool position for joint angles.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Joint angles ``(q1, q2)`` in rad.

        Returns
        -------
        numpy.ndarray, shape (..., 2)
            Tool point ``(x, y)`` in metres.

        """
        q = _as_pairs(q, 'q')
        l1, l2 = self.link_lengths
        q1, q12 = q[..., 0], q[..., 0] + q[..., 1]
        return np.stack((l1 * np.cos(q1) + l2 * np.cos(q12),
                         l1 * np.sin(q1) + l2 * np.sin(q12)), axis=-1)

    def inverse(self, p):
        """
        Joint angles on the configured elbow branch for tool positions.

        Parameters
        ----------
        p : array_like, shape (..., 2)
            Tool points ``(x, y)`` in metres.

        Returns
        -------
        numpy.ndarray, shape (..., 2)
            ``(q1, q2)`` in rad, ``q1`` wrapped into ``[-pi, pi]``, ``|q2| <= pi``.

        Raises
        ------
        ValueError
            If any point lies outside the annulus ``r_min <= r <= r_max``.

        """
        p = _as_pairs(p, 'p')
        l1, l2 = self.link_lengths
        r_min, r_max = self.reach
        r_sq = p[..., 0] ** 2 + p[..., 1] ** 2
        # Half-angle form tan^2(q2/2) = (r_max^2 - r^2) / (r^2 - r_min^2) stays
        # accurate near the stretched pose, unlike arccos of the cosine law.
        outer = r_max ** 2 - r_sq
        inner = r_sq - r_min ** 2
        tolerance = 1e-12 * r_max ** 2
        unreachable = (outer < -tolerance) | (inner < -tolerance)
        if np.any(unreachable):
            bad = p[unreachable][0]
            raise ValueError(
                f'point {tuple(float(v) for v in bad)} is unreachable: distance from the '
                f'base must lie in [{r_min:g}, {r_max:g}] m')
        q2 = self._elbow_sign * 2.0 * np.arctan2(np.sqrt(np.maximum(outer, 0.0)),
                                                 np.sqrt(np.maximum(inner, 0.0)))
        q1 = (np.arctan2(p[..., 1], p[..., 0])
              - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2)))
        # Wrap into [-pi, pi]; exact (no-op) for angles already in range.
        q1 = q1 - 2.0 * np.pi * np.round(q1 / (2.0 * np.pi))
        return np.stack((q1, q2), axis=-1)

    def jacobian(self, q):
        """
        Return the Jacobian ``dp/dq`` for joint angles.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Joint angles in rad.

        Returns
        -------
        numpy.ndarray, shape (..., 2, 2)
            ``J[..., i, j] = d p_i / d q_j``.

        """
        q = _as_pairs(q, 'q')
        l1, l2 = self.link_lengths
        q1, q12 = q[..., 0], q[..., 0] + q[..., 1]
        s1, c1, s12, c12 = np.sin(q1), np.cos(q1), np.sin(q12), np.cos(q12)
        row_x = np.stack((-l1 * s1 - l2 * s12, -l2 * s12), axis=-1)
        row_y = np.stack((l1 * c1 + l2 * c12, l2 * c12), axis=-1)
        return np.stack((row_x, row_y), axis=-2)

    def _solve(self, q, rhs):
        """Solve ``J(q) x = rhs`` with the closed-form 2x2 inverse."""
        jac = self.jacobian(q)
        det = jac[..., 0, 0] * jac[..., 1, 1] - jac[..., 0, 1] * jac[..., 1, 0]
        # |det| = l1 l2 |sin q2|; refuse poses where the inverse blows up.
        if np.any(np.abs(det) < 1e-12 * self.link_lengths[0] * self.link_lengths[1]):
            raise ValueError('Jacobian is singular (sin q2 == 0): the arm is fully '
                             'stretched or folded')
        x0 = (jac[..., 1, 1] * rhs[..., 0] - jac[..., 0, 1] * rhs[..., 1]) / det
        x1 = (-jac[..., 1, 0] * rhs[..., 0] + jac[..., 0, 0] * rhs[..., 1]) / det
        return np.stack((x0, x1), axis=-1)

    def joint_velocity(self, q, pd):
        """
        Joint velocities ``qd = J(q)^-1 pd``.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Joint angles in rad.
        pd : array_like, shape (..., 2)
            Tool velocity in m/s.

        Returns
        -------
        numpy.ndarray, shape (..., 2)
            Joint velocities in rad/s.

        Raises
        ------
        ValueError
            At a singular pose.

        """
        return self._solve(_as_pairs(q, 'q'), _as_pairs(pd, 'pd'))

    def joint_acceleration(self, q, qd, pdd):
        """
        Joint accelerations ``qdd = J(q)^-1 (pdd - Jdot(q, qd) qd)``.

        Parameters
        ----------
        q : array_like, shape (..., 2)
            Joint angles in rad.
        qd : array_like, shape (..., 2)
            Joint velocities in rad/s.
        pdd : array_like, shape (..., 2)
            Tool acceleration in m/s^2.

        Returns
        -------
        numpy.ndarray, shape (..., 2)
            Joint accelerations in rad/s^2.

        Raises
        ------
        ValueError
            At a singular pose.

        """
        q, qd, pdd = _as_pairs(q, 'q'), _as_pairs(qd, 'qd'), _as_pairs(pdd, 'pdd')
        l1, l2 = self.link_lengths
        q1, q12 = q[..., 0], q[..., 0] + q[..., 1]
        w1, w12 = qd[..., 0], qd[..., 0] + qd[..., 1]
        # Centripetal term Jdot * qd of the forward kinematics.
        jdot_qd = np.stack((-l1 * np.cos(q1) * w1 ** 2 - l2 * np.cos(q12) * w12 ** 2,
                            -l1 * np.sin(q1) * w1 ** 2 - l2 * np.sin(q12) * w12 ** 2),
                           axis=-1)
        return self._solve(q, pdd - jdot_qd)


def _as_pairs(values, name):
    values = np.asarray(values, dtype=float)
    if values.ndim < 1 or values.shape[-1] != 2:
        raise ValueError(f'{name} must have shape (..., 2), got {values.shape}')
    return values
