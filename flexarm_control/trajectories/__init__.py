"""ROS-free trajectory generation: motion laws, SCARA kinematics, paths, samples."""

from .flywheel_experiments import (
    JOINT_NAMES,
    LINEAR_SWEEP_DURATIONS,
    TRAJECTORIES,
    default_kinematics,
    flywheel_path,
    flywheel_reference_path,
    flywheel_trajectory,
    peak_joint_rates,
    peak_rate_table,
    print_peak_rate_table,
)
from .paths import CirclePath, LinePath
from .profiles import BangBangProfile, TrapezoidalAccelerationProfile
from .sampled import (
    SampledTrajectory,
    cartesian_trajectory,
    joint_point_to_point,
    sample_times,
)
from .scara import ScaraKinematics

__all__ = [
    'BangBangProfile',
    'CirclePath',
    'JOINT_NAMES',
    'LINEAR_SWEEP_DURATIONS',
    'LinePath',
    'SampledTrajectory',
    'ScaraKinematics',
    'TRAJECTORIES',
    'TrapezoidalAccelerationProfile',
    'cartesian_trajectory',
    'default_kinematics',
    'flywheel_path',
    'flywheel_reference_path',
    'flywheel_trajectory',
    'joint_point_to_point',
    'peak_joint_rates',
    'peak_rate_table',
    'print_peak_rate_table',
    'sample_times',
]
