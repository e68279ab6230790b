"""
The S2 sensitivity map: which physical effect makes the flywheel paper's ranking appear.

The paper (Jatta et al.) ranks DIC lowest in max and RMS path error and PID highest in
chattering; on the ideal simulated rig neither holds (``docs/reproduction.md``). This sweep
crosses the effects the rig model has or is one parameter away from, each from its nominal
value to well past what a real rig has,

* computation delay: 0-4 samples (``command_delay_samples``);
* encoder quantization: the step x1, x10, x100 (``rig.encoder_step``);
* tacho (velocity-measurement) noise: std 1e-3 (nominal), 3e-3, 1e-2, 3e-2 rad/s;
* torque-sensor noise on the drive's torque test point: std 0, 0.02, 0.1 N m
  (``rig.torque_noise_std``, where the rig model has it);
* friction level: Coulomb, static and viscous torques x0 (none), x0.5, x1, x2;

one at a time and each together with every delay, with the four laws (their committed
gains) on the three references (point-to-point, linear, circle; spring attached). Each
run is a plain-loop task on the cluster (the plain loop equals lockstep). For every
setting and reference it records whether each published claim holds and by what margin:

* ``dic_lowest_max`` / ``dic_lowest_rms``: margin = best other law / DIC (> 1: DIC best);
* ``pid_highest_chattering``: margin = PID / highest other law (> 1: PID highest).

``flexarm sweep flywheel-sensitivity [--cluster ...] [--output DIR] [--resume]`` writes
``sweep.md``, ``sweep.json``, ``runs.csv`` and ``sensitivity_map.png``.
"""

import csv
import dataclasses
import json
import math
import os

import numpy as np

from flexarm_control.experiments import flywheel
from flexarm_control.experiments.execution import run_many

SWEEP = 'flywheel-sensitivity'
LAWS = ('pid', 'tarokh', 'dic', 'ddic')
REFERENCES = ('point_to_point', 'linear', 'circle')
NOMINAL = {'delay': 0, 'encoder': 1.0, 'tacho': 1e-3, 'torque_noise': 0.0, 'friction': 1.0}
LEVELS = {'delay': (0, 1, 2, 3, 4), 'encoder': (1.0, 10.0, 100.0),
          'tacho': (1e-3, 3e-3, 1e-2, 3e-2), 'torque_noise': (0.0, 0.02, 0.1),
          'friction': (0.0, 0.5, 1.0, 2.0)}
CLAIMS = ('dic_lowest_max', 'dic_lowest_rms', 'pid_highest_chattering')
_NOMINAL_RIG = {'encoder_step': math.pi * 1e-5, 'coulomb': (0.12, 0.06),
                'static': (0.16, 0.08), 'viscous': (0.04, 0.02)}


def rig_has_torque_noise():
    """Return True when the rig model takes ``torque_noise_std``."""
    from flexarm_plants.flywheel_rig import FlywheelRigParams
    return 'torque_noise_std' in {f.name for f in dataclasses.fields(FlywheelRigParams)}


def settings():
    """
    Return the swept settings: nominal, each effect alone, each effect with every delay.

    Returns
    -------
    list of dict
        ``{'name', 'delay', 'encoder', 'tacho', 'torque_noise', 'friction'}``, unique.

    """
    effects = [k for k in LEVELS if k != 'torque_noise' or rig_has_torque_noise()]
    out, seen = [], set()
    for effect in effects:
        for level in LEVELS[effect]:
            for delay in LEVELS['delay'] if effect != 'delay' else (level,):
                setting = dict(NOMINAL, **{effect: level, 'delay': delay})
                key = tuple(setting[k] for k in NOMINAL)
                if key not in seen:
                    seen.add(key)
                    out.append(dict(setting, name=setting_name(setting)))
    return out


def setting_name(setting):
    """Return a setting's short name, e.g. ``d2-enc10-tacho0.01``; nominal values left out."""
    parts = [f'd{setting["delay"]}']
    for key, label in (('encoder', 'enc'), ('tacho', 'tacho'), ('torque_noise', 'tq'),
                       ('friction', 'fric')):
        if setting[key] != NOMINAL[key]:
            parts.append(f'{label}{setting[key]:g}')
    return '-'.join(parts)


def experiments(chosen=None, stop_after=None):
    """
    Return every run of the sweep: settings x laws x references.

    ``chosen``: the settings (default :func:`settings`); ``stop_after``: simulated seconds
    of each run (default: the whole reference; tests use a fraction).
    """
    out = []
    for setting in (settings() if chosen is None else chosen):
        overrides = [('rig.encoder_step', _NOMINAL_RIG['encoder_step'] * setting['encoder']),
                     ('rig.tacho_noise_std', setting['tacho'])]
        for key in ('coulomb', 'static', 'viscous'):
            overrides.append((f'rig.{key}', [v * setting['friction']
                                             for v in _NOMINAL_RIG[key]]))
        if rig_has_torque_noise():
            overrides.append(('rig.torque_noise_std', setting['torque_noise']))
        for law in LAWS:
            for reference in REFERENCES:
                base = flywheel.make_experiment(law, reference, True)
                out.append(dataclasses.replace(
                    base, name=f'{SWEEP}-{setting["name"]}-{law}-{reference}',
                    stop_after=stop_after,
                    plant_overrides=base.plant_overrides + tuple(overrides),
                    info=dict(base.info, setting=setting['name'], delay=setting['delay'],
                              **{k: setting[k] for k in NOMINAL if k != 'delay'})))
    return out


def plain_options(experiment):
    """Return the plain loop's options of one run: its computation delay."""
    return {'command_delay_samples': int(experiment.info['delay'])}


def evaluate(experiment, recording):
    """Return one run's row (computed in the worker: a few numbers travel back)."""
    result = flywheel.evaluate(experiment, recording)
    info = experiment.info
    path = result.signals.get('path')
    joints = [result.signals[j] for j in flywheel.JOINT_NAMES]
    if path is not None:
        error_max, error_rms, unit = path.max, path.rms, 'mm'
    else:  # point to point: the joints (rad), worst of the two
        error_max = max(s.max for s in joints)
        error_rms = float(np.sqrt(np.mean([s.rms ** 2 for s in joints])))
        unit = 'rad'
    return {'name': experiment.name, 'setting': info['setting'], 'law': info['controller'],
            'reference': info['trajectory'], 'delay': info['delay'],
            'encoder': info['encoder'], 'tacho': info['tacho'],
            'torque_noise': info['torque_noise'], 'friction': info['friction'],
            'max': float(error_max), 'rms': float(error_rms), 'unit': unit,
            'chattering': float(np.mean([result.chattering[j]
                                         for j in flywheel.JOINT_NAMES]))}


def _finite(value):
    return value is not None and math.isfinite(value)


def claims(rows):
    """
    Return, per setting and reference, whether each published claim holds and its margin.

    Returns
    -------
    list of dict
        ``{'setting', 'reference', claim: margin, claim + '_holds': bool}``; a margin is
        None where a law's run is missing or not finite.

    """
    by = {}
    for row in rows:
        by.setdefault((row['setting'], row['reference']), {})[row['law']] = row
    out = []
    for (setting, reference), laws in sorted(by.items()):
        entry = {'setting': setting, 'reference': reference}
        for claim, law, metric, lowest in (('dic_lowest_max', 'dic', 'max', True),
                                           ('dic_lowest_rms', 'dic', 'rms', True),
                                           ('pid_highest_chattering', 'pid', 'chattering',
                                            False)):
            mine = laws.get(law, {}).get(metric)
            others = [laws[o][metric] for o in LAWS if o != law and o in laws]
            margin = None
            if _finite(mine) and others and all(_finite(v) for v in others) and mine > 0:
                margin = (min(others) / mine) if lowest else (mine / max(others))
            entry[claim] = margin
            entry[claim + '_holds'] = margin is not None and margin > 1.0
        out.append(entry)
    return out


def summary(claim_rows, settings_list):
    """Return per setting: how many references each claim holds on, and the mean margin."""
    out = []
    for setting in settings_list:
        entries = [c for c in claim_rows if c['setting'] == setting['name']]
        row = dict(setting)
        for claim in CLAIMS:
            margins = [c[claim] for c in entries if c[claim] is not None]
            row[f'{claim}_holds'] = sum(c[claim + '_holds'] for c in entries)
            row[f'{claim}_margin'] = (float(np.exp(np.mean(np.log(margins))))
                                      if margins else None)
        row['all_hold'] = sum(all(c[k + '_holds'] for k in CLAIMS) for c in entries)
        row['references'] = len(entries)
        out.append(row)
    return out


def run_sweep(output_dir, cluster='local', progress=True, resume=False, chosen=None,
              stop_after=None):
    """
    Run the sweep and write its tables and figure into ``output_dir``.

    ``chosen`` and ``stop_after`` as for :func:`experiments` (a smaller sweep).

    Returns
    -------
    dict
        ``rows`` (one per run), ``claims``, ``summary``, ``failures``, ``resumed``.

    """
    from flexarm_control.experiments.study import load_run_result, save_run_result
    runs_dir = os.path.join(output_dir, 'runs')
    rows, todo, resumed = [], [], []
    chosen = settings() if chosen is None else chosen
    for experiment in experiments(chosen, stop_after):
        done = load_run_result(runs_dir, experiment.name) if resume else None
        if done is None:
            todo.append(experiment)
        else:
            rows.append(done['row'])
            resumed.append(experiment.name)

    def on_result(experiment, recording, row):
        save_run_result(runs_dir, experiment.name, {'row': row, 'traces': {}})
        rows.append(row)
    failures = run_many(todo, on_result, through_ros=False, cluster=cluster,
                        progress=progress, evaluate=evaluate, plain_options=plain_options,
                        raise_failures=False, label=SWEEP, keep_recording=False)
    rows.sort(key=lambda r: r['name'])
    claim_rows = claims(rows)
    table = summary(claim_rows, chosen)
    write_outputs(output_dir, rows, claim_rows, table, failures)
    return {'rows': rows, 'claims': claim_rows, 'summary': table, 'failures': failures,
            'resumed': resumed}


def _fmt(value, digits=2):
    return '–' if value is None else f'{value:.{digits}f}'


def markdown(table, runs):
    """Return ``sweep.md``: one line per setting, strongest first."""
    lines = [f'# S2 sensitivity map ({runs} runs, plain loop = lockstep)', '',
             'Per setting: on how many of the 3 references each published claim holds, and '
             'its geometric-mean margin (> 1: holds; DIC claims: best other law / DIC; '
             'chattering: PID / highest other law).', '',
             '| setting | delay | encoder × | tacho std | torque noise | friction × | '
             'DIC lowest max | DIC lowest RMS | PID highest chattering | all three |',
             '|---|---:|---:|---:|---:|---:|---|---|---|---:|']
    order = sorted(table, key=lambda r: (-r['all_hold'], -(r['dic_lowest_rms_margin'] or 0)))
    for r in order:
        cells = [f'{r[f"{c}_holds"]}/{r["references"]} ({_fmt(r[f"{c}_margin"])})'
                 for c in CLAIMS]
        lines.append(f'| {r["name"]} | {r["delay"]} | {r["encoder"]:g} | {r["tacho"]:g} | '
                     f'{r["torque_noise"]:g} | {r["friction"]:g} | ' + ' | '.join(cells)
                     + f' | {r["all_hold"]}/{r["references"]} |')
    return lines


def write_outputs(output_dir, rows, claim_rows, table, failures):
    """Write ``sweep.md``, ``sweep.json``, ``runs.csv`` and ``sensitivity_map.png``."""
    from flexarm_control.provenance import provenance
    os.makedirs(output_dir, exist_ok=True)
    with open(os.path.join(output_dir, 'sweep.md'), 'w', encoding='utf-8') as f:
        f.write('\n'.join(markdown(table, len(rows))) + '\n')
    with open(os.path.join(output_dir, 'sweep.json'), 'w', encoding='utf-8') as f:
        json.dump({'sweep': SWEEP, 'summary': table, 'claims': claim_rows,
                   'failures': [{'name': x.name, 'error': x.error} for x in failures],
                   'provenance': provenance()}, f, indent=1)
    if rows:
        with open(os.path.join(output_dir, 'runs.csv'), 'w', newline='',
                  encoding='utf-8') as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    plot_map(table, os.path.join(output_dir, 'sensitivity_map.png'))


def plot_map(table, path):
    """Heat map: margin of each claim (columns) per setting (rows), log colour scale."""
    from flexarm_control.evaluation.report import headless_pyplot, save_figure
    plt = headless_pyplot()
    from matplotlib.colors import LogNorm
    names = [r['name'] for r in table]
    data = np.array([[r[f'{c}_margin'] if r[f'{c}_margin'] is not None else np.nan
                      for c in CLAIMS] for r in table], dtype=float)
    fig, ax = plt.subplots(figsize=(6.5, max(3.0, 0.17 * len(names) + 1.2)))
    image = ax.imshow(data, aspect='auto', cmap='RdBu', norm=LogNorm(vmin=0.5, vmax=2.0))
    ax.set_xticks(range(len(CLAIMS)), ['DIC lowest\nmax', 'DIC lowest\nRMS',
                                       'PID highest\nchattering'])
    ax.set_yticks(range(len(names)), names, fontsize=6)
    fig.colorbar(image, ax=ax, label='margin (> 1: the published claim holds)')
    ax.set_title('S2: published ranking vs rig effects (geometric mean over 3 references)',
                 fontsize=8)
    save_figure(fig, path, dpi=130)
