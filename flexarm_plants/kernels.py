"""
The plants' inner loops: plain Python, and the same in C where the extension is built.

Each kernel is a Python function of floats and one constants vector; ``_kernels.c`` has the
same function statement for statement (the same IEEE operations in the same order, libm's
transcendental functions as Python's ``math`` calls, no fused multiply-add), so on one
machine both backends give the same bits. The plant models call the kernels through this
module; every loop that steps a plant (the plain loop, lockstep and real time, through the
simulator node) therefore steps the same backend in one process, and lockstep stays equal
to the plain loop exactly.

The backend is chosen once per process by ``FLEXARM_PLANT_BACKEND``:

``auto`` (default)
    the C extension ``flexarm_plants._kernels`` if it was built (``setup.py`` builds it
    when a C compiler is present), else plain Python.
``compiled``
    the C extension, or ImportError.
``python``
    plain Python (the reference the compiled kernels are tested against).

Why C and not numba: measured on this project's 2-core machine, numba's import and cache
load cost a process 2.1-2.4 s of CPU before its first sample, more than its kernels save
in a 4,500-sample run; the extension loads in a millisecond (``docs/performance.md``).
"""

import math
import os

__all__ = ['BACKEND', 'constants', 'drive_limit', 'flywheel_substeps', 'flywheel_sample',
           'arm_substeps', 'linear_zoh_step', 'round_half_even', 'encoder_reading']


def _compiled_module():
    wanted = os.environ.get('FLEXARM_PLANT_BACKEND', 'auto').strip().lower() or 'auto'
    if wanted not in ('auto', 'compiled', 'python'):
        raise ValueError('FLEXARM_PLANT_BACKEND must be auto, compiled or python '
                         f'(got {wanted!r})')
    if wanted == 'python':
        return None
    try:
        from flexarm_plants import _kernels
    except ImportError:
        if wanted == 'compiled':
            raise
        return None
    return _kernels


_compiled = _compiled_module()
#: The backend of this process: ``'compiled'`` (the C extension) or ``'python'``.
BACKEND = 'python' if _compiled is None else 'compiled'


def _kernel(fn):
    """Return the compiled kernel of ``fn``'s name in the compiled backend, else ``fn``."""
    return fn if _compiled is None else getattr(_compiled, fn.__name__)


def constants(values):
    """
    Pack a kernel's constants: a tuple of floats (what both backends read fastest).

    Parameters
    ----------
    values : sequence of float
        The kernel's constants, in the order its ``*_CONSTANTS`` tuple names them.

    Returns
    -------
    tuple of float

    """
    return tuple(float(v) for v in values)


# ------------------------------------------------------------------ flywheel rig
#: Index of each constant in the flywheel kernel's vector.
FLYWHEEL_CONSTANTS = ('h', 'substeps', 'spring', 'friction', 'r', 'd', 'l0', 'minus_k',
                      'inv_inertia1', 'inv_inertia2', 'coulomb1', 'coulomb2',
                      'static_minus_coulomb1', 'static_minus_coulomb2', 'inv_stribeck1',
                      'inv_stribeck2', 'viscous1', 'viscous2', 'inv_smoothing')


def _flywheel_acceleration(q1, q2, v1, v2, u1, u2, c):
    """Return the two flywheels' accelerations at one state (:func:`flywheel_substeps`)."""
    # With s = -k (l - l0) / l: tau1 = s (d r sin q1 + r^2 sin(q1 - q2)),
    # tau2 = s (-d r sin q2 - r^2 sin(q1 - q2)); friction
    # g(v) = (Tc + (Ts - Tc) exp(-(v/vs)^2)) tanh(v/veps) + b v.
    a1, a2 = u1, u2
    if c[2] != 0.0:
        r, d = c[4], c[5]
        s1 = math.sin(q1)
        c1 = math.cos(q1)
        s2 = math.sin(q2)
        c2 = math.cos(q2)
        dx = d + r * (c2 - c1)
        dy = r * (s2 - s1)
        length = math.sqrt(dx * dx + dy * dy)
        scale = c[7] * (length - c[6]) / length
        s12 = math.sin(q1 - q2)
        a1 += scale * (d * r * s1 + r * r * s12)
        a2 += scale * (-d * r * s2 - r * r * s12)
    if c[3] != 0.0:
        x = v1 * c[14]
        a1 -= (c[10] + c[12] * math.exp(-x * x)) * math.tanh(v1 * c[18]) + c[16] * v1
        x = v2 * c[15]
        a2 -= (c[11] + c[13] * math.exp(-x * x)) * math.tanh(v2 * c[18]) + c[17] * v2
    return a1 * c[8], a2 * c[9]


@_kernel
def flywheel_substeps(q1, q2, v1, v2, u1, u2, c):
    """
    Advance the two flywheels by one sample: RK4 substeps with the torques held.

    Parameters
    ----------
    q1, q2, v1, v2 : float
        Angles (rad) and velocities (rad/s).
    u1, u2 : float
        Applied torques (N m), held over the sample.
    c : constants
        :data:`FLYWHEEL_CONSTANTS`, packed by :func:`constants`.

    Returns
    -------
    tuple of float
        ``(q1, q2, v1, v2)`` at the end of the sample.

    """
    h = c[0]
    half = 0.5 * h
    h6 = h / 6.0
    for _ in range(int(c[1])):
        # RK4: stages 2 and 3 at h/2 along the previous stage's rates, stage 4 at h.
        a1_1, a2_1 = _flywheel_acceleration(q1, q2, v1, v2, u1, u2, c)
        q1b, q2b = q1 + half * v1, q2 + half * v2
        v1b, v2b = v1 + half * a1_1, v2 + half * a2_1
        a1_2, a2_2 = _flywheel_acceleration(q1b, q2b, v1b, v2b, u1, u2, c)
        q1c, q2c = q1 + half * v1b, q2 + half * v2b
        v1c, v2c = v1 + half * a1_2, v2 + half * a2_2
        a1_3, a2_3 = _flywheel_acceleration(q1c, q2c, v1c, v2c, u1, u2, c)
        q1d, q2d = q1 + h * v1c, q2 + h * v2c
        v1d, v2d = v1 + h * a1_3, v2 + h * a2_3
        a1_4, a2_4 = _flywheel_acceleration(q1d, q2d, v1d, v2d, u1, u2, c)
        q1 += h6 * (v1 + 2.0 * v1b + 2.0 * v1c + v1d)
        q2 += h6 * (v2 + 2.0 * v2b + 2.0 * v2c + v2d)
        v1 += h6 * (a1_1 + 2.0 * a1_2 + 2.0 * a1_3 + a1_4)
        v2 += h6 * (a2_1 + 2.0 * a2_2 + 2.0 * a2_3 + a2_4)
    return q1, q2, v1, v2


#: The sample kernel's vector: :data:`FLYWHEEL_CONSTANTS`, then the drive limits, the
#: torque test point's low-pass gain and the encoder step.
FLYWHEEL_SAMPLE_CONSTANTS = FLYWHEEL_CONSTANTS + (
    'torque_limit1', 'torque_limit2', 'no_load_speed1', 'no_load_speed2', 'filter_gain',
    'encoder_step')


def round_half_even(x):
    """Return ``float(numpy.round(x))`` for a float, without numpy (the sign of 0 kept)."""
    if not math.isfinite(x):
        return x
    rounded = float(round(x))  # Python rounds floats half to even, as numpy.rint and C rint
    return rounded if rounded != 0.0 else math.copysign(0.0, x)


def encoder_reading(angle, step):
    """Return an encoder's reading of ``angle``: the nearest multiple of ``step``, ties to even."""
    return round_half_even(angle / step) * step


def drive_limit(command, velocity, limit, no_load_speed):
    """
    Return the torque a drive applies for ``command`` at ``velocity`` (one joint).

    ``|u| <= limit``; torque in the direction of motion is further limited to
    ``limit * max(0, 1 - |v| / no_load_speed)``. Comparisons instead of min()/max() calls,
    each choosing what ``min(max(u, -limit), limit)``, ``max(0.0, x)`` and ``min(a, b)``
    would (ties included); the C kernel makes the same choices.
    """
    u = command
    if -limit > u:
        u = -limit
    if limit < u:
        u = limit
    if u * velocity > 0.0:
        room = 1.0 - abs(velocity) / no_load_speed
        available = limit * (room if room > 0.0 else 0.0)
        magnitude = abs(u)
        u = math.copysign(available if available < magnitude else magnitude, u)
    return u


@_kernel
def flywheel_sample(q1, q2, v1, v2, e1, e2, command1, command2, c):
    """
    Advance the rig by one sample: drive limits, RK4 substeps, test-point low-pass, encoder.

    Parameters
    ----------
    q1, q2, v1, v2 : float
        Angles (rad) and velocities (rad/s) at the start of the sample.
    e1, e2 : float
        The torque test points' low-pass outputs (N m).
    command1, command2 : float
        Commanded torques (N m, finite), limited at the velocities of the sample's start
        and then held.
    c : constants
        :data:`FLYWHEEL_SAMPLE_CONSTANTS`, packed by :func:`constants`.

    Returns
    -------
    tuple of float
        ``(q1, q2, v1, v2, u1, u2, e1, e2, encoder1, encoder2)``: the state at the end,
        the applied torques, the low-pass outputs and the encoder readings (the angles
        rounded to the nearest step, half to even).

    """
    u1 = drive_limit(command1, v1, c[19], c[21])
    u2 = drive_limit(command2, v2, c[20], c[22])
    q1, q2, v1, v2 = flywheel_substeps(q1, q2, v1, v2, u1, u2, c)  # reads c[:19]
    g, step = c[23], c[24]
    return (q1, q2, v1, v2, u1, u2, e1 + g * (u1 - e1), e2 + g * (u2 - e2),
            encoder_reading(q1, step), encoder_reading(q2, step))


# ---------------------------------------------------------------- flexible arm
#: Index of each constant in the flexible-arm kernel's vector.
ARM_CONSTANTS = ('h', 'substeps', 'w0_squared', 'inv_motor_inertia', 'viscous',
                 'stiffness_over_ratio', 'coulomb')


def _arm_rk4(qm, wm, qt, wt, drive, h, w0sq, inv_j, v, cn):
    """One RK4 step of the linear arm with the constant motor torque ``drive``."""
    # Each stage's acceleration (drive - v wm - (c/n) d) / J, w0^2 d, d = qm - qt.
    half = 0.5 * h
    d = qm - qt
    am1, at1 = (drive - v * wm - cn * d) * inv_j, w0sq * d
    qm2, wm2, qt2, wt2 = qm + half * wm, wm + half * am1, qt + half * wt, wt + half * at1
    d = qm2 - qt2
    am2, at2 = (drive - v * wm2 - cn * d) * inv_j, w0sq * d
    qm3, wm3, qt3, wt3 = qm + half * wm2, wm + half * am2, qt + half * wt2, wt + half * at2
    d = qm3 - qt3
    am3, at3 = (drive - v * wm3 - cn * d) * inv_j, w0sq * d
    qm4, wm4, qt4, wt4 = qm + h * wm3, wm + h * am3, qt + h * wt3, wt + h * at3
    d = qm4 - qt4
    am4, at4 = (drive - v * wm4 - cn * d) * inv_j, w0sq * d
    sixth = h / 6.0
    return (qm + sixth * (wm + 2.0 * wm2 + 2.0 * wm3 + wm4),
            wm + sixth * (am1 + 2.0 * am2 + 2.0 * am3 + am4),
            qt + sixth * (wt + 2.0 * wt2 + 2.0 * wt3 + wt4),
            wt + sixth * (at1 + 2.0 * at2 + 2.0 * at3 + at4))


def _arm_rk4_link(qm, qt, wt, h, w0sq):
    """One RK4 step of the link alone, the motor held at ``qm`` (stuck)."""
    half = 0.5 * h
    a1 = w0sq * (qm - qt)
    qt2, wt2 = qt + half * wt, wt + half * a1
    a2 = w0sq * (qm - qt2)
    qt3, wt3 = qt + half * wt2, wt + half * a2
    a3 = w0sq * (qm - qt3)
    qt4, wt4 = qt + h * wt3, wt + h * a3
    a4 = w0sq * (qm - qt4)
    sixth = h / 6.0
    return (qt + sixth * (wt + 2.0 * wt2 + 2.0 * wt3 + wt4),
            wt + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4))


@_kernel
def arm_substeps(qm, wm, qt, wt, stuck, direction, drive, c):
    """
    Advance the flexible arm by one sample with the motor torque ``drive`` held.

    With Coulomb friction ``mu`` the motor sticks while the net torque is within
    ``+-mu``; a substep in which the motor velocity reverses is split at the (linearly
    interpolated) instant of zero velocity, where the motor sticks or slips on.

    Parameters
    ----------
    qm, wm, qt, wt : float
        Motor and tip angle (rad) and velocity (rad/s).
    stuck : bool
        Whether static friction holds the motor.
    direction : float
        +1 or -1: the sign of the friction's last motion.
    drive : float
        Motor torque ``k u`` (N m).
    c : constants
        :data:`ARM_CONSTANTS`, packed by :func:`constants`.

    Returns
    -------
    tuple
        ``(qm, wm, qt, wt, stuck, direction)`` at the end of the sample.

    """
    h_sub = c[0]
    substeps = int(c[1])
    w0sq, inv_j, v, cn, mu = c[2], c[3], c[4], c[5], c[6]
    for _ in range(substeps):
        if mu == 0.0:
            qm, wm, qt, wt = _arm_rk4(qm, wm, qt, wt, drive, h_sub, w0sq, inv_j, v, cn)
            continue
        h = h_sub
        depth = 0
        while True:
            if stuck:
                net = drive - cn * (qm - qt)
                if abs(net) <= mu:
                    qt, wt = _arm_rk4_link(qm, qt, wt, h, w0sq)
                    break
                stuck = False  # break away in the direction of the net torque
                direction = 1.0 if net > 0.0 else -1.0
            qm1, wm1, qt1, wt1 = _arm_rk4(qm, wm, qt, wt, drive - mu * direction, h,
                                          w0sq, inv_j, v, cn)
            if wm1 * direction >= 0.0:
                if wm1 != 0.0:
                    direction = 1.0 if wm1 > 0.0 else -1.0
                qm, wm, qt, wt = qm1, wm1, qt1, wt1
                break
            # The velocity reverses within the substep: friction changes sign there.
            # Integrate to the instant of zero velocity, then stick or slip on.
            fraction = min(max(wm / (wm - wm1), 0.0), 1.0)
            qm, _, qt, wt = _arm_rk4(qm, wm, qt, wt, drive - mu * direction,
                                     fraction * h, w0sq, inv_j, v, cn)
            wm = 0.0
            net = drive - cn * (qm - qt)
            if abs(net) <= mu:
                stuck = True
            else:
                direction = 1.0 if net > 0.0 else -1.0
            rest = (1.0 - fraction) * h
            # After the switch the motor sticks or accelerates away from zero velocity,
            # so the remainder has no second reversal; the depth bound only guards
            # rounding cases.
            if not (rest > 0.0 and depth < 2):
                break
            h = rest
            depth += 1
    return qm, wm, qt, wt, stuck, direction


# -------------------------------------------------------------------- cmm axes
@_kernel
def linear_zoh_step(ad, bd, ed, x, u1, u2, outputs, next_state, next_outputs):
    """
    Write ``ad @ x + bd @ (u1, u2) + ed`` and ``outputs @`` that state, in place.

    The sums run in index order (a fixed order on every CPU, unlike BLAS).

    Parameters
    ----------
    ad : numpy.ndarray
        (n, n) state transition over one sample.
    bd : numpy.ndarray
        (n, 2) input matrix of the two held inputs.
    ed : numpy.ndarray
        (n,) constant input (gravity).
    x : numpy.ndarray
        (n,) state.
    u1, u2 : float
        The held inputs.
    outputs : numpy.ndarray
        (m, n) output rows.
    next_state : numpy.ndarray
        (n,) receives the next state (C-contiguous float64, as every array here).
    next_outputs : numpy.ndarray
        (m,) receives its outputs.

    """
    n = x.shape[0]
    a, b, e, xs, c = ad.tolist(), bd.tolist(), ed.tolist(), x.tolist(), outputs.tolist()
    state = [0.0] * n
    for i in range(n):
        row = a[i]
        acc = 0.0
        for j in range(n):
            acc += row[j] * xs[j]
        state[i] = acc + (b[i][0] * u1 + b[i][1] * u2) + e[i]
    next_state[:] = state
    for i in range(len(c)):
        row = c[i]
        acc = 0.0
        for j in range(n):
            acc += row[j] * state[j]
        next_outputs[i] = acc
