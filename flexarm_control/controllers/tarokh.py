"""
Tarokh's nonlinear three-term joint controller (no ROS).

SPEC S2 (Jatta et al., eq. 3, after Tarokh 1996), with ``e = reference - measured`` and the
tacho velocity for ``de/dt``::

    eta = lam*e + de/dt
    u   = k*eta + p*eta*integral(eta^2) + q*sat(eta/eps)*integral(|eta|)

``sat`` replaces the original ``sign`` to stop chattering (boundary layer ``eps``;
``eps = 0`` gives the sign). The first term is a PD; the second is a gain that grows with
the accumulated squared error (transients); the third a torque that grows with the
accumulated absolute error and holds the steady load (gravity, a spring, friction).

Discretization (sample time ``Ts``): both integrals by the rectangle rule at the current
sample, ``I2(n) = I2(n-1) + Ts*eta(n)^2`` and ``I1(n) = I1(n-1) + Ts*|eta(n)|``, so the
present error enters without a sample of delay (the integrands are non-negative, so there
is no stability subtlety in the choice); the command is then held over the sample.

Both integrals only grow: they act as adaptive gains. Optional limits bound them
(``integral_square_limit``, ``integral_abs_limit``), and both are frozen in a sample where
the output saturates and ``eta`` has the sign of the command (every increment would push it
further into the limit; conditional integration).
"""

from dataclasses import dataclass
import math
from typing import List

from flexarm_control.controllers.base import (
    check_gains, clip_with_conditional_integration, control_output, ControlOutput,
    gain_field, JointMeasurement, ReferenceSample)
from flexarm_control.controllers.sliding_mode import (
    sliding_variable, SlidingModeLaw, switching)


@dataclass(frozen=True)
class TarokhGains:
    """Gains of :class:`Tarokh` (SI units, torque output in N·m); ``lam > 0`` required."""

    lam: float = gain_field(
        20.0, 'lambda in eta = lambda*e + de/dt', '1/s')
    k: float = gain_field(
        10.0, 'proportional gain on eta', 'N·m·s/rad')
    p: float = gain_field(
        0.0, 'gain of eta*integral(eta^2)', 'N·m·s²/rad³')
    q: float = gain_field(
        0.0, 'gain of sat(eta/eps)*integral(|eta|)', 'N·m/rad')
    boundary_layer: float = gain_field(
        0.01, 'boundary layer eps of sat(eta/eps) (0: sign)', 'rad/s')
    output_limit: float = gain_field(
        math.inf, 'saturation of the torque command', 'N·m')
    integral_square_limit: float = gain_field(
        math.inf, 'bound on integral(eta^2)', 'rad²/s')
    integral_abs_limit: float = gain_field(
        math.inf, 'bound on integral(|eta|)', 'rad')
    inertia: float = gain_field(
        1.0, 'joint inertia J, used only by the discrete-time gain check of the report',
        'kg·m²', minimum=1e-12)

    def __post_init__(self):
        check_gains(self, positive=('lam',), limits=(
            'output_limit', 'integral_square_limit', 'integral_abs_limit'))


def gain_bound(gains: TarokhGains) -> float:
    """
    Return the largest total gain on ``eta`` the law can reach under its integral limits.

    ``K = k + p*I2max + q*I1max/eps`` (``q*I1max/eps`` is the third term's slope inside the
    boundary layer; with ``eps = 0`` the term is a switching one and not counted). Infinite
    when a used integral is unlimited.
    """
    total = gains.k
    if gains.p > 0.0:
        total += gains.p * gains.integral_square_limit
    if gains.q > 0.0 and gains.boundary_layer > 0.0:
        total += gains.q * gains.integral_abs_limit / gains.boundary_layer
    return total


class Tarokh(SlidingModeLaw):
    """
    Tarokh's three-term controller for one joint, sampled.

    Gains: :class:`TarokhGains`; constructor parameters as for ``ControlLaw``.
    """

    controller_type = 'tarokh'
    state_names = ('int_eta2', 'int_abs_eta')

    def set_gains(self, gains: TarokhGains):
        """
        Change gains bumplessly.

        The integrals are rescaled so that the effective gains ``p*I2`` and ``q*I1`` are
        unchanged at the switch (when old and new gains are > 0), then clamped to the new
        limits.
        """
        old = self._gains
        if old.p > 0.0 and gains.p > 0.0:
            self._int_eta2 *= old.p / gains.p
        if old.q > 0.0 and gains.q > 0.0:
            self._int_abs_eta *= old.q / gains.q
        self._int_eta2 = min(self._int_eta2, gains.integral_square_limit)
        self._int_abs_eta = min(self._int_abs_eta, gains.integral_abs_limit)
        self._gains = gains

    def reset(self):
        """Forget both integrals."""
        self._int_eta2 = 0.0
        self._int_abs_eta = 0.0

    def _state_values(self):
        return (self._int_eta2, self._int_abs_eta)

    def set_state(self, state):
        """Set the internal state (ordered as :attr:`state_names`)."""
        self._int_eta2, self._int_abs_eta = (float(x) for x in state)

    def stability_report(self) -> List[str]:
        """
        Return Tarokh's conditions and the discrete-time gain bound, one per line.

        The continuous law is stable for ``lam > 0`` and non-negative gains. Sampled, the
        total gain on ``eta``, ``K = k + p*I2 + q*I1/eps`` (the third term's slope inside
        the boundary layer), must stay below about ``2*J/Ts``: the sampled
        ``J*dv/dt = -K*eta`` has its velocity pole at ``1 - K*Ts/J``. The integrals only
        grow, so without limits ``K`` grows without bound and the loop eventually goes
        unstable; :func:`gain_bound` gives ``K``'s largest value under the limits.
        """
        g = self._gains
        lines = [f"{'PASS' if ok else 'FAIL'}: {name} (sufficient; {name.split()[0]}={v:g})"
                 for name, ok, v in (('lam > 0', g.lam > 0.0, g.lam),
                                     ('k > 0', g.k > 0.0, g.k))]
        bound = 2.0 * g.inertia / self._ts
        worst = gain_bound(g)
        if math.isfinite(worst):
            status = 'PASS' if worst < bound else 'FAIL'
            detail = f'largest K={worst:.6g}'
        else:
            status = 'FAIL'
            detail = 'K unbounded: set integral_square_limit / integral_abs_limit'
        lines.append(f'{status}: k + p*I2max + q*I1max/eps < 2*J/Ts (necessary; {detail}, '
                     f'2*J/Ts={bound:.6g} with J={g.inertia:g})')
        return lines

    def _update(self, reference: ReferenceSample,
                measurement: JointMeasurement) -> ControlOutput:
        """Compute the torque for one sample (inputs checked by ``update``)."""
        g, ts = self._gains, self._ts
        eta = sliding_variable(g.lam, reference, measurement)
        int_eta2 = min(self._int_eta2 + ts * eta * eta, g.integral_square_limit)
        int_abs_eta = min(self._int_abs_eta + ts * abs(eta), g.integral_abs_limit)
        s = switching(eta, g.boundary_layer)

        def command(integrals):
            i2, i1 = integrals
            return g.k * eta + g.p * eta * i2 + g.q * s * i1

        # The growing terms have the sign of eta: it is what drives them into the limit.
        effort, unsaturated, _, (int_eta2, int_abs_eta) = clip_with_conditional_integration(
            command, (int_eta2, int_abs_eta), (self._int_eta2, self._int_abs_eta), eta,
            g.output_limit)
        self._int_eta2 = int_eta2
        self._int_abs_eta = int_abs_eta
        # ``saturated``: whether the command sent is clipped (with the integrals kept).
        return control_output(effort, unsaturated, bool(effort != unsaturated), {
            'eta': eta, 'int_eta2': int_eta2, 'int_abs_eta': int_abs_eta})
