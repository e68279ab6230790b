"""
trajectory_action: a FollowJointTrajectory action server in front of the joint controllers.

What MoveIt (or any planner) sends to ros2_control's joint_trajectory_controller, served
for a group of flexarm joint controllers: ``<node name>/<action_name>``
(``/arm_controller/follow_joint_trajectory`` for a node named ``arm_controller``), the
topic interface ``~/joint_trajectory``, the ``~/query_state`` service and
``~/controller_state`` (control_msgs/JointTrajectoryControllerState, Jazzy layout), all
relative, as the controller names them.

An accepted goal goes to the controllers' ``reference_topic`` as one
``trajectory_msgs/JointTrajectory`` (every joint of the group, in ``joints`` order; the
controllers follow it with their own goal semantics); each controller's
``~/controller_state`` (flexarm_msgs/ControllerState: its reference, measurement and
effort) is what the goal is judged on, per measurement stamp, and what the feedback
(``feedback_rate``) and ``~/controller_state`` carry. Acceptance, tolerances, preemption,
cancel and results are joint_trajectory_controller's (jazzy), in the ROS-free core
:mod:`flexarm_control.trajectory_action`; where flexarm differs is in
``docs/integration.md``. The node only translates messages and parameters.
"""

import math
import sys

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.task import Future

from flexarm_control.ros_interface import qos
from flexarm_control.ros_interface.conversions import time_msg
from flexarm_control.ros_interface.node_main import run_node
from flexarm_control.ros_interface.parameters import declare_checked, ParameterError
from flexarm_control.ros_interface.publishing import GuardedPublisher
from flexarm_control.trajectory_action.execution import (
    JointSample, SampleCollector, TrajectoryExecution)
from flexarm_control.trajectory_action.tolerances import default_tolerances, goal_tolerances
from flexarm_control.trajectory_action.validation import GoalRejected, TrajectoryGoal
from flexarm_msgs.msg import ControllerState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

try:
    from control_msgs.action import FollowJointTrajectory
    from control_msgs.msg import JointTrajectoryControllerState
    from control_msgs.srv import QueryTrajectoryState
    from rclpy.action import ActionServer, CancelResponse, GoalResponse
except ImportError:  # control_msgs is not a dependency of the rest of the package
    FollowJointTrajectory = None

CONTROL_MSGS_MISSING = (
    'trajectory_action needs control_msgs (FollowJointTrajectory), which is not installed: '
    'apt install ros-jazzy-control-msgs on a ROS install, or here bash '
    '../shared/ros2-tools/install.sh (then source its setup.bash)')


def _ns(duration):
    return int(duration.sec) * 1_000_000_000 + int(duration.nanosec)


def goal_from_msg(msg):
    """Return the :class:`TrajectoryGoal` of a ``trajectory_msgs/JointTrajectory``."""
    points = msg.points
    return TrajectoryGoal(
        joint_names=list(msg.joint_names), stamp_ns=_ns(msg.header.stamp),
        times_ns=[_ns(p.time_from_start) for p in points],
        positions=[list(p.positions) for p in points],
        velocities=[list(p.velocities) for p in points],
        accelerations=[list(p.accelerations) for p in points],
        efforts=[list(p.effort) for p in points])


def goal_to_msg(goal):
    """Return the ``trajectory_msgs/JointTrajectory`` of a :class:`TrajectoryGoal`."""
    msg = JointTrajectory()
    msg.header.stamp = time_msg(*divmod(goal.stamp_ns, 1_000_000_000))
    msg.joint_names = list(goal.joint_names)
    for i, t in enumerate(goal.times_ns):
        p = JointTrajectoryPoint()
        sec, nsec = divmod(t, 1_000_000_000)
        p.time_from_start.sec, p.time_from_start.nanosec = int(sec), int(nsec)
        p.positions = [float(v) for v in goal.positions[i]]
        p.velocities = [float(v) for v in goal.velocities[i]]
        p.accelerations = [float(v) for v in goal.accelerations[i]]
        msg.points.append(p)
    return msg


def _tolerance_entries(entries):
    return [(t.name, t.position, t.velocity, t.acceleration) for t in entries]


class TrajectoryActionNode(Node):
    """Serve FollowJointTrajectory for a group of flexarm joint controllers."""

    def __init__(self, node_name='trajectory_action', **kwargs):
        super().__init__(node_name, **kwargs)
        self._declare_parameters()
        self.core = TrajectoryExecution(
            self.joints, self._defaults, self.allow_partial,
            self.allow_nonzero_velocity_at_end)
        self._collector = SampleCollector(self.joints)
        self._futures = {}  # goal id -> (goal handle, rclpy Future of its Outcome)
        self.rejected_states = 0
        self._last_feedback_ns = None
        profile = qos.data(self.qos_profile)
        lossless = self.qos_profile == 'lockstep'
        self._reference_pub = self.create_publisher(JointTrajectory, self.reference_topic,
                                                    qos.REFERENCE)
        self._state_pub = GuardedPublisher(self, self.create_publisher(
            JointTrajectoryControllerState, '~/controller_state', profile), lossless)
        for joint in self.joints:
            topic = self.state_topic.replace('{joint}', joint)
            self.create_subscription(
                ControllerState, topic, lambda msg, j=joint: self._on_state(j, msg),
                qos.fan_in(self.qos_profile))
        self.create_subscription(JointTrajectory, '~/joint_trajectory', self._on_topic,
                                 QoSProfile(depth=10))
        self.create_service(QueryTrajectoryState, '~/query_state', self._on_query)
        name = self.action_name if self.action_name.startswith('/') else \
            f'{self.get_name()}/{self.action_name}'
        self._server = ActionServer(
            self, FollowJointTrajectory, name, execute_callback=self._execute,
            goal_callback=self._on_goal, handle_accepted_callback=self._on_accepted,
            cancel_callback=self._on_cancel)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0 / self.feedback_rate, self._send_feedback, clock=steady)
        self.get_logger().info(
            f'serving {self.resolve_topic_name(name)} for {", ".join(self.joints)}: goals to '
            f'{self.resolve_topic_name(self.reference_topic)}, states from '
            f'{self.resolve_topic_name(self.state_topic.replace("{joint}", self.joints[0]))}'
            f' (...), feedback {self.feedback_rate:g} Hz'
            + (', partial goals allowed' if self.allow_partial else ''))

    # -- parameters ---------------------------------------------------------------------
    def _declare_parameters(self):
        joints = declare_checked(self, 'joints', [''], 'joints of the group, in the order '
                                 'of feedback and controller_state', read_only=True)
        self.joints = [j for j in joints if j]
        if not self.joints or len(set(self.joints)) != len(self.joints):
            raise ParameterError('parameter joints must name the group\'s joints, each once '
                                 f'(got {list(joints)})')
        self.action_name = declare_checked(
            self, 'action_name', 'follow_joint_trajectory', 'action name under the node\'s '
            'name (<node>/<action_name>, as joint_trajectory_controller; absolute if it '
            'starts with /)', read_only=True, nonempty=True)
        self.reference_topic = declare_checked(
            self, 'reference_topic', 'reference_trajectory', 'the joint controllers\' '
            'reference_topic (trajectory_msgs/JointTrajectory, transient local)',
            read_only=True, nonempty=True)
        self.state_topic = declare_checked(
            self, 'controller_state_topic', '{joint}_controller/controller_state',
            'each joint controller\'s flexarm_msgs/ControllerState, {joint} = joint name',
            read_only=True, nonempty=True)
        self.feedback_rate = declare_checked(
            self, 'feedback_rate', 20.0, 'action feedback rate (joint_trajectory_controller\'s '
            'action_monitor_rate) [Hz]', minimum=0.1, maximum=1000.0, read_only=True)
        self.qos_profile = declare_checked(
            self, 'qos_profile', 'realtime', 'QoS of the controller states in and out: '
            'lockstep (lossless) or realtime (newest samples, never blocks)',
            read_only=True, choices=list(qos.PROFILES))
        self.allow_partial = declare_checked(
            self, 'allow_partial_joints_goal', False, 'accept goals naming some of the '
            'joints (the others hold their measured position)', read_only=True)
        self.allow_nonzero_velocity_at_end = declare_checked(
            self, 'allow_nonzero_velocity_at_trajectory_end', False, 'accept trajectories '
            'whose last point has a non-zero velocity', read_only=True)
        goal_time = declare_checked(
            self, 'constraints.goal_time', 0.0, 'time after the last point allowed to reach '
            'the goal tolerance (0: unlimited) [s]', minimum=0.0, maximum=3600.0,
            read_only=True)
        stopped = declare_checked(
            self, 'constraints.stopped_velocity_tolerance', 0.01, 'goal velocity tolerance '
            'of every joint (0: not enforced) [rad/s]', minimum=0.0, maximum=1e6,
            read_only=True)
        trajectory, goal = {}, {}
        for j in self.joints:
            trajectory[j] = declare_checked(
                self, f'constraints.{j}.trajectory', 0.0, f'path position tolerance of {j} '
                '(0: not enforced) [rad]', minimum=0.0, maximum=1e6, read_only=True)
            goal[j] = declare_checked(
                self, f'constraints.{j}.goal', 0.0, f'goal position tolerance of {j} '
                '(0: not enforced) [rad]', minimum=0.0, maximum=1e6, read_only=True)
        unknown = [n for n in self._parameter_overrides if n.startswith('constraints.')
                   and n not in self._parameters]
        if unknown:
            raise ParameterError(f'parameter {unknown[0]}: unknown (constraints.<joint>.'
                                 'trajectory/goal of the joints in joints, goal_time, '
                                 'stopped_velocity_tolerance)')
        self._defaults = default_tolerances(self.joints, trajectory, goal, stopped, goal_time)

    # -- inputs -------------------------------------------------------------------------
    def _clock_ns(self):
        return self.get_clock().now().nanoseconds

    def _on_state(self, joint, msg):
        why = None
        if msg.joint_name != joint:
            why = f'a controller state of joint {msg.joint_name!r} on {joint}\'s topic'
        elif not all(math.isfinite(v) for v in (
                msg.reference, msg.reference_velocity, msg.reference_acceleration,
                msg.measured, msg.effort)):
            # A velocity may be NaN (a JointState without velocities); positions may not.
            why = f'a non-finite controller state of {joint}'
        if why is not None:
            self.rejected_states += 1
            self.get_logger().warning(f'{why}: ignored ({self.rejected_states} so far)',
                                      throttle_duration_sec=5.0)
            return
        sample = self._collector.add(joint, JointSample(
            _ns(msg.measurement_stamp), msg.reference, msg.reference_velocity,
            msg.reference_acceleration, msg.measured, msg.measured_velocity, msg.effort))
        if sample is None:
            return
        decision = self.core.update(sample)
        self._log_core()
        self._apply(decision)
        self._publish_state(sample)

    def _log_core(self):
        for line in self.core.take_log():
            self.get_logger().warning(line)

    def _apply(self, decision):
        if decision.command is not None:
            self._reference_pub.publish(goal_to_msg(decision.command))
        for outcome in decision.outcomes:
            entry = self._futures.get(outcome.goal_id)
            if entry is not None and not entry[1].done():
                entry[1].set_result(outcome)
            line = f'goal {outcome.status}: {outcome.error_string or "(canceled)"}'
            if outcome.status == 'succeeded':
                self.get_logger().info(line)
            else:
                self.get_logger().warning(line)

    def _on_topic(self, msg):
        goal = goal_from_msg(msg)
        try:
            self.core.check(goal, self._clock_ns())
        except GoalRejected as exc:
            self.get_logger().error(f'~/joint_trajectory refused: {exc}')
            return
        self._apply(self.core.replace(goal, self._clock_ns()))
        self.get_logger().info(f'~/joint_trajectory: {len(msg.points)} points sent')

    # -- the action ---------------------------------------------------------------------
    def _on_goal(self, request):
        try:
            self.core.check(goal_from_msg(request.trajectory), self._clock_ns())
        except GoalRejected as exc:
            self.get_logger().error(f'goal rejected: {exc}')
            return GoalResponse.REJECT
        self.get_logger().info('Accepted new action goal')
        return GoalResponse.ACCEPT

    def _on_accepted(self, goal_handle):
        request = goal_handle.request
        tolerances, why = goal_tolerances(
            self._defaults, self.joints, _tolerance_entries(request.path_tolerance),
            _tolerance_entries(request.goal_tolerance), _ns(request.goal_time_tolerance) * 1e-9)
        if why:
            self.get_logger().error(why)
        goal_id = bytes(goal_handle.goal_id.uuid)
        future = Future()
        decision = self.core.start(goal_from_msg(request.trajectory), self._clock_ns(),
                                   goal_id, tolerances)
        self._futures[goal_id] = (goal_handle, future)
        self._apply(decision)
        goal_handle.execute()

    async def _execute(self, goal_handle):
        goal_id = bytes(goal_handle.goal_id.uuid)
        result = FollowJointTrajectory.Result()
        # The outcome may be there already (decided before this coroutine ran).
        outcome = await self._futures[goal_id][1]
        del self._futures[goal_id]
        result.error_code = outcome.error_code
        result.error_string = outcome.error_string
        if outcome.status == 'succeeded':
            goal_handle.succeed()
        elif outcome.status == 'canceled' and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return result

    def _on_cancel(self, goal_handle):
        self.get_logger().info('Got request to cancel goal')
        self._apply(self.core.cancel(bytes(goal_handle.goal_id.uuid)))
        return CancelResponse.ACCEPT

    # -- outputs ------------------------------------------------------------------------
    def _send_feedback(self):
        current = self.core.feedback()
        entry = self._futures.get(self.core.active_goal)
        if current is None or entry is None:
            return
        sample, since_start = current
        if self._last_feedback_ns is not None and sample.stamp_ns <= self._last_feedback_ns:
            return  # nothing new: feedback stamps only increase
        self._last_feedback_ns = sample.stamp_ns
        fb = FollowJointTrajectory.Feedback()
        fb.header.stamp = time_msg(*divmod(sample.stamp_ns, 1_000_000_000))
        fb.joint_names = list(self.joints)
        self._fill(fb.desired, fb.actual, fb.error, sample, since_start)
        entry[0].publish_feedback(fb)

    def _fill(self, desired, actual, error, sample, since_start):
        sec, nsec = divmod(int(round(since_start * 1e9)), 1_000_000_000)
        for point in (desired, actual, error):
            point.time_from_start.sec, point.time_from_start.nanosec = int(sec), int(nsec)
        desired.positions = sample.desired_position.tolist()
        desired.velocities = sample.desired_velocity.tolist()
        desired.accelerations = sample.desired_acceleration.tolist()
        actual.positions = sample.actual_position.tolist()
        actual.velocities = sample.actual_velocity.tolist()
        error.positions = sample.position_error.tolist()
        error.velocities = sample.velocity_error.tolist()

    def _publish_state(self, sample):
        msg = JointTrajectoryControllerState()
        msg.header.stamp = time_msg(*divmod(sample.stamp_ns, 1_000_000_000))
        msg.joint_names = list(self.joints)
        _, since_start = self.core.feedback()
        self._fill(msg.reference, msg.feedback, msg.error, sample, since_start)
        msg.output.effort = sample.effort.tolist()
        msg.speed_scaling_factor = 1.0
        self._state_pub.publish(msg)

    def _on_query(self, request, response):
        ok, message, pos, vel, acc = self.core.query(_ns(request.time))
        if not ok:
            self.get_logger().error(f'query_state: {message}')
        response.success, response.message = ok, message
        response.name = list(self.joints)
        response.position, response.velocity = pos.tolist(), vel.tolist()
        response.acceleration = acc.tolist()
        return response


def main(args=None):
    """Serve the action until shutdown (one line and exit 2 without control_msgs)."""
    if FollowJointTrajectory is None:
        print(f'[FATAL] [trajectory_action]: {CONTROL_MSGS_MISSING}', file=sys.stderr)
        return 2
    return run_node(TrajectoryActionNode, 'trajectory_action', args)


if __name__ == '__main__':
    sys.exit(main())
