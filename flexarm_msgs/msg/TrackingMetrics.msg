# Tracking-error statistics of one run, as computed by the flexarm evaluator.

# header.stamp: time the metrics were computed.
std_msgs/Header header

# Where the data came from (bag path or "live").
string source

# One entry per error signal: a joint name (error in rad) or "path" (end-effector path
# error, signed minimum distance to the reference path, in mm).
string[] signal_names
# Unit of each signal's statistics ("rad", "mm", ...).
string[] units
# max |e| over the evaluated window, in the signal's unit.
float64[] max_abs
# Root mean square of e, in the signal's unit.
float64[] rms
# Error index e.i. = mean(|e|) + 3*std(|e|) (population std), in the signal's unit.
float64[] error_index
# Mean of e (signed), in the signal's unit.
float64[] mean
# Standard deviation of e (population), in the signal's unit.
float64[] std
# Number of samples evaluated per signal.
uint32[] samples

# Chattering index per joint: mean |high-pass-filtered effort|, in chattering_unit.
string[] chattering_joint_names
float64[] chattering_index
string chattering_unit
# High-pass cut-off used for the chattering index, Hz.
float64 chattering_cutoff_hz
