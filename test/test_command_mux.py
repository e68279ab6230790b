"""command_mux: one group command per stamp in the group's order; missing joints stop."""

import contextlib
import math
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from conftest import unique_domain_id
from flexarm_control.nodes.command_mux import CommandMuxNode
from flexarm_control.ros_interface import qos
from flexarm_control.ros_interface.diagnostics import ERROR, OK, WARN
from flexarm_control.ros_interface.parameters import ParameterError
from flexarm_msgs.msg import JointCommand
from std_msgs.msg import Float64MultiArray


@contextlib.contextmanager
def mux_rig(profile='realtime', **params):
    """Yield (mux, got, send, spin, helper): a mux between a helper's publisher and reader."""
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=unique_domain_id())
    overrides = {'joints': ['wrist', 'shoulder', 'elbow'], 'timeout': 0.2,
                 'diagnostics_period': 0.0, 'qos_profile': profile, **params}
    mux = CommandMuxNode(context=ctx, parameter_overrides=[
        Parameter(k, value=v) for k, v in overrides.items()])
    helper = rclpy.create_node('helper', context=ctx)
    got = []
    helper.create_subscription(Float64MultiArray, 'effort_controller/commands',
                               lambda m: got.append(list(m.data)), qos.fan_in(profile))
    pub = helper.create_publisher(JointCommand, 'joint_commands', qos.fan_in(profile))
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(mux)
    ex.add_node(helper)

    def spin(predicate, timeout=10.0):
        end = time.monotonic() + timeout
        while not predicate() and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
        return predicate()

    def send(joint, effort, k):
        msg = JointCommand(joint_name=joint, effort=effort)
        msg.measurement_stamp.nanosec = k * 1_000_000
        pub.publish(msg)

    assert spin(lambda: pub.get_subscription_count() and
                mux._pub.get_subscription_count())
    try:
        yield mux, got, send, spin, helper
    finally:
        ex.shutdown()
        mux.destroy_node()
        helper.destroy_node()
        rclpy.try_shutdown(context=ctx)


@pytest.fixture
def rig():
    with mux_rig() as (mux, got, send, spin, _):
        yield mux, got, send, spin


def send_all(send, k, efforts):
    for joint, e in zip(('wrist', 'shoulder', 'elbow'), efforts):
        send(joint, e, k)


@pytest.mark.parametrize('profile', ['lockstep', 'realtime'])
def test_arrays_wait_until_the_output_has_matched_its_readers(profile):
    # Writer-side start-up handshake: the mux's writer can learn of a reader after that
    # reader has matched the mux, and an array sent then would be lost. Held until the
    # second reader is there: every array in lockstep, the newest only in real time.
    with mux_rig(profile, wait_for_subscribers=2, timeout=30.0) as (mux, got, send, spin,
                                                                    helper):
        send_all(send, 1, (1.0, 2.0, 3.0))
        send_all(send, 2, (4.0, 5.0, 6.0))
        assert spin(lambda: mux.published == 2)
        assert not spin(lambda: got, timeout=0.2)
        assert mux._pub.holding == (2 if profile == 'lockstep' else 1)
        second = []
        helper.create_subscription(Float64MultiArray, 'effort_controller/commands',
                                   lambda m: second.append(list(m.data)),
                                   qos.fan_in(profile))
        want = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]] if profile == 'lockstep' else [
            [4.0, 5.0, 6.0]]
        assert spin(lambda: len(got) == len(want) and len(second) == len(want))
        assert got == want and second == want
        assert mux._pub.holding == 0 and mux._pub.held == 2
        # Open from now on: the next array goes straight out.
        send_all(send, 3, (7.0, 8.0, 9.0))
        assert spin(lambda: len(second) == len(want) + 1) and second[-1] == [7.0, 8.0, 9.0]


def test_group_order_and_one_array_per_stamp(rig):
    mux, got, send, spin = rig
    send('elbow', 3.0, 1)
    send('wrist', 1.0, 1)
    assert not spin(lambda: got, timeout=0.05)  # shoulder still missing
    send('shoulder', 2.0, 1)
    assert spin(lambda: got)
    assert got == [[1.0, 2.0, 3.0]]  # the group's order, not the arrival order
    assert mux._report().level == OK


def test_missing_joint_gets_zero_once_a_newer_stamp_is_complete(rig):
    mux, got, send, spin = rig
    send('wrist', 1.0, 1)
    send('elbow', 3.0, 1)  # shoulder never answers stamp 1
    for j, e in (('wrist', 4.0), ('shoulder', 5.0), ('elbow', 6.0)):
        send(j, e, 2)
    assert spin(lambda: len(got) == 2)
    assert got == [[1.0, 0.0, 3.0], [4.0, 5.0, 6.0]]
    assert mux.missing == [0, 1, 0]
    report = mux._report()
    assert report.level == WARN and 'shoulder' in report.message
    # A late shoulder command for a published stamp is dropped, never sent.
    send('shoulder', 9.0, 1)
    assert spin(lambda: mux.late == 1)
    assert all(9.0 not in g for g in got)


def test_missing_joint_gets_zero_after_the_timeout(rig):
    mux, got, send, spin = rig
    send('wrist', 1.0, 1)
    send('elbow', 3.0, 1)
    assert spin(lambda: got)
    assert got[0] == [1.0, 0.0, 3.0] and mux.missing == [0, 1, 0]
    # Then silence: every joint is stopped too.
    assert spin(lambda: len(got) == 2) and got[1] == [0.0, 0.0, 0.0]


def test_silence_stops_every_joint_once_and_commands_resume(rig):
    mux, got, send, spin = rig
    for j, e in (('wrist', 1.0), ('shoulder', 2.0), ('elbow', 3.0)):
        send(j, e, 1)
    assert spin(lambda: len(got) == 2)  # the array, then the watchdog's zeros
    assert got[1] == [0.0, 0.0, 0.0] and mux.stopped
    assert mux._report().level == ERROR
    for j, e in (('wrist', 4.0), ('shoulder', 5.0), ('elbow', 6.0)):
        send(j, e, 2)
    assert spin(lambda: len(got) >= 3 and got[2] == [4.0, 5.0, 6.0])
    assert not mux.stopped


def test_foreign_and_non_finite_commands_are_rejected(rig):
    mux, got, send, spin = rig
    send('knee', 1.0, 1)
    send('wrist', math.nan, 1)
    assert spin(lambda: mux.rejected == 2)
    assert got == []


def test_joints_must_be_given_once_each():
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=unique_domain_id())
    try:
        with pytest.raises(ParameterError, match='joints'):
            CommandMuxNode(context=ctx)
        with pytest.raises(ParameterError, match='joints'):
            CommandMuxNode(context=ctx, parameter_overrides=[
                Parameter('joints', value=['a', 'a'])])
    finally:
        rclpy.try_shutdown(context=ctx)
