"""
The studies' tuned laws with a computation delay: plain loop, d = 0 against d = 1 (no ROS).

On a digital rig the command computed from sample k acts from sample k + 1 (one sample
of computation delay); the lockstep runs and the committed gains assume it acts at once
(``d = 0``). :func:`run_delay_study` re-runs each study's headline experiments with
``command_delay_samples = d`` in the plain loop and tabulates each one's headline metric
at every d, with a verdict; ``docs/reproduction.md`` ("Computation delay") has the table.
Delay-robust gains, re-tuned by each law's documented procedure with d = 1, are the
``config/*_delay1.yaml`` files; ``--configs`` runs them in place of the committed ones::

    python -m flexarm_control.experiments.delay_study [--delays 0 1] [--markdown F]
        [--json F] [--configs flywheel_pid.yaml=flywheel_pid_delay1.yaml ...]
"""

import argparse
from dataclasses import replace
import json
import math
import sys

import numpy as np

from flexarm_control.experiments import cmm, flexible_arm, flywheel
from flexarm_control.experiments.execution import run_many

#: Ratio d=1 / d=0 of an error metric from which a law counts as "much worse".
MUCH_WORSE = 2.0
#: Ratio from which it counts as "worse" (its inverse: "better"; between: unchanged).
WORSE = 1.25
#: Ratio (or a non-finite metric) from which the loop counts as unstable.
UNSTABLE = 100.0


def experiments():
    """Return the experiments of the delay study by name (each study's headline runs)."""
    out = {}
    fly = flywheel.experiments()
    for law in flywheel.available_controllers():
        for trajectory in ('point_to_point', 'linear', 'circle'):
            for coupled in (True, False):
                e = fly[flywheel.experiment_name(law, trajectory, coupled)]
                out[e.name] = e
    arm = flexible_arm.experiments()
    for law in ('gpi', 'pi', 'integral'):
        for friction in ('coulomb', 'frictionless'):
            e = arm[f'arm-{law}-omega1x-{friction}']
            out[e.name] = e
    for name, e in cmm.experiments().items():
        if e.info.get('output_limit') is None:
            out[name] = e
    return out


def law_of(experiment):
    """Return ``(study, law)`` of an experiment of the delay study."""
    info = experiment.info
    if experiment.study == 'cmm':
        return 'cmm', f"{info['controller']} ({info['drive']})"
    return experiment.study, info['controller']


def headline(experiment, evaluation):
    """
    Return ``(metric name, value)`` pairs: the study's headline metrics of one run.

    Flywheel: path error max and RMS (mm) on the linear and circle paths, the max joint
    error (encoder steps, worse joint) point to point, and the chattering index (N·m,
    mean of the joints); flexible arm: tip error RMS (mrad) and the final tip error
    (encoder steps); CMM: the maximum contour error (mm).
    """
    if experiment.study == 'flywheel':
        chattering = float(np.mean(list(evaluation.chattering.values())))
        if experiment.info['trajectory'] == 'point_to_point':
            step = math.pi * 1e-5
            worst = max(evaluation.signals[j].max for j in ('joint1', 'joint2')) / step
            return [('max joint error [steps]', worst), ('chattering [N·m]', chattering)]
        path = evaluation.signals['path']
        return [('path max [mm]', path.max), ('path rms [mm]', path.rms),
                ('chattering [N·m]', chattering)]
    if experiment.study == 'flexible-arm':
        return [('tip rms [mrad]', evaluation['tip']['rms']),
                ('final tip error [steps]', evaluation['final_tip_error_steps'])]
    return [('contour max [mm]', evaluation['contour']['max'])]


def evaluate(experiment, recording):
    """Evaluate a run with its study's evaluation (in the worker)."""
    module = {'flywheel': flywheel, 'flexible-arm': flexible_arm, 'cmm': cmm}
    return headline(experiment, module[experiment.study].evaluate(experiment, recording))


def verdict(values):
    """Return the verdict of a metric's values over the delays (first: d = 0)."""
    base, worst = values[0], max(values[1:], default=values[0])
    if not all(math.isfinite(v) for v in values):
        return 'unstable'
    if base <= 0.0:
        return 'unchanged' if worst <= 0.0 else 'worse'
    ratio = worst / base
    if ratio >= UNSTABLE:
        return 'unstable'
    if ratio >= MUCH_WORSE:
        return 'much worse'
    if ratio >= WORSE:
        return 'worse'
    if ratio <= 1.0 / WORSE:
        return 'better'
    return 'unchanged'


def with_configs(experiment, configs):
    """Return the experiment with its controller config replaced as ``configs`` says."""
    config = configs.get(experiment.controller_config)
    if config is None:
        return experiment
    return replace(experiment, controller_config=config)


def run_delay_study(delays=(0, 1), names=None, configs=None, cluster='local', progress=None):
    """
    Run the delay study; return one row per experiment and metric.

    Parameters
    ----------
    delays : sequence of int
        The computation delays (samples), the first the reference (normally 0).
    names : sequence of str, optional
        Subset of :func:`experiments`.
    configs : dict, optional
        ``{committed controller config: replacement}`` (e.g. the ``*_delay1.yaml``).
    cluster : str or distributed.Client
        Where the plain-loop runs execute (:mod:`flexarm_control.cluster`).
    progress : callable(str), optional
        One line per finished run.

    Returns
    -------
    list of dict
        ``study``, ``law``, ``experiment``, ``config``, ``metric``, ``values`` (one per
        delay), ``delays`` and ``verdict``.

    """
    table = experiments()
    chosen = [with_configs(table[n], configs or {}) for n in sorted(names or table)]
    results = {}
    from flexarm_control.cluster import open_client
    with open_client(cluster) as client:  # one cluster for every delay
        for d in delays:
            run_many(chosen, lambda e, r, m: results.__setitem__((e.name, d), m),
                     through_ros=False, cluster=client, progress=progress,
                     evaluate=evaluate, plain_options={'command_delay_samples': d})
    rows = []
    for e in chosen:
        study, law = law_of(e)
        per_delay = [dict(results[(e.name, d)]) for d in delays]
        for metric, _ in results[(e.name, delays[0])]:
            values = [float(m[metric]) for m in per_delay]
            rows.append({'study': study, 'law': law, 'experiment': e.name,
                         'config': e.controller_config, 'metric': metric,
                         'delays': list(delays), 'values': values,
                         'verdict': verdict(values)})
    return rows


def _fmt(value):
    if not math.isfinite(value):
        return str(value)
    if value == 0.0:
        return '0'
    return f'{value:.3g}' if abs(value) < 1e4 else f'{value:.2e}'


def markdown(rows):
    """Return the rows as a Markdown table (one line per experiment and metric)."""
    delays = rows[0]['delays'] if rows else [0, 1]
    lines = ['| law | experiment | metric | ' + ' | '.join(f'd = {d}' for d in delays)
             + ' | verdict |', '|' + '---|' * (len(delays) + 4)]
    for r in rows:
        lines.append(f"| {r['law']} | {r['experiment']} | {r['metric']} | "
                     + ' | '.join(_fmt(v) for v in r['values']) + f" | {r['verdict']} |")
    return '\n'.join(lines) + '\n'


def _configs(pairs):
    out = {}
    for pair in pairs or ():
        committed, sep, replacement = pair.partition('=')
        if not sep or not committed or not replacement:
            raise ValueError(f'--configs takes COMMITTED=REPLACEMENT (got {pair!r})')
        out[committed] = replacement
    return out


def main(argv=None):
    """Run the delay study from the command line (one-line errors)."""
    parser = argparse.ArgumentParser(prog='python -m flexarm_control.experiments.delay_study',
                                     description=__doc__.splitlines()[1])
    parser.add_argument('--delays', type=int, nargs='+', default=[0, 1])
    parser.add_argument('--names', nargs='+', help='a subset of the experiments')
    parser.add_argument('--configs', nargs='+', metavar='COMMITTED=REPLACEMENT',
                        help='run other controller configs in place of the committed ones')
    parser.add_argument('--markdown', help='write the table to this file')
    parser.add_argument('--json', help='write the rows to this file')
    parser.add_argument('--cluster', default='local', help='local[:N] or tcp://HOST:PORT')
    args = parser.parse_args(argv)
    try:
        if any(d < 0 for d in args.delays):
            raise ValueError('--delays must be >= 0')
        unknown = sorted(set(args.names or ()) - set(experiments()))
        if unknown:
            raise ValueError(f'unknown experiments: {", ".join(unknown)}')
        rows = run_delay_study(args.delays, args.names, _configs(args.configs), args.cluster,
                               progress=print)
    except (ValueError, OSError) as exc:
        print(f'delay_study: {exc}', file=sys.stderr)
        return 2
    text = markdown(rows)
    print(text)
    if args.markdown:
        with open(args.markdown, 'w') as f:
            f.write(text)
    if args.json:
        # Where the numbers came from, as every results file of the project records it.
        from flexarm_control.provenance import provenance
        with open(args.json, 'w') as f:
            json.dump({'delays': args.delays, 'rows': rows, 'provenance': provenance()}, f,
                      indent=1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
