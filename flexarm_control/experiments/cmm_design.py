"""
The CMM axes' discrete plants from the plant model, and ``flexarm design ptc`` (no ROS).

:func:`cmm_plant` discretizes a CMM axis of :mod:`flexarm_plants.cmm_axis` (ZOH, through
:func:`~flexarm_control.design.ptc_design.discretize`): the published plants (36), (38)
the PTC is designed on. It lives here, above the plants and the design procedures, so that
``design/ptc_design.py`` stays pure design math that takes any plant transfer function.
"""

import argparse
import json
import math
import sys

import numpy as np

from flexarm_control.design import add_design_parser
from flexarm_control.design.ptc_design import (
    DEFAULT_CS0, delayed, describe, design_ptc, DiscreteTF, discretize, gains_yaml,
    ultimate_gain, ziegler_nichols_pi)
from flexarm_plants.cmm_axis import axis_model, CmmAxesParams, printed_output_unit

PLANT_CHOICES = ('cmm-rigid', 'cmm-flexible')


def cmm_plant(name, sample_time=0.004, axis=1, params=None, printed_units=False):
    """
    Discrete plant of one CMM axis from ``flexarm_plants.cmm_axis``.

    Parameters
    ----------
    name : str
        ``'cmm-rigid'`` or ``'cmm-flexible'``.
    sample_time : float
        T [s].
    axis : int
        1, 2 or 3 (the published plants are axis 1: m1..m5 moved).
    params : CmmAxesParams, optional
        Default Table 1.
    printed_units : bool
        Output in the published plants' unit (:func:`printed_output_unit`) instead of m.

    Returns
    -------
    DiscreteTF
        From voltage [V] to carriage position [m] (or printed units).

    """
    if name not in PLANT_CHOICES:
        raise ValueError(f'plant must be one of {", ".join(PLANT_CHOICES)} (got {name!r})')
    params = params or CmmAxesParams()
    model = axis_model(axis, name.split('-', 1)[1], params)
    tf = discretize(model, sample_time)
    if printed_units:
        scale = printed_output_unit(params)
        tf = DiscreteTF(tuple(np.asarray(tf.num) / scale), tf.den)
    return tf


# ------------------------------------------------------------------------------- CLI
def _error(message):
    print(f'flexarm design ptc: error: {message}', file=sys.stderr)
    return 2


def _positive_float(text, name):
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number (got {text!r})') from None
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f'{name} must be > 0 (got {text!r})')
    return value


def _run_cli(args):
    try:
        if args.plant not in PLANT_CHOICES:
            raise ValueError(f'--plant must be one of {", ".join(PLANT_CHOICES)} '
                             f'(got {args.plant!r})')
        sample_time = _positive_float(args.T, '--T')
        output_limit = _positive_float(args.output_limit, '--output-limit')
        if args.axis not in ('1', '2', '3'):
            raise ValueError(f'--axis must be 1, 2 or 3 (got {args.axis!r})')
        if args.json and args.yaml:
            raise ValueError('--json and --yaml exclude each other')
        if args.pi and args.json:
            raise ValueError('--json prints the PTC design; use --pi with --yaml or alone')
        delay = int(args.delay) if str(args.delay).isdigit() else -1
        if delay < 0:
            raise ValueError(f'--delay must be an integer >= 0 (got {args.delay!r})')
        plant = delayed(cmm_plant(args.plant, sample_time, int(args.axis),
                                  printed_units=args.printed_units), delay)
        design = design_ptc(plant, cs0=delayed(DEFAULT_CS0, delay))
        kp, ki = ziegler_nichols_pi(plant, sample_time)
    except ValueError as exc:
        return _error(exc)
    unit = 'printed unit' if args.printed_units else 'm'
    if args.json:
        print(json.dumps(design.to_json_dict()))
    elif args.yaml and args.pi:
        print(f'gains:\n  kp: {kp!r}\n  ki: {ki!r}\n  output_limit: {output_limit!r}')
    elif args.yaml:
        print(gains_yaml(design, output_limit), end='')
    elif args.pi:
        ku, pu = ultimate_gain(plant, sample_time)
        print(f'{args.plant}, axis {args.axis}, T = {sample_time:g} s: Ziegler-Nichols PI')
        print(f'ultimate gain Ku = {ku:.9g} V/{unit}, period Pu = {pu:.9g} s')
        print(f'kp = 0.45 Ku = {kp:.9g} V/{unit}, ki = kp / (Pu / 1.2) = {ki:.9g} '
              f'V/({unit} s)')
    else:
        print(f'{args.plant}, axis {args.axis}, T = {sample_time:g} s')
        print('\n'.join(describe(design, unit)))
    return 0


def register_cli(subparsers):
    """Add ``flexarm design ptc`` (see :mod:`flexarm_control.design`)."""
    parser = add_design_parser(
        subparsers, 'ptc', 'precision tracking controller of a CMM axis (SPEC S3)',
        'Discretize a CMM axis (ZOH) and design the feedback PTC '
        'Qc = CS0/(1-CS0) G^-1 with CS0 = 0.2 z^-1/(1 - 0.8 z^-1) and a 2-tap FIR in '
        'place of the non-minimum-phase zeros. Coefficients in ascending powers of z^-1.')
    parser.add_argument('--plant', required=True, metavar='{cmm-rigid,cmm-flexible}',
                        help='axis drive model')
    parser.add_argument('--T', default='0.004', help='sample time, s (default 0.004)')
    parser.add_argument('--axis', default='1', help='CMM axis 1, 2 or 3 (default 1: the '
                        'axis of the published plants)')
    parser.add_argument('--printed-units', action='store_true',
                        help="plant output in the paper's unit (N*0.3048/(2 pi) m) "
                        'instead of metres')
    parser.add_argument('--json', action='store_true',
                        help='print {"plant", "fir", "controller"} as JSON')
    parser.add_argument('--yaml', action='store_true',
                        help='print the gains block of a ptc controller config')
    parser.add_argument('--pi', action='store_true',
                        help='the Ziegler-Nichols PI baseline of the same plant instead')
    parser.add_argument('--delay', default='0',
                        help='computation delay in samples (the command of sample k acts '
                        'from k + delay): design for z^-delay G with the target '
                        'z^-delay CS0 (default 0)')
    parser.add_argument('--output-limit', default='1000.0',
                        help='output_limit written by --yaml, V (default 1000: none of '
                        'the study reaches it)')
    parser.set_defaults(func=_run_cli)
    return parser


if __name__ == '__main__':  # pragma: no cover
    _p = argparse.ArgumentParser(prog='flexarm design')
    register_cli(_p.add_subparsers(dest='design', required=True))
    _a = _p.parse_args()
    sys.exit(_a.func(_a))
