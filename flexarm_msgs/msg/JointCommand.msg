# Effort command for one joint, answering one measurement.
#
# The plant simulator runs lockstep by waiting, for every joint, for the command whose
# measurement_stamp equals the stamp of the JointState it published; the same stamp lets
# anyone measure sensor-to-command latency (header.stamp - measurement_stamp).

# header.stamp: time the command was computed (node clock; sim time under use_sim_time).
# header.frame_id: unused (empty).
std_msgs/Header header

# Name of the joint this command drives; must match a name in /joint_states.
string joint_name

# Commanded effort before the drive's own limits. Unit per plant: N*m for torque-driven
# joints (flywheel rig), V for voltage-driven drives (flexible arm, CMM axes).
float64 effort

# header.stamp of the sensor_msgs/JointState sample this command was computed from.
builtin_interfaces/Time measurement_stamp
