"""
The 6-joint arm's reference motions: a joint-space one and a Cartesian one (no ROS).

Both start at the nominal pose :data:`NOMINAL_POSE` (the Robotics Toolbox's ``qn`` of the
PUMA 560, arm forward and bent, wrist off its singularity) and are rest-to-rest:

``joint``
    every joint at once, out by :data:`JOINT_DISPLACEMENT` and back, each leg a
    jerk-limited double-S move of :data:`JOINT_MOVE_TIME` with a hold between. Joint 2
    swings the upper arm through the horizontal (the largest gravity torque) while joint 1
    turns the base (the shoulder and elbow see its centrifugal and Coriolis torques, and
    joint 1's inertia changes by ~40 % with the arm's reach): gravity and coupling are
    what the decentralized laws must reject.
``cartesian``
    the tool point (site ``tool``) once round a circle of :data:`CIRCLE_RADIUS` in the
    vertical plane through the start point, perpendicular to the arm's reach, with the
    tool's orientation held; arc length on a double-S profile of :data:`CIRCLE_TIME`.
    Joint references by inverse kinematics done once, offline, before the run: at every
    sample Newton steps on the 6-D pose error (position and orientation, the model's
    Jacobian) from the previous sample's solution to 1e-12; joint velocities
    ``J(q)^-1 [v; 0]`` exactly; accelerations by central differences of those
    velocities (second order, 1 ms).

Every value comes from the MuJoCo model the plant steps (``flexarm_plants/models``), so
the kinematics of the references and of the evaluation (``mujoco:arm6.xml:tool``) are the
plant's. The model is the caller's argument (this layer imports no plant): the study
(:mod:`flexarm_control.experiments.arm6`) builds it and names the references
(``arm6_trajectory``).
"""

import math

import numpy as np

from .profiles import TrapezoidalAccelerationProfile
from .sampled import SampledTrajectory, sample_times

__all__ = ['CIRCLE_RADIUS', 'CIRCLE_TIME', 'JOINT_DISPLACEMENT', 'JOINT_MOVE_TIME',
           'JOINT_NAMES', 'MODEL_FILE', 'NOMINAL_POSE', 'TOOL_SITE', 'TRAJECTORIES',
           'cartesian_circle', 'joint_out_and_back', 'solve_pose']

MODEL_FILE = 'arm6.xml'
TOOL_SITE = 'tool'
JOINT_NAMES = tuple(f'joint{i}' for i in range(1, 7))
#: The Robotics Toolbox's nominal pose ``qn`` (elbow at -pi, the same pose inside the range).
NOMINAL_POSE = (0.0, math.pi / 4, -math.pi, 0.0, math.pi / 4, 0.0)
#: Joint-space move, rad: base, shoulder through the horizontal, elbow, the three wrist joints.
JOINT_DISPLACEMENT = (1.2, -0.9, 1.2, 1.0, -1.0, 1.5)
JOINT_MOVE_TIME = 1.5   # s per leg
JOINT_HOLD_TIME = 0.5   # s at the far pose
CIRCLE_RADIUS = 0.15    # m
CIRCLE_TIME = 3.0       # s, once round
TRAJECTORIES = ('joint', 'cartesian')


def _leg(start, displacement, duration, times):
    """Positions, velocities, accelerations of a double-S move of every joint."""
    columns = [TrapezoidalAccelerationProfile(d, duration).evaluate(times) for d in displacement]
    return tuple(np.stack([c[i] for c in columns], axis=-1) + (start if i == 0 else 0.0)
                 for i in range(3))


def joint_out_and_back(sample_time, start=NOMINAL_POSE, displacement=JOINT_DISPLACEMENT,
                       move_time=JOINT_MOVE_TIME, hold_time=JOINT_HOLD_TIME):
    """
    Every joint out by ``displacement`` and back, double-S legs with a hold between.

    Parameters
    ----------
    sample_time : float
        Ts, s (the move and hold times must be multiples of it).
    start, displacement : sequence of 6 float
        Start pose and signed travel, rad.
    move_time, hold_time : float
        Duration of each leg and of the hold at the far pose, s.

    Returns
    -------
    SampledTrajectory
        Named :data:`JOINT_NAMES`, ``2 move_time + hold_time`` long.

    """
    start = np.asarray(start, dtype=float)
    far = start + np.asarray(displacement, dtype=float)
    leg = sample_times(move_time, sample_time)
    hold = sample_times(hold_time, sample_time)
    out = _leg(start, displacement, move_time, leg)
    back = _leg(far, -np.asarray(displacement, dtype=float), move_time, leg)
    n_hold = hold.size - 2  # the hold's inner samples; its ends are the legs' ends
    still = (np.tile(far, (n_hold, 1)), np.zeros((n_hold, 6)), np.zeros((n_hold, 6)))
    parts = [np.vstack([out[i], still[i], back[i]]) for i in range(3)]
    steps = parts[0].shape[0]
    times = np.arange(steps) * sample_time
    times[-1] = 2 * move_time + hold_time
    return SampledTrajectory(JOINT_NAMES, times, *parts)


def _orientation_error(rotation, target):
    """Rotation vector (small-angle) taking ``rotation`` to ``target``, rad."""
    # 0.5 * sum_i (r_i x t_i) over the columns, written out (np.cross is slow on 3-vectors).
    a, b = rotation, target
    return 0.5 * (a[[1, 2, 0]] * b[[2, 0, 1]] - a[[2, 0, 1]] * b[[1, 2, 0]]).sum(axis=1)


def solve_pose(physics, site, point, rotation, guess, tolerance=1e-12, iterations=50):
    """
    Joint positions that put ``site`` at ``point`` with ``rotation`` (Newton from ``guess``).

    Raises
    ------
    ValueError
        If the iteration does not converge (a singular or unreachable pose).

    """
    q = np.array(guess, dtype=float)
    for _ in range(iterations):
        x, r, jacobian = physics.site_kinematics(q, site)
        error = np.concatenate([point - x, _orientation_error(r, rotation)])
        if np.max(np.abs(error)) < tolerance:
            return q
        q = q + np.linalg.solve(jacobian, error)
    raise ValueError(f'inverse kinematics did not converge at {point} (residual '
                     f'{np.max(np.abs(error)):.2e})')


def cartesian_circle(sample_time, physics, start=NOMINAL_POSE, radius=CIRCLE_RADIUS,
                     duration=CIRCLE_TIME, site=TOOL_SITE):
    """
    Tool point once round a vertical circle, orientation held, through inverse kinematics.

    The circle lies in the vertical plane through the start point that is perpendicular
    to the horizontal reach (base axis to tool); it starts and ends at the start point
    and first goes up. Arc length follows a double-S profile.

    Parameters
    ----------
    sample_time : float
        Ts, s; ``duration`` must be a multiple of it.
    start : sequence of 6 float
        Start pose, rad.
    radius : float
        Circle radius, m.
    duration : float
        Time once round, s.
    physics : MujocoPhysics
        The robot's model (``site_id``, ``site_kinematics``), e.g.
        :func:`flexarm_control.experiments.arm6.model_physics`; given by the caller, so
        that this module needs no plant.
    site : str
        The model's tool site.

    Returns
    -------
    SampledTrajectory
        Named :data:`JOINT_NAMES`.

    """
    sid = physics.site_id(site)
    q0 = np.asarray(start, dtype=float)
    p0, r0, _ = physics.site_kinematics(q0, sid)
    reach = np.array([p0[0], p0[1], 0.0])
    reach /= np.linalg.norm(reach)
    across = np.cross([0.0, 0.0, 1.0], reach)  # horizontal, perpendicular to the reach
    up = np.array([0.0, 0.0, 1.0])
    centre = p0 - radius * across
    times = sample_times(duration, sample_time)
    s, sd, _ = TrapezoidalAccelerationProfile(2 * math.pi * radius, duration).evaluate(times)
    angle = s / radius
    points = centre + radius * (np.cos(angle)[:, None] * across + np.sin(angle)[:, None] * up)
    tangent = -np.sin(angle)[:, None] * across + np.cos(angle)[:, None] * up
    point_velocity = tangent * sd[:, None]
    positions = np.empty((times.size, 6))
    velocities = np.empty((times.size, 6))
    guess = q0
    twist = np.zeros(6)
    for k in range(times.size):
        q = solve_pose(physics, sid, points[k], r0, guess)
        positions[k] = q
        _, _, jacobian = physics.site_kinematics(q, sid)
        twist[:3] = point_velocity[k]
        velocities[k] = np.linalg.solve(jacobian, twist)
        guess = q + sample_time * velocities[k]  # first-order prediction of the next pose
    accelerations = np.gradient(velocities, sample_time, axis=0, edge_order=2)
    # Rest to rest: the profile's acceleration is zero at both ends (jerk-limited).
    accelerations[0] = accelerations[-1] = 0.0
    return SampledTrajectory(JOINT_NAMES, times, positions, velocities, accelerations)
