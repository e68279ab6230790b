# Coupling torque measured by strain gauges at the base of flexible links.

# header.stamp: time of the measurement (same stamp as the matching /joint_states sample).
std_msgs/Header header

# Names of the joints whose link carries the gauges (same names as in /joint_states).
string[] joint_names

# Measured coupling torque Gamma = c*(theta_motor - theta_tip) for each joint, N*m,
# on the gear's output side; same order as joint_names.
float64[] torque
