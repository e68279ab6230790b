"""
Path and goal tolerances, as joint_trajectory_controller's ``tolerances.hpp`` (jazzy).

A tolerance of 0 is not enforced. The defaults come from parameters
(``constraints.<joint>.trajectory`` and ``.goal`` for positions,
``constraints.stopped_velocity_tolerance`` for the goal velocity,
``constraints.goal_time``); a goal's ``path_tolerance``, ``goal_tolerance`` and
``goal_time_tolerance`` override them per joint and per variable: a value > 0 replaces the
default, 0 keeps it, -1 erases it (not enforced), any other negative value is illegal and
the whole goal then runs with the defaults (logged), as the controller does.
"""

from dataclasses import dataclass, field, replace
import math
from typing import List

#: joint_trajectory_controller's ``constraints.stopped_velocity_tolerance`` default, rad/s.
STOPPED_VELOCITY_TOLERANCE = 0.01
_ERASE = -1.0
_FLOAT_EPS = 1.1920929e-07  # std::numeric_limits<float>::epsilon()


@dataclass(frozen=True)
class StateTolerance:
    """Tolerances of one joint's state; 0: not enforced."""

    position: float = 0.0
    velocity: float = 0.0
    acceleration: float = 0.0


@dataclass(frozen=True)
class SegmentTolerances:
    """
    Tolerances of one trajectory, per joint (the controller's joint order).

    Attributes
    ----------
    path : list of StateTolerance
        Checked while the trajectory moves (and on its first sample).
    goal : list of StateTolerance
        Checked after its last point.
    goal_time : float
        Time after the last point allowed to reach the goal tolerance, s (0: unlimited).

    """

    path: List[StateTolerance] = field(default_factory=list)
    goal: List[StateTolerance] = field(default_factory=list)
    goal_time: float = 0.0


def default_tolerances(joints, trajectory=None, goal=None,
                       stopped_velocity=STOPPED_VELOCITY_TOLERANCE, goal_time=0.0):
    """
    Return the defaults, as ``get_segment_tolerances(params)``.

    Parameters
    ----------
    joints : sequence of str
        The controller's joints.
    trajectory, goal : mapping of joint name to float, optional
        ``constraints.<joint>.trajectory`` / ``.goal`` (position tolerances; missing: 0).
    stopped_velocity : float
        ``constraints.stopped_velocity_tolerance`` (every joint's goal velocity tolerance).
    goal_time : float
        ``constraints.goal_time``, s.

    """
    trajectory, goal = trajectory or {}, goal or {}
    for name, value in [('goal_time', goal_time), ('stopped_velocity_tolerance',
                                                   stopped_velocity)] + [
            (f'{j}.trajectory', v) for j, v in trajectory.items()] + [
            (f'{j}.goal', v) for j, v in goal.items()]:
        if not math.isfinite(value) or value < 0:
            raise ValueError(f'constraints.{name} must be finite and >= 0 (got {value})')
    return SegmentTolerances(
        path=[StateTolerance(position=float(trajectory.get(j, 0.0))) for j in joints],
        goal=[StateTolerance(position=float(goal.get(j, 0.0)),
                             velocity=float(stopped_velocity)) for j in joints],
        goal_time=float(goal_time))


def resolve(default, goal_value):
    """
    Return the tolerance a goal's value gives (``resolve_tolerance_source``).

    Raises
    ------
    ValueError
        For a negative value other than -1 (or a non-finite one).

    """
    if not math.isfinite(goal_value):
        raise ValueError('illegal tolerance value')
    if goal_value > 0.0:
        return float(goal_value)
    if abs(goal_value - _ERASE) < _FLOAT_EPS:
        return 0.0
    if goal_value < 0.0:
        raise ValueError('illegal tolerance value')
    return default


def goal_tolerances(defaults, joints, path_tolerance=(), goal_tolerance=(),
                    goal_time_tolerance=0.0):
    """
    Return (tolerances of a goal, error or None), as ``get_segment_tolerances(goal)``.

    Parameters
    ----------
    defaults : SegmentTolerances
        The tolerances from parameters.
    joints : sequence of str
        The controller's joints (order of ``defaults``).
    path_tolerance, goal_tolerance : sequence of (name, position, velocity, acceleration)
        The goal's ``control_msgs/JointTolerance`` entries.
    goal_time_tolerance : float
        The goal's ``goal_time_tolerance``, s.

    Returns
    -------
    (SegmentTolerances, str or None)
        The defaults and the reason, where the goal's tolerances are illegal or name a
        joint the controller does not have (the controller falls back to the defaults and
        logs why, it does not refuse the goal).

    """
    joints = list(joints)
    try:
        goal_time = resolve(defaults.goal_time, float(goal_time_tolerance))
    except ValueError:
        return defaults, (f'illegal goal_time_tolerance {goal_time_tolerance}: using the '
                          'default tolerances')
    out = {'path': list(defaults.path), 'goal': list(defaults.goal)}
    for kind, entries in (('path', path_tolerance), ('goal', goal_tolerance)):
        for name, position, velocity, acceleration in entries:
            if name not in joints:
                return defaults, (f"joint '{name}' specified in goal.{kind}_tolerance does "
                                  'not exist: using the default tolerances')
            i = joints.index(name)
            base = getattr(defaults, kind)[i]
            values = {}
            for var, value in (('position', position), ('velocity', velocity),
                               ('acceleration', acceleration)):
                try:
                    values[var] = resolve(getattr(base, var), float(value))
                except ValueError:
                    return defaults, (f"joint '{name}' specified in goal.{kind}_tolerance "
                                      f'has an invalid {var} tolerance: using the default '
                                      'tolerances')
            out[kind][i] = replace(base, **values)
    return SegmentTolerances(out['path'], out['goal'], goal_time), None


def within(tolerance, position_error, velocity_error=0.0, acceleration_error=0.0):
    """Return whether an error satisfies a :class:`StateTolerance` (0: not enforced)."""
    return not (
        (tolerance.position > 0.0 and abs(position_error) > tolerance.position)
        or (tolerance.velocity > 0.0 and abs(velocity_error) > tolerance.velocity)
        or (tolerance.acceleration > 0.0 and abs(acceleration_error) > tolerance.acceleration))


def describe_violation(joint, tolerance, position_error, velocity_error=0.0):
    """Return one line naming what of a joint's state is outside its tolerance."""
    parts = []
    if tolerance.position > 0.0 and abs(position_error) > tolerance.position:
        parts.append(f'position error {position_error:.6g} (tolerance {tolerance.position:g})')
    if tolerance.velocity > 0.0 and abs(velocity_error) > tolerance.velocity:
        parts.append(f'velocity error {velocity_error:.6g} (tolerance {tolerance.velocity:g})')
    return f'{joint}: ' + ', '.join(parts)
