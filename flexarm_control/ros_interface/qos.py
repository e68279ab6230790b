"""QoS profiles of the flexarm topics (stated once, used by every node)."""

from rclpy.qos import (
    DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)

# Sensor samples and commands: reliable, so a lockstep run never loses a sample; the deep
# history lets a slow subscriber (the bag recorder) catch up without the publisher
# overwriting unacknowledged samples.
LOCKSTEP_DATA = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.VOLATILE)

# Reference trajectories: latched, like a ROS 2 map or robot_description.
REFERENCE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)

# /clock, as rosgraph publishers use it.
CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                   reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.VOLATILE)
