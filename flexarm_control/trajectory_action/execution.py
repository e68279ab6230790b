"""
The execution of FollowJointTrajectory goals, as joint_trajectory_controller's ``update``.

:class:`TrajectoryExecution` is the state machine of the ``trajectory_action`` node
without ROS. The joint controllers do the following (their goal semantics,
:mod:`flexarm_control.trajectories.goal`); this class decides what a goal's outcome is
from what they report each sample (:class:`Sample`: their reference, their measurement,
their effort), as joint_trajectory_controller decides it from its own sampled trajectory
and state interfaces:

* a goal starts at its stamp (0: now); a new goal preempts the running one, which ends
  aborted with ``INVALID_GOAL`` ("Current goal preempted by new incoming action.");
* while the trajectory moves (before its last point, and on its first sample) every joint's
  error (reference - measured, position and velocity) is checked against the path
  tolerance: a violation aborts the goal with ``PATH_TOLERANCE_VIOLATED`` and the arm
  holds its measured position;
* after the last point the error to the last point is checked against the goal tolerance:
  inside it the goal succeeds; outside it for longer than ``goal_time`` (when that is not
  0) the goal aborts with ``GOAL_TOLERANCE_VIOLATED`` and the arm holds; with ``goal_time``
  0 the goal waits for the tolerance without limit;
* a cancel ends the goal canceled and holds the measured position;
* a trajectory from the topic interface replaces the running trajectory; a running goal
  stays active and is judged on it, as in joint_trajectory_controller.
"""

from dataclasses import dataclass
from typing import List, Optional

import numpy as np

from flexarm_control.trajectories.goal import GoalTrajectory
from flexarm_control.trajectory_action.tolerances import (
    describe_violation, SegmentTolerances, within)
from flexarm_control.trajectory_action.validation import GoalRejected, TrajectoryGoal, validate

# control_msgs/action/FollowJointTrajectory Result error codes.
SUCCESSFUL = 0
INVALID_GOAL = -1
INVALID_JOINTS = -2
OLD_HEADER_TIMESTAMP = -3
PATH_TOLERANCE_VIOLATED = -4
GOAL_TOLERANCE_VIOLATED = -5

#: A goal is refused while this node's clock is further ahead of the controllers' newest
#: measurement stamp than this (s): the node is on wall time and the controllers on /clock,
#: or they have stopped reporting.
MAX_CLOCK_OFFSET = 5.0
#: ... or further behind it than this (s): the node is on /clock and the controllers on
#: wall time. Behind by less is only lag: a loaded node takes its /clock (best effort,
#: keep-last 1) late; measured 5.9 s of simulated time behind the stamps it was taking, in
#: lockstep beside the test suite. Goals are timed on the stamps then (:meth:`now_ns`).
MAX_CLOCK_LAG = 3600.0
#: Stamps gathered at once waiting for every joint's state.
PENDING_LIMIT = 64


@dataclass(frozen=True)
class JointSample:
    """One joint controller's report for one measurement (its ``ControllerState``)."""

    stamp_ns: int
    reference: float
    reference_velocity: float
    reference_acceleration: float
    measured: float
    measured_velocity: float
    effort: float


@dataclass
class Sample:
    """Every joint's report for one measurement stamp (arrays in the controller's order)."""

    stamp_ns: int
    desired_position: np.ndarray
    desired_velocity: np.ndarray
    desired_acceleration: np.ndarray
    actual_position: np.ndarray
    actual_velocity: np.ndarray
    effort: np.ndarray

    @property
    def position_error(self):
        """Desired - actual position."""
        return self.desired_position - self.actual_position

    @property
    def velocity_error(self):
        """Desired - actual velocity."""
        return self.desired_velocity - self.actual_velocity


class SampleCollector:
    """
    Gather the joints' reports into one :class:`Sample` per measurement stamp.

    A stamp is complete once every joint has reported it; a stamp older than the newest
    complete one is dropped (a joint's report of it was lost: real-time QoS keeps the
    newest only).
    """

    def __init__(self, joints):
        self.joints = list(joints)
        self._index = {j: i for i, j in enumerate(self.joints)}
        self._pending = {}
        self._last_ns = -1
        self.dropped = 0

    def add(self, joint, sample):
        """Take one joint's report; return the :class:`Sample` it completes, or None."""
        i = self._index.get(joint)
        if i is None or sample.stamp_ns <= self._last_ns:
            return None
        entry = self._pending.setdefault(sample.stamp_ns, [None] * len(self.joints))
        entry[i] = sample
        if any(s is None for s in entry):
            if len(self._pending) > PENDING_LIMIT:
                self.dropped += 1
                del self._pending[min(self._pending)]
            return None
        stamp = sample.stamp_ns
        for old in [s for s in self._pending if s <= stamp]:
            self.dropped += old < stamp
            del self._pending[old]
        self._last_ns = stamp
        arr = (lambda name: np.array([getattr(s, name) for s in entry], dtype=float))
        return Sample(stamp, arr('reference'), arr('reference_velocity'),
                      arr('reference_acceleration'), arr('measured'), arr('measured_velocity'),
                      arr('effort'))


@dataclass(frozen=True)
class Outcome:
    """How a goal ended: ``status`` is succeeded, aborted or canceled."""

    goal_id: object
    status: str
    error_code: int
    error_string: str


@dataclass
class Decision:
    """What to do now: results to report, and a trajectory to send to the controllers."""

    outcomes: List[Outcome]
    command: Optional[TrajectoryGoal] = None


class _Running:
    """The trajectory the controllers follow and how it is judged."""

    def __init__(self, goal, start_ns, tolerances, goal_id, start_position):
        self.goal = goal
        self.start_ns = start_ns
        self.end_ns = start_ns + goal.duration_ns
        self.tolerances = tolerances
        self.goal_id = goal_id
        self.sampled = False
        self.holding = False
        self.start_position = start_position
        last = goal.velocities[-1]
        self.final_position = np.array(goal.positions[-1], dtype=float)
        self.final_velocity = np.array(last if last else [0.0] * len(goal.joint_names))


class TrajectoryExecution:
    """
    Accept, run and judge trajectories for one group of joints.

    Parameters
    ----------
    joints : sequence of str
        The group's joints, in the order of every array here.
    defaults : SegmentTolerances
        The tolerances of a goal that sets none (and of topic trajectories).
    allow_partial_joints_goal, allow_nonzero_velocity_at_trajectory_end : bool
        joint_trajectory_controller's parameters of the same names.

    """

    def __init__(self, joints, defaults, allow_partial_joints_goal=False,
                 allow_nonzero_velocity_at_trajectory_end=False):
        self.joints = list(joints)
        self.defaults = defaults
        self.allow_partial_joints_goal = allow_partial_joints_goal
        self.allow_nonzero_velocity_at_trajectory_end = allow_nonzero_velocity_at_trajectory_end
        self.latest = None  # the newest complete Sample
        self._running = None
        self.log = []  # lines for the node's log (violations), taken by take_log()

    # -- acceptance -----------------------------------------------------------------------
    @property
    def active_goal(self):
        """Return the id of the goal being executed, or None."""
        return None if self._running is None else self._running.goal_id

    @property
    def running(self):
        """Whether a trajectory is being followed and judged (not holding)."""
        return self._running is not None and not self._running.holding

    def now_ns(self, clock_ns):
        """
        Return when a goal received now starts: ``clock_ns``, or the newest stamp if later.

        The controllers start a goal stamped 0 at their first measurement after they
        receive it, so "now" is the newest of this node's clock and the controllers' newest
        measurement stamp taken: a clock that lags the stamps (a loaded node reads /clock
        late) would start the goal in the controllers' past and judge its end early.
        """
        if self.latest is None:
            return clock_ns
        return max(clock_ns, self.latest.stamp_ns)

    def check(self, goal, clock_ns):
        """
        Raise :class:`GoalRejected` if ``goal`` cannot be accepted at ``clock_ns``.

        ``clock_ns`` is this node's clock. Besides joint_trajectory_controller's checks:
        the controllers must have reported (their measured positions fill a partial goal
        and a hold), on the node's time base (``use_sim_time`` alike).
        """
        validate(goal, self.joints, self.now_ns(clock_ns), self.allow_partial_joints_goal,
                 self.allow_nonzero_velocity_at_trajectory_end)
        if self.latest is None:
            raise GoalRejected('No state from the joint controllers yet (their '
                               '~/controller_state): they must be answering measurements '
                               '(hold_without_reference: true, or a reference) before a goal.')
        offset = (clock_ns - self.latest.stamp_ns) * 1e-9
        if offset > MAX_CLOCK_OFFSET or -offset > MAX_CLOCK_LAG:
            raise GoalRejected(
                f"This node's clock is {offset:+.1f} s from the controllers' measurement "
                'stamps: use_sim_time must be the same for this node and the controllers '
                '(true with a simulator publishing /clock).')

    def start(self, goal, clock_ns, goal_id=None, tolerances=None):
        """
        Start ``goal`` (already checked) at ``clock_ns``; return the :class:`Decision`.

        The decision's command is the trajectory for the controllers: every joint of the
        group in its order (a joint a partial goal leaves out holds its measured
        position), stamped as the goal is. A goal that was running ends preempted.
        """
        outcomes = []
        if self.active_goal is not None:
            outcomes.append(Outcome(self.active_goal, 'aborted', INVALID_GOAL,
                                    'Current goal preempted by new incoming action.'))
        full = self._complete(goal)
        start_ns = goal.stamp_ns if goal.stamp_ns != 0 else self.now_ns(clock_ns)
        self._running = _Running(full, start_ns, tolerances or self.defaults, goal_id,
                                 self.latest.actual_position.copy())
        return Decision(outcomes, full)

    def replace(self, goal, clock_ns):
        """
        Replace the running trajectory by one from the topic interface, at ``clock_ns``.

        A running goal stays active and is judged on the new trajectory (with its own
        tolerances), as joint_trajectory_controller does.
        """
        running = self._running
        goal_id = running.goal_id if running is not None else None
        tolerances = running.tolerances if goal_id is not None else self.defaults
        full = self._complete(goal)
        start_ns = goal.stamp_ns if goal.stamp_ns != 0 else self.now_ns(clock_ns)
        self._running = _Running(full, start_ns, tolerances, goal_id,
                                 self.latest.actual_position.copy())
        return Decision([], full)

    def cancel(self, goal_id):
        """Cancel ``goal_id`` if it is the running goal: it ends canceled, the arm holds."""
        if goal_id is None or self.active_goal != goal_id:
            return Decision([])
        outcome = Outcome(goal_id, 'canceled', SUCCESSFUL, '')
        return Decision([outcome], self._hold())

    def _complete(self, goal):
        """Return the goal over every joint in the group's order; missing joints hold."""
        order = [goal.joint_names.index(j) if j in goal.joint_names else None
                 for j in self.joints]
        hold = self.latest.actual_position

        def arrange(rows, fill):
            out = []
            for row in rows:
                if not row:
                    out.append([])
                    continue
                out.append([float(row[c]) if c is not None else fill(i)
                            for i, c in enumerate(order)])
            return out
        return TrajectoryGoal(
            joint_names=list(self.joints), stamp_ns=goal.stamp_ns,
            times_ns=list(goal.times_ns),
            positions=arrange(goal.positions, lambda i: float(hold[i])),
            velocities=arrange(goal.velocities, lambda i: 0.0),
            accelerations=arrange(goal.accelerations, lambda i: 0.0),
            efforts=[[] for _ in goal.times_ns])

    def _hold(self):
        """Return the trajectory holding the measured position; stop judging."""
        if self._running is not None:
            self._running.goal_id = None
            self._running.holding = True
        position = self.latest.actual_position
        return TrajectoryGoal(list(self.joints), 0, [0], [[float(p) for p in position]],
                              [[]], [[]], [[]])

    # -- execution ------------------------------------------------------------------------
    def update(self, sample):
        """
        Judge one complete sample; return the :class:`Decision`.

        Samples before the trajectory's start are the previous trajectory's: not judged.
        """
        self.latest = sample
        run = self._running
        if run is None or run.holding or sample.stamp_ns < run.start_ns:
            return Decision([])
        first, run.sampled = not run.sampled, True
        before_last_point = sample.stamp_ns < run.end_ns
        time_difference = (sample.stamp_ns - run.end_ns) * 1e-9
        tol = run.tolerances
        if before_last_point:
            position_error, velocity_error = sample.position_error, sample.velocity_error
        else:
            position_error = run.final_position - sample.actual_position
            velocity_error = run.final_velocity - sample.actual_velocity
        path_violations = [
            describe_violation(j, tol.path[i], position_error[i], velocity_error[i])
            for i, j in enumerate(self.joints)
            if (before_last_point or first)
            and not within(tol.path[i], position_error[i], velocity_error[i])]
        outside_goal = not before_last_point and not all(
            within(tol.goal[i], position_error[i], velocity_error[i])
            for i in range(len(self.joints)))
        within_goal_time = not (outside_goal and tol.goal_time != 0.0
                                and time_difference > tol.goal_time)
        goal_id = run.goal_id
        if path_violations:
            self.log.append('path tolerance violated: ' + '; '.join(path_violations))
        if goal_id is not None:
            if path_violations:
                outcome = Outcome(goal_id, 'aborted', PATH_TOLERANCE_VIOLATED,
                                  'Aborted due to path tolerance violation')
                return Decision([outcome], self._hold())
            if not before_last_point:
                if not outside_goal:
                    run.goal_id = None
                    run.holding = True  # the controllers hold the last point by themselves
                    return Decision([Outcome(goal_id, 'succeeded', SUCCESSFUL,
                                             'Goal successfully reached!')])
                if not within_goal_time:
                    self._log_goal_violation(run, position_error, velocity_error)
                    outcome = Outcome(
                        goal_id, 'aborted', GOAL_TOLERANCE_VIOLATED,
                        f'Aborted due to goal_time_tolerance exceeding by '
                        f'{time_difference:f} seconds')
                    return Decision([outcome], self._hold())
            return Decision([])
        if path_violations:
            self.log.append('holding position due to state tolerance violation')
            return Decision([], self._hold())
        if not before_last_point and not within_goal_time:
            self.log.append('exceeded goal_time_tolerance: holding position')
            return Decision([], self._hold())
        if not before_last_point and not outside_goal:
            run.holding = True
        return Decision([])

    def _log_goal_violation(self, run, position_error, velocity_error):
        tol = run.tolerances
        self.log.append('goal tolerance violated: ' + '; '.join(
            describe_violation(j, tol.goal[i], position_error[i], velocity_error[i])
            for i, j in enumerate(self.joints)
            if not within(tol.goal[i], position_error[i], velocity_error[i])))

    def take_log(self):
        """Return and clear the lines to log."""
        lines, self.log = self.log, []
        return lines

    # -- queries --------------------------------------------------------------------------
    def feedback(self):
        """
        Return (sample, seconds since the trajectory's start) for feedback, or None.

        None before any sample.
        """
        if self.latest is None:
            return None
        start = self._running.start_ns if self._running is not None else self.latest.stamp_ns
        return self.latest, (self.latest.stamp_ns - start) * 1e-9

    def query(self, t_ns):
        """
        Return (success, message, position, velocity, acceleration) at ``t_ns``.

        The trajectory as the controllers follow it from the measured position at its
        start (``~/query_state``); success only between its start and its last point, as
        joint_trajectory_controller answers.
        """
        run = self._running
        latest = self.latest
        here = (latest.actual_position if latest is not None else np.zeros(len(self.joints)))
        zeros = np.zeros(len(self.joints))
        if run is None:
            return False, 'Currently there is no valid trajectory instance.', here, zeros, zeros
        goal = run.goal
        vel = goal.velocities if goal.velocities[0] else None
        acc = goal.accelerations if goal.accelerations[0] else None
        trajectory = GoalTrajectory(self.joints, [t * 1e-9 for t in goal.times_ns],
                                    goal.positions, vel, acc, start_position=run.start_position)
        if t_ns < run.start_ns:
            return (False, 'Requested sample time is earlier than the current trajectory start '
                    'time.', here, zeros, zeros)
        pos, v, a = trajectory.sample((t_ns - run.start_ns) * 1e-9)
        if t_ns >= run.end_ns:
            return (False, 'Requested sample time precedes the current trajectory end time.',
                    pos, v, a)
        return True, '', pos, v, a


__all__ = ['GoalRejected', 'TrajectoryGoal', 'SegmentTolerances', 'TrajectoryExecution',
           'SampleCollector', 'Sample', 'JointSample', 'Outcome', 'Decision']
