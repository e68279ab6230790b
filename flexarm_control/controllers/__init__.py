"""Joint control laws (no ROS): each a class stepped once per sample, plus its gains."""

from flexarm_control.controllers.base import (
    ControlOutput, InvalidMeasurement, JointMeasurement, ReferenceSample)
from flexarm_control.controllers.cascaded_pid import (
    CascadedPid, CascadedPidGains, tune_cascaded_pid)

# controller_type parameter value -> (law class, gains dataclass)
CONTROLLER_TYPES = {
    'cascaded_pid': (CascadedPid, CascadedPidGains),
}


def make_controller(controller_type, gains, sample_time):
    """Build a control law by name from a gains mapping (validated by the gains class)."""
    try:
        law, gains_cls = CONTROLLER_TYPES[controller_type]
    except KeyError:
        raise ValueError(f'controller_type must be one of {", ".join(CONTROLLER_TYPES)} '
                         f'(got {controller_type!r})') from None
    unknown = set(gains) - set(gains_cls.__dataclass_fields__)
    if unknown:
        raise ValueError(f'unknown gains for {controller_type}: {", ".join(sorted(unknown))}')
    return law(gains_cls(**gains), sample_time)


__all__ = ['CONTROLLER_TYPES', 'CascadedPid', 'CascadedPidGains', 'ControlOutput',
           'InvalidMeasurement', 'JointMeasurement', 'ReferenceSample', 'make_controller',
           'tune_cascaded_pid']
