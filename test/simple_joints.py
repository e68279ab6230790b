"""
The joints the sliding-mode, Tarokh and PID unit tests close their loops on (no ROS).

A double integrator ``J*q'' = u + d(t)`` with the smooth disturbance
``d = 0.3*sin(2t) + 0.1`` N·m, stepped exactly over each sample with the command held
(ZOH), and a blocked joint (held at 0 whatever the command) for the anti-windup tests.
"""

import math

import numpy as np

from flexarm_control.controllers.base import JointMeasurement, ReferenceSample

INERTIA = 0.2
AMPLITUDE, OMEGA, BIAS = 0.3, 2.0, 0.1


def disturbance(t):
    return AMPLITUDE * np.sin(OMEGA * t) + BIAS


def zoh_step(q, v, u, t0, ts):
    """Exact step of ``J*q'' = u + d(t)`` over [t0, t0 + ts] with u held."""
    c0, s0 = math.cos(OMEGA * t0), math.sin(OMEGA * t0)
    c1, s1 = math.cos(OMEGA * (t0 + ts)), math.sin(OMEGA * (t0 + ts))
    dv = (u * ts + BIAS * ts + AMPLITUDE * (c0 - c1) / OMEGA) / INERTIA
    dq = ts * v + (0.5 * (u + BIAS) * ts * ts
                   + AMPLITUDE / OMEGA * (ts * c0 - (s1 - s0) / OMEGA)) / INERTIA
    return q + dq, v + dv


def blocked_joint(law, samples, reference=1.0):
    """Yield the law's outputs for a joint held at 0 (position, velocity) under a reference."""
    for _ in range(samples):
        yield law.update(ReferenceSample(reference), JointMeasurement(0.0, 0.0))
