"""
Tuning of the flywheel study's laws, by the paper's procedure, re-runnable by a command.

The paper tunes each law "PD part first, then the integral/switching terms up to
vibration". Here that procedure is the same for every law:

1. PD part: the cascaded PID's proportional part, ``u = Kv*(Kp*e + de/dt)``, from the pole
   placement of ``docs/tuning.md`` (``config/flywheel_pid.yaml``). Every law gets it as its
   linear part: PID keeps it; Tarokh ``lam = Kp, k = Kv``; DIC ``c = Kp, l = Kv``; DDIC
   ``c = Kp, ke = Kv*Ts/J`` (its increment ``ke*J*dsigma/Ts`` is the linear term).
2. The law's own integral/switching gains are swept on a grid (circle, coupled, plain
   loop); "vibration" is a chattering index more than :data:`VIBRATION_RATIO` times the
   PD-only one, or a run whose path error exceeds the PD-only one. Among the grid points
   below vibration the one with the lowest RMS path error is kept.

Gains scale with each joint's inertia (J1/J2 = 2.5), so one grid value means the same
closed-loop behaviour on both joints. ``flexarm tune flywheel`` re-runs this and rewrites
``config/flywheel_<law>.yaml`` (not the PID's: it keeps its pole-placement design, whose
integral gain the sweep confirms); the sweeps are tabulated in ``tuning.md``.
"""

import itertools
import os
import tempfile

import numpy as np
import yaml

from flexarm_control.experiments import flywheel, runner
from flexarm_control.experiments.execution import run_many

#: Chattering index (mean of the joints) above VIBRATION_RATIO x the PD-only one = vibration.
VIBRATION_RATIO = 1.5
TUNING_TRAJECTORY = 'circle'
OUTPUT_LIMITS = {'joint1': 8.0, 'joint2': 5.0}
INERTIA = {'joint1': 0.2, 'joint2': 0.08}

#: Per law: the grid of its own gains, per unit inertia of the joint (x J in N m units).
GRIDS = {
    'pid': {'velocity_ki': (0.0, 1.0, 3.0, 10.0, 15.1, 30.0, 60.0)},
    'tarokh': {'p': (0.0, 1e6, 1e7, 3e7), 'q': (0.0, 100.0, 1000.0, 3000.0)},
    'dic': {'k': (0.0, 0.01, 0.05, 0.2, 0.5), 'h': (0.0, 10.0, 50.0, 200.0, 800.0)},
    'ddic': {'k': (0.0, 0.02, 0.075, 0.3, 1.0)},
}
#: Tarokh's integrals only grow; bounded, the sampled loop stays stable (docs/controllers.md).
TAROKH_INTEGRAL_LIMITS = {'integral_square_limit': 3e-5, 'integral_abs_limit': 3e-3}
#: Gains that scale with the joint inertia (per unit J in GRIDS); the others do not.
SCALED = {'pid': (), 'tarokh': ('p', 'q'), 'dic': ('k', 'h'), 'ddic': ('k',)}
#: Tarokh's boundary layer (sat replaces sign, SPEC S2), rad/s.
TAROKH_BOUNDARY_LAYER = 0.01


#: Bandwidth scale of the shared PD part (1: the PID's design). A compliant real rig
#: "vibrates" at a lower bandwidth; PD_SCALE < 1 emulates that limit (docs/reproduction.md).
PD_SCALE = 1.0


def pd_part(scale=None):
    """
    Return ``{joint: (Kp, Kv, pid_gains)}`` from the PID configuration.

    ``scale`` multiplies both PD poles (Kp and Kv scale with it; default :data:`PD_SCALE`).
    """
    scale = PD_SCALE if scale is None else scale
    params = runner.resolved_parameters(flywheel.make_experiment('pid', 'circle', True))
    out = {}
    for node, p in params.items():
        if node == runner.SIMULATOR_NODE:
            continue
        g = dict(p['gains'])
        g['position_kp'] = float(g['position_kp']) * scale
        g['velocity_kp'] = float(g['velocity_kp']) * scale
        g['velocity_ki'] = float(g['velocity_ki']) * scale ** 2
        out[p['joint_name']] = (g['position_kp'], g['velocity_kp'], g)
    return out


def law_gains(law, joint, values, sample_time=0.001):
    """
    Return the gains mapping of ``law`` on ``joint`` for one grid point.

    Parameters
    ----------
    law : str
        ``pid``, ``tarokh``, ``dic`` or ``ddic``.
    joint : str
        ``joint1`` or ``joint2``.
    values : dict
        The law's own gains per unit inertia (see :data:`GRIDS`).
    sample_time : float
        Ts, s (DDIC's linear term depends on it).

    """
    kp, kv, pid = pd_part()[joint]
    j = INERTIA[joint]
    scaled = {k: (v * j if k in SCALED[law] else v) for k, v in values.items()}
    limit = OUTPUT_LIMITS[joint]
    if law == 'pid':
        gains = dict(pid)
        # velocity_ki in GRIDS is the integral gain per unit Kv (1/s): Ki = Kv * value.
        gains['velocity_ki'] = kv * float(values['velocity_ki'])
        return gains
    if law == 'tarokh':
        return {'lam': kp, 'k': kv, 'boundary_layer': TAROKH_BOUNDARY_LAYER,
                'output_limit': limit, 'inertia': j, **TAROKH_INTEGRAL_LIMITS, **scaled}
    if law == 'dic':
        return {'c': kp, 'l': kv, 'output_limit': limit, 'inertia': j, **scaled}
    if law == 'ddic':
        # DDIC's increment ke*J*dsigma/Ts is its linear term: ke*J/Ts = Kv.
        return {'c': kp, 'ke': kv * sample_time / j, 'inertia': j, 'output_limit': limit,
                **scaled}
    raise ValueError(f'unknown law {law!r}')


def controller_document(law, values):
    """Return the controller YAML document (both joints) for one grid point."""
    doc = {}
    for node, joint in flywheel.CONTROLLER_NODES.items():
        doc[node] = {'ros__parameters': {
            'joint_name': joint, 'controller_type': 'cascaded_pid' if law == 'pid' else law,
            'sample_time': 0.001, 'gains': law_gains(law, joint, values)}}
    return doc


def _grid_experiment(law, index, values, directory):
    """Write the grid point's controller file; return its circle-coupled experiment."""
    path = os.path.join(directory, f'{law}-{index}.yaml')
    with open(path, 'w') as f:
        yaml.safe_dump(controller_document(law, values), f)
    base = flywheel.make_experiment('pid', TUNING_TRAJECTORY, True)
    return runner.Experiment(f'tune-{law}-{index}', base.plant_config, path, base.trajectory,
                             plant_overrides=base.plant_overrides, study='flywheel',
                             info=dict(base.info, controller=law))


def tune_law(law, cluster='local', progress=print, command_delay_samples=0):
    """
    Sweep one law's grid; return (chosen values, rows of the sweep).

    Each row: the grid values, path max/rms (mm), chattering (mean of joints, N m) and
    whether it counts as vibration. ``command_delay_samples``: the computation delay the
    sweep's plain-loop runs have (0: the ideal lockstep; 1: a digital rig's).
    """
    grid = GRIDS[law]
    names = list(grid)
    points = [dict(zip(names, combo)) for combo in itertools.product(*grid.values())]
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        exps = [_grid_experiment(law, i, values, tmp) for i, values in enumerate(points)]
        run_many(exps, lambda e, r, m: results.__setitem__(e.name, m),
                 through_ros=False, cluster=cluster, progress=None,
                 evaluate=flywheel.evaluate,
                 plain_options={'command_delay_samples': command_delay_samples})
    rows = []
    for e, values in zip(exps, points):
        m = results[e.name]
        rows.append(dict(values, path_max_mm=m.signals['path'].max,
                         path_rms_mm=m.signals['path'].rms,
                         chattering=float(np.mean(list(m.chattering.values())))))
    pd_only = [r for r in rows if all(r[k] == 0.0 for k in names)]
    reference = pd_only[0] if pd_only else min(rows, key=lambda r: r['chattering'])
    for r in rows:
        r['vibration'] = bool(r['chattering'] > VIBRATION_RATIO * reference['chattering']
                              or not np.isfinite(r['path_max_mm'])
                              or r['path_max_mm'] > reference['path_max_mm'] * 1.0001
                              and r is not reference)
    calm = [r for r in rows if not r['vibration']] or [reference]
    best = min(calm, key=lambda r: r['path_rms_mm'])
    if progress:
        progress(f'{law}: chose {dict((k, best[k]) for k in names)} '
                 f'(path rms {best["path_rms_mm"]:.4f} mm, chattering '
                 f'{best["chattering"]:.4f} N m; PD only {reference["path_rms_mm"]:.4f} mm, '
                 f'{reference["chattering"]:.4f} N m)')
    return {k: best[k] for k in names}, rows


def delay_config_name(law, command_delay_samples):
    """Return the config file of a law tuned with a computation delay (d > 0)."""
    base = flywheel.CONTROLLER_CONFIGS[law]
    return base if not command_delay_samples else \
        base.replace('.yaml', f'_delay{command_delay_samples}.yaml')


def write_config(law, values, path=None, command_delay_samples=0):
    """Write ``config/flywheel_<law>[_delay<d>].yaml``: tuned gains, a header saying how."""
    path = path or runner.config_path(delay_config_name(law, command_delay_samples))
    doc = controller_document(law, values)
    delay = ('' if not command_delay_samples else
             f'# Tuned with a computation delay of {command_delay_samples} sample(s) '
             '(the command of sample k acting\n'
             f'# from k + {command_delay_samples}, docs/reproduction.md "Computation delay"): '
             'flywheel_tuning.tune(command_delay_samples=\n'
             f'# {command_delay_samples}); use it with that delay.\n')
    header = (f'# {law} for the two-flywheel rig, one node per joint. Tuned by\n'
              '# `flexarm tune flywheel` (flexarm_control/experiments/flywheel_tuning.py):\n'
              '# PD part = the PID\'s (Kp, Kv); own gains per unit inertia '
              f'{values} swept on the\n# circle (coupled), kept the lowest RMS path '
              f'error below vibration (chattering > {VIBRATION_RATIO} x PD only).\n'
              + delay)
    with open(path, 'w') as f:
        f.write(header)
        yaml.safe_dump(doc, f, sort_keys=False)
    return path


def sweep_markdown(law, rows, chosen):
    """Return the sweep of one law as a Markdown table."""
    names = list(GRIDS[law])
    lines = [f'### {law}', '', '| ' + ' | '.join(names) + ' | path max (mm) | '
             'path rms (mm) | chattering (N m) | vibration | chosen |',
             '|' + '---|' * (len(names) + 5)]
    for r in rows:
        mark = 'yes' if all(r[k] == chosen[k] for k in names) else ''
        lines.append('| ' + ' | '.join(f'{r[k]:g}' for k in names)
                     + f' | {r["path_max_mm"]:.4f} | {r["path_rms_mm"]:.4f} | '
                     f'{r["chattering"]:.4f} | {"yes" if r["vibration"] else ""} | '
                     f'{mark} |')
    return lines + ['']


def tune(laws=None, output_dir=None, write=True, cluster='local', progress=print,
         command_delay_samples=0):
    """
    Tune every law (plain loop), write its config and the sweep tables.

    With ``command_delay_samples`` > 0 the sweeps run with that computation delay and the
    configs go to ``config/flywheel_<law>_delay<d>.yaml`` (the committed ones untouched).

    Returns
    -------
    dict
        ``{law: (chosen values, sweep rows)}``.

    """
    out = {}
    delay = command_delay_samples
    lines = ['# Flywheel tuning sweeps (circle, coupled, plain loop'
             + (f', computation delay {delay} sample(s))' if delay else ')'), '']
    for law in laws or GRIDS:
        chosen, rows = tune_law(law, cluster=cluster, progress=progress,
                                command_delay_samples=delay)
        out[law] = (chosen, rows)
        lines += sweep_markdown(law, rows, chosen)
        # The PID keeps its pole-placement design (docs/tuning.md): its sweep is reported
        # to show that design is already at the sweep's optimum (within quantization).
        if write and law != 'pid':
            path = write_config(law, chosen, command_delay_samples=delay)
            if progress:
                progress(f'  wrote {path}')
    if output_dir:
        os.makedirs(output_dir, exist_ok=True)
        with open(os.path.join(output_dir, 'tuning.md'), 'w') as f:
            f.write('\n'.join(lines))
    return out
