"""The trajectory_action core without ROS: acceptance, tolerances, the state machine."""

import re
import subprocess
import sys

import numpy as np
from numpy.testing import assert_allclose
import pytest

from flexarm_control.trajectory_action import execution as ex
from flexarm_control.trajectory_action.execution import (
    JointSample, Sample, SampleCollector, TrajectoryExecution)
from flexarm_control.trajectory_action.tolerances import (
    default_tolerances, goal_tolerances, resolve, SegmentTolerances, StateTolerance, within)
from flexarm_control.trajectory_action.validation import GoalRejected, TrajectoryGoal, validate

JOINTS = ['a', 'b', 'c']
S = 1_000_000_000


def goal(names=JOINTS, times=(0.5, 1.0), positions=None, velocities=None, stamp=0,
         efforts=None, accelerations=None):
    n, k = len(names), len(times)
    positions = positions or [[0.1 * (i + 1) * (j + 1) for j in range(n)] for i in range(k)]
    return TrajectoryGoal(list(names), stamp, [int(round(t * S)) for t in times],
                          positions, velocities or [[] for _ in times],
                          accelerations or [[] for _ in times],
                          efforts or [[] for _ in times])


def sample(t, desired, actual, desired_velocity=None, actual_velocity=None):
    z = np.zeros(len(JOINTS))
    dv = z if desired_velocity is None else np.asarray(desired_velocity, float)
    av = z if actual_velocity is None else np.asarray(actual_velocity, float)
    return Sample(int(round(t * S)), np.asarray(desired, float), dv, z.copy(),
                  np.asarray(actual, float), av, z.copy())


# -- acceptance ------------------------------------------------------------------------------
def test_a_full_goal_in_any_order_is_accepted():
    validate(goal(['c', 'a', 'b']), JOINTS, 0)


@pytest.mark.parametrize('bad, allow_partial, words', [
    (goal(['a', 'b']), False, "don't match the controller joints"),
    (goal(['a', 'b', 'x']), False, 'Incoming joint x'),
    (goal(['a', 'x']), True, 'Incoming joint x'),
    (goal([]), True, 'Empty joint names'),
    (goal(times=()), False, 'Empty trajectory'),
    (goal(['a', 'a', 'b']), False, 'named twice'),
    (goal(times=(1.0, 1.0)), False, 'not strictly increasing'),
    (goal(times=(-0.5, 1.0)), False, 'negative'),
    (goal(positions=[[0.0, 0.0], [0.0, 0.0, 0.0]]), False, 'positions (2) at point #0'),
    (goal(velocities=[[0.0, 0.0, 0.0], [0.0, 0.0]]), False, 'velocities (2) at point #1'),
    (goal(velocities=[[0.1, 0.1, 0.1], []]), False, 'some points but not at others'),
    (goal(velocities=[[], [0.0, 0.2, 0.0]]), False, 'joint b is not zero'),
    (goal(positions=[[0.0, float('nan'), 0.0], [0.0, 0.0, 0.0]]), False, 'Non-finite'),
    (goal(efforts=[[1.0, 1.0, 1.0], [1.0, 1.0, 1.0]]), False, 'effort'),
])
def test_refused_goals_say_why(bad, allow_partial, words):
    with pytest.raises(GoalRejected, match=re.escape(words)):
        validate(bad, JOINTS, 0, allow_partial_joints_goal=allow_partial)


def test_partial_goals_and_a_moving_end_need_their_parameters():
    validate(goal(['b']), JOINTS, 0, allow_partial_joints_goal=True)
    moving = goal(velocities=[[0.1] * 3, [0.2] * 3])
    with pytest.raises(GoalRejected):
        validate(moving, JOINTS, 0)
    validate(moving, JOINTS, 0, allow_nonzero_velocity_at_trajectory_end=True)


def test_a_stamped_goal_that_ends_in_the_past_is_refused_a_future_one_accepted():
    with pytest.raises(GoalRejected, match='ends in the past'):
        validate(goal(stamp=10 * S), JOINTS, 12 * S)
    validate(goal(stamp=10 * S), JOINTS, int(10.9 * S))  # ends at 11 s: still ahead
    validate(goal(stamp=20 * S), JOINTS, 12 * S)


# -- tolerances ------------------------------------------------------------------------------
def test_tolerance_values_of_a_goal_resolve_as_joint_trajectory_controller():
    assert resolve(0.2, 0.5) == 0.5  # > 0 replaces
    assert resolve(0.2, 0.0) == 0.2  # 0 keeps the default
    assert resolve(0.2, -1.0) == 0.0  # -1 erases
    with pytest.raises(ValueError):
        resolve(0.2, -2.0)


def test_goal_tolerances_override_per_joint_and_fall_back_on_bad_ones():
    defaults = default_tolerances(JOINTS, {'a': 0.1}, {'b': 0.01}, 0.02, 1.5)
    assert defaults.path[0] == StateTolerance(position=0.1)
    assert defaults.goal[1] == StateTolerance(position=0.01, velocity=0.02)
    assert defaults.goal_time == 1.5
    tol, why = goal_tolerances(defaults, JOINTS, [('c', 0.3, 0.4, 0.0)],
                               [('b', -1.0, 0.0, 0.0)], 2.0)
    assert why is None
    assert tol.path[2] == StateTolerance(0.3, 0.4, 0.0) and tol.path[0] == defaults.path[0]
    assert tol.goal[1] == StateTolerance(0.0, 0.02, 0.0)
    assert tol.goal_time == 2.0
    for path, goal_, goal_time in (([('x', 0.1, 0, 0)], [], 0.0), ([('a', -3.0, 0, 0)], [], 0),
                                   ([], [], -0.5)):
        tol, why = goal_tolerances(defaults, JOINTS, path, goal_, goal_time)
        assert tol is defaults and 'default tolerances' in why
    with pytest.raises(ValueError, match='constraints.a.trajectory'):
        default_tolerances(JOINTS, {'a': -0.1})


def test_a_zero_tolerance_is_not_enforced():
    assert within(StateTolerance(), 1e9, 1e9)
    assert within(StateTolerance(0.1, 0.2), 0.1, -0.2)
    assert not within(StateTolerance(0.1, 0.2), 0.11, 0.0)
    assert not within(StateTolerance(0.1, 0.2), 0.0, 0.21)


# -- samples ---------------------------------------------------------------------------------
def test_a_sample_is_complete_when_every_joint_reported_its_stamp():
    c = SampleCollector(JOINTS)
    js = (lambda t, v: JointSample(t, v, 0.0, 0.0, v - 0.01, 0.0, 2 * v))
    assert c.add('a', js(10, 1.0)) is None
    assert c.add('b', js(10, 2.0)) is None
    assert c.add('x', js(10, 9.0)) is None  # not a joint of the group
    assert c.add('a', js(20, 1.5)) is None
    done = c.add('c', js(10, 3.0))
    assert done.stamp_ns == 10
    assert_allclose(done.desired_position, [1, 2, 3])
    assert_allclose(done.position_error, [0.01] * 3)
    assert_allclose(done.effort, [2, 4, 6])
    assert c.add('b', js(10, 2.0)) is None  # already complete: late
    c.add('b', js(30, 1.0))
    c.add('c', js(30, 1.0))
    assert c.add('a', js(30, 1.0)).stamp_ns == 30
    assert c.dropped == 1  # stamp 20 never completed


# -- execution -------------------------------------------------------------------------------
def machine(path=0.0, goal_pos=0.0, goal_time=0.0, stopped=0.01, **kw):
    m = TrajectoryExecution(JOINTS, default_tolerances(
        JOINTS, dict.fromkeys(JOINTS, path), dict.fromkeys(JOINTS, goal_pos), stopped,
        goal_time), **kw)
    m.update(sample(1.0, [0, 0, 0], [0, 0, 0]))
    return m


def test_a_partial_goal_is_sent_for_every_joint_in_order_the_others_holding():
    m = machine(allow_partial_joints_goal=True)
    m.update(sample(1.01, [0, 0, 0], [0.5, 0.6, 0.7]))
    g = goal(['c', 'a'], positions=[[1.0, 2.0], [3.0, 4.0]], stamp=5 * S)
    m.check(g, int(1.02 * S))
    sent = m.start(g, int(1.02 * S), 'g1').command
    assert sent.joint_names == JOINTS and sent.stamp_ns == 5 * S
    assert sent.positions == [[2.0, 0.6, 1.0], [4.0, 0.6, 3.0]]
    assert sent.velocities == [[], []]


def test_a_goal_tracked_to_its_end_succeeds_and_is_then_left_alone():
    m = machine(path=0.05, goal_pos=0.01)
    g = goal(positions=[[0.5] * 3, [1.0] * 3])
    m.check(g, 1 * S)
    d = m.start(g, 1 * S, 'g1')
    assert d.outcomes == [] and m.active_goal == 'g1'
    for t in np.arange(1.0, 2.0, 0.01):
        ref = min(t - 1.0, 1.0)
        assert m.update(sample(t, [ref] * 3, [ref - 0.02] * 3)).outcomes == []
    d = m.update(sample(2.0, [1.0] * 3, [0.995] * 3))
    assert [(o.goal_id, o.status, o.error_code) for o in d.outcomes] == [
        ('g1', 'succeeded', ex.SUCCESSFUL)]
    assert d.command is None  # the controllers hold the last point themselves
    assert m.active_goal is None
    assert m.update(sample(2.5, [1.0] * 3, [0.5] * 3)).outcomes == []


def test_a_path_violation_aborts_and_holds_the_measured_position():
    m = machine(path=0.05)
    m.start(goal(positions=[[0.5] * 3, [1.0] * 3]), 1 * S, 'g1')
    m.update(sample(1.1, [0.1] * 3, [0.08] * 3))
    d = m.update(sample(1.2, [0.2, 0.2, 0.2], [0.2, 0.14, 0.2]))
    assert [(o.status, o.error_code) for o in d.outcomes] == [
        ('aborted', ex.PATH_TOLERANCE_VIOLATED)]
    assert d.command.positions == [[0.2, 0.14, 0.2]] and d.command.times_ns == [0]
    assert d.command.stamp_ns == 0
    assert 'b: position error' in m.take_log()[0]
    assert m.update(sample(1.3, [0.2] * 3, [0.0] * 3)).outcomes == []  # holding


def test_the_path_tolerance_checks_velocities_too():
    m = machine()
    tol, _ = goal_tolerances(m.defaults, JOINTS, [('a', 0.0, 0.1, 0.0)])
    m.start(goal(), 1 * S, 'g1', tol)
    d = m.update(sample(1.1, [0.1] * 3, [0.1] * 3, [0.5] * 3, [0.35, 0.5, 0.5]))
    assert d.outcomes[0].error_code == ex.PATH_TOLERANCE_VIOLATED


def test_outside_the_goal_tolerance_past_goal_time_aborts_and_zero_waits():
    m = machine(goal_pos=0.01, goal_time=0.5)
    m.start(goal(positions=[[0.5] * 3, [1.0] * 3]), 1 * S, 'g1')
    assert m.update(sample(2.2, [1.0] * 3, [0.9] * 3)).outcomes == []  # within goal_time
    d = m.update(sample(2.6, [1.0] * 3, [0.9] * 3))
    assert [(o.status, o.error_code) for o in d.outcomes] == [
        ('aborted', ex.GOAL_TOLERANCE_VIOLATED)]
    assert 'exceeding by 0.6' in d.outcomes[0].error_string
    assert d.command.positions == [[0.9] * 3]
    waits = machine(goal_pos=0.01, goal_time=0.0)
    waits.start(goal(positions=[[0.5] * 3, [1.0] * 3]), 1 * S, 'g1')
    assert waits.update(sample(500.0, [1.0] * 3, [0.9] * 3)).outcomes == []
    assert waits.update(sample(501.0, [1.0] * 3, [0.999] * 3)).outcomes[0].status == \
        'succeeded'


def test_a_goal_ends_only_once_the_arm_has_stopped():
    m = machine(goal_pos=0.01, stopped=0.01)
    m.start(goal(positions=[[0.5] * 3, [1.0] * 3]), 1 * S, 'g1')
    assert m.update(sample(2.0, [1.0] * 3, [1.0] * 3, None, [0.05, 0, 0])).outcomes == []
    assert m.update(sample(2.1, [1.0] * 3, [1.0] * 3)).outcomes[0].status == 'succeeded'


def test_a_new_goal_preempts_the_running_one_and_a_cancel_holds():
    m = machine()
    m.start(goal(), 1 * S, 'g1')
    d = m.start(goal(), int(1.2 * S), 'g2')
    assert [(o.goal_id, o.status, o.error_code, o.error_string) for o in d.outcomes] == [
        ('g1', 'aborted', ex.INVALID_GOAL, 'Current goal preempted by new incoming action.')]
    assert m.cancel('g1').outcomes == []  # no longer running
    m.update(sample(1.3, [0.1] * 3, [0.3, 0.2, 0.1]))
    d = m.cancel('g2')
    assert [(o.goal_id, o.status) for o in d.outcomes] == [('g2', 'canceled')]
    assert d.command.positions == [[0.3, 0.2, 0.1]]
    assert m.active_goal is None and not m.running


def test_samples_before_a_stamped_start_are_not_judged():
    m = machine(path=0.01)
    m.start(goal(stamp=3 * S), int(1.5 * S), 'g1')
    assert m.update(sample(2.9, [0.0] * 3, [0.5] * 3)).outcomes == []  # the previous one
    assert m.update(sample(3.0, [0.0] * 3, [0.5] * 3)).outcomes[0].error_code == \
        ex.PATH_TOLERANCE_VIOLATED


def test_a_topic_trajectory_replaces_the_running_one_and_the_goal_is_judged_on_it():
    m = machine(goal_pos=0.01)
    m.start(goal(positions=[[0.5] * 3, [1.0] * 3]), 1 * S, 'g1')
    d = m.replace(goal(times=(3.0,), positions=[[2.0] * 3]), int(1.5 * S))
    assert d.outcomes == [] and d.command.positions == [[2.0] * 3]
    assert m.active_goal == 'g1'
    assert m.update(sample(2.5, [1.0] * 3, [1.0] * 3)).outcomes == []  # the old end: moving
    assert m.update(sample(4.5, [2.0] * 3, [2.0] * 3)).outcomes[0].status == 'succeeded'


def test_goals_wait_for_the_controllers_states_on_the_same_clock():
    m = TrajectoryExecution(JOINTS, default_tolerances(JOINTS))
    with pytest.raises(GoalRejected, match='No state from the joint controllers'):
        m.check(goal(), 0)
    m.update(sample(1.0, [0] * 3, [0] * 3))
    m.check(goal(), int(1.5 * S))
    with pytest.raises(GoalRejected, match='use_sim_time'):
        m.check(goal(), 1_800_000_000 * S)  # a wall-clock node against simulated stamps
    m.update(sample(1_800_000_000.0, [0] * 3, [0] * 3))
    with pytest.raises(GoalRejected, match=r'-1799999900\.0 s from'):
        m.check(goal(), 100 * S)  # a node on /clock against wall-clock stamps


def test_a_node_clock_lagging_the_stamps_times_goals_on_the_stamps():
    # Measured beside the test suite: the node's /clock 5.9 s of simulated time behind the
    # controller states it was taking. A goal stamped 0 starts at the newest stamp then, so
    # its end is judged when the controllers reach it, not 5.9 s early.
    m = machine(goal_pos=0.01, goal_time=1.0)
    m.update(sample(10.0, [0] * 3, [0] * 3))
    clock = int(4.1 * S)
    assert m.now_ns(clock) == 10 * S
    g = goal(times=(0.5, 2.0), positions=[[0.5] * 3, [1.0] * 3])
    m.check(g, clock)  # accepted: lag, not another time base
    m.start(g, clock, 'g1')
    # The controllers are half-way at 11 s (their end is 12 s): still moving, not judged
    # against the last point, where a start at the clock's 4.1 s had aborted it already.
    assert m.update(sample(11.0, [0.75] * 3, [0.74] * 3)).outcomes == []
    assert m.feedback()[1] == pytest.approx(1.0)
    done = m.update(sample(12.0, [1.0] * 3, [0.995] * 3)).outcomes
    assert [o.status for o in done] == ['succeeded']
    later = machine()
    assert later.now_ns(2 * S) == 2 * S  # a clock ahead of the stamps is "now" itself
    stamped = goal(stamp=5 * S, times=(1.0,), positions=[[1.0] * 3])
    with pytest.raises(GoalRejected, match='ends in the past'):
        m.check(stamped, clock)  # ended at 6 s, before the controllers' 12 s


def test_query_state_samples_the_trajectory_between_its_start_and_end():
    m = machine()
    ok, why, *_ = m.query(1 * S)
    assert not ok and 'no valid trajectory' in why
    m.update(sample(1.0, [0.0] * 3, [0.2] * 3))
    m.start(goal(times=(1.0, 2.0), positions=[[1.2] * 3, [2.2] * 3]), 1 * S, 'g1')
    ok, _, pos, vel, _ = m.query(int(1.5 * S))
    assert ok
    assert_allclose(pos, [0.7] * 3)  # linear from the measured 0.2 to the first point
    assert_allclose(vel, [1.0] * 3)
    assert not m.query(int(0.5 * S))[0]
    ok, why, pos, *_ = m.query(4 * S)
    assert not ok and 'end time' in why
    assert_allclose(pos, [2.2] * 3)


def test_error_codes_are_control_msgs_ones():
    action = pytest.importorskip('control_msgs.action',
                                 reason='control_msgs is not installed (bash '
                                        '../shared/ros2-tools/install.sh)')
    r = action.FollowJointTrajectory.Result
    assert (ex.SUCCESSFUL, ex.INVALID_GOAL, ex.INVALID_JOINTS, ex.OLD_HEADER_TIMESTAMP,
            ex.PATH_TOLERANCE_VIOLATED, ex.GOAL_TOLERANCE_VIOLATED) == (
        r.SUCCESSFUL, r.INVALID_GOAL, r.INVALID_JOINTS, r.OLD_HEADER_TIMESTAMP,
        r.PATH_TOLERANCE_VIOLATED, r.GOAL_TOLERANCE_VIOLATED)


def test_messages_convert_both_ways():
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    from flexarm_control.nodes.trajectory_action import goal_from_msg, goal_to_msg
    msg = JointTrajectory(joint_names=['b', 'a'])
    msg.header.stamp.sec, msg.header.stamp.nanosec = 3, 5
    for t, p in ((0.25, [1.0, 2.0]), (1.5, [3.0, 4.0])):
        point = JointTrajectoryPoint(positions=p, velocities=[0.0, 0.0])
        point.time_from_start.sec, point.time_from_start.nanosec = int(t), int(t % 1 * 1e9)
        msg.points.append(point)
    g = goal_from_msg(msg)
    assert g.stamp_ns == 3 * S + 5 and g.times_ns == [250_000_000, 1_500_000_000]
    assert g.positions == [[1.0, 2.0], [3.0, 4.0]] and g.accelerations == [[], []]
    back = goal_to_msg(g)
    assert (back.header.stamp.sec, back.header.stamp.nanosec) == (3, 5)
    assert [list(p.positions) for p in back.points] == g.positions
    assert back.points[1].time_from_start.sec == 1


def test_without_control_msgs_the_node_exits_with_one_line():
    code = ('import sys; sys.modules["control_msgs"] = None; '
            'from flexarm_control.nodes import trajectory_action as t; sys.exit(t.main([]))')
    run = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and 'control_msgs' in lines[0] and 'install.sh' in lines[0]
    assert run.stdout == ''


def test_segment_tolerances_default_to_nothing_enforced():
    assert SegmentTolerances() == SegmentTolerances([], [], 0.0)
    d = default_tolerances(JOINTS)
    assert all(t == StateTolerance() for t in d.path)
    assert all(t == StateTolerance(velocity=0.01) for t in d.goal)


def test_the_recorders_controller_state_layout_is_the_bundled_jazzy_one():
    from flexarm_control.evaluation import typestore
    from flexarm_control.evaluation.message_types import BUNDLED_LAYOUTS, JTC_STATE
    assert typestore.JTC_STATE == JTC_STATE
    assert typestore.JTC_STATE_JAZZY == BUNDLED_LAYOUTS[JTC_STATE][-1][1]
    assert JTC_STATE in typestore.flexarm_typestore().fielddefs
