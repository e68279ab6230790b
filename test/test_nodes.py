"""Node behaviour in-process: parameter validation, bad input, the command watchdog."""

import contextlib
import math
import subprocess
import sys
import time

import pytest
from rclpy.parameter import Parameter

from conftest import unique_domain_id
from node_graph import beside_helper, joint_states_to_commands, spin_until, spinning
from flexarm_control.nodes.joint_controller import JointControllerNode
from flexarm_control.nodes.trajectory_publisher import TrajectoryPublisherNode
from flexarm_control.ros_interface import qos
from flexarm_control.ros_interface.parameters import ParameterError
from flexarm_plants.nodes.plant_simulator import PlantSimulatorNode
from sensor_msgs.msg import JointState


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


def test_nan_measurement_rejected_and_counted_never_commanded(context):
    ctrl = JointControllerNode(context=context, parameter_overrides=[
        Parameter('hold_without_reference', value=True)])
    with joint_states_to_commands(context, ctrl) as (ex, pub, commands):
        for k, value in enumerate([0.0, math.nan, 0.001]):
            msg = JointState(name=['joint1', 'joint2'], position=[value, 0.0],
                             velocity=[0.0, 0.0], effort=[0.0, 0.0])
            msg.header.stamp.nanosec = (k + 1) * 1_000_000
            pub.publish(msg)
        malformed = JointState(name=['joint1'], position=[0.0, 1.0])
        malformed.header.stamp.nanosec = 9_000_000
        pub.publish(malformed)
        assert spin_until(ex, lambda: len(commands) >= 2 and ctrl.rejected >= 2)
        spin_until(ex, lambda: False, timeout=0.2)
        assert ctrl.rejected == 2
        assert [c.measurement_stamp.nanosec for c in commands] == [1_000_000, 3_000_000]
        assert all(math.isfinite(c.effort) for c in commands)


def test_missing_controller_gets_zero_effort_and_others_go_on(context):
    # Only joint1 has a controller: joint2's drive gets zero effort each sample (watchdog)
    # while joint1 is controlled every sample. joint2 is declared dead after the first
    # sample it misses (startup_timeout), so the others are never made to wait for it
    # again; the timeouts are far above any answer time, so load cannot make joint1 miss.
    sim = PlantSimulatorNode(context=context, parameter_overrides=[
        Parameter('duration', value=0.02), Parameter('command_timeout', value=30.0),
        Parameter('startup_timeout', value=5.0), Parameter('dead_after_missed', value=1),
        Parameter('wait_for_subscribers', value=1),
        Parameter('initial_position', value=[-0.4, 1.2])])
    ctrl = JointControllerNode(context=context)
    traj = TrajectoryPublisherNode(context=context, parameter_overrides=[
        Parameter('trajectory', value='circle')])
    with spinning(context, sim, ctrl, traj) as ex:
        assert spin_until(ex, lambda: sim.done, timeout=30.0)
        assert sim.published == 21
        assert sim.missed[0] == 0
        # Sample 0 waits startup_timeout only while joint1 is missing too; joint2 misses all.
        assert sim.missed[1] == 21
        assert sim.plant.applied_torque[1] == 0.0
        assert sim.plant.applied_torque[0] != 0.0


def test_the_simulator_starts_only_once_its_command_input_has_its_writers(context):
    # Subscribers of /joint_states are there from the start; the one command writer it is
    # told to wait for comes later: nothing is published before it has matched.
    from flexarm_msgs.msg import JointCommand
    sim = PlantSimulatorNode(context=context, parameter_overrides=[
        Parameter('duration', value=0.01), Parameter('wait_for_subscribers', value=1),
        Parameter('wait_for_command_publishers', value=1)])
    with beside_helper(context, sim) as (ex, helper):
        states = []
        helper.create_subscription(JointState, 'joint_states', states.append,
                                   qos.data('lockstep'))
        spin_until(ex, lambda: False, timeout=1.0)
        assert not sim._started and states == []
        helper.create_publisher(JointCommand, 'joint_commands', qos.data('lockstep'))
        assert spin_until(ex, lambda: sim._started and states, timeout=30.0)


def test_a_controller_holds_its_commands_until_its_readers_have_matched(context):
    # The writer's half of the start-up handshake (the reader's half above): commands
    # answered before the command topic has its two readers are held, then sent in order.
    from flexarm_msgs.msg import JointCommand
    ctrl = JointControllerNode(context=context, parameter_overrides=[
        Parameter('hold_without_reference', value=True),
        Parameter('wait_for_subscribers', value=2)])
    with beside_helper(context, ctrl) as (ex, helper):
        first, second = [], []
        helper.create_subscription(JointCommand, 'joint_commands', first.append,
                                   qos.data('lockstep'))
        js_pub = helper.create_publisher(JointState, 'joint_states', qos.data('lockstep'))
        assert spin_until(ex, lambda: js_pub.get_subscription_count() > 0)
        for k in (1, 2, 3):
            msg = JointState(name=['joint1'], position=[0.1 * k], velocity=[0.0],
                             effort=[0.0])
            msg.header.stamp.sec = k
            js_pub.publish(msg)
        assert spin_until(ex, lambda: ctrl.answered == 3, timeout=30.0)
        assert not spin_until(ex, lambda: first, timeout=0.3)
        assert ctrl._output.publisher.holding == 3
        helper.create_subscription(JointCommand, 'joint_commands', second.append,
                                   qos.data('lockstep'))
        assert spin_until(ex, lambda: len(first) == 3 and len(second) == 3, timeout=30.0)
        assert [m.measurement_stamp.sec for m in first] == [1, 2, 3]
        assert [m.measurement_stamp.sec for m in second] == [1, 2, 3]


@pytest.mark.parametrize('sig', ['SIGINT', 'SIGTERM'])
def test_recorder_closes_bag_cleanly_on_signal(tmp_path, sig):
    import os
    import signal
    from flexarm_control.evaluation.recording import count_messages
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


def _gpi_node(context, sync):
    return JointControllerNode(context=context, parameter_overrides=[
        Parameter('joint_name', value='arm'), Parameter('controller_type', value='two_stage_gpi'),
        Parameter('hold_without_reference', value=True),
        Parameter('coupling_torque_sync', value=sync)])


@contextlib.contextmanager
def _gpi_graph(context, sync):
    """Yield the GPI controller, the executor, the JointState and torque publishers, states."""
    from flexarm_msgs.msg import ControllerState, CouplingTorque
    ctrl = _gpi_node(context, sync)
    with beside_helper(context, ctrl) as (ex, helper):
        states = []
        helper.create_subscription(ControllerState, '/joint_controller/controller_state',
                                   states.append, qos.LOCKSTEP_DATA)
        js_pub = helper.create_publisher(JointState, '/joint_states', qos.LOCKSTEP_DATA)
        ct_pub = helper.create_publisher(CouplingTorque, '/coupling_torque',
                                         qos.LOCKSTEP_DATA)
        assert spin_until(ex, lambda: js_pub.get_subscription_count() > 0
                          and ct_pub.get_subscription_count() > 0)
        yield ctrl, ex, js_pub, ct_pub, states


def _arm_state(k):
    msg = JointState(name=['arm'], position=[0.0])
    msg.header.stamp.nanosec = (k + 1) * 1_000_000
    return msg


def _torque(k, value):
    from flexarm_msgs.msg import CouplingTorque
    msg = CouplingTorque(joint_names=['arm'], torque=[value])
    msg.header.stamp.nanosec = (k + 1) * 1_000_000
    return msg


def test_coupling_torque_paired_by_stamp_and_nan_rejected(context):
    # exact: a JointState waits for the strain-gauge sample of its own stamp, whichever
    # arrives first; a NaN torque is rejected and counted, never commanded.
    with _gpi_graph(context, 'exact') as (ctrl, ex, js_pub, ct_pub, states):
        # One sample at a time, as the lockstep simulator sends them.
        js_pub.publish(_arm_state(0))          # the state first: it waits for its torque
        assert not spin_until(ex, lambda: states, timeout=0.3)
        ct_pub.publish(_torque(0, 0.2))
        assert spin_until(ex, lambda: len(states) == 1)
        ct_pub.publish(_torque(1, 0.5))        # the torque first: answered on arrival
        spin_until(ex, lambda: False, timeout=0.1)
        js_pub.publish(_arm_state(1))
        assert spin_until(ex, lambda: len(states) == 2)
        ct_pub.publish(_torque(2, math.nan))
        spin_until(ex, lambda: False, timeout=0.1)
        js_pub.publish(_arm_state(2))
        assert spin_until(ex, lambda: ctrl.rejected == 1)
        spin_until(ex, lambda: False, timeout=0.2)
        assert [s.measurement_stamp.nanosec for s in states] == [1_000_000, 2_000_000]
        tips = [dict(zip(s.internal_names, s.internal_values))['theta_tip_estimate']
                for s in states]
        # The law saw each sample's own torque: reconstructed tip = theta_m - Gamma/c.
        c = ctrl.law.gains.stiffness
        assert tips == pytest.approx([-0.2 / c, -0.5 / c], rel=1e-12)
        assert all(math.isfinite(s.effort) for s in states)


def test_coupling_torque_latest_uses_the_newest_sample(context):
    # latest (a strain gauge on its own clock): no waiting; before any torque the sample
    # is rejected (the law refuses NaN), afterwards the newest torque is used.
    with _gpi_graph(context, 'latest') as (ctrl, ex, js_pub, ct_pub, states):
        js_pub.publish(_arm_state(0))
        assert spin_until(ex, lambda: ctrl.rejected == 1)
        ct_pub.publish(_torque(7, 0.3))  # any stamp
        spin_until(ex, lambda: False, timeout=0.1)
        js_pub.publish(_arm_state(1))
        assert spin_until(ex, lambda: len(states) == 1)
        tip = dict(zip(states[0].internal_names, states[0].internal_values))
        assert tip['theta_tip_estimate'] == pytest.approx(-0.3 / ctrl.law.gains.stiffness,
                                                          rel=1e-12)


def test_integer_accepted_for_a_double_at_startup_and_at_run_time(context):
    # ROS users write kp:=20; rclpy alone refuses an integer for a double parameter.
    node = JointControllerNode(context=context, parameter_overrides=[
        Parameter('gains.position_kp', value=20)])
    try:
        assert node.law.gains.position_kp == 20.0
        assert isinstance(node.get_parameter('gains.position_kp').value, float)
        result = node.set_parameters([Parameter('gains.position_kp', value=35)])[0]
        assert result.successful, result.reason
        assert node.law.gains.position_kp == 35.0
    finally:
        node.destroy_node()


def test_empty_joint_name_and_unknown_gain_refused(context):
    with pytest.raises(ParameterError, match='joint_name must not be empty'):
        JointControllerNode(context=context, parameter_overrides=[
            Parameter('joint_name', value='')])
    with pytest.raises(ParameterError, match='gains.fooo is not a parameter'):
        JointControllerNode(context=context, parameter_overrides=[
            Parameter('gains.fooo', value=1.0)])
    node = JointControllerNode(context=context)
    try:
        result = node.set_parameters([Parameter('command_topic', value='')])[0]
        assert not result.successful and 'command_topic' in result.reason
    finally:
        node.destroy_node()
