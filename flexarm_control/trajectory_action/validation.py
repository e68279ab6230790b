"""
A trajectory as the action receives it, and its acceptance test.

:func:`validate` is joint_trajectory_controller's ``validate_trajectory_msg`` (jazzy,
4.x): the same checks in the same order and, where a check refuses, a reason saying
which. Four refusals are flexarm's own, because the joint controllers behind the action
would refuse or misread such a goal (``docs/integration.md``): a joint named twice,
non-finite values, a negative first ``time_from_start``, and velocities or accelerations
given at some points but not at others (the controllers interpolate one degree over a
whole goal). Effort fields are refused as joint_trajectory_controller refuses them without
an effort command interface: the controllers take no effort feed-forward.
"""

from dataclasses import dataclass, field
import math
from typing import List

_FLOAT_EPS = 1.1920929e-07  # std::numeric_limits<float>::epsilon()


class GoalRejected(ValueError):
    """A trajectory refused, with the reason (one line)."""


@dataclass
class TrajectoryGoal:
    """
    A ``trajectory_msgs/JointTrajectory`` as plain data.

    Attributes
    ----------
    joint_names : list of str
    stamp_ns : int
        ``header.stamp`` in ns; 0: start now.
    times_ns : list of int
        Each point's ``time_from_start``, ns.
    positions, velocities, accelerations, efforts : list of list of float
        Per point; an empty list where the point gives none.

    """

    joint_names: List[str]
    stamp_ns: int = 0
    times_ns: List[int] = field(default_factory=list)
    positions: List[List[float]] = field(default_factory=list)
    velocities: List[List[float]] = field(default_factory=list)
    accelerations: List[List[float]] = field(default_factory=list)
    efforts: List[List[float]] = field(default_factory=list)

    @property
    def duration_ns(self):
        """``time_from_start`` of the last point, ns."""
        return self.times_ns[-1]


def validate(goal, joints, now_ns, allow_partial_joints_goal=False,
             allow_nonzero_velocity_at_trajectory_end=False):
    """
    Accept ``goal`` for a controller of ``joints`` at time ``now_ns``, or raise.

    Raises
    ------
    GoalRejected
        With joint_trajectory_controller's reason (or flexarm's, for its own checks).

    """
    names = list(goal.joint_names)
    nj = len(names)
    if not allow_partial_joints_goal and nj != len(joints):
        raise GoalRejected("Joints on incoming trajectory don't match the controller joints "
                           f'(got {nj} joints, the controller has {len(joints)}; '
                           'allow_partial_joints_goal is false).')
    if not names:
        raise GoalRejected('Empty joint names on incoming trajectory.')
    if not goal.times_ns:
        raise GoalRejected('Empty trajectory received.')
    for name in names:
        if name not in joints:
            raise GoalRejected(f"Incoming joint {name} doesn't match the controller's joints "
                               f'({", ".join(joints)}).')
    if len(set(names)) != nj:
        raise GoalRejected(f'A joint is named twice in the trajectory ({", ".join(names)}).')
    if not allow_nonzero_velocity_at_trajectory_end:
        for name, v in zip(names, goal.velocities[-1]):
            if abs(v) > _FLOAT_EPS:
                raise GoalRejected(f'Velocity of last trajectory point of joint {name} is not '
                                   f'zero: {v:.15f}')
    if goal.stamp_ns != 0 and goal.stamp_ns + goal.duration_ns < now_ns:
        raise GoalRejected(
            f'Received trajectory with non-zero start time ({goal.stamp_ns * 1e-9:f}) that '
            f'ends in the past ({(goal.stamp_ns + goal.duration_ns) * 1e-9:f})')
    if goal.times_ns[0] < 0:
        raise GoalRejected(f'time_from_start of the first point is negative '
                           f'({goal.times_ns[0] * 1e-9:f} s).')
    for i, t in enumerate(goal.times_ns):
        if i > 0 and t <= goal.times_ns[i - 1]:
            raise GoalRejected(
                f'Time between points {i - 1} and {i} is not strictly increasing, it is '
                f'{goal.times_ns[i - 1] * 1e-9:f} and {t * 1e-9:f} respectively')
        for kind, values, allow_empty in (('positions', goal.positions[i], False),
                                          ('velocities', goal.velocities[i], True),
                                          ('accelerations', goal.accelerations[i], True)):
            if allow_empty and not values:
                continue
            if len(values) != nj:
                raise GoalRejected(f'Mismatch between joint_names size ({nj}) and {kind} '
                                   f'({len(values)}) at point #{i}.')
            if not all(math.isfinite(v) for v in values):
                raise GoalRejected(f'Non-finite {kind} at point #{i}.')
        if goal.efforts[i]:
            raise GoalRejected('Trajectories with effort fields are only supported for '
                               "controllers using the 'effort' command interface (the "
                               'flexarm controllers take no effort feed-forward).')
    for kind in ('velocities', 'accelerations'):
        given = [bool(p) for p in getattr(goal, kind)]
        if any(given) and not all(given):
            raise GoalRejected(f'{kind} given at some points but not at others (the joint '
                               'controllers interpolate one degree over the whole goal).')
