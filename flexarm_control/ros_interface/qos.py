"""QoS profiles of the flexarm topics (stated once, used by every node)."""

from rclpy.qos import (
    DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)

# The two stepping modes; every node that carries samples or commands takes one of them as
# its ``qos_profile`` parameter (the simulator follows its ``mode``).
PROFILES = ('lockstep', 'realtime')


def _reliable(depth, durability=DurabilityPolicy.VOLATILE):
    """Return a reliable profile keeping the newest ``depth`` samples (None: all of them)."""
    if depth is None:
        return QoSProfile(history=HistoryPolicy.KEEP_ALL,
                          reliability=ReliabilityPolicy.RELIABLE, durability=durability)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(depth),
                      reliability=ReliabilityPolicy.RELIABLE, durability=durability)


# Every profile is reliable (a reliable subscriber, e.g. a ros2_control command
# subscription, still matches); they differ in the history kept and the durability.

# Lockstep: the whole history kept until acknowledged, so a run never loses a sample: a
# slow subscriber (the bag recorder on a loaded machine) slows the publishers down instead
# of having its samples overwritten, as a KEEP_LAST history would (measured: 12 of 9402
# commands lost with depth 1000 under load). Only one sample is in flight at a time on the
# control path, so the control loop itself never queues.
LOCKSTEP_DATA = _reliable(None)

# Real time: only the newest sample is kept: a publisher never blocks on a slow subscriber
# and a slow subscriber takes the newest sample instead of a backlog.
REALTIME_DATA = _reliable(1)

# Real time, a subscription fed by several publishers at once (the simulator's commands
# from every joint; the recorder): deep enough that one joint's command never displaces
# another's before it is taken. Depth is a reader-side buffer, it never blocks a writer.
REALTIME_FAN_IN = _reliable(100)

# Reference trajectories: latched, like a ROS 2 map or robot_description.
REFERENCE = _reliable(1, DurabilityPolicy.TRANSIENT_LOCAL)

# /clock, as rosgraph publishers use it.
CLOCK = _reliable(10)


def latched_fan_in(depth):
    """Return the QoS of a transient-local subscription fed by several latched publishers."""
    return _reliable(depth, DurabilityPolicy.TRANSIENT_LOCAL)


def data(profile):
    """Return the QoS of a sample or command publisher (or single-source subscription)."""
    return LOCKSTEP_DATA if profile == 'lockstep' else REALTIME_DATA


def fan_in(profile):
    """Return the QoS of a subscription that several publishers feed at once."""
    return LOCKSTEP_DATA if profile == 'lockstep' else REALTIME_FAN_IN
