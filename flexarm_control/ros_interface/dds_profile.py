"""
flexarm's Fast DDS writer profile, applied to every flexarm node process.

Fast DDS (Jazzy's default middleware, ``rmw_fastrtps_cpp``) reads its XML profiles from the
file named by ``FASTRTPS_DEFAULT_PROFILES_FILE`` when the process creates its first
participant. :func:`use_flexarm_profile` points that variable at
``fastdds_profile.xml`` (next to this module) before ``rclpy.init``: two reliable-writer
times and no piggybacked heartbeats, which save the event threads' wake-ups of every
sample sent to another process, the writer's and the readers' (the file says which and
why; measured in ``docs/performance.md``). It leaves the environment alone when the user
has a profile file of their own (theirs wins: add the three settings to it), when another
middleware is selected, or when ``FLEXARM_FASTDDS_PROFILE=off``.

The profile changes only how a writer times its NACK handling and heartbeats; messages,
QoS and interoperability with other ROS 2 processes are as without it.
"""

import os

#: Fast DDS 2.x's variable naming the XML profiles file (Jazzy ships Fast DDS 2.14).
PROFILES_VARIABLE = 'FASTRTPS_DEFAULT_PROFILES_FILE'
#: ``off`` here leaves Fast DDS on its own defaults.
SWITCH_VARIABLE = 'FLEXARM_FASTDDS_PROFILE'
#: The middlewares that read the profile (``RMW_IMPLEMENTATION``; unset = Fast DDS).
FASTDDS_RMWS = ('', 'rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp')

PROFILE_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'fastdds_profile.xml')


def use_flexarm_profile(environ=None):
    """
    Point Fast DDS at flexarm's profile unless the user chose otherwise; return its path.

    Parameters
    ----------
    environ : mapping, optional
        The environment to change (default: ``os.environ``, before ``rclpy.init``).

    Returns
    -------
    str or None
        The profile file now in ``environ``, or None where it was left alone.

    """
    environ = os.environ if environ is None else environ
    if environ.get(SWITCH_VARIABLE, '').strip().lower() == 'off':
        return None
    if environ.get('RMW_IMPLEMENTATION', '').strip() not in FASTDDS_RMWS:
        return None
    if environ.get(PROFILES_VARIABLE):
        return None
    environ[PROFILES_VARIABLE] = PROFILE_PATH
    return PROFILE_PATH
