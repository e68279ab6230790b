"""
The whole two-flywheel study (SPEC S2): every run, the paper's tables and figures.

The study module of ``flexarm study flywheel`` (the interface of
:mod:`flexarm_control.experiments.study`; the experiments and their evaluation are in
:mod:`flexarm_control.experiments.flywheel`). :func:`prepare` identifies friction (if the
model files are missing); the runs are every law on every trajectory, coupled and not,
without and with friction compensation, and the linear-duration sweep; :func:`tables`
writes ``study.md`` (our tables next to the published ones, in the paper's layout),
``study.json``/``runs.csv`` (every number) and :func:`figures` the figures.
"""

import os

import numpy as np

from flexarm_control.evaluation.metrics import ENCODER_STEP_RAD
from flexarm_control.experiments import flywheel, friction_identification, runner
from flexarm_control.experiments.flywheel import (  # noqa: F401 (the study interface)
    evaluate, experiments, get_experiment, write_reports)
from flexarm_control.experiments.study import (
    figure_writer, find_row as _find, format_fixed, StudyTables, study_runner)
from flexarm_control.trajectories.flywheel_experiments import LINEAR_SWEEP_DURATIONS

STUDY = flywheel.STUDY
LAWS = ('pid', 'tarokh', 'dic', 'ddic')
LAW_TITLES = {'pid': 'PID', 'tarokh': 'Tarokh', 'dic': 'DIC', 'ddic': 'DDIC'}

#: Published path errors, mm (max, rms, e.i.), Tables I-IV (SPEC S2).
PUBLISHED = {
    ('linear', False): {'pid': (.194, .037, .164), 'tarokh': (.154, .031, .129),
                        'dic': (.063, .012, .050), 'ddic': (.069, .014, .056)},
    ('linear', True): {'pid': (.190, .032, .148), 'tarokh': (.184, .034, .145),
                       'dic': (.065, .011, .049), 'ddic': (.083, .020, .080)},
    ('circle', False): {'pid': (.200, .045, .737), 'tarokh': (.205, .036, .737),
                        'dic': (.088, .021, .734), 'ddic': (.126, .021, .737)},
    ('circle', True): {'pid': (.203, .052, .917), 'tarokh': (.280, .045, .735),
                       'dic': (.092, .021, .734), 'ddic': (.131, .034, .916)},
}
PUBLISHED_TABLE = {('linear', False): 'I', ('linear', True): 'II', ('circle', False): 'III',
                   ('circle', True): 'IV'}
#: Published chattering index (Table V; the paper states no unit or trajectory).
PUBLISHED_CHATTERING = {'pid': .215, 'tarokh': .164, 'dic': .043, 'ddic': .063}
#: Published point-to-point maximum joint errors, encoder steps (text of the paper).
PUBLISHED_P2P_STEPS = {'pid': 25, 'dic': 5}


def study_experiments(laws=None):
    """Return the study's runs (no identification runs), in name order; ``laws``: a subset."""
    laws = [law for law in (laws or LAWS) if law in flywheel.available_controllers()]
    table = flywheel.experiments(laws)
    return [table[name] for name in sorted(table)
            if table[name].info['trajectory'] != 'velocity_plateaus']


def metrics_row(experiment, result):
    """Flatten one run's EvaluationResult into a table row (mm, encoder steps, N m)."""
    info = experiment.info
    row = {'name': experiment.name, 'law': info['controller'],
           'trajectory': info['trajectory'], 'coupled': info['coupled'],
           'friction_compensation': info['friction_compensation'],
           'duration': info.get('duration')}
    path = result.signals.get('path')
    if path is not None:
        row.update(path_max_mm=path.max, path_rms_mm=path.rms, path_ei_mm=path.ei)
    for joint in flywheel.JOINT_NAMES:
        row[f'{joint}_max_steps'] = result.signals[joint].max / ENCODER_STEP_RAD
        row[f'{joint}_chattering'] = result.chattering[joint]
    row['chattering'] = float(np.mean([result.chattering[j] for j in flywheel.JOINT_NAMES]))
    return row


def _num(value, digits=3):
    return format_fixed(value, digits, scientific=None)


def _law_table_head(title, laws):
    # A Markdown table with one column per law: its heading, header row and rule.
    return [f'#### {title}', '', '| | ' + ' | '.join(LAW_TITLES[law] for law in laws) + ' |',
            '|---|' + '---|' * len(laws)]


def path_tables(rows, laws, friction_compensation):
    """Return Markdown for Tables I-IV (or VI-IX with compensation): ours | published."""
    lines = []
    numerals = ['VI', 'VII', 'VIII', 'IX'] if friction_compensation else None
    for i, ((trajectory, coupled), published) in enumerate(PUBLISHED.items()):
        number = numerals[i] if numerals else PUBLISHED_TABLE[(trajectory, coupled)]
        title = (f'Table {number} — {trajectory}, {"coupled" if coupled else "not coupled"}'
                 f'{", friction compensation" if friction_compensation else ""} '
                 '(path error, mm: ours / published)')
        lines += _law_table_head(title, laws)
        for k, metric in enumerate(('max', 'rms', 'ei')):
            cells = []
            for law in laws:
                row = _find(rows, law=law, trajectory=trajectory, coupled=coupled,
                            friction_compensation=friction_compensation, duration=None)
                ours = None if row is None else row[f'path_{metric}_mm']
                pub = published[law][k] if not friction_compensation else None
                cells.append(f'{_num(ours, 4)} / {_num(pub)}' if pub is not None
                             else _num(ours, 4))
            label = {'max': 'max', 'rms': 'rms', 'ei': 'e.i.'}[metric]
            lines.append(f'| {label} | ' + ' | '.join(cells) + ' |')
        lines.append('')
    return lines


def chattering_table(rows, laws):
    """Return Markdown for Table V: chattering index, circle coupled, mean of the joints."""
    lines = _law_table_head('Table V — chattering index (circle, coupled; mean of the two '
                            'joints, N·m, ours / published (unit not stated))', laws)
    for fc in (False, True):
        cells = []
        for law in laws:
            row = _find(rows, law=law, trajectory='circle', coupled=True,
                        friction_compensation=fc, duration=None)
            ours = None if row is None else row['chattering']
            cells.append(f'{_num(ours, 4)} / {PUBLISHED_CHATTERING[law]:.3f}' if not fc
                         else _num(ours, 4))
        lines.append(f'| {"with" if fc else "without"} compensation | '
                     + ' | '.join(cells) + ' |')
    return lines + ['']


def point_to_point_table(rows, laws):
    """Return Markdown: point-to-point maximum joint errors in encoder steps."""
    lines = _law_table_head('Point-to-point — max joint error, encoder steps (π·1e-5 rad) '
                            '(joint1 / joint2; published: PID up to 25, DIC 5)', laws)
    for coupled in (False, True):
        for fc in (False, True):
            cells = []
            for law in laws:
                row = _find(rows, law=law, trajectory='point_to_point', coupled=coupled,
                            friction_compensation=fc, duration=None)
                cells.append('–' if row is None else
                             f'{row["joint1_max_steps"]:.1f} / {row["joint2_max_steps"]:.1f}')
            lines.append(f'| {"coupled" if coupled else "not coupled"}'
                         f'{", comp." if fc else ""} | ' + ' | '.join(cells) + ' |')
    return lines + ['']


def sweep_table(rows, laws):
    """Return Markdown: max / rms path error vs linear duration."""
    lines = ['#### Linear-duration sweep — path error max / rms, mm', '',
             '| duration | ' + ' | '.join(f'{LAW_TITLES[law]} {c}' for law in laws
                                          for c in ('not coupled', 'coupled')) + ' |',
             '|---|' + '---|' * (2 * len(laws))]
    for d in LINEAR_SWEEP_DURATIONS:
        cells = []
        for law in laws:
            for coupled in (False, True):
                row = _sweep_row(rows, law, coupled, d)
                cells.append('–' if row is None else
                             f'{row["path_max_mm"]:.4f} / {row["path_rms_mm"]:.4f}')
        lines.append(f'| {d:g} s | ' + ' | '.join(cells) + ' |')
    return lines + ['']


def _sweep_row(rows, law, coupled, duration):
    row = _find(rows, law=law, trajectory='linear', coupled=coupled,
                friction_compensation=False, duration=duration)
    if row is None and duration == 6.0:  # the 6 s run is the base linear experiment
        row = _find(rows, law=law, trajectory='linear', coupled=coupled,
                    friction_compensation=False, duration=None)
    return row


def path_error_figure(traces, pairs, path):
    """Write the signed path error vs time of each law pair (circle, coupled), PNG."""
    from flexarm_control.evaluation.report import headless_pyplot, save_figure
    fig, axes = headless_pyplot().subplots(len(pairs), 1, figsize=(8, 3 * len(pairs)),
                                           squeeze=False)
    for ax, pair in zip(axes[:, 0], pairs):
        for law in pair:
            t, err, _ = traces[law]
            ax.plot(t, err, lw=0.8, label=LAW_TITLES[law])
        ax.set_ylabel('path error [mm]')
        ax.grid(True, alpha=0.3)
        ax.legend()
    axes[-1, 0].set_xlabel('time [s]')
    axes[0, 0].set_title('circle, coupled: signed path error')
    return save_figure(fig, path, dpi=120)


def torque_figure(traces, path):
    """Write the torque commands of each law (circle, coupled), PNG."""
    from flexarm_control.evaluation.report import headless_pyplot, save_figure
    fig, axes = headless_pyplot().subplots(2, 1, figsize=(8, 6), sharex=True)
    for law in [x for x in LAWS if x in traces]:  # not in completion order
        t, _, command = traces[law]
        for j in range(2):
            axes[j].plot(t, command[:, j], lw=0.6, label=LAW_TITLES[law])
    for j, ax in enumerate(axes):
        ax.set_ylabel(f'joint{j + 1} torque command [N m]')
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_title('circle, coupled: torque commands')
    axes[-1].set_xlabel('time [s]')
    return save_figure(fig, path, dpi=120)


def sweep_figure(rows, laws, path):
    """Write the path max and RMS vs the linear motion's duration, PNG."""
    from flexarm_control.evaluation.report import headless_pyplot, save_figure
    fig, axes = headless_pyplot().subplots(1, 2, figsize=(10, 3.8), sharey=False)
    for ax, metric in zip(axes, ('path_max_mm', 'path_rms_mm')):
        for law in laws:
            for coupled, style in ((False, '--'), (True, '-')):
                pts = [(d, _sweep_row(rows, law, coupled, d)) for d in LINEAR_SWEEP_DURATIONS]
                pts = [(d, r[metric]) for d, r in pts if r is not None]
                if pts:
                    ax.plot(*zip(*pts), style, marker='o', ms=3,
                            label=f'{LAW_TITLES[law]} {"coupled" if coupled else "free"}')
        ax.set_xlabel('linear motion duration [s]')
        ax.set_ylabel(metric.replace('_mm', ' [mm]').replace('path_', 'path '))
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    return save_figure(fig, path, dpi=120)


def figure_jobs(rows, traces):
    """
    Return the study's figures as ``(file name, function, args)`` jobs.

    Error-vs-time per law pair, torque traces and max/RMS vs duration
    (:func:`.study.draw_figures` draws them).
    """
    jobs = []
    pairs = [p for p in (('pid', 'dic'), ('tarokh', 'ddic')) if all(x in traces for x in p)]
    if pairs:
        jobs.append(('path_error_vs_time.png', path_error_figure, (traces, pairs)))
    if traces:
        jobs.append(('torque_traces.png', torque_figure, (traces,)))
    jobs.append(('sweep_vs_duration.png', sweep_figure, (rows, _laws(rows))))
    return jobs


def prepare(run, identify_friction=None):
    """
    Identify friction first (constant-velocity runs) if asked or if a model file is missing.

    Parameters
    ----------
    run : StudyRun
        How the study runs (the identification runs the same way).
    identify_friction : bool, optional
        Re-run the identification; default: only if a model file is missing.

    """
    missing = any(not os.path.exists(friction_identification.model_path(j))
                  for j in flywheel.JOINT_NAMES)
    if identify_friction or (identify_friction is None and missing):
        if run.progress:
            run.progress('friction identification (constant-velocity runs)')
        _identify_friction(run)


def _identify_friction(run):
    exps = friction_identification.identification_experiments()
    recordings = {}
    run.run_many(exps.values(), lambda e, r, _: recordings.__setitem__(e.name, r))
    result = friction_identification.identify(recordings)
    rig, _ = runner.build_plant(
        runner.resolved_parameters(next(iter(exps.values())))[runner.SIMULATOR_NODE])

    def truth(v, j):
        return float(rig.friction_torque((v, v))[j])
    friction_identification.plot_identification(
        result, truth, os.path.join(run.output_dir, 'friction_identification.png'))
    return result


def row(experiment, result):
    """Return the run's table row, as :func:`metrics_row` makes it."""
    return metrics_row(experiment, result)


def traces(experiment, recording, result):
    """Return the figure data of a run: ``{law: (t, path error, commands)}`` (circle, coupled)."""
    info = experiment.info
    if info['trajectory'] == 'circle' and info['coupled'] and \
            not info['friction_compensation']:
        return {info['controller']: (result.times, result.error_series['path'],
                                     recording.command)}
    return {}


def _laws(rows):
    return [law for law in LAWS if any(r['law'] == law for r in rows)]


def tables(rows, run):
    """Return study.md (paper layout, ours next to published), study.json and runs.csv."""
    laws = _laws(rows)
    mode = 'ROS nodes, lockstep' if run.through_ros else 'plain-Python loop'
    wall = run.wall_s
    lines = [f'# Flywheel study ({mode}): {len(rows)} runs in {wall:.0f} s wall', '',
             'Path error = signed distance of FK(encoder angles) to the reference path; '
             'chattering index = mean |high-pass(20 Hz) torque test point|.', '']
    lines += path_tables(rows, laws, False)
    lines += path_tables(rows, laws, True)
    lines += chattering_table(rows, laws)
    lines += point_to_point_table(rows, laws)
    lines += sweep_table(rows, laws)
    return StudyTables(markdown=lines, document={'mode': mode, 'wall_s': wall, 'runs': rows},
                       csv_rows=rows, json_indent=1)


figures = figure_writer(figure_jobs)


run_study = study_runner(__name__)
