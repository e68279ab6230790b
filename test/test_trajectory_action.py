"""
The trajectory_action node with a real action client, as MoveIt's controller manager uses it.

The 6-joint arm (PUMA 560, ``mujoco`` plant) runs in lockstep on simulated time (the
simulator waits for every controller's command, so the control loop does not depend on the
machine's speed or load) with the laws designed for 10 ms (``config/arm6_pid_10ms.yaml``),
six joint controllers in one process, ``trajectory_action`` named ``arm_controller`` and
the bag recorder; an rclpy ``ActionClient`` sends FollowJointTrajectory goals to
``/arm_controller/follow_joint_trajectory``. Timeouts are wall-clock bounds only a hung
process reaches; what is asserted are results, tolerances and positions.

The simulator does not wait for ``trajectory_action`` or for this client: a goal, a cancel
or a query reaches the arm as many simulated samples after the client decided it as the
machine's load makes it (lockstep runs about ten times faster than real time here, so 50 ms
of wall time are half a second of the arm's). Nothing asserted depends on that delay: the
moves that are interrupted are slow (8 s), a hold is compared with the measured positions
the node reported, and a query's time is taken from the trajectory's own start.

Needs control_msgs (``bash ../shared/ros2-tools/install.sh``); skipped without it.
"""

import os
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

from captured_process import CapturedProcess
from flexarm_control.experiments.domains import reserved_domain_id
from flexarm_control.experiments.runner import config_path, write_every_node_params
from flexarm_control.nodes.trajectory_action import CONTROL_MSGS_MISSING
from flexarm_control.trajectories.arm6 import NOMINAL_POSE

try:
    from control_msgs.action import FollowJointTrajectory
    from control_msgs.msg import JointTolerance, JointTrajectoryControllerState
    from control_msgs.srv import QueryTrajectoryState
    from rclpy.action import ActionClient
    from rosgraph_msgs.msg import Clock
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
except ImportError:
    FollowJointTrajectory = None

pytestmark = pytest.mark.skipif(FollowJointTrajectory is None, reason=CONTROL_MSGS_MISSING)

JOINTS = [f'joint{i}' for i in range(1, 7)]
SAMPLE_TIME = 0.01
ACTION = '/arm_controller/follow_joint_trajectory'
# A 2 s move of every joint, rad: about a third of the arm6 study's joint move.
STEP = np.array([0.4, -0.3, 0.4, 0.3, -0.3, 0.5])
# Goal tolerance, rad. Measured with these gains (10 ms PID, lockstep, the 2 s moves
# here): at the last point every joint is within 2.4 mrad of it and still settling
# (constraints.goal_time 1 s gives it that long); 5 mrad is twice that, and 1/60 of the
# smallest move (0.3 rad), so a goal that is not reached cannot pass for one.
GOAL_TOLERANCE = 5e-3
# A hold (cancel, abort) is the measured position at that instant with zero velocity, as
# joint_trajectory_controller holds. Measured after a cancel at ~0.3 rad/s (a 4 s move):
# the joints overshoot it by up to 8 mrad while braking, stick in the model's dry friction
# for 1-2 s until the integral breaks them free, and are back within 1 mrad 4 s after the
# cancel. 20 mrad bounds that overshoot with margin and is 5 times less than what is left
# of the moves when they are stopped (> 0.1 rad).
HOLD_TOLERANCE = 0.02
HOLD_WINDOW = 400  # samples (4 s) watched after a hold
WALL_TIMEOUT = 300.0  # s: only a hung process reaches it


def rest_to_rest(start, target, duration, points=21):
    """Return a quintic rest-to-rest trajectory as a planner sends it (p, v, a; from t=0)."""
    start, target = np.asarray(start, float), np.asarray(target, float)
    msg = JointTrajectory()
    msg.joint_names = list(JOINTS)
    for k in range(points):
        t = duration * k / (points - 1)
        s = t / duration
        shape = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
        rate = (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / duration
        curve = (60 * s - 180 * s ** 2 + 120 * s ** 3) / duration ** 2
        p = JointTrajectoryPoint()
        p.positions = (start + (target - start) * shape).tolist()
        p.velocities = ((target - start) * rate).tolist()
        p.accelerations = ((target - start) * curve).tolist()
        sec, nsec = divmod(int(round(t * 1e9)), 1_000_000_000)
        p.time_from_start.sec, p.time_from_start.nanosec = sec, nsec
        msg.points.append(p)
    msg.points[-1].velocities = [0.0] * len(JOINTS)
    return msg


class Arm:
    """The simulated arm, its controllers, trajectory_action, a recorder and a client."""

    def __init__(self, domain, folder, law='pid'):
        env = {**os.environ, 'ROS_DOMAIN_ID': str(domain), 'PYTHONUNBUFFERED': '1'}
        overrides = write_every_node_params(
            os.path.join(folder, 'overrides.yaml'),
            {'use_sim_time': True, 'qos_profile': 'lockstep', 'hold_without_reference': True})
        self.bag = os.path.join(folder, 'bag')
        self.stopped = set()
        py = [sys.executable, '-m']
        self.procs = {
            'recorder': CapturedProcess(py + [
                'flexarm_control.nodes.bag_recorder', '--ros-args',
                '-p', f'bag_path:={self.bag}',
                '-p', 'topics:=[/joint_states,/reference_trajectory,'
                      '/arm_controller/controller_state]',
                '-p', 'types:=[sensor_msgs/msg/JointState,trajectory_msgs/msg/JointTrajectory,'
                      'control_msgs/msg/JointTrajectoryControllerState]'], env),
            'controllers': CapturedProcess(py + ['flexarm_control.nodes.node_container'] + [
                f'{j}_controller=joint_controller' for j in JOINTS] + [
                '--ros-args', '--params-file', config_path(f'arm6_{law}_10ms.yaml'),
                '--params-file', overrides], env),
            'action': CapturedProcess(py + [
                'flexarm_control.nodes.trajectory_action', '--ros-args',
                '-r', '__node:=arm_controller', '-p', 'use_sim_time:=true',
                '-p', f'joints:=[{",".join(JOINTS)}]', '-p', 'qos_profile:=lockstep',
                '-p', 'constraints.goal_time:=1.0',
                # 100 Hz of wall time: lockstep runs a 2 s move in about 0.2 s of it.
                '-p', 'feedback_rate:=100.0'], env),
            'simulator': CapturedProcess(py + [
                'flexarm_plants.nodes.plant_simulator', '--ros-args',
                '--params-file', config_path('arm6_plant.yaml'),
                '-p', f'sample_time:={SAMPLE_TIME}', '-p', 'mode:=lockstep',
                # A starved controller process (two suites and SCHED_FIFO processes beside
                # it) once left the arm without a command for more than the default 0.5 s:
                # zero effort, and the PUMA sagged 0.1 rad after SUCCEEDED. The action's
                # semantics are tested here, not the drive watchdog (test_nodes has it).
                '-p', 'command_timeout:=30.0',
                '-p', f'initial_position:=[{",".join(map(str, NOMINAL_POSE))}]',
                '-p', 'wait_for_subscribers:=7', '-p', 'exit_when_done:=false'], env),
        }
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node('moveit_stand_in', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.client = ActionClient(self.node, FollowJointTrajectory, ACTION)
        self.states = []  # (stamp ns, feedback positions, reference positions, efforts)
        # Deep: a hold is looked up among the states reported since a cancel was sent,
        # and this process may take them seconds of simulated time late.
        self.node.create_subscription(JointTrajectoryControllerState,
                                      '/arm_controller/controller_state', self._on_state,
                                      10000)
        # Keep-last 1: the newest simulated time, however far the states queue lags behind.
        self.clock_ns = None
        self.node.create_subscription(Clock, '/clock', self._on_clock, 1)
        self.topic = self.node.create_publisher(JointTrajectory,
                                                '/arm_controller/joint_trajectory', 10)
        self.query = self.node.create_client(QueryTrajectoryState,
                                             '/arm_controller/query_state')

    def wait_ready(self):
        assert self.spin(lambda: self.client.server_is_ready() and len(self.states) > 10), \
            self.logs()

    def _on_state(self, msg):
        self.states.append((msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
                            np.array(msg.feedback.positions), np.array(msg.reference.positions),
                            np.array(msg.output.effort)))

    def _on_clock(self, msg):
        self.clock_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec

    def caught_up(self):
        """
        Take the states up to the simulated time /clock says now; return how many there are.

        On a loaded machine this process can fall behind the states (queued): the last one
        taken is then an old one. A result or a feedback is later than
        the states queued before it, so "now" is read from /clock, which keeps no backlog.
        """
        assert self.spin(lambda: self.clock_ns is not None), self.logs()
        now = self.clock_ns
        assert self.spin(lambda: self.states[-1][0] >= now), self.logs()
        return len(self.states)

    def logs(self):
        return '\n'.join(f'--- {name}\n' + ''.join(p.lines[-40:])
                         for name, p in self.procs.items())

    def spin(self, predicate, timeout=WALL_TIMEOUT):
        end = time.monotonic() + timeout
        while not predicate() and time.monotonic() < end:
            for name, p in self.procs.items():
                assert p.proc.poll() is None or name in self.stopped, f'{name} exited\n' + \
                    self.logs()
            self.executor.spin_once(timeout_sec=0.01)
        return predicate()

    def position(self):
        """Return the measured positions now (:meth:`caught_up`)."""
        self.caught_up()
        return self.states[-1][1]

    def wait_samples(self, count):
        """Let ``count`` more samples of simulated time pass."""
        n = len(self.states)
        assert self.spin(lambda: len(self.states) >= n + count), self.logs()

    def send(self, trajectory, feedback=None, **goal_fields):
        goal = FollowJointTrajectory.Goal(trajectory=trajectory, **goal_fields)
        future = self.client.send_goal_async(goal, feedback_callback=feedback)
        assert self.spin(future.done), self.logs()
        return future.result()

    def result(self, handle):
        future = handle.get_result_async()
        assert self.spin(future.done), self.logs()
        return future.result()

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        codes = {name: p.stop() for name, p in reversed(list(self.procs.items()))}
        return codes


@pytest.fixture(scope='module')
def arm(tmp_path_factory):
    # A domain reserved for the module (the per-test reservations of conftest end with
    # each test; these processes live across the module's tests).
    with reserved_domain_id() as domain:
        a = Arm(domain, str(tmp_path_factory.mktemp('arm6_action')))
        try:
            a.wait_ready()
            yield a
        finally:
            a.close()
        zeroed = [x for x in a.procs['simulator'].lines if 'zero effort' in x]
        assert not zeroed, 'the simulator zeroed a command: ' + ''.join(zeroed[:5])


def _assert_holds(arm, n0, target):
    """From sample ``n0`` on the reference holds still and so does the arm (within)."""
    arm.wait_samples(HOLD_WINDOW)
    window = arm.states[n0 + 20:]  # the hold reaches the controllers within a few samples
    reference = np.array([s[2] for s in window])
    measured = np.array([s[1] for s in window])
    assert np.ptp(reference, axis=0).max() < 1e-12  # one position, held
    assert np.abs(measured - reference).max() < HOLD_TOLERANCE
    assert np.abs(measured[-1] - reference[-1]).max() < GOAL_TOLERANCE  # settled on it
    assert np.abs(reference[-1] - target).min() > 0.1  # stopped early in the move


def _move_goal(arm, step=STEP, duration=2.0):
    start = arm.position()
    return rest_to_rest(start, start + step, duration), start + step


def test_a_2s_move_of_six_joints_succeeds_with_monotone_feedback(arm):
    trajectory, target = _move_goal(arm)
    feedback = []
    handle = arm.send(trajectory, feedback=feedback.append, goal_tolerance=[
        JointTolerance(name=j, position=GOAL_TOLERANCE) for j in JOINTS])
    assert handle.accepted
    result = arm.result(handle)
    assert result.result.error_code == FollowJointTrajectory.Result.SUCCESSFUL, \
        result.result.error_string
    assert result.status == 4  # GoalStatus.STATUS_SUCCEEDED
    assert np.all(np.abs(arm.position() - target) <= GOAL_TOLERANCE)
    stamps = [f.feedback.header.stamp.sec * 10 ** 9 + f.feedback.header.stamp.nanosec
              for f in feedback]
    assert len(stamps) >= 3
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    since = [f.feedback.desired.time_from_start.sec + f.feedback.desired.time_from_start.nanosec
             * 1e-9 for f in feedback]
    assert all(b > a for a, b in zip(since, since[1:]))
    last = feedback[-1].feedback
    assert list(last.joint_names) == JOINTS
    assert np.allclose(np.array(last.desired.positions) - np.array(last.actual.positions),
                       last.error.positions, atol=1e-12)


def _since_start(feedback_msg):
    d = feedback_msg.feedback.desired.time_from_start
    return d.sec + d.nanosec * 1e-9


def test_a_path_tolerance_the_arm_cannot_hold_aborts_and_holds(arm):
    # 0.1 mrad: the moves here lag their reference by up to 21 mrad (measured), 200 times
    # more; only a perfect follower would hold it.
    trajectory, target = _move_goal(arm, -STEP)
    handle = arm.send(trajectory, path_tolerance=[
        JointTolerance(name=j, position=1e-4) for j in JOINTS])
    assert handle.accepted
    result = arm.result(handle)
    n0 = arm.caught_up()
    assert result.result.error_code == FollowJointTrajectory.Result.PATH_TOLERANCE_VIOLATED
    assert result.status == 6  # ABORTED
    _assert_holds(arm, n0, target)


def test_unknown_joints_and_malformed_goals_are_rejected(arm):
    start = arm.position()
    good, _ = _move_goal(arm)
    unknown = rest_to_rest(start, start + STEP, 2.0)
    unknown.joint_names[5] = 'joint7'
    partial = rest_to_rest(start, start + STEP, 2.0)
    partial.joint_names = JOINTS[:5]
    for p in partial.points:
        p.positions, p.velocities, p.accelerations = (
            list(p.positions)[:5], list(p.velocities)[:5], list(p.accelerations)[:5])
    empty = JointTrajectory(joint_names=list(JOINTS))
    moving_end = rest_to_rest(start, start + STEP, 2.0)
    moving_end.points[-1].velocities = [0.1] * 6
    reference = arm.states[-1][2]
    for bad in (unknown, partial, empty, moving_end):
        assert not arm.send(bad).accepted
    assert 'joint7' in ''.join(arm.procs['action'].lines)
    arm.wait_samples(20)
    assert np.array_equal(arm.states[-1][2], reference)  # nothing reached the controllers


def test_cancel_mid_move_holds_the_arm(arm):
    # 8 s: the cancel reaches the node some simulated time after it is sent (the machine's
    # load sets how long); the move must still be on its way then.
    trajectory, target = _move_goal(arm, STEP, duration=8.0)
    feedback = []
    handle = arm.send(trajectory, feedback=feedback.append)
    assert handle.accepted
    assert arm.spin(lambda: feedback and _since_start(feedback[-1]) > 1.5), arm.logs()
    arm.position()
    sent = len(arm.states) - 1
    cancel = handle.cancel_goal_async()
    assert arm.spin(cancel.done)
    result = arm.result(handle)
    assert result.status == 5  # CANCELED
    n0 = arm.caught_up()
    _assert_holds(arm, n0, target)
    # The hold is the arm's measured position when the node took the cancel: one of the
    # positions it reported from the moment the cancel was sent, exactly.
    held = arm.states[-1][2]
    assert any(np.array_equal(s[1], held) for s in arm.states[sent:n0]), \
        (held, arm.states[sent][1], arm.states[n0 - 1][1])


def test_a_second_goal_preempts_the_first(arm):
    first, _ = _move_goal(arm, -STEP, duration=8.0)  # still moving when the second comes
    feedback = []
    one = arm.send(first, feedback=feedback.append)
    assert one.accepted
    assert arm.spin(lambda: feedback and _since_start(feedback[-1]) > 1.0), arm.logs()
    now = arm.position()
    second = rest_to_rest(now, now + STEP / 2, 2.0)
    target = now + STEP / 2
    two = arm.send(second, goal_tolerance=[
        JointTolerance(name=j, position=GOAL_TOLERANCE) for j in JOINTS])
    assert two.accepted
    result_one = arm.result(one)
    assert result_one.status == 6  # ABORTED
    assert result_one.result.error_code == FollowJointTrajectory.Result.INVALID_GOAL
    assert 'preempted' in result_one.result.error_string
    result_two = arm.result(two)
    assert result_two.result.error_code == FollowJointTrajectory.Result.SUCCESSFUL
    assert np.all(np.abs(arm.position() - target) <= GOAL_TOLERANCE)


def test_query_state_and_the_topic_interface(arm):
    start = arm.position()
    before, held = len(arm.states), arm.states[-1][2]
    target = start - STEP / 2
    trajectory = rest_to_rest(start, target, 2.0)
    arm.topic.publish(trajectory)

    def moved():  # the stamp of the first reference off the previous hold
        return next((s[0] for s in arm.states[before:] if np.abs(s[2] - held).max() > 1e-3),
                    None)
    assert arm.spin(lambda: moved() is not None), arm.logs()
    assert arm.query.wait_for_service(timeout_sec=30)
    stamp = moved() + 500_000_000  # half a second into the trajectory, however late we are
    request = QueryTrajectoryState.Request()
    request.time.sec, request.time.nanosec = divmod(stamp, 1_000_000_000)
    future = arm.query.call_async(request)
    assert arm.spin(future.done)
    answer = future.result()
    assert answer.success, answer.message
    assert list(answer.name) == JOINTS
    between = (np.array(answer.position) - start) / (target - start)
    assert np.all((between > 0) & (between < 1))
    arm.wait_samples(300)
    assert np.all(np.abs(arm.position() - target) < GOAL_TOLERANCE)
    request.time.sec += 10  # after the trajectory's end
    future = arm.query.call_async(request)
    assert arm.spin(future.done)
    assert not future.result().success


def test_the_bag_scores_the_executed_motion(arm):
    from flexarm_control.evaluation.pipeline import evaluate_bag
    arm.stopped.add('recorder')
    assert arm.procs['recorder'].stop() == 0
    by_goal = evaluate_bag(arm.bag, reference='/reference_trajectory', measured='/joint_states',
                           kinematics='none')
    by_state = evaluate_bag(arm.bag, topic='/arm_controller/controller_state',
                            kinematics='none')
    # The same motion scored two ways: the goals on /reference_trajectory followed as the
    # controllers follow them (from the measured position, at the first measurement after
    # receipt) against /joint_states, and the controllers' own reference and measurement
    # in ~/controller_state (exact: what they tracked). The first places a goal stamped 0
    # by the recorder's receive order, which a loaded recorder (a backlog of samples)
    # can put samples early: measured 1-4 % apart on an idle machine, up to 2.9 times the
    # maximum under the full suite's load. So: both score the module's moves (errors of
    # millirad, every sample), the controllers' record is bounded by what they tracked.
    assert by_goal.result.samples > 1000  # every move of the module, 10 ms samples
    assert by_state.result.samples > 1000
    for j in JOINTS:
        g, s = by_goal.result.signals[j], by_state.result.signals[j]
        assert 1e-3 < s.max < 0.05, (j, s.max)  # the moves' tracking errors, 8-21 mrad
        assert 1e-3 < g.max < 0.2, (j, g.max)  # below the smallest move (0.3 rad)
        assert g.rms > 0.5 * s.rms, (j, g.rms, s.rms)  # misplaced goals only add error


@pytest.mark.parametrize('args, named', [
    (['joints:=[joint1,joint1]'], 'joints'),
    (['joints:=[joint1]', 'constraints.joint9.goal:=0.1'], 'constraints.joint9.goal'),
    (['joints:=[joint1]', 'constraints.joint1.trajectory:=-0.1'],
     'constraints.joint1.trajectory'),
    (['joints:=[joint1]', 'feedback_rate:=0.0'], 'feedback_rate'),
])
def test_bad_parameters_are_refused_at_start_up(args, named):
    from conftest import unique_domain_id
    cmd = [sys.executable, '-m', 'flexarm_control.nodes.trajectory_action', '--ros-args']
    for a in args:
        cmd += ['-p', a]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=120,
                         env={**os.environ, 'ROS_DOMAIN_ID': str(unique_domain_id())})
    out = run.stdout + run.stderr
    assert run.returncode == 2, out
    assert named in out and 'Traceback' not in out


def test_malformed_controller_states_are_refused_and_counted():
    from conftest import unique_domain_id
    from flexarm_control.nodes.trajectory_action import TrajectoryActionNode
    from flexarm_msgs.msg import ControllerState
    from rclpy.parameter import Parameter
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=unique_domain_id())
    try:
        node = TrajectoryActionNode('arm_controller', context=context, parameter_overrides=[
            Parameter('joints', value=['joint1', 'joint2'])])

        def state(joint, stamp, measured=0.1, reference=0.1):
            msg = ControllerState(joint_name=joint, measured=measured, reference=reference)
            msg.measurement_stamp.sec = stamp
            return msg
        node._on_state('joint1', state('joint2', 1))  # another joint's state on this topic
        node._on_state('joint1', state('joint1', 1, measured=float('nan')))
        node._on_state('joint2', state('joint2', 1, reference=float('inf')))
        assert node.rejected_states == 3 and node.core.latest is None
        node._on_state('joint1', state('joint1', 2))
        node._on_state('joint2', state('joint2', 2))
        assert node.core.latest.stamp_ns == 2_000_000_000
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
