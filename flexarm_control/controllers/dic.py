"""
Discontinuous integral control (DIC), continuous law discretized (no ROS).

SPEC S2 (Jatta et al., after Bonivento and Zanasi): with the sliding variable
``sigma = c*e + de/dt`` (``e = reference - measured``, ``de/dt`` from the tachometer)::

    u = l*sigma + k*sign(sigma) + psi_hat,    d(psi_hat)/dt = h*sign(sigma)

``psi_hat`` is a switching-input integrator that estimates the disturbance ``psi`` so that
the switching gain ``k`` has to cover only the estimation error (less chattering).

Sign convention. On a joint ``J*q'' = u + d`` the sliding variable obeys
``J*dsigma/dt = psi - u`` with ``psi = J*(c*de/dt + r'') - d``; the estimate therefore
converges to ``psi``, i.e. to ``-d`` (plus ``J*r''``) once the error has settled.

Discretization (sample time ``Ts``, rectangle rule at the current sample)::

    sigma(n)   = c*e(n) + de/dt(n)
    s(n)       = sign(sigma(n))          (or sat(sigma(n)/eps) with a boundary layer eps > 0)
    psi_hat(n) = clip(psi_hat(n-1) + h*Ts*s(n), +-min(estimate_limit, output_limit))
    u(n)       = clip(l*sigma(n) + k*s(n) + psi_hat(n), +-output_limit)

The increment uses the current sign so the integrator acts without a sample of delay (the
continuous law's integrator input is the present sign); with a bounded integrand the
rectangle rule is as accurate as any other one-step rule, and simplest. Anti-windup: the
estimate is clamped to what the drive can deliver, and frozen (conditional integration) in
a sample where the output saturates and the increment would push it further.

Stability (continuous law, SPEC S2): ``l > 0, k > 0, h > Delta1,
h*l*k > Delta1**2*(1 - ln 2)`` with ``|psi| < Delta0`` and ``|dpsi/dt| < Delta1``. The
printed product condition is written for a unit input gain (``dsigma/dt = psi - u``): it
is dimensionally consistent only then. For ``J*dsigma/dt = psi - u`` (torques, N·m) the
same theorem applied to ``u/J`` gives ``h*l*k > J*Delta1**2*(1 - ln 2)``; ``inertia = 1``
reproduces the printed form. See :class:`DicGains` for how the conditions are enforced.
"""

from dataclasses import dataclass
import math
from typing import List

from flexarm_control.controllers.base import (
    check_gains, clip_with_conditional_integration, control_output, ControlOutput,
    gain_field, JointMeasurement, ReferenceSample)
from flexarm_control.controllers.sliding_mode import (
    clip_estimate, enforce_conditions_field, estimate_limit_field, refuse_failed,
    sliding_slope_field, sliding_variable, StabilityCondition, SlidingModeLaw, switching,
    switching_gain_field)

LN2_MARGIN = 1.0 - math.log(2.0)


@dataclass(frozen=True)
class DicGains:
    """
    Gains of :class:`Dic` (SI units, torque output in N·m).

    ``c > 0`` is always required (otherwise the sliding surface does not make the error
    converge). The paper's conditions are sufficient for global stability; they are
    evaluated by :meth:`stability_conditions` and, when the disturbance rate bound
    ``Delta1`` is declared (> 0) and ``enforce_stability_conditions`` is true, a violated
    one is refused with ValueError (a user who declares the bounds asks for the guarantee;
    the joint controller then reports ``successful=False``). With
    ``enforce_stability_conditions`` false they are only reported (deliberate experiments
    outside the theorem, e.g. the very small ``k`` the paper recommends).
    """

    c: float = sliding_slope_field()
    l: float = gain_field(  # noqa: E741 -- the paper's name for the linear gain
        10.0, 'linear gain on sigma', 'N·m·s/rad')
    k: float = switching_gain_field()
    h: float = gain_field(
        20.0, 'rate of the disturbance-estimate integrator (h*sign(sigma))', 'N·m/s')
    boundary_layer: float = gain_field(
        0.0, 'sign(sigma) replaced by sat(sigma/boundary_layer) in both terms (0: sign)',
        'rad/s')
    output_limit: float = gain_field(
        math.inf, 'saturation of the torque command', 'N·m')
    estimate_limit: float = estimate_limit_field()
    disturbance_bound: float = gain_field(
        0.0, 'Delta0 with |psi| < Delta0 (0: not declared)', 'N·m')
    disturbance_rate_bound: float = gain_field(
        0.0, 'Delta1 with |dpsi/dt| < Delta1 (0: not declared)', 'N·m/s')
    inertia: float = gain_field(
        1.0, 'joint inertia J in the stability check only (1: the printed unit-gain form)',
        'kg·m²', minimum=1e-12)
    enforce_stability_conditions: bool = enforce_conditions_field()

    def __post_init__(self):
        check_gains(self, positive=('c',), limits=('output_limit', 'estimate_limit'),
                    flags=('enforce_stability_conditions',))
        refuse_failed(self.stability_conditions(), self.enforce_stability_conditions)

    def stability_conditions(self) -> List[StabilityCondition]:
        """Evaluate the paper's conditions (and the authority checks) for these gains."""
        d0, d1, j = self.disturbance_bound, self.disturbance_rate_bound, self.inertia
        rate_declared = d1 > 0.0
        undeclared = 'Delta1 not declared'
        conds = [
            StabilityCondition('l > 0', self.l > 0.0, f'l={self.l:g}', 'l',
                               enforced=rate_declared),
            StabilityCondition('k > 0', self.k > 0.0, f'k={self.k:g}', 'k',
                               enforced=rate_declared)]
        if rate_declared:
            rhs = j * d1 * d1 * LN2_MARGIN
            hlk = self.h * self.l * self.k
            conds += [
                StabilityCondition('h > Delta1', self.h > d1, f'h={self.h:g}, Delta1={d1:g}',
                                   'h'),
                StabilityCondition(
                    'h*l*k > J*Delta1^2*(1 - ln 2)', hlk > rhs,
                    f'h*l*k={hlk:.6g}, J*Delta1^2*(1 - ln 2)={rhs:.6g}, J={j:g}', 'h, l, k')]
        else:
            conds += [StabilityCondition('h > Delta1', None, undeclared, 'h'),
                      StabilityCondition('h*l*k > J*Delta1^2*(1 - ln 2)', None, undeclared,
                                         'h, l, k')]
        if d0 > 0.0:
            cap = min(self.estimate_limit, self.output_limit)
            conds += [
                StabilityCondition(
                    'min(estimate_limit, output_limit) > Delta0', cap > d0,
                    f'min(estimate_limit, output_limit)={cap:g}, Delta0={d0:g}',
                    'estimate_limit', 'necessary'),
                StabilityCondition(
                    'output_limit > Delta0 + k', self.output_limit > d0 + self.k,
                    f'output_limit={self.output_limit:g}, Delta0 + k={d0 + self.k:g}',
                    'output_limit', 'necessary')]
        return conds


def stability_report(gains, sample_time=None) -> List[str]:
    """
    Return one line per stability condition of a DIC gain set (PASS / FAIL / not checked).

    With ``sample_time`` the discrete-time condition of the linear part is added:
    ``l*Ts/J < 2`` (the sampled ``J*dsigma/dt = -l*sigma`` has its pole at
    ``1 - l*Ts/J``; this uses the declared ``inertia``).
    """
    lines = [str(c) for c in gains.stability_conditions()]
    if sample_time is not None:
        ratio = gains.l * sample_time / gains.inertia
        lines.append(str(StabilityCondition(
            'l*Ts/J < 2', ratio < 2.0, f'l*Ts/J={ratio:.4g} with J={gains.inertia:g}', 'l',
            'necessary', enforced=False)))
    return lines


class Dic(SlidingModeLaw):
    """
    Discontinuous integral sliding-mode control of one joint (continuous law, sampled).

    Gains: :class:`DicGains`; constructor parameters as for ``ControlLaw``.
    """

    controller_type = 'dic'
    state_names = ('disturbance_estimate',)

    def set_gains(self, gains: DicGains):
        """Change gains bumplessly: the estimate (a torque) is kept, clamped to new limits."""
        self._gains = gains
        self._estimate = clip_estimate(self._estimate, gains)

    def reset(self):
        """Forget the disturbance estimate."""
        self._estimate = 0.0

    def _state_values(self):
        return (self._estimate,)

    def set_state(self, state):
        """Set the internal state (ordered as :attr:`state_names`)."""
        (self._estimate,) = (float(x) for x in state)

    def stability_report(self) -> List[str]:
        """Return the stability conditions of the current gains at this Ts, one per line."""
        return stability_report(self._gains, self._ts)

    def _update(self, reference: ReferenceSample,
                measurement: JointMeasurement) -> ControlOutput:
        """Compute the torque for one sample (inputs checked by ``update``)."""
        g, ts = self._gains, self._ts
        sigma = sliding_variable(g.c, reference, measurement)
        s = switching(sigma, g.boundary_layer)
        estimate = clip_estimate(self._estimate + g.h * ts * s, g)
        linear_and_switching = g.l * sigma + g.k * s
        effort, unsaturated, _, estimate = clip_with_conditional_integration(
            lambda e: linear_and_switching + e, estimate, self._estimate, s, g.output_limit)
        self._estimate = estimate
        # ``saturated``: whether the command sent is clipped (with the estimate kept).
        return control_output(effort, unsaturated, bool(effort != unsaturated), {
            'sigma': sigma, 'switching': g.k * s, 'disturbance_estimate': estimate})
