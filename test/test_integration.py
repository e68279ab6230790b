"""
Joint controllers as a robot stack uses them, through real node processes.

Every command interface end to end, every torque source, the lifecycle and the
diagnostics levels.
"""

import math
import os
import sys
import time

import numpy as np
from numpy.testing import assert_allclose
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

from captured_process import CapturedProcess
from conftest import unique_domain_id
from flexarm_control.ros_interface import qos
from flexarm_control.ros_interface.diagnostics import ERROR, OK, WARN


# -- command interfaces end to end ----------------------------------------------------------
@pytest.mark.parametrize('path', ['mux', 'float64_multi_array', 'float64'])
def test_every_command_path_gives_the_plain_loop_samples(tmp_path, path):
    # The ros2_control paths (Float64MultiArray through the mux to a group controller, or
    # unstamped per joint to forward controllers) deliver the same efforts as the
    # stamped JointCommand: lockstep samples equal the plain loop's.
    from flexarm_control.evaluation.recording import read_recording
    from flexarm_control.experiments import flywheel
    from flexarm_control.experiments.ros_run import run_through_ros
    from flexarm_control.experiments.runner import run_plain_loop
    e = flywheel.make_experiment('pid', 'point_to_point', True, settle_time=0.2)
    bag = run_through_ros(e, str(tmp_path), domain_id=unique_domain_id(), timeout=300,
                          verbose=False, layout='controllers', command_path=path,
                          controller_state=False)
    ros, plain = read_recording(bag), run_plain_loop(e)
    assert ros.samples == plain.samples
    assert_allclose(ros.position, plain.position, rtol=0, atol=1e-9)
    assert_allclose(ros.true_position, plain.true_position, rtol=0, atol=1e-9)


# -- one controller process and a test node around it ------------------------------------------
class ControllerProcess(CapturedProcess):
    """A joint_controller process, with a test node publishing to it and listening."""

    def __init__(self, domain, params, name='ctrl',
                 module='flexarm_control.nodes.joint_controller'):
        self.name = name
        settings = [a for k, v in params.items() for a in ('-p', f'{k}:={v}')]
        cmd = [sys.executable, '-m', module, '--ros-args',
               '-r', f'__node:={name}'] + settings
        super().__init__(cmd, {**os.environ, 'ROS_DOMAIN_ID': str(domain)})
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node('tester', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin(self, predicate, timeout=30.0):
        # A generous bound that only a hung process reaches: the condition is what is
        # asserted, not the time it takes.
        end = time.monotonic() + timeout
        while not predicate() and time.monotonic() < end:
            assert self.proc.poll() is None, ''.join(self.lines)
            self.executor.spin_once(timeout_sec=0.01)
        return predicate()

    def settle(self, seconds=0.3):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.stop(30)


@pytest.fixture
def controller(request):
    made = []

    def make(params, name='ctrl', module='flexarm_control.nodes.joint_controller'):
        c = ControllerProcess(unique_domain_id(), params, name, module)
        made.append(c)
        return c
    yield make
    for c in made:
        c.close()


def _joint_state(k, position, effort=None, name='arm'):
    from sensor_msgs.msg import JointState
    msg = JointState(name=[name], position=[position], velocity=[0.0],
                     effort=[] if effort is None else [effort])
    msg.header.stamp.nanosec = (k + 1) * 1_000_000
    return msg


def _tip_estimates(states):
    return [dict(zip(s.internal_names, s.internal_values))['theta_tip_estimate']
            for s in states]


@pytest.mark.parametrize('source', ['coupling_torque', 'joint_state_effort', 'wrench',
                                    'float64'])
def test_every_torque_source_reaches_the_law(controller, source):
    # The GPI reconstructs the tip from the motor angle and the joint torque:
    # theta_tip = theta_m - torque / c. Each source's torque must arrive as that torque.
    from flexarm_msgs.msg import ControllerState, CouplingTorque
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64
    params = {'joint_name': 'arm', 'controller_type': 'two_stage_gpi',
              'hold_without_reference': 'true', 'torque_source': source,
              'torque_topic': {'coupling_torque': 'coupling_torque',
                               'wrench': 'ft_sensor', 'float64': 'joint_torque',
                               'joint_state_effort': 'unused'}[source],
              'torque_axis': 'torque.y', 'torque_sign': -1.0, 'torque_scale': 2.0}
    c = controller(params)
    states = []
    c.node.create_subscription(ControllerState, '/ctrl/controller_state', states.append,
                               qos.LOCKSTEP_DATA)
    js = c.node.create_publisher(JointState, 'joint_states', qos.LOCKSTEP_DATA)
    kind = {'coupling_torque': CouplingTorque, 'wrench': WrenchStamped,
            'float64': Float64}.get(source)
    torque_pub = None if kind is None else c.node.create_publisher(
        kind, params['torque_topic'], qos.LOCKSTEP_DATA)
    assert c.spin(lambda: js.get_subscription_count() > 0 and (
        torque_pub is None or torque_pub.get_subscription_count() > 0))
    from flexarm_control.controllers import CONTROLLER_TYPES
    stiffness = CONTROLLER_TYPES['two_stage_gpi'][1]().stiffness
    stamp = iter(range(1000))

    def publish(reading):
        k = next(stamp)
        if source == 'coupling_torque':
            msg = CouplingTorque(joint_names=['arm'], torque=[reading])
            msg.header.stamp.nanosec = (k + 1) * 1_000_000
            torque_pub.publish(msg)
        elif source == 'wrench':
            msg = WrenchStamped()
            msg.header.stamp.nanosec = (k + 1) * 1_000_000
            msg.wrench.torque.y = reading
            torque_pub.publish(msg)
        elif source == 'float64':
            torque_pub.publish(Float64(data=reading))
        effort = reading if source == 'joint_state_effort' else None
        js.publish(_joint_state(k, 0.0, effort))
    # A writer matched is not yet its reader matched (a reader drops what comes from a
    # writer it does not know yet): zero readings until the law answers, so every
    # endpoint of the three topics has matched both ways.
    for _ in range(100):
        publish(0.0)
        if c.spin(lambda: states, timeout=0.3):
            break
    c.settle(0.5)
    states.clear()
    for reading in [0.2, -0.4, 0.1]:
        # Every reading is scaled by torque_sign * torque_scale = -2 on its way to the law.
        expected = 2.0 * reading / stiffness
        # Stamped sources pair by stamp (exact); the unstamped one is the latest value,
        # which may reach the controller after a measurement or two: measure until the law
        # has used it.
        publish(reading)
        if source == 'float64':
            for _ in range(100):
                if c.spin(lambda: states and _tip_estimates(states)[-1] == pytest.approx(
                        expected), timeout=0.3):
                    break
                js.publish(_joint_state(next(stamp), 0.0))
        assert c.spin(lambda: states), ''.join(c.lines)
        assert _tip_estimates(states)[-1] == pytest.approx(expected, rel=1e-12)
        states.clear()


def test_lifecycle_configure_activate_deactivate(controller):
    from flexarm_msgs.msg import JointCommand
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState
    from sensor_msgs.msg import JointState
    c = controller({'joint_name': 'arm', 'autostart': 'false',
                    'hold_without_reference': 'true'})
    commands = []
    command_sub = c.node.create_subscription(JointCommand, 'joint_commands', commands.append,
                                             qos.LOCKSTEP_DATA)
    js = c.node.create_publisher(JointState, 'joint_states', qos.LOCKSTEP_DATA)
    change = c.node.create_client(ChangeState, '/ctrl/change_state')
    get = c.node.create_client(GetState, '/ctrl/get_state')

    def state():
        future = get.call_async(GetState.Request())
        assert c.spin(future.done)
        return future.result().current_state.label

    def transition(tid):
        future = change.call_async(ChangeState.Request(transition=Transition(id=tid)))
        assert c.spin(future.done)
        return future.result().success

    assert c.spin(lambda: get.service_is_ready() and change.service_is_ready())
    assert state() == 'unconfigured'
    assert transition(Transition.TRANSITION_CONFIGURE) and state() == 'inactive'
    # Configured: the interfaces exist (and are matched before anything is sent).
    assert c.spin(lambda: js.get_subscription_count() > 0
                  and command_sub.get_publisher_count() > 0)
    js.publish(_joint_state(0, 0.1))
    c.settle()
    assert commands == []  # inactive: configured but not answering
    assert transition(Transition.TRANSITION_ACTIVATE) and state() == 'active'
    for k in range(1, 4):
        js.publish(_joint_state(k, 0.1))
        assert c.spin(lambda: len(commands) == k)
    assert transition(Transition.TRANSITION_DEACTIVATE) and state() == 'inactive'
    assert c.spin(lambda: len(commands) == 4)
    assert commands[-1].effort == 0.0  # one zero command on deactivation
    for k in range(4, 7):
        js.publish(_joint_state(k, 0.1))
    c.settle(0.5)
    assert len(commands) == 4  # and nothing after it
    assert transition(Transition.TRANSITION_CLEANUP) and state() == 'unconfigured'
    assert transition(Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
    assert state() == 'finalized'


def test_diagnostics_levels(controller):
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    c = controller({'joint_name': 'arm', 'hold_without_reference': 'true',
                    'qos_profile': 'realtime', 'measurement_timeout': 0.2,
                    'diagnostics_period': 0.2})
    reports = []
    c.node.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda m: reports.extend(s for s in m.status if s.name == 'ctrl: control'), 10)
    js = c.node.create_publisher(JointState, 'joint_states', qos.REALTIME_DATA)
    assert c.spin(lambda: js.get_subscription_count() > 0 and reports)

    def level_after(action, wanted):
        action()
        return c.spin(lambda: reports and ord(reports[-1].level) == wanted)

    def streaming_until(wanted, nan_every=0):
        # Measurements keep coming while waiting (a stream, as from a robot, at 200 Hz): a
        # burst would stall again after measurement_timeout, before a report could say OK;
        # a flood as fast as this process can publish would starve the controller's own
        # timers on a loaded machine (seen with the suite beside another).
        last = [0.0]

        def publish():
            if time.monotonic() - last[0] < 0.005:
                return
            last[0] = time.monotonic()
            i = next(k)
            bad = nan_every and i % nan_every == 0
            js.publish(_joint_state(i, math.nan if bad else 0.0))
        return c.spin(lambda: publish() or (reports and ord(reports[-1].level) == wanted))

    k = iter(range(10 ** 6))
    # Healthy measurements: OK.
    assert streaming_until(OK)
    # NaN measurements among good ones: WARN (rejected, never commanded).
    assert streaming_until(WARN, nan_every=3)
    # Only NaN measurements: as silence, ERROR and zero effort sent.
    assert streaming_until(ERROR, nan_every=1)
    assert 'no measurements' in reports[-1].message
    assert streaming_until(OK)
    # Measurements stop (real time): ERROR, zero effort sent.
    assert level_after(lambda: None, ERROR)
    assert 'no measurements' in reports[-1].message
    # They return: OK again.
    assert streaming_until(OK)
    values = {kv.key: kv.value for kv in reports[-1].values}
    assert int(values['rejected inputs']) > 1


def test_simulator_diagnostics_report_each_drive_and_rejected_commands(controller):
    # The simulator in real time (100 Hz, a watchdog of 50 samples) with only joint1 driven:
    # joint1's drive is OK, joint2's is ERROR (the watchdog applies zero effort), a
    # malformed command makes the simulation status WARN (or worse) naming it.
    from diagnostic_msgs.msg import DiagnosticArray
    from flexarm_msgs.msg import JointCommand
    from sensor_msgs.msg import JointState
    sim = controller({'plant': 'flywheel_rig', 'mode': 'realtime', 'sample_time': 0.01,
                      'realtime_timeout_samples': 50, 'diagnostics_period': 0.2,
                      'exit_when_done': 'false'},
                     name='sim', module='flexarm_plants.nodes.plant_simulator')
    latest = {}
    sim.node.create_subscription(
        DiagnosticArray, '/diagnostics',
        lambda m: latest.update({s.name: s for s in m.status}), 10)
    cmd = sim.node.create_publisher(JointCommand, 'joint_commands', qos.REALTIME_FAN_IN)

    def answer(msg):
        cmd.publish(JointCommand(joint_name='joint1', effort=0.0,
                                 measurement_stamp=msg.header.stamp))
    sim.node.create_subscription(JointState, 'joint_states', answer, qos.REALTIME_DATA)

    def level(name):
        return ord(latest[name].level) if name in latest else None
    assert sim.spin(lambda: level('sim: drive joint1') == OK
                    and level('sim: drive joint2') == ERROR)
    assert 'watchdog' in latest['sim: drive joint2'].message
    values = {kv.key: kv.value for kv in latest['sim: drive joint2'].values}
    assert int(values['watchdog zero effort']) > 0
    if os.path.exists('/proc/stat'):  # Linux: the hypervisor's steal in the period
        assert sim.spin(lambda: 'hypervisor steal [ms]' in {
            kv.key for kv in latest['sim: simulation'].values})
    bad = sim.node.create_publisher(JointCommand, 'joint_commands', qos.REALTIME_FAN_IN)
    assert sim.spin(lambda: [bad.publish(JointCommand(joint_name='no_such_joint'))]
                    and level('sim: simulation') in (WARN, ERROR)
                    and 'rejected' in latest['sim: simulation'].message)


def _realtime_arm(controller, measurement_timeout):
    """
    Start a real-time controller of joint ``arm`` holding still, wired to the test node.

    Returns the controller, the list its commands arrive in and a JointState publisher it
    is subscribed to.
    """
    from flexarm_msgs.msg import JointCommand
    from sensor_msgs.msg import JointState
    c = controller({'joint_name': 'arm', 'hold_without_reference': 'true',
                    'qos_profile': 'realtime', 'measurement_timeout': measurement_timeout})
    commands = []
    c.node.create_subscription(JointCommand, 'joint_commands', commands.append,
                               qos.REALTIME_FAN_IN)
    js = c.node.create_publisher(JointState, 'joint_states', qos.REALTIME_DATA)
    assert c.spin(lambda: js.get_subscription_count() > 0)
    return c, commands, js


def test_refused_measurements_never_become_a_command(controller):
    # Only refused measurements (NaN), then silence: nothing was ever commanded, so the
    # watchdog has nothing to retract; the node neither commands nor dies.
    c, commands, js = _realtime_arm(controller, measurement_timeout=0.1)
    js.publish(_joint_state(7, math.nan))
    assert c.spin(lambda: any('rejected' in line for line in c.lines))
    c.settle(0.5)
    assert c.proc.poll() is None and commands == []


def test_measurement_timeout_sends_zero_once_and_the_law_restarts(controller):
    c, commands, js = _realtime_arm(controller, measurement_timeout=0.2)
    js.publish(_joint_state(0, 0.0))
    assert c.spin(lambda: len(commands) == 1)
    js.publish(_joint_state(1, -0.5))  # an error: a non-zero command
    assert c.spin(lambda: len(commands) == 2) and commands[1].effort != 0.0
    assert c.spin(lambda: len(commands) == 3)  # silence: the safe command
    assert commands[2].effort == 0.0
    assert commands[2].measurement_stamp == commands[1].measurement_stamp
    c.settle(0.6)
    assert len(commands) == 3  # once
    js.publish(_joint_state(50, -0.5))
    assert c.spin(lambda: len(commands) == 4) and math.isfinite(commands[3].effort)
    # The log line comes through a pipe, maybe after the command: wait for it.
    assert c.spin(lambda: any('the law restarts' in line for line in c.lines))
    assert np.isfinite([m.effort for m in commands]).all()
