# Internal state of one joint controller at one sample, for logging and tuning.

# header.stamp: time the command was computed (node clock).
std_msgs/Header header

# Joint this controller drives.
string joint_name

# Control law, e.g. "cascaded_pid".
string controller_type

# header.stamp of the measurement this sample answers (same as JointCommand.measurement_stamp).
builtin_interfaces/Time measurement_stamp

# Reference position, rad (or m for linear axes).
float64 reference
# Reference velocity, rad/s (or m/s).
float64 reference_velocity
# Reference acceleration, rad/s^2 (or m/s^2).
float64 reference_acceleration
# Measured position, rad (or m).
float64 measured
# Measured velocity, rad/s (or m/s); NaN where the plant has no velocity sensor.
float64 measured_velocity
# Tracking error reference - measured, rad (or m).
float64 error

# Effort sent (after the controller's own saturation and output filter), N*m or V.
float64 effort
# Effort before the controller's saturation, N*m or V.
float64 effort_unsaturated
# True when effort was clipped by the controller's output limit.
bool saturated

# Law-specific internal signals (e.g. integral terms, filtered derivative), named in
# internal_names; units are given in the controller's documentation.
string[] internal_names
float64[] internal_values

# Number of measurements rejected so far (NaN, wrong joint set, stale stamps).
uint64 rejected_measurements
