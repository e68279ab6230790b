"""Node behaviour in-process: parameter validation, bad input, the command watchdog."""

import math
import subprocess
import sys
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from conftest import unique_domain_id
from flexarm_control.nodes.joint_controller import JointControllerNode
from flexarm_control.nodes.trajectory_publisher import TrajectoryPublisherNode
from flexarm_control.ros_interface import qos
from flexarm_control.ros_interface.parameters import ParameterError
from flexarm_msgs.msg import JointCommand
from flexarm_plants.nodes.plant_simulator import PlantSimulatorNode
from sensor_msgs.msg import JointState


@pytest.fixture
def context():
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=unique_domain_id())
    yield ctx
    rclpy.try_shutdown(context=ctx)


def test_negative_gain_refused_at_startup(context):
    with pytest.raises(ParameterError, match='gains.position_kp'):
        JointControllerNode(context=context, parameter_overrides=[
            Parameter('gains.position_kp', value=-1.0)])


def test_zero_sample_time_refused_at_startup(context):
    with pytest.raises(ParameterError, match='sample_time'):
        JointControllerNode(context=context, parameter_overrides=[
            Parameter('sample_time', value=0.0)])
    with pytest.raises(ParameterError, match='sample_time'):
        PlantSimulatorNode(context=context, parameter_overrides=[
            Parameter('sample_time', value=0.0)])


def test_bad_plant_parameter_refused_with_name(context):
    with pytest.raises(ParameterError, match='inertia'):
        PlantSimulatorNode(context=context, parameter_overrides=[
            Parameter('rig.inertia', value=[-0.2, 0.08])])


def test_set_parameters_refuses_bad_and_applies_good(context):
    node = JointControllerNode(context=context)
    try:
        bad = node.set_parameters([Parameter('gains.velocity_ki', value=-5.0)])[0]
        assert not bad.successful and 'gains.velocity_ki' in bad.reason
        also_bad = node.set_parameters([Parameter('sample_time', value=0.0)])[0]
        assert not also_bad.successful and 'sample_time' in also_bad.reason
        assert node.law.gains.velocity_ki != -5.0
        good = node.set_parameters([Parameter('gains.velocity_ki', value=321.0)])[0]
        assert good.successful
        assert node.law.gains.velocity_ki == 321.0
    finally:
        node.destroy_node()


def test_negative_gain_refused_by_the_executable():
    # Start-up refusal as a user sees it: non-zero exit, the parameter named on stderr.
    proc = subprocess.run(
        [sys.executable, '-m', 'flexarm_control.nodes.joint_controller', '--ros-args',
         '-p', 'gains.position_kp:=-1.0'], capture_output=True, text=True, timeout=60,
        env={**__import__('os').environ, 'ROS_DOMAIN_ID': str(unique_domain_id())})
    assert proc.returncode != 0
    assert 'gains.position_kp' in proc.stderr + proc.stdout


def _spin_until(executor, predicate, timeout=10.0):
    end = time.monotonic() + timeout
    while not predicate() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
    return predicate()


def test_nan_measurement_rejected_and_counted_never_commanded(context):
    ctrl = JointControllerNode(context=context, parameter_overrides=[
        Parameter('hold_without_reference', value=True)])
    helper = rclpy.create_node('helper', context=context)
    commands = []
    helper.create_subscription(JointCommand, '/joint_commands', commands.append,
                               qos.LOCKSTEP_DATA)
    pub = helper.create_publisher(JointState, '/joint_states', qos.LOCKSTEP_DATA)
    ex = SingleThreadedExecutor(context=context)
    ex.add_node(ctrl)
    ex.add_node(helper)
    try:
        assert _spin_until(ex, lambda: pub.get_subscription_count() > 0)
        for k, value in enumerate([0.0, math.nan, 0.001]):
            msg = JointState(name=['joint1', 'joint2'], position=[value, 0.0],
                             velocity=[0.0, 0.0], effort=[0.0, 0.0])
            msg.header.stamp.nanosec = (k + 1) * 1_000_000
            pub.publish(msg)
        malformed = JointState(name=['joint1'], position=[0.0, 1.0])
        malformed.header.stamp.nanosec = 9_000_000
        pub.publish(malformed)
        assert _spin_until(ex, lambda: len(commands) >= 2 and ctrl.rejected >= 2)
        _spin_until(ex, lambda: False, timeout=0.2)
        assert ctrl.rejected == 2
        assert [c.measurement_stamp.nanosec for c in commands] == [1_000_000, 3_000_000]
        assert all(math.isfinite(c.effort) for c in commands)
    finally:
        ex.shutdown()
        ctrl.destroy_node()
        helper.destroy_node()


def test_missing_controller_gets_zero_effort_and_others_go_on(context):
    # Only joint1 has a controller: joint2's drive gets zero effort each sample (watchdog)
    # while joint1 is controlled every sample.
    sim = PlantSimulatorNode(context=context, parameter_overrides=[
        Parameter('duration', value=0.02), Parameter('command_timeout', value=0.02),
        Parameter('startup_timeout', value=0.5), Parameter('wait_for_subscribers', value=1),
        Parameter('initial_position', value=[-0.4, 1.2])])
    ctrl = JointControllerNode(context=context)
    traj = TrajectoryPublisherNode(context=context, parameter_overrides=[
        Parameter('trajectory', value='circle')])
    ex = SingleThreadedExecutor(context=context)
    for n in (sim, ctrl, traj):
        ex.add_node(n)
    try:
        assert _spin_until(ex, lambda: sim.done, timeout=30.0)
        assert sim.published == 21
        assert sim.missed[0] == 0
        # Sample 0 waits startup_timeout only while joint1 is missing too; joint2 misses all.
        assert sim.missed[1] == 21
        assert sim.plant.applied_torque[1] == 0.0
        assert sim.plant.applied_torque[0] != 0.0
    finally:
        ex.shutdown()
        for n in (sim, ctrl, traj):
            n.destroy_node()


@pytest.mark.parametrize('sig', ['SIGINT', 'SIGTERM'])
def test_recorder_closes_bag_cleanly_on_signal(tmp_path, sig):
    import os
    import signal
    from flexarm_control.evaluation.bag_reader import count_messages
    bag = tmp_path / 'bag'
    proc = subprocess.Popen(
        [sys.executable, '-m', 'flexarm_control.nodes.bag_recorder', '--ros-args',
         '-p', f'bag_path:={bag}'], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True, env={**os.environ, 'ROS_DOMAIN_ID': str(unique_domain_id())})
    try:
        end = time.monotonic() + 30.0
        while not (bag / 'metadata.yaml').exists() and not list(bag.glob('*.mcap')) \
                and time.monotonic() < end:
            time.sleep(0.05)
        time.sleep(0.5)
        proc.send_signal(getattr(signal, sig))
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    assert (bag / 'metadata.yaml').exists()
    assert count_messages(str(bag)) == {'/joint_states': 0}
    assert 'closed' in out
