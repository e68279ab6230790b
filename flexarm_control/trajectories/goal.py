"""
A trajectory goal, followed as ros2_control's joint_trajectory_controller follows one.

A ``trajectory_msgs/JointTrajectory`` is a list of points, each reached at its
``time_from_start``; between two points joint_trajectory_controller interpolates by the
degree of what the points give (its default ``interpolation_method: splines``): linear
with positions only (the velocity is then the slope), a cubic Hermite segment with
positions and velocities, a quintic one with accelerations too. A goal whose first point
lies after its start (``time_from_start > 0``, the usual case in ROS) is reached from the
state at the moment the goal starts: the measured position (default) or, as the
controller's ``interpolate_from_desired_state``, the previous reference. After its last
point the last position is held.

:class:`GoalTrajectory` evaluates one goal at any time; at a point's own time it returns
the point's values exactly (no interpolation arithmetic), so a goal densely sampled at the
control period (the studies' references) gives exactly those samples, as
:class:`~flexarm_control.trajectories.sampled.SampledTrajectory` does.
"""

import bisect
import math

import numpy as np

from flexarm_control.timing import stamp_to_seconds


def _hermite_cubic(p0, v0, p1, v1, h, s):
    """Cubic Hermite on [0, h] at s: position, velocity, acceleration."""
    u = s / h
    h00, h10, h01, h11 = 2 * u ** 3 - 3 * u ** 2 + 1, u ** 3 - 2 * u ** 2 + u, \
        -2 * u ** 3 + 3 * u ** 2, u ** 3 - u ** 2
    d00, d10, d01, d11 = (6 * u ** 2 - 6 * u) / h, 3 * u ** 2 - 4 * u + 1, \
        (-6 * u ** 2 + 6 * u) / h, 3 * u ** 2 - 2 * u
    a00, a10, a01, a11 = (12 * u - 6) / h ** 2, (6 * u - 4) / h, (-12 * u + 6) / h ** 2, \
        (6 * u - 2) / h
    pos = h00 * p0 + h10 * h * v0 + h01 * p1 + h11 * h * v1
    vel = d00 * p0 + d10 * v0 + d01 * p1 + d11 * v1
    acc = a00 * p0 + a10 * v0 + a01 * p1 + a11 * v1
    return pos, vel, acc


def _quintic(p0, v0, a0, p1, v1, a1, h, s):
    """Quintic with position, velocity and acceleration given at 0 and h, at s."""
    c0, c1, c2 = p0, v0, a0 / 2.0
    d = p1 - p0 - v0 * h - a0 * h * h / 2.0
    e = v1 - v0 - a0 * h
    f = a1 - a0
    c3 = (20 * d - 8 * e * h + f * h * h) / (2 * h ** 3)
    c4 = (-30 * d + 14 * e * h - 2 * f * h * h) / (2 * h ** 4)
    c5 = (12 * d - 6 * e * h + f * h * h) / (2 * h ** 5)
    pos = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
    vel = c1 + s * (2 * c2 + s * (3 * c3 + s * (4 * c4 + s * 5 * c5)))
    acc = 2 * c2 + s * (6 * c3 + s * (12 * c4 + s * 20 * c5))
    return pos, vel, acc


class GoalTrajectory:
    """
    One trajectory goal, evaluated as joint_trajectory_controller follows it.

    Parameters
    ----------
    joint_names : sequence of str
        The joints of the goal.
    times : array_like, shape (N,)
        ``time_from_start`` of each point, s; >= 0 and strictly increasing.
    positions : array_like, shape (N, nj)
    velocities, accelerations : array_like, shape (N, nj), optional
        ``None`` where the goal gives none (the interpolation degree follows).
    start_position, start_velocity : array_like, shape (nj,), optional
        The state the goal starts from at time 0; needed when ``times[0] > 0`` (the
        velocity defaults to 0).

    """

    def __init__(self, joint_names, times, positions, velocities=None, accelerations=None,
                 start_position=None, start_velocity=None):
        self.joint_names = tuple(joint_names)
        nj = len(self.joint_names)
        times = [float(t) for t in times]
        if not times or times[0] < 0 or any(b <= a for a, b in zip(times, times[1:])):
            raise ValueError('time_from_start must be >= 0 and strictly increasing')
        pos = np.asarray(positions, dtype=float).reshape(len(times), nj)
        vel = None if velocities is None else np.asarray(
            velocities, dtype=float).reshape(len(times), nj)
        acc = None if accelerations is None else np.asarray(
            accelerations, dtype=float).reshape(len(times), nj)
        if acc is not None and vel is None:
            vel = np.zeros_like(pos)  # accelerations without velocities: velocities 0
        if times[0] > 0:
            if start_position is None:
                raise ValueError('a goal whose first point is after its start needs the '
                                 'state it starts from')
            p0 = np.asarray(start_position, dtype=float).reshape(1, nj)
            v0 = np.zeros((1, nj)) if start_velocity is None else np.asarray(
                start_velocity, dtype=float).reshape(1, nj)
            times = [0.0] + times
            pos = np.vstack([p0, pos])
            vel = None if vel is None else np.vstack([v0, vel])
            acc = None if acc is None else np.vstack([np.zeros((1, nj)), acc])
        for name, values in (('positions', pos), ('velocities', vel),
                             ('accelerations', acc)):
            if values is not None and not np.all(np.isfinite(values)):
                raise ValueError(f'{name} must be finite')
        self.times = times
        self._pos, self._vel, self._acc = pos, vel, acc
        self.degree = 1 if vel is None else 3 if acc is None else 5

    @property
    def duration(self):
        """Time of the last point, s."""
        return self.times[-1]

    def sample(self, t):
        """
        Return position, velocity and acceleration at time ``t`` (s since the start).

        At a point's time, its values exactly; before the first point its position is held
        and after the last one the last position (velocity and acceleration 0 there).
        """
        times = self.times
        if math.isnan(t):
            raise ValueError('t must not be NaN')
        if t < times[0] or t > times[-1]:
            k = 0 if t < times[0] else len(times) - 1
            zero = np.zeros(len(self.joint_names))
            return self._pos[k].copy(), zero, zero.copy()
        k = bisect.bisect_right(times, t) - 1
        if times[k] == t:
            return self._point(k)
        h = times[k + 1] - times[k]
        s = t - times[k]
        p0, p1 = self._pos[k], self._pos[k + 1]
        if self.degree == 1:
            slope = (p1 - p0) / h
            return p0 + slope * s, slope, np.zeros(len(self.joint_names))
        v0, v1 = self._vel[k], self._vel[k + 1]
        if self.degree == 3:
            return _hermite_cubic(p0, v0, p1, v1, h, s)
        return _quintic(p0, v0, self._acc[k], p1, v1, self._acc[k + 1], h, s)

    def _point(self, k):
        """Point ``k``'s own values (linear goals: the velocity of the segment it starts)."""
        nj = len(self.joint_names)
        if self._vel is not None:
            vel = self._vel[k].copy()
        elif k + 1 < len(self.times):
            vel = (self._pos[k + 1] - self._pos[k]) / (self.times[k + 1] - self.times[k])
        else:
            vel = np.zeros(nj)
        acc = np.zeros(nj) if self._acc is None else self._acc[k].copy()
        return self._pos[k].copy(), vel, acc


GOAL_STARTS = ('measured', 'reference')


def repeated_names(names):
    """
    Return the joint names ``names`` holds more than once (empty: each once).

    A JointState or JointTrajectory naming a joint twice is refused everywhere (the
    controller, the evaluator), as ros2_control's joint_trajectory_controller refuses such
    a goal: which entry is meant cannot be known.
    """
    seen, twice = set(), []
    for name in names:
        if name in seen and name not in twice:
            twice.append(name)
        seen.add(name)
    return twice


class GoalFollower:
    """
    The reference one joint follows: its goals, one after the other, as the controller does.

    A goal starts at its stamp, or at the first measurement after it was received when the
    stamp is zero; from then on it replaces the rest of the previous goal. Its points
    already in the past when it starts are skipped, and the way to its first point still
    ahead starts from the state at that moment: the measured position (``measured``), or
    the previous reference (``reference``, joint_trajectory_controller's
    ``interpolate_from_desired_state``), at rest. A goal that has ended before it starts
    is refused, as joint_trajectory_controller refuses it.

    Parameters
    ----------
    joint_name : str
        The joint whose column of each goal is followed.
    start_from : {'measured', 'reference'}
        The state a new goal starts from.

    """

    def __init__(self, joint_name, start_from='measured'):
        if start_from not in GOAL_STARTS:
            raise ValueError(f'goal start must be one of {", ".join(GOAL_STARTS)} '
                             f'(got {start_from!r})')
        self.joint_name = joint_name
        self.start_from = start_from
        self._pending = None  # (stamp ns or 0, times, positions, velocities, accelerations)
        self._goal = None  # GoalTrajectory of the active goal
        self._activated_ns = None
        self._goal_end_ns = None
        self._last = None  # the last reference given: (position, velocity, acceleration)
        self.accepted = 0
        self.superseded = 0
        self.refused = 0
        self.last_refusal = None

    @property
    def has_goal(self):
        """Whether a goal has been received (pending or active)."""
        return self._goal is not None or self._pending is not None

    def receive(self, joint_names, times, positions, velocities=None, accelerations=None,
                stamp_ns=0):
        """
        Take a new goal (arrays over all its joints); it starts at the next measurement due.

        Raises
        ------
        ValueError
            If the goal does not name this joint or its points are malformed.

        """
        names = list(joint_names)
        twice = repeated_names(names)
        if twice:
            # As joint_trajectory_controller: which of the two would be meant is unknown.
            raise ValueError(f'the goal names {", ".join(twice)} more than once ({names})')
        if self.joint_name not in names:
            raise ValueError(f'the goal has no joint {self.joint_name} (it names {names})')
        c = names.index(self.joint_name)
        times = np.asarray(times, dtype=float)
        column = (lambda a: None if a is None else np.asarray(a, dtype=float)[:, c:c + 1])
        GoalTrajectory([self.joint_name], times, column(positions), column(velocities),
                       column(accelerations),
                       start_position=[0.0])  # validate now, at receipt
        self._pending = (int(stamp_ns), times, column(positions), column(velocities),
                         column(accelerations))

    def reference(self, t_ns, measured_position):
        """
        Return (position, velocity, acceleration) of the reference at ``t_ns``, or None.

        None: no goal has started yet. ``measured_position`` is the joint's measurement
        now (a goal starting now starts from it).
        """
        pending = self._pending
        if pending is not None and (pending[0] == 0 or pending[0] <= t_ns):
            self._pending = None
            self._activate(pending, t_ns, measured_position)
        if self._goal is None:
            return None
        # Seconds as the stamps' (sec + nanosec * 1e-9): a goal sampled on its own point
        # times hits them exactly.
        pos, vel, acc = self._goal.sample(
            stamp_to_seconds(*divmod(t_ns - self._activated_ns, 1_000_000_000)))
        self._last = (float(pos[0]), float(vel[0]), float(acc[0]))
        return self._last

    def _activate(self, pending, t_ns, measured_position):
        stamp_ns, times, pos, vel, acc = pending
        start_ns = t_ns if stamp_ns == 0 else stamp_ns
        elapsed = (t_ns - start_ns) * 1e-9
        ahead = times >= elapsed
        if not np.any(ahead):
            self.refused += 1
            self.last_refusal = (f'a goal that ended {elapsed - times[-1]:.3f} s before it '
                                 'could start (refused, as joint_trajectory_controller does)')
            return
        if self.start_from == 'reference' and self._last is not None:
            start_position, start_velocity = self._last[0], 0.0
        else:
            start_position, start_velocity = measured_position, 0.0
        keep = (lambda a: None if a is None else a[ahead])
        if self._goal is not None and self._goal_end_ns > t_ns:
            self.superseded += 1
        self._goal = GoalTrajectory([self.joint_name], times[ahead] - elapsed, keep(pos),
                                    keep(vel), keep(acc), start_position=[start_position],
                                    start_velocity=[start_velocity])
        self._activated_ns = t_ns
        self._goal_end_ns = t_ns + int(round(self._goal.duration * 1e9))
        self.accepted += 1
