"""
Two-stage GPI design for the one-link flexible arm (SPEC S1): estimates in, controller out.

Plant as the controller sees it (the coupling torque cancelled by the feed-forward
``Gamma / (k n)``)::

    link:   theta_t / theta_m = omega0^2 / (s^2 + omega0^2)
    motor:  theta_m / u_c     = A / (s (s + B))

Outer loop (link), designed as if the motor followed its reference exactly: the flat
reference ``theta_m* = theta_t* + dd(theta_t*) / omega0^2`` plus the compensator::

    theta_m,ref - theta_m* = (gamma1 s + gamma0) / (s + gamma2) * (theta_t - theta_t*)

closes ``s^3 + gamma2 s^2 + omega0^2 (1 - gamma1) s + omega0^2 (gamma2 - gamma0)``, placed at
``(s + a)^3``: ``gamma2 = 3a``, ``gamma1 = 1 - 3a^2/omega0^2``, ``gamma0 = 3a - a^3/omega0^2``.

Inner loop (motor, GPI with the integral reconstructor of the velocity hidden in it)::

    u_c - u_c* = (beta2 s^2 + beta1 s + beta0) / (s (s + beta3)) * (theta_m,ref - theta_m)
    u_c* = dd(theta_m*) / A + (B / A) d(theta_m*)

closes ``s^4 + (beta3 + B) s^3 + (beta3 B + beta2 A) s^2 + beta1 A s + beta0 A``, placed at
``(s + p)^4``: ``beta3 = 4p - B``, ``beta2 = (6p^2 - B beta3)/A``, ``beta1 = 4p^3/A``,
``beta0 = p^4/A``.

:func:`closed_loop_polynomials` multiplies the plant and controller polynomials instead of
using these formulas, so that tests check the design against the loop it is used in.
Polynomials are numpy coefficient arrays in descending powers of ``s``.
"""

from dataclasses import dataclass
import json
import math
import sys

import numpy as np

from flexarm_control.design import add_design_parser

#: The paper's estimates (SPEC S1) and the poles its printed controllers correspond to.
PAPER_A = 61.14
PAPER_B = 15.15
PAPER_OMEGA0 = 9.0
PRINTED_OUTER_POLE = 10.0
PRINTED_INNER_POLE = 95.0
#: The poles the paper's text states (its printed controllers do not match them).
STATED_OUTER_POLE = 35.0
STATED_INNER_POLE = 60.0


@dataclass(frozen=True)
class GpiDesign:
    """
    Coefficients of the two-stage GPI controller.

    Attributes
    ----------
    A, B, omega0 : float
        Estimates the design used: ``A = k/J`` (rad/(V s^2)), ``B = V/J`` (1/s) and the
        link's natural frequency (rad/s).
    a, p : float
        Outer triple and inner quadruple closed-loop pole locations ``-a``, ``-p`` (rad/s).
    gamma0, gamma1, gamma2 : float
        Outer compensator ``(gamma1 s + gamma0) / (s + gamma2)``.
    beta0, beta1, beta2, beta3 : float
        Inner compensator ``(beta2 s^2 + beta1 s + beta0) / (s (s + beta3))`` (V/rad).

    """

    A: float
    B: float
    omega0: float
    a: float
    p: float
    gamma0: float
    gamma1: float
    gamma2: float
    beta0: float
    beta1: float
    beta2: float
    beta3: float

    @property
    def outer_num(self):
        """numpy.ndarray: outer compensator numerator ``[gamma1, gamma0]``."""
        return np.array([self.gamma1, self.gamma0])

    @property
    def outer_den(self):
        """numpy.ndarray: outer compensator denominator ``[1, gamma2]``."""
        return np.array([1.0, self.gamma2])

    @property
    def inner_num(self):
        """numpy.ndarray: inner compensator numerator ``[beta2, beta1, beta0]`` (V/rad)."""
        return np.array([self.beta2, self.beta1, self.beta0])

    @property
    def inner_den(self):
        """numpy.ndarray: inner compensator denominator ``[1, beta3, 0]``."""
        return np.array([1.0, self.beta3, 0.0])

    @property
    def feedforward(self):
        """tuple: ``(1/A, B/A)``, the gains of ``dd(theta_m*)`` and ``d(theta_m*)`` in u_c*."""
        return (1.0 / self.A, self.B / self.A)

    @property
    def flat_reference(self):
        """float: ``1/omega0^2``, the gain of ``dd(theta_t*)`` in ``theta_m*`` (s^2)."""
        return 1.0 / self.omega0 ** 2

    def to_json_dict(self):
        """Return the transfer functions as the ``flexarm design gpi --json`` mapping."""
        return {
            'outer': {'num': self.outer_num.tolist(), 'den': self.outer_den.tolist()},
            'inner': {'num': self.inner_num.tolist(), 'den': self.inner_den.tolist()},
            'feedforward': list(self.feedforward),
            'flat_reference': self.flat_reference,
        }


def _positive(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer,
                                                         np.floating)):
        raise ValueError(f'{name} must be a number (got {value!r})')
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f'{name} must be > 0 (got {value!r})')
    return value


def gpi_design(A, B, omega0, a, p):
    """
    Design the two-stage GPI controller by pole placement.

    Parameters
    ----------
    A : float
        Motor gain estimate ``k/J`` in rad/(V s^2), > 0.
    B : float
        Motor pole estimate ``V/J`` in 1/s, >= 0.
    omega0 : float
        Natural frequency estimate of the link in rad/s, > 0.
    a : float
        Outer loop: all three poles at ``s = -a`` (rad/s), > 0.
    p : float
        Inner loop: all four poles at ``s = -p`` (rad/s), > 0 and ``4 p > B`` (so that the
        compensator pole ``-beta3`` is stable).

    Returns
    -------
    GpiDesign
        The coefficients.

    Raises
    ------
    ValueError
        Naming the first invalid argument.

    """
    A = _positive('A', A)
    if isinstance(B, bool) or not isinstance(B, (int, float, np.integer, np.floating)) \
            or not math.isfinite(B) or B < 0.0:
        raise ValueError(f'B must be >= 0 (got {B!r})')
    B = float(B)
    omega0 = _positive('omega0', omega0)
    a = _positive('a', a)
    p = _positive('p', p)
    if 4.0 * p <= B:
        raise ValueError(f'p must be > B/4 = {B / 4.0!r} (got {p!r}): beta3 = 4p - B > 0')
    w2 = omega0 * omega0
    gamma2 = 3.0 * a
    gamma1 = 1.0 - 3.0 * a * a / w2
    gamma0 = 3.0 * a - a ** 3 / w2
    beta3 = 4.0 * p - B
    beta2 = (6.0 * p * p - B * beta3) / A
    beta1 = 4.0 * p ** 3 / A
    beta0 = p ** 4 / A
    return GpiDesign(A=A, B=B, omega0=omega0, a=a, p=p, gamma0=gamma0, gamma1=gamma1,
                     gamma2=gamma2, beta0=beta0, beta1=beta1, beta2=beta2, beta3=beta3)


def closed_loop_polynomials(design, A, B, omega0):
    """
    Characteristic polynomials of the two loops, from plant x controller polynomials.

    Outer loop (motor ideal, ``theta_m = theta_m,ref``): link ``omega0^2 / (s^2 + omega0^2)``
    closed by the outer compensator: ``(s^2 + omega0^2) den_o - omega0^2 num_o``.
    Inner loop: motor ``A / (s (s + B))`` closed by the GPI compensator:
    ``s (s + B) den_i + A num_i``.

    Parameters
    ----------
    design : GpiDesign
        Controller coefficients.
    A, B, omega0 : float
        The plant the controller is closed around (the truth, which may differ from the
        estimates the design used).

    Returns
    -------
    outer, inner : numpy.ndarray
        Monic coefficient arrays (degrees 3 and 4), descending powers of ``s``.

    """
    link_den = np.array([1.0, 0.0, omega0 * omega0])
    link_num = np.array([omega0 * omega0])
    outer = np.polysub(np.polymul(link_den, design.outer_den),
                       np.polymul(link_num, design.outer_num))
    motor_den = np.polymul([1.0, 0.0], [1.0, B])
    inner = np.polyadd(np.polymul(motor_den, design.inner_den),
                       np.polymul([A], design.inner_num))
    return outer / outer[0], inner / inner[0]


def cascade_polynomial(design, A, B, omega0):
    """
    Characteristic polynomial of the whole cascade (degree 7), motor dynamics included.

    With the motor no longer ideal the two loops interact; this is the polynomial of the
    linear loop link + motor + both compensators (exact decoupling, no friction, no
    saturation)::

        [s (s+B) den_i + A num_i] [(s^2 + w^2) den_o] - w^2 A num_i num_o

    Its roots show how far the two-stage (singular perturbation) design is from the
    ``(s+a)^3 (s+p)^4`` it aims at.

    Parameters
    ----------
    design : GpiDesign
        Controller coefficients.
    A, B, omega0 : float
        True plant parameters.

    Returns
    -------
    numpy.ndarray
        Monic coefficients, descending powers of ``s``.

    """
    w2 = omega0 * omega0
    inner = np.polyadd(np.polymul(np.polymul([1.0, 0.0], [1.0, B]), design.inner_den),
                       np.polymul([A], design.inner_num))
    link_den = np.array([1.0, 0.0, w2])
    full = np.polysub(np.polymul(inner, np.polymul(link_den, design.outer_den)),
                      w2 * A * np.polymul(design.inner_num, design.outer_num))
    return full / full[0]


# ------------------------------------------------------------------ baselines
def motor_servo_polynomial(A, B, omega0, stiffness, decoupling_gain, kp, ki):
    """
    Return the closed loop of a PI (or I-P) on the arm's motor encoder, no decoupling.

    Without the feed-forward ``Gamma/(k n)`` the link loads the motor:
    ``theta_m / u = A (s^2 + w^2) / (s [(s + B)(s^2 + w^2) + rho s])`` with
    ``rho = c / (n J) = c A / (k n)``. Closed by ``u = kp e + ki/s e`` (PI) or
    ``u = ki/s e - kp theta_m`` (I-P; same polynomial)::

        s^2 [(s + B)(s^2 + w^2) + rho s] + A (kp s + ki)(s^2 + w^2)

    With ``kp = 0`` the ``s`` coefficient is zero: pure integral control is unstable.

    Parameters
    ----------
    A, B, omega0, stiffness : float
        Motor gain and pole, link frequency and stiffness (rad/(V s^2), 1/s, rad/s, N m/rad).
    decoupling_gain : float
        ``1/(k n)`` in V/(N m).
    kp, ki : float
        Gains in V/rad and V/(rad s).

    Returns
    -------
    numpy.ndarray
        Monic coefficients (degree 5), descending powers of ``s``.

    """
    w2 = omega0 * omega0
    rho = stiffness * A * decoupling_gain
    loaded = np.polyadd(np.polymul([1.0, B], [1.0, 0.0, w2]), [rho, 0.0])
    return np.polyadd(np.polymul([1.0, 0.0, 0.0], loaded),
                      A * np.polymul([kp, ki], [1.0, 0.0, w2]))


def tune_motor_pi(A, B, omega0, stiffness, decoupling_gain):
    """
    Tune the baselines: the PI on the motor encoder with the fastest slowest pole.

    The rule: maximize the decay rate ``min(-Re(s_i))`` of
    :func:`motor_servo_polynomial` over ``(kp, ki)``, from the same estimates the GPI
    uses. Nelder-Mead starts at the rigid-motor triple pole ``(s + B/3)^3``
    (``kp = B^2/(3A)``, ``ki = B^3/(27A)``). The optimum puts two lightly damped pairs
    together near the link frequency: a motor-encoder PI cannot damp the link faster.

    Parameters
    ----------
    A, B, omega0, stiffness, decoupling_gain : float
        As in :func:`motor_servo_polynomial`.

    Returns
    -------
    kp, ki, decay_rate : float
        Gains (V/rad, V/(rad s)) and the decay rate reached (1/s).

    """
    def decay(x):
        return -np.roots(motor_servo_polynomial(A, B, omega0, stiffness, decoupling_gain,
                                                x[0], x[1])).real.max()

    start = np.array([B * B / (3.0 * A), B ** 3 / (27.0 * A)])
    # fatol above np.roots' rounding jitter (~1e-12 here): a tighter one is never met and
    # the search ran its 20,000 iterations (90 s) to the same gains as 126 (0.13 s).
    from scipy.optimize import minimize  # 2 s to import: only where poles are searched
    result = minimize(lambda x: -decay(x), start, method='Nelder-Mead',
                      options={'xatol': 1e-9, 'fatol': 1e-10, 'maxiter': 20000})
    kp, ki = (float(v) for v in result.x)
    return kp, ki, float(decay(result.x))


def _format_poly(coeffs, var='s'):
    """Return a polynomial as text, e.g. ``-2.704 s + 17.654``."""
    coeffs = np.asarray(coeffs, dtype=float)
    degree = len(coeffs) - 1
    terms = []
    for i, c in enumerate(coeffs):
        power = degree - i
        if c == 0.0:
            continue
        mag = abs(c)
        if power == 0 or mag != 1.0:
            text = f'{mag:.6g}'
        else:
            text = ''
        if power >= 1:
            text = (text + ' ' if text else '') + var + (f'^{power}' if power > 1 else '')
        sign = '-' if c < 0.0 else '+'
        terms.append((sign, text))
    if not terms:
        return '0'
    first_sign, first = terms[0]
    out = ('-' if first_sign == '-' else '') + first
    for sign, text in terms[1:]:
        out += f' {sign} {text}'
    return out


def describe(design):
    """Return the design as human-readable lines (transfer functions and gains)."""
    d = design
    ff_acc, ff_vel = d.feedforward
    lines = [
        f'Two-stage GPI for A = {d.A:g} rad/(V s^2), B = {d.B:g} 1/s, '
        f'omega0 = {d.omega0:g} rad/s; poles outer -{d.a:g} (x3), inner -{d.p:g} (x4)',
        '',
        'flat reference:  theta_m* = theta_t* + '
        f'{d.flat_reference:.6g} * dd(theta_t*)',
        'outer loop:      (theta_m,ref - theta_m*) / (theta_t - theta_t*) = '
        f'({_format_poly(d.outer_num)}) / ({_format_poly(d.outer_den)})',
        'inner loop:      (u_c - u_c*) / (theta_m,ref - theta_m) = '
        f'({_format_poly(d.inner_num)}) / (s ({_format_poly([1.0, d.beta3])}))',
        f'feed-forward:    u_c* = {ff_acc:.6g} * dd(theta_m*) + {ff_vel:.6g} * d(theta_m*)',
        'decoupling:      u = u_c + Gamma / (k n)',
        '',
        f'gamma0 = {d.gamma0:.6g}, gamma1 = {d.gamma1:.6g}, gamma2 = {d.gamma2:.6g}',
        f'beta0 = {d.beta0:.6g}, beta1 = {d.beta1:.6g}, beta2 = {d.beta2:.6g}, '
        f'beta3 = {d.beta3:.6g}',
    ]
    return lines


def _run_cli(args):
    try:
        design = gpi_design(args.A, args.B, args.omega0, args.a, args.p)
    except ValueError as exc:
        print(f'flexarm design gpi: error: {exc}', file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(design.to_json_dict()))
    else:
        print('\n'.join(describe(design)))
    return 0


def register_cli(subparsers):
    """Add ``flexarm design gpi`` (see :mod:`flexarm_control.design`)."""
    parser = add_design_parser(
        subparsers, 'gpi', 'two-stage GPI controller of the flexible arm (SPEC S1)',
        'Pole-placement design of the two-stage GPI controller. Defaults: the '
        "paper's estimates and the poles its printed controllers correspond to.")
    parser.add_argument('--A', type=float, default=PAPER_A,
                        help='motor gain estimate k/J, rad/(V s^2) (default %(default)s)')
    parser.add_argument('--B', type=float, default=PAPER_B,
                        help='motor pole estimate V/J, 1/s (default %(default)s)')
    parser.add_argument('--omega0', type=float, default=PAPER_OMEGA0,
                        help='link natural frequency estimate, rad/s (default %(default)s)')
    parser.add_argument('--a', type=float, default=PRINTED_OUTER_POLE,
                        help='outer triple pole at -a, rad/s (default %(default)s)')
    parser.add_argument('--p', type=float, default=PRINTED_INNER_POLE,
                        help='inner quadruple pole at -p, rad/s (default %(default)s)')
    parser.add_argument('--json', action='store_true',
                        help='print the transfer functions as JSON')
    parser.set_defaults(func=_run_cli)
    return parser
