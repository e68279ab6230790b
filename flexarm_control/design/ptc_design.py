"""
Precision tracking controller (PTC) design for the CMM axes (SPEC S3): plant in, Qc out.

All transfer functions are :class:`DiscreteTF` in ascending powers of ``z^-1``:
``num[0] + num[1] z^-1 + ...`` over ``den[0] + den[1] z^-1 + ...`` with ``den[0] = 1``.

The design (Xia & Menq 1995 as used by Özel 2006), for a plant
``G = z^-d K Bs(z^-1) Bu~(z^-1) / A(z^-1)`` and a target complementary sensitivity
``CS0 = Nc / Dc`` (default ``0.2 z^-1 / (1 - 0.8 z^-1)``)::

    Qc = CS0 / (1 - CS0) * G^-1  ~=  z^(d+m) Nc A H / ((Dc - Nc) K Bs)

* ``Bs`` (monic) holds the plant zeros that may be cancelled; they become controller
  poles. ``Bu~ = Bu / Bu(1)`` holds the others, scaled to unit DC gain: zeros on or outside
  the unit circle (non-minimum phase) and zeros whose s-plane equivalent is poorly damped
  (near ``z = -1`` or lightly damped pairs), which would make the controller ring.
* ``Bu~^-1`` is replaced by the FIR ``H = sum_{j=-m}^{n} h_j z^-j`` with ``m`` non-causal and
  ``n`` causal steps that minimizes ``|| Bu~ * h - delta ||^2`` (time domain; by Parseval the
  integral of ``|Bu~ H - 1|^2`` over frequency) subject to unit DC gain ``sum h = 1``. With
  ``m = 0``, ``n = 1`` this gives the printed factors 0.7248 + 0.2752 z^-1 (rigid) and
  0.5216 + 0.4784 z^-1 (flexible); ``m`` non-causal steps cost ``m`` samples of delay in a
  feedback controller and need a CS0 with at least ``d + m`` delays.
* All plant poles are cancelled by controller zeros (they must be stable); one plant
  integrator cancels the integrator of ``1 / (1 - CS0)``, so the PTC of an axis with an
  integrator has none itself (constant disturbances such as gravity leave an offset).

The achieved closed loop is ``CS = 0.2 z^-1 H Bu~ / (1 - z^-1 + 0.2 z^-1 H Bu~)`` with the
default CS0; :func:`closed_loop` computes it by multiplying the plant and controller
polynomials, not from this formula, so tests check the design against the loop it is used
in.
"""

from dataclasses import dataclass
import math
from typing import Tuple

import numpy as np
from numpy.polynomial import polynomial as poly

#: Relative tolerance under which a plant pole counts as the integrator z = 1.
INTEGRATOR_TOLERANCE = 1e-6


@dataclass(frozen=True)
class DiscreteTF:
    """
    Discrete transfer function in ascending powers of ``z^-1``.

    Parameters
    ----------
    num : tuple of float
        ``num[0] + num[1] z^-1 + ...`` (leading zeros are pure delays and are kept).
    den : tuple of float
        ``den[0] + den[1] z^-1 + ...``; normalized so that ``den[0] = 1``.

    """

    num: Tuple[float, ...]
    den: Tuple[float, ...]

    def __post_init__(self):
        num = np.atleast_1d(np.asarray(self.num, dtype=float))
        den = np.atleast_1d(np.asarray(self.den, dtype=float))
        if num.ndim != 1 or den.ndim != 1 or num.size == 0 or den.size == 0:
            raise ValueError('num and den must be non-empty sequences of numbers')
        if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
            raise ValueError('num and den must be finite')
        if den[0] == 0.0:
            raise ValueError('den[0] must be non-zero (the z^0 coefficient)')
        object.__setattr__(self, 'num', tuple(float(v) for v in num / den[0]))
        object.__setattr__(self, 'den', tuple(float(v) for v in den / den[0]))

    def dc_gain(self):
        """Return the gain at z = 1, ``sum(num) / sum(den)`` (inf for a pole at 1)."""
        d = math.fsum(self.den)
        n = math.fsum(self.num)
        return n / d if d != 0.0 else math.copysign(math.inf, n)

    def poles(self):
        """Return the poles in the z plane (roots of ``den``)."""
        return _roots(self.den)

    def zeros(self):
        """Return the finite non-zero zeros in the z plane (roots of ``num``)."""
        return _roots(self.num)

    def to_dict(self):
        """Return ``{'num': [...], 'den': [...]}`` (plain floats)."""
        return {'num': list(self.num), 'den': list(self.den)}


def _trim(c, tol=0.0):
    """Drop trailing (highest z^-1 power) coefficients that are exactly/nearly zero."""
    c = np.asarray(c, dtype=float)
    scale = np.max(np.abs(c)) if c.size else 0.0
    end = c.size
    while end > 1 and abs(c[end - 1]) <= tol * scale:
        end -= 1
    return c[:end]


def _roots(c):
    """Roots in z of ``c[0] + c[1] z^-1 + ...`` (leading and trailing zeros dropped)."""
    c = np.trim_zeros(np.asarray(c, dtype=float))
    if c.size <= 1:
        return np.zeros(0, dtype=complex)
    # c0 + c1 z^-1 + ... + cn z^-n = z^-n (c0 z^n + ... + cn): np.roots' descending order.
    return np.roots(c).astype(complex)


def _from_roots(roots):
    """Return ``prod(1 - r z^-1)`` as real ascending z^-1 coefficients."""
    if len(roots) == 0:
        return np.ones(1)
    return np.real_if_close(np.poly(np.asarray(roots, dtype=complex)), tol=1e6).real


def _as_tf(value, name):
    if isinstance(value, DiscreteTF):
        return value
    try:
        num, den = value
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a DiscreteTF or a (num, den) pair') from None
    return DiscreteTF(tuple(np.atleast_1d(num)), tuple(np.atleast_1d(den)))


# -------------------------------------------------------------------- discretization
def discretize(model, sample_time):
    """
    Zero-order-hold discretization of a SISO continuous state space.

    Parameters
    ----------
    model : object with ``A, B, C, D`` attributes, or tuple ``(A, B, C, D)``
        Continuous model, e.g. :func:`flexarm_plants.cmm_axis.axis_model`. Constant
        inputs other than ``B`` (gravity) are ignored.
    sample_time : float
        T [s], > 0.

    Returns
    -------
    DiscreteTF
        ``G(z^-1)`` with ``den = det(I - Ad z^-1)``; the numerator comes from the Markov
        parameters ``C Ad^(k-1) Bd`` (no subtraction of nearly equal polynomials, so the
        small numerator coefficients keep their relative accuracy).

    """
    if hasattr(model, 'A'):
        a, b, c, d = model.A, model.B, model.C, model.D
    else:
        try:
            a, b, c, d = model
        except (TypeError, ValueError):
            raise ValueError('model must have A, B, C, D or be an (A, B, C, D) tuple') \
                from None
    a = np.atleast_2d(np.asarray(a, dtype=float))
    n = a.shape[0]
    b = np.asarray(b, dtype=float).reshape(n, -1)
    c = np.asarray(c, dtype=float).reshape(-1, n)
    d = np.asarray(d, dtype=float).reshape(c.shape[0], b.shape[1])
    if a.shape != (n, n) or b.shape[1] != 1 or c.shape[0] != 1:
        raise ValueError('discretize needs a single-input single-output model')
    if not (isinstance(sample_time, (int, float)) and not isinstance(sample_time, bool)
            and math.isfinite(sample_time) and sample_time > 0.0):
        raise ValueError(f'sample_time must be > 0 s (got {sample_time!r})')
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = a
    aug[:n, n] = b[:, 0]
    from scipy.linalg import expm  # 1 s to import: only where a model is discretised
    phi = expm(aug * float(sample_time))
    ad, bd = phi[:n, :n], phi[:n, n]
    den = np.real(np.poly(ad))
    markov = np.empty(n + 1)
    markov[0] = d[0, 0]
    x = bd
    for k in range(1, n + 1):
        markov[k] = float(c[0] @ x)
        x = ad @ x
    num = np.convolve(den, markov)[:n + 1]
    return DiscreteTF(tuple(num), tuple(den))


# ----------------------------------------------------------------------------- design
#: Target complementary sensitivity of the paper (eq. 34).
DEFAULT_CS0 = DiscreteTF((0.0, 0.2), (1.0, -0.8))


@dataclass(frozen=True)
class PtcDesign:
    """
    Result of :func:`design_ptc`.

    Attributes
    ----------
    plant : DiscreteTF
        The plant the design used.
    cs0 : DiscreteTF
        Target complementary sensitivity.
    delay : int
        Plant delay ``d`` (leading zero numerator coefficients).
    gain : float
        ``K = b_d Bu(1)``: plant numerator gain with ``Bs`` monic and ``Bu~(1) = 1``.
    cancelled_zeros : tuple of complex
        Plant zeros cancelled by controller poles (``Bs``).
    replaced_zeros : tuple of complex
        Plant zeros not inverted but approximated by the FIR (``Bu``).
    cancelled_poles : tuple of complex
        Plant poles cancelled by controller zeros (an integrator at z = 1 is cancelled by
        the integrator of ``1 / (1 - CS0)`` instead).
    fir : tuple of float
        ``h_-m .. h_n`` of the approximate inverse of ``Bu~``; ``sum(fir) = 1``.
    noncausal_steps, causal_steps : int
        ``m`` and ``n``.
    controller : DiscreteTF
        Qc(z^-1), input the position error, output the voltage.

    """

    plant: DiscreteTF
    cs0: DiscreteTF
    delay: int
    gain: float
    cancelled_zeros: Tuple[complex, ...]
    replaced_zeros: Tuple[complex, ...]
    cancelled_poles: Tuple[complex, ...]
    fir: Tuple[float, ...]
    noncausal_steps: int
    causal_steps: int
    controller: DiscreteTF

    def to_json_dict(self):
        """Return ``{'plant': {num, den}, 'fir': [...], 'controller': {num, den}}``."""
        return {'plant': self.plant.to_dict(), 'fir': list(self.fir),
                'controller': self.controller.to_dict()}


def zero_damping_ratio(z):
    """
    Damping ratio of the s-plane equivalent ``s = ln(z) / T`` of a z-plane root.

    Parameters
    ----------
    z : complex
        Root in the z plane, ``z != 0`` (``z = 0`` returns 1).

    Returns
    -------
    float
        ``-Re(s) / |s|``, independent of T: 1 on the positive real axis inside the unit
        circle, small near ``z = -1`` and for lightly damped pairs, <= 0 on/outside the
        unit circle.

    """
    z = complex(z)
    if z == 0:
        return 1.0
    s = complex(math.log(abs(z)), math.atan2(z.imag, z.real))
    return -s.real / abs(s) if abs(s) > 0.0 else 0.0


def fir_inverse(bu_normalized, noncausal_steps=0, causal_steps=1):
    """
    Least-squares FIR approximate inverse of a polynomial with unit DC gain.

    Parameters
    ----------
    bu_normalized : array_like
        ``Bu~(z^-1)`` ascending coefficients, ``sum = 1``.
    noncausal_steps, causal_steps : int
        ``m``, ``n`` >= 0: the FIR ``sum_{j=-m}^{n} h_j z^-j``.

    Returns
    -------
    numpy.ndarray
        ``h`` (m + n + 1,) minimizing ``|| Bu~ * h - delta_m ||^2`` (``delta_m``: the unit
        impulse at the sample of ``z^0``) subject to ``sum(h) = 1``.

    """
    b = np.asarray(bu_normalized, dtype=float)
    length = noncausal_steps + causal_steps + 1
    rows = b.size + length - 1
    m = np.zeros((rows, length))
    for j in range(length):
        m[j:j + b.size, j] = b
    target = np.zeros(rows)
    target[noncausal_steps] = 1.0
    # Equality-constrained least squares through its KKT system.
    kkt = np.zeros((length + 1, length + 1))
    kkt[:length, :length] = 2.0 * m.T @ m
    kkt[:length, length] = 1.0
    kkt[length, :length] = 1.0
    rhs = np.concatenate([2.0 * m.T @ target, [1.0]])
    return np.linalg.solve(kkt, rhs)[:length]


def _check_steps(value, name):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ValueError(f'{name} must be an int >= 0 (got {value!r})')
    return int(value)


def design_ptc(plant, cs0=DEFAULT_CS0, noncausal_steps=0, causal_steps=1, zero_radius=1.0,
               zero_damping=0.2):
    """
    Design the feedback precision tracking controller ``Qc = CS0 / (1 - CS0) G^-1``.

    Parameters
    ----------
    plant : DiscreteTF or (num, den)
        Discrete plant, ascending ``z^-1``; all poles stable except at most one at z = 1.
    cs0 : DiscreteTF or (num, den)
        Target complementary sensitivity with ``CS0(1) = 1``; default
        ``0.2 z^-1 / (1 - 0.8 z^-1)``.
    noncausal_steps : int
        ``m`` >= 0 of the FIR (needs ``d + m`` delays in CS0).
    causal_steps : int
        ``n`` >= 0 of the FIR.
    zero_radius : float
        Zeros with ``|z| >= zero_radius`` are replaced (default 1: non-minimum phase).
    zero_damping : float
        Zeros whose s-plane equivalent damping ratio is below this are replaced too
        (default 0.2: a real zero left of about -0.5, or a lightly damped pair).

    Returns
    -------
    PtcDesign

    Raises
    ------
    ValueError
        If the plant is zero, has unstable or repeated integrating poles, blocks DC,
        has more delay than CS0 allows, or CS0 does not have unit DC gain.

    """
    plant = _as_tf(plant, 'plant')
    cs0 = _as_tf(cs0, 'cs0')
    m = _check_steps(noncausal_steps, 'noncausal_steps')
    n = _check_steps(causal_steps, 'causal_steps')
    if not (math.isfinite(zero_radius) and zero_radius > 0.0):
        raise ValueError(f'zero_radius must be > 0 (got {zero_radius!r})')
    if not (math.isfinite(zero_damping) and -1.0 <= zero_damping <= 1.0):
        raise ValueError(f'zero_damping must be in [-1, 1] (got {zero_damping!r})')
    num = np.asarray(plant.num)
    if not np.any(num != 0.0):
        raise ValueError('plant numerator is zero')
    delay = int(np.argmax(num != 0.0))
    b = _trim(num[delay:], 1e-14)
    lead = b[0]
    zeros = _roots(b)
    keep = np.array([abs(z) < zero_radius and zero_damping_ratio(z) >= zero_damping
                     for z in zeros], dtype=bool)
    cancelled_zeros, replaced_zeros = zeros[keep], zeros[~keep]
    bs = _from_roots(cancelled_zeros)
    bu = _from_roots(replaced_zeros)
    bu_dc = math.fsum(bu)
    if abs(bu_dc) < 1e-12 * np.max(np.abs(bu)):
        raise ValueError('plant has a zero at z = 1 (blocks DC): no unit-gain inverse')
    gain = float(lead * bu_dc)
    fir = fir_inverse(bu / bu_dc, m, n)

    den = _trim(np.asarray(plant.den), 1e-14)
    poles = _roots(den)
    integrator = np.abs(poles - 1.0) < INTEGRATOR_TOLERANCE
    if np.count_nonzero(integrator) > 1:
        raise ValueError('plant has more than one pole at z = 1; the PTC cancels one only')
    other = poles[~integrator]
    if np.any(np.abs(other) >= 1.0):
        bad = other[np.abs(other) >= 1.0]
        raise ValueError(f'plant poles {np.round(bad, 6).tolist()} are on or outside the '
                         'unit circle and cannot be cancelled')

    nc = np.asarray(cs0.num)
    if abs(cs0.dc_gain() - 1.0) > 1e-9:
        raise ValueError(f'cs0 must have unit DC gain (got {cs0.dc_gain()!r})')
    cs_delay = int(np.argmax(nc != 0.0)) if np.any(nc != 0.0) else 0
    if delay + m > cs_delay:
        raise ValueError(f'cs0 has {cs_delay} delay(s) but the plant delay {delay} plus '
                         f'{m} non-causal FIR step(s) needs {delay + m}: Qc would be '
                         'non-causal')
    dm = poly.polysub(np.asarray(cs0.den), nc)    # Dc - Nc, has a root at z = 1
    a = den
    if np.any(integrator):
        a, rem_a = poly.polydiv(a, [1.0, -1.0])
        dm, rem_d = poly.polydiv(dm, [1.0, -1.0])
        if np.max(np.abs(rem_a)) > 1e-9 * np.max(np.abs(den)) or \
                np.max(np.abs(rem_d)) > 1e-9:
            raise ValueError('could not divide out the integrator (numerical)')
    controller_num = poly.polymul(poly.polymul(nc[delay + m:], a), fir)
    controller_den = gain * poly.polymul(dm, bs)
    controller = DiscreteTF(tuple(_trim(controller_num)), tuple(_trim(controller_den)))
    return PtcDesign(
        plant=plant, cs0=cs0, delay=delay, gain=gain,
        cancelled_zeros=tuple(complex(z) for z in cancelled_zeros),
        replaced_zeros=tuple(complex(z) for z in replaced_zeros),
        cancelled_poles=tuple(complex(p) for p in poles),
        fir=tuple(float(h) for h in fir), noncausal_steps=m, causal_steps=n,
        controller=controller)


def delayed(tf, samples):
    """
    Return ``z^-samples * tf`` (a computation delay in front of a plant or a target).

    Designing for a one-sample computation delay (the command of sample k acting from
    k + 1) is the same procedure on ``z^-1 G`` with the target ``z^-1 CS0``.
    """
    tf = _as_tf(tf, 'tf')
    samples = _check_steps(samples, 'samples')
    return DiscreteTF((0.0,) * samples + tuple(tf.num), tf.den)


def closed_loop(plant, controller):
    """
    Complementary sensitivity ``G Qc / (1 + G Qc)`` by multiplying the polynomials.

    Parameters
    ----------
    plant, controller : DiscreteTF or (num, den)
        Ascending ``z^-1``.

    Returns
    -------
    DiscreteTF
        ``Gn Qn / (Gd Qd + Gn Qn)``; cancelled plant poles and zeros stay in it as common
        factors (they are closed-loop modes too).

    """
    g = _as_tf(plant, 'plant')
    q = _as_tf(controller, 'controller')
    forward = poly.polymul(g.num, q.num)
    den = poly.polyadd(poly.polymul(g.den, q.den), forward)
    return DiscreteTF(tuple(forward), tuple(den))


# ------------------------------------------------------------------- the PI baseline
def ultimate_gain(plant, sample_time):
    """
    Ultimate gain and period of a proportional loop around a discrete plant.

    Parameters
    ----------
    plant : DiscreteTF or (num, den)
        Discrete plant, stable under small proportional feedback.
    sample_time : float
        T [s] (to express the period in seconds).

    Returns
    -------
    ku : float
        Smallest gain K > 0 at which ``den + K num`` has a root on the unit circle.
    pu : float
        ``2 pi T / angle`` of that root [s].

    Raises
    ------
    ValueError
        If the loop is unstable for small gains or never becomes unstable.

    """
    g = _as_tf(plant, 'plant')
    num, den = np.asarray(g.num), np.asarray(g.den)

    def radius(k):
        return float(np.max(np.abs(_roots(poly.polyadd(den, k * num)))))

    low = 1e-6 / float(np.max(np.abs(num)))
    if radius(low) >= 1.0:
        raise ValueError('the proportional loop is unstable already for small gains')
    high = low
    for _ in range(200):
        high *= 2.0
        if radius(high) >= 1.0:
            break
    else:
        raise ValueError('the proportional loop stays stable for every gain')
    for _ in range(200):
        mid = 0.5 * (low + high)
        if radius(mid) >= 1.0:
            high = mid
        else:
            low = mid
        if high - low <= 1e-12 * high:
            break
    roots = _roots(poly.polyadd(den, high * num))
    critical = roots[np.argmax(np.abs(roots))]
    angle = abs(math.atan2(critical.imag, critical.real))
    period = 2.0 * math.pi * sample_time / angle if angle > 0.0 else math.inf
    return high, period


def ziegler_nichols_pi(plant, sample_time):
    """
    Ziegler-Nichols ultimate-sensitivity PI gains: ``kp = 0.45 Ku``, ``Ti = Pu / 1.2``.

    The paper gives no PI gains; this classical rule, applied to each drive's own discrete
    plant, is the PI baseline of the CMM study (docs/cmm.md).

    Parameters
    ----------
    plant : DiscreteTF or (num, den)
        Discrete plant (input V, output m).
    sample_time : float
        T [s].

    Returns
    -------
    kp, ki : float
        For :class:`flexarm_control.controllers.pi.PositionPi`
        (``u = kp e + I``, ``I += ki T e``): ``ki = kp / Ti``.

    """
    ku, pu = ultimate_gain(plant, sample_time)
    kp = 0.45 * ku
    return kp, kp / (pu / 1.2)


def pi_controller(kp, ki, sample_time):
    """
    Transfer function of the PositionPi law, ``kp + ki T / (1 - z^-1)``.

    Parameters
    ----------
    kp, ki : float
        Gains.
    sample_time : float
        T [s].

    Returns
    -------
    DiscreteTF
        ``((kp + ki T) - kp z^-1) / (1 - z^-1)``.

    """
    return DiscreteTF((kp + ki * sample_time, -kp), (1.0, -1.0))


# ------------------------------------------------------------------------------- CLI
def _fmt(values):
    return '[' + ', '.join(f'{v:.9g}' for v in values) + ']'


def _fmt_roots(roots):
    return '[' + ', '.join(f'{complex(r).real:.6g}' + (
        f'{complex(r).imag:+.6g}j' if abs(complex(r).imag) > 1e-12 else '')
        for r in roots) + ']'


def describe(design, unit='m'):
    """
    Human-readable summary of a design.

    Parameters
    ----------
    design : PtcDesign
        The design.
    unit : str
        Name of the plant output unit.

    Returns
    -------
    list of str
        Lines.

    """
    cl = closed_loop(design.plant, design.controller)
    return [
        f'plant G(z^-1) [{unit}/V]:  num {_fmt(design.plant.num)}',
        f'                     den {_fmt(design.plant.den)}',
        f'  zeros cancelled {_fmt_roots(design.cancelled_zeros)}, replaced by the FIR '
        f'{_fmt_roots(design.replaced_zeros)}; poles cancelled '
        f'{_fmt_roots(design.cancelled_poles)}',
        f'FIR (m={design.noncausal_steps}, n={design.causal_steps}): {_fmt(design.fir)}',
        f'controller Qc(z^-1) [V/{unit}]:  num {_fmt(design.controller.num)}',
        f'                          den {_fmt(design.controller.den)}',
        f'closed loop: DC gain {cl.dc_gain():.9g}, max |pole| '
        f'{max(abs(cl.poles())):.6g}',
    ]


def gains_yaml(design, output_limit):
    """
    ROS parameter block of :class:`~flexarm_control.controllers.ptc.PrecisionTracking`.

    Parameters
    ----------
    design : PtcDesign
        The design.
    output_limit : float
        Saturation [V].

    Returns
    -------
    str
        ``gains:`` mapping with ``numerator``, ``denominator``, ``output_limit``.

    """
    def flow(values):
        return '[' + ', '.join(repr(float(v)) for v in values) + ']'
    return ('gains:\n'
            f'  numerator: {flow(design.controller.num)}\n'
            f'  denominator: {flow(design.controller.den)}\n'
            f'  output_limit: {float(output_limit)!r}\n')
