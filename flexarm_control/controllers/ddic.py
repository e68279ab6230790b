"""
Discretized discontinuous integral control (DDIC), a discrete law used as published (no ROS).

SPEC S2 (Jatta et al., eq. 5, after Bonivento, Sandri and Zanasi 1998)::

    sigma(n)   = c*e(n) + de/dt(n)                 (e = reference - measured, tacho rate)
    u(n)       = k*sign(sigma(n)) + psi_hat(n)
    psi_hat(n) = psi_hat(n-1) + ke*gamma(n)
    gamma(n)   = J*(sigma(n) - sigma(n-1))/Ts + k*sign(sigma(n-1))

With ``inertia`` ``J = 1`` (the default) this is the printed law exactly. The printed
``gamma`` adds a rate of ``sigma`` to a torque, which is consistent only for a unit input
gain (``dsigma/dt = psi - u``); the paper calls ``gamma`` the disturbance estimation error,
and it is that only then. On a joint ``J*q'' = u + d`` the sliding variable obeys
``J*dsigma/dt = psi - u`` (``psi = J*(c*de/dt + r'') - d``) and, over one sample with the
command held, ``J*(sigma(n) - sigma(n-1))/Ts = psi_bar(n) - u(n-1)`` exactly, where
``psi_bar(n)`` is the mean of ``psi`` over the sample. Hence with the joint's ``J``::

    gamma(n)   = psi_bar(n) - psi_hat(n-1)         (a torque)
    psi_hat(n) = (1 - ke)*psi_hat(n-1) + ke*psi_bar(n)

so ``ke`` is dimensionless (``ke = 1``: dead-beat estimate one sample late) and the estimate
converges to ``psi``, i.e. ``-d`` (plus ``J*r''``) once the error has settled. Declaring
``J`` is what the original authors' "known parameters" assumption means.

The previous switching term enters as the torque actually commanded at ``n-1`` beyond the
estimate, ``u(n-1) - psi_hat(n-1)``; while the command is inside the output limit this is
exactly ``k*sign(sigma(n-1))`` (the printed law), after a gain change it is the old ``k``'s
term (so the estimate is not disturbed), and when the command was clipped it is what was
really applied -- ``gamma`` stays the true estimation error and the estimate cannot wind up
(a blocked joint makes it converge to the clipped command, the torque the block resists).

First sample (after construction or :meth:`Ddic.reset`): there is no ``sigma(n-1)``; we take
``Delta sigma = 0`` and no previous switching term, so ``gamma(0) = 0`` and
``psi_hat(0) = 0``.

Limits: ``u`` is clipped to ``+-output_limit`` and ``psi_hat`` to
``+-min(estimate_limit, output_limit)``; neither acts while the command is inside the limits,
so the law is the published one there.

Stability (paper, section 2.3): if the mean disturbance has a bounded discrete derivative,
``|psi_bar(n) - psi_bar(n-1)|/Ts < Delta_psi``, the estimation error settles at
``|gamma| <= Delta_psi*Ts`` (``ke = 1``), and ``k > Delta_psi*Ts`` makes ``|gamma| < k``: a
discrete sliding mode. For any ``ke`` the recursion above gives
``|gamma(inf)| <= Delta_psi*Ts/(1 - |1 - ke|)``, requiring ``0 < ke < 2`` (estimator pole
``1 - ke`` inside the unit circle) and ``k > Delta_psi*Ts/(1 - |1 - ke|)``.
"""

from dataclasses import dataclass
import math
from typing import List

from flexarm_control.controllers.base import (
    check_gains, clip, control_output, ControlOutput, gain_field, JointMeasurement,
    ReferenceSample)
from flexarm_control.controllers.sliding_mode import (
    clip_estimate, enforce_conditions_field, estimate_limit_field, refuse_failed,
    sliding_slope_field, sliding_variable, StabilityCondition, SlidingModeLaw, switching,
    switching_gain_field)


@dataclass(frozen=True)
class DdicGains:
    """
    Gains of :class:`Ddic` (SI units, torque output in N·m).

    ``c > 0`` is always required. The conditions of :func:`stability_conditions` are
    refused (ValueError, message starting with the gain to change) when
    ``disturbance_rate_bound`` is declared (> 0) and ``enforce_stability_conditions`` is
    true; otherwise they are only reported. The Ts-dependent condition on ``k`` is checked by
    :class:`Ddic` (which knows Ts) at construction and in :meth:`Ddic.set_gains`.
    """

    c: float = sliding_slope_field()
    k: float = switching_gain_field()
    ke: float = gain_field(
        0.05, 'estimator gain: fraction of the estimation error corrected per sample', '1')
    inertia: float = gain_field(
        1.0, 'joint inertia J scaling the sigma increment in gamma (1: the printed law)',
        'kg·m²', minimum=1e-12)
    boundary_layer: float = gain_field(
        0.0, 'sign(sigma) replaced by sat(sigma/boundary_layer) (0: sign, the printed law)',
        'rad/s')
    output_limit: float = gain_field(
        math.inf, 'saturation of the torque command', 'N·m')
    estimate_limit: float = estimate_limit_field()
    disturbance_rate_bound: float = gain_field(
        0.0, 'Delta_psi: bound on the discrete derivative of the mean disturbance '
        '(0: not declared)', 'N·m/s')
    enforce_stability_conditions: bool = enforce_conditions_field()

    def __post_init__(self):
        check_gains(self, positive=('c',), limits=('output_limit', 'estimate_limit'),
                    flags=('enforce_stability_conditions',))
        refuse_failed(stability_conditions(self), self.enforce_stability_conditions)


def estimator_contraction(ke):
    """Return ``1 - |1 - ke|``: how much of a disturbance step the estimator removes."""
    return 1.0 - abs(1.0 - ke)


def stability_conditions(gains: DdicGains, sample_time=None) -> List[StabilityCondition]:
    """
    Evaluate the DDIC conditions for a gain set (and a sample time, if given).

    Parameters
    ----------
    gains : DdicGains
        The gains.
    sample_time : float, optional
        Ts in s; without it the condition on ``k`` is reported as not checked.

    Returns
    -------
    list of StabilityCondition

    """
    d = gains.disturbance_rate_bound
    declared = d > 0.0
    conds = [
        StabilityCondition('k > 0', gains.k > 0.0, f'k={gains.k:g}', 'k', 'necessary',
                           enforced=declared),
        StabilityCondition('0 < ke < 2', 0.0 < gains.ke < 2.0,
                           f'ke={gains.ke:g}; estimator pole 1 - ke={1.0 - gains.ke:g}',
                           'ke', 'necessary', enforced=declared)]
    name = 'k > Delta_psi*Ts/(1 - |1 - ke|)'
    if not declared:
        conds.append(StabilityCondition(name, None, 'Delta_psi not declared', 'k'))
    elif sample_time is None:
        conds.append(StabilityCondition(name, None, 'needs Ts', 'k'))
    elif not 0.0 < gains.ke < 2.0:
        conds.append(StabilityCondition(name, False, 'no bound: the estimator diverges', 'k'))
    else:
        bound = d * sample_time / estimator_contraction(gains.ke)
        conds.append(StabilityCondition(
            name, gains.k > bound,
            f'k={gains.k:g}, Delta_psi*Ts/(1 - |1 - ke|)={bound:.6g}, Delta_psi={d:g}, '
            f'Ts={sample_time:g}', 'k'))
    return conds


class Ddic(SlidingModeLaw):
    """
    Discretized discontinuous integral control of one joint (the published discrete law).

    Gains: :class:`DdicGains`; constructor parameters as for ``ControlLaw``.

    Raises
    ------
    ValueError
        If the gains enforce their conditions and ``k`` violates the Ts-dependent one.

    """

    controller_type = 'ddic'
    state_names = ('previous_sigma', 'previous_effort', 'disturbance_estimate')

    def _check(self, gains):
        refuse_failed(stability_conditions(gains, self._ts), gains.enforce_stability_conditions)

    def set_gains(self, gains: DdicGains):
        """
        Change gains bumplessly (the estimate, a torque, is kept and clamped to new limits).

        Raises
        ------
        ValueError
            As the constructor; the gains are then left unchanged.

        """
        self._check(gains)
        self._gains = gains
        self._estimate = clip_estimate(self._estimate, gains)

    def reset(self):
        """Forget all history; the next sample is a first sample (``gamma = 0``)."""
        self._initialized = False
        self._previous_sigma = 0.0
        self._previous_effort = 0.0
        self._estimate = 0.0

    def _state_values(self):
        return (self._previous_sigma, self._previous_effort, self._estimate)

    def set_state(self, state):
        """Set the internal state (ordered as :attr:`state_names`); marks it initialized."""
        self._previous_sigma, self._previous_effort, self._estimate = (
            float(x) for x in state)
        self._initialized = True

    def stability_report(self) -> List[str]:
        """Return the stability conditions of the current gains at this Ts, one per line."""
        return [str(c) for c in stability_conditions(self._gains, self._ts)]

    def _update(self, reference: ReferenceSample,
                measurement: JointMeasurement) -> ControlOutput:
        """Compute the torque for one sample (inputs checked by ``update``)."""
        g, ts = self._gains, self._ts
        sigma = sliding_variable(g.c, reference, measurement)
        if self._initialized:
            # u(n-1) - psi_hat(n-1) = k*sign(sigma(n-1)) unless the command was clipped.
            gamma = (g.inertia * (sigma - self._previous_sigma) / ts
                     + self._previous_effort - self._estimate)
        else:
            gamma = 0.0
        estimate = clip_estimate(self._estimate + g.ke * gamma, g)
        switching_term = g.k * switching(sigma, g.boundary_layer)
        unsaturated = switching_term + estimate
        effort = clip(unsaturated, -g.output_limit, g.output_limit)
        self._initialized = True
        self._previous_sigma = sigma
        self._previous_effort = effort
        self._estimate = estimate
        return control_output(effort, unsaturated, bool(effort != unsaturated), {
            'sigma': sigma, 'switching': switching_term, 'disturbance_estimate': estimate,
            'estimation_error': gamma})
