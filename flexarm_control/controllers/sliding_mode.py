"""
Pieces shared by the sliding-mode-type laws (DIC, DDIC, Tarokh), no ROS.

The sliding variable ``sigma = c*e + de/dt`` (Tarokh's ``eta = lam*e + de/dt``), the
switching function with an optional boundary layer, the gains DIC and DDIC share, and the
stability conditions each law checks and reports.
"""

from dataclasses import dataclass
import math
from typing import List, Optional

from flexarm_control.controllers.base import clip, ControlLaw, flag_field, gain_field


@dataclass(frozen=True)
class StabilityCondition:
    """
    One stability condition of a law and whether the current gains meet it.

    Attributes
    ----------
    name : str
        The condition as a formula, e.g. ``'h > Delta1'``.
    holds : bool or None
        True/False, or None when it cannot be checked (a bound is not declared).
    detail : str
        The values it was evaluated with, or why it was not checked.
    fields : str
        The gain field(s) to change to meet it; a refusal message starts with them.
    kind : str
        ``'sufficient'`` (part of a sufficient stability theorem) or ``'necessary'``.
    enforced : bool
        Whether a failure is refused (when the gains enforce their conditions): true when
        the bounds the condition needs are declared.

    """

    name: str
    holds: Optional[bool]
    detail: str
    fields: str
    kind: str = 'sufficient'
    enforced: bool = True

    def __str__(self):
        status = {True: 'PASS', False: 'FAIL', None: 'not checked'}[self.holds]
        note = '' if self.enforced or self.holds is None else ', not enforced'
        return f'{status}: {self.name} ({self.kind}{note}; {self.detail})'


# The gains DIC and DDIC share, declared once. Not a base dataclass: its fields would come
# first, and each gains class (its ROS parameters) keeps its own order.

def sliding_slope_field():
    """Declare ``c``, the slope of the sliding surface ``sigma = c*e + de/dt``."""
    return gain_field(20.0, 'sliding-surface slope: sigma = c*e + de/dt', '1/s')


def switching_gain_field():
    """Declare ``k``, the gain on ``sign(sigma)``."""
    return gain_field(0.05, 'switching gain on sign(sigma)', 'N·m')


def estimate_limit_field():
    """Declare ``estimate_limit``, the bound on the disturbance estimate ``|psi_hat|``."""
    return gain_field(
        math.inf, 'bound on |psi_hat| (it is also bounded by output_limit)', 'N·m')


def enforce_conditions_field():
    """Declare ``enforce_stability_conditions`` (see :func:`refuse_failed`)."""
    return flag_field(
        True, 'refuse gains violating a declared stability condition (false: report)')


def clip_estimate(estimate, gains):
    """Return a disturbance estimate clipped to ``+-min(estimate_limit, output_limit)``."""
    cap = min(gains.estimate_limit, gains.output_limit)
    return clip(estimate, -cap, cap)


def switching(sigma, boundary_layer):
    """Return ``sign(sigma)`` (``boundary_layer == 0``) or ``sat(sigma/boundary_layer)``."""
    if boundary_layer > 0.0:
        return clip(sigma / boundary_layer, -1.0, 1.0)
    # numpy.sign's values (+0.0 for both zeros), without a numpy call per sample.
    return 1.0 if sigma > 0.0 else -1.0 if sigma < 0.0 else 0.0 if sigma == 0.0 else sigma


def refuse_failed(conditions, enforce):
    """Raise ValueError for the first failed enforced condition when ``enforce`` is true."""
    if not enforce:
        return
    for cond in conditions:
        if cond.holds is False and cond.enforced:
            raise ValueError(
                f'{cond.fields} must satisfy the stability condition {cond.name} '
                f'({cond.detail}); set enforce_stability_conditions=false to run anyway')


def sliding_variable(slope, reference, measurement):
    """Return ``slope*e + de/dt`` with ``e = reference - measured`` (tacho velocity)."""
    return (slope * (reference.position - measurement.position)
            + (reference.velocity - measurement.velocity))


class SlidingModeLaw(ControlLaw):
    """
    Plumbing shared by the DIC, DDIC and Tarokh laws: the Ts-dependent check, warnings.

    A subclass defines what :class:`~flexarm_control.controllers.base.ControlLaw` asks,
    ``set_gains()`` and ``stability_report()``; ``_check(gains)`` may refuse gains at
    this Ts.
    """

    def _use_gains(self, gains):
        self._check(gains)
        self._gains = gains

    def _check(self, gains):
        """Raise ValueError for gains the law refuses at this sample time (none here)."""

    def warnings(self) -> List[str]:
        """Return the report lines of conditions that fail (not refused when not enforced)."""
        return [line for line in self.stability_report() if line.startswith('FAIL')]
