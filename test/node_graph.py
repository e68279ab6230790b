"""
In-process ROS graphs for the node tests: nodes spun together, a helper node beside them.

:func:`spinning` adds nodes to one executor and destroys them afterwards;
:func:`beside_helper` adds a plain node to publish and subscribe from;
:func:`joint_states_to_commands` is the joint controller between a JointState publisher
and a JointCommand subscription, matched before it is handed out.
"""

import contextlib
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor

from flexarm_control.ros_interface import qos
from flexarm_msgs.msg import JointCommand
from sensor_msgs.msg import JointState


def spin_until(executor, predicate, timeout=10.0):
    """Spin until ``predicate()`` holds or ``timeout`` s have passed; return ``predicate()``."""
    end = time.monotonic() + timeout
    while not predicate() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
    return predicate()


@contextlib.contextmanager
def spinning(context, *nodes):
    """Yield one executor spinning ``nodes``; shut it down and destroy them afterwards."""
    executor = SingleThreadedExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    try:
        yield executor
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()


@contextlib.contextmanager
def beside_helper(context, node, name='helper'):
    """Yield ``(executor, helper)``: ``node`` and a plain helper node spun together."""
    helper = rclpy.create_node(name, context=context)
    with spinning(context, node, helper) as executor:
        yield executor, helper


@contextlib.contextmanager
def joint_states_to_commands(context, controller):
    """Yield ``(executor, JointState publisher, commands received)`` around a controller."""
    with beside_helper(context, controller) as (executor, helper):
        commands = []
        helper.create_subscription(JointCommand, '/joint_commands', commands.append,
                                   qos.LOCKSTEP_DATA)
        publisher = helper.create_publisher(JointState, '/joint_states', qos.LOCKSTEP_DATA)
        assert spin_until(executor, lambda: publisher.get_subscription_count() > 0), \
            'the controller never subscribed to /joint_states'
        yield executor, publisher, commands
