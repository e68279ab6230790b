"""
The CMM study (SPEC S3): PI vs precision tracking control of a two-axis sharp corner.

Every experiment is a :class:`~flexarm_control.experiments.runner.Experiment` on
``config/cmm_<drive>.yaml`` (axes 1 and 2 of Table 1, gravity on axis 2, 0.1 um scales)
with ``config/cmm_<drive>_<law>.yaml`` (one controller node per axis, each designed on its
own axis model) and the constant-speed corner of
:mod:`flexarm_control.trajectories.corner` (axis 1 first, then axis 2 upwards):

* drive ``rigid`` / ``flexible`` x law ``pi`` / ``ptc`` x speed 3.33, 37.5, 93.8 mm/s
  (the paper's grid; no voltage limit is reached, as in the paper's linear simulation);
* the flexible PTC again with the drive command limited to +-10 V (``-sat10``), because
  the unlimited PTC asks for up to ~220 V there.

:func:`evaluate` measures the contour error: the normal distance of the TRUE carriage
position (simulator ground truth) to the corner path, with the legs continued past the
start and the end so that a lag or overshoot along a leg counts as what it is (tangential,
not contour) error. :func:`run_study` runs the grid and writes the comparison with the
published values (SPEC S3) and the figures.
"""

from functools import partial
import math

import numpy as np

from flexarm_control.design.ptc_design import (
    closed_loop, design_ptc, pi_controller, ultimate_gain, ziegler_nichols_pi)
from flexarm_control.experiments.cmm_design import cmm_plant
from flexarm_control.evaluation.metrics import error_statistics
from flexarm_control.evaluation.path_error import signed_path_distance
from flexarm_control.experiments import runner
from flexarm_control.experiments.study import (
    figure_writer, find_row as _find, format_significant as _fmt, run_mode, StudyTables,
    study_runner)
from flexarm_control.trajectories.corner import (
    corner_leg_length, corner_path, corner_trajectory, DEFAULT_DWELL)

STUDY = 'cmm'
DRIVES = ('rigid', 'flexible')
LAWS = ('pi', 'ptc')
LAW_TITLES = {'pi': 'PI (Ziegler-Nichols)', 'ptc': 'PTC'}
#: The paper's corner speeds, mm/s.
SPEEDS_MM_S = (3.33, 37.5, 93.8)
SAMPLE_TIME = 0.004
SETTLE_TIME = 0.5
#: The realistic drive-command limit of the ``-sat10`` variants, V.
SATURATED_LIMIT = 10.0
AXES = ('axis1', 'axis2')

#: Published maximum contour errors, mm (SPEC S3); strings where the paper gives a bound.
PUBLISHED_CONTOUR_MM = {
    ('rigid', 'pi', 37.5): 1.7, ('rigid', 'pi', 93.8): 4.4,
    ('rigid', 'ptc', 37.5): 0.7, ('rigid', 'ptc', 93.8): 1.7,
    ('flexible', 'pi', 3.33): 3.25, ('flexible', 'pi', 37.5): '> 10',
    ('flexible', 'ptc', 3.33): 0.12, ('flexible', 'ptc', 37.5): 1.2,
}
#: Published peak control efforts, V (flexible drive, 3.33 mm/s; SPEC S3).
PUBLISHED_EFFORT_V = {('flexible', 'ptc', 3.33): 5.3, ('flexible', 'pi', 3.33): 0.0013}


def experiment_name(drive, law, speed_mm_s, output_limit=None):
    """Return ``cmm-<drive>-<law>-<speed>`` (``-sat<limit>`` with a voltage limit)."""
    name = f'cmm-{drive}-{law}-{speed_mm_s:g}'
    return name if output_limit is None else f'{name}-sat{output_limit:g}'


def make_experiment(drive, law, speed_mm_s, output_limit=None, leg_length=None,
                    dwell=DEFAULT_DWELL, settle_time=SETTLE_TIME, name=None):
    """
    Build one corner experiment.

    Parameters
    ----------
    drive : str
        ``'rigid'`` or ``'flexible'``.
    law : str
        ``'pi'`` or ``'ptc'``.
    speed_mm_s : float
        Path speed, mm/s.
    output_limit : float, optional
        Voltage limit of both controllers (default: the config's 1000 V, never reached).
    leg_length : float, optional
        Leg length in m (default the corner module's rule: >= 50 mm and >= 2 s).
    dwell : float
        Hold before the motion, s.
    settle_time : float
        Time recorded after the end of the path, s.
    name : str, optional
        Default :func:`experiment_name`.

    Returns
    -------
    runner.Experiment

    """
    if drive not in DRIVES:
        raise ValueError(f'drive must be one of {", ".join(DRIVES)} (got {drive!r})')
    if law not in LAWS:
        raise ValueError(f'law must be one of {", ".join(LAWS)} (got {law!r})')
    speed = float(speed_mm_s) * 1e-3
    overrides = ()
    if output_limit is not None:
        overrides = tuple((f'{axis}_controller', 'gains.output_limit', float(output_limit))
                          for axis in AXES)
    return runner.Experiment(
        name=name or experiment_name(drive, law, speed_mm_s, output_limit),
        plant_config=f'cmm_{drive}.yaml', controller_config=f'cmm_{drive}_{law}.yaml',
        trajectory=partial(corner_trajectory, speed, leg_length=leg_length, dwell=dwell,
                           joint_names=AXES),
        settle_time=settle_time, controller_overrides=overrides, study=STUDY,
        info={'drive': drive, 'controller': law, 'speed_mm_s': float(speed_mm_s),
              'output_limit': output_limit, 'leg_length': leg_length, 'dwell': dwell})


def experiments():
    """Return every experiment of the study by name."""
    out = {}
    for drive in DRIVES:
        for law in LAWS:
            for speed in SPEEDS_MM_S:
                e = make_experiment(drive, law, speed)
                out[e.name] = e
    for speed in SPEEDS_MM_S:
        e = make_experiment('flexible', 'ptc', speed, output_limit=SATURATED_LIMIT)
        out[e.name] = e
    return out


def get_experiment(name):
    """Look an experiment up by name (ValueError listing the valid names)."""
    return runner.lookup(experiments(), name)


def path_of(experiment, sample_time=SAMPLE_TIME, extension=True):
    """
    Return the corner polyline of an experiment (m), legs continued by one leg length.

    Parameters
    ----------
    experiment : runner.Experiment
        A corner experiment.
    sample_time : float
        Ts [s] (the leg length is a whole number of samples).
    extension : bool
        Continue both legs (for the contour error) or return the corner only.

    Returns
    -------
    numpy.ndarray, shape (5, 2) or (3, 2)

    """
    info = experiment.info
    length = corner_leg_length(info['speed_mm_s'] * 1e-3, sample_time, info['leg_length'])
    start = experiment.trajectory(sample_time).positions[0]
    return corner_path(length, start, extension=length if extension else 0.0)


def true_path(recording):
    """Return the true carriage positions (N, 2) in m, axis 1 and axis 2."""
    return np.column_stack([recording.truth(axis) for axis in AXES])


def contour_error(experiment, recording):
    """
    Return the signed contour error (N,) in m: + inside (left of travel), - outside.

    Parameters
    ----------
    experiment : runner.Experiment
        The run.
    recording : Recording
        Its samples (the ground truth is used).

    Returns
    -------
    numpy.ndarray
        Normal distance of the true carriage position to the (continued) corner path.

    """
    ts = float(np.median(np.diff(recording.times)))
    return signed_path_distance(true_path(recording), path_of(experiment, ts))


def corner_time(experiment, sample_time=SAMPLE_TIME):
    """Return the instant the reference passes the corner, s."""
    traj = experiment.trajectory(sample_time)
    at_corner = np.flatnonzero(traj.velocities[:, 1] > 0.0)
    return float(traj.times[at_corner[0]]) if at_corner.size else math.nan


def evaluate(experiment, recording):
    """
    Return the study's metrics of one run.

    Parameters
    ----------
    experiment : runner.Experiment
        The run.
    recording : Recording
        Its samples (plain loop or bag).

    Returns
    -------
    dict
        ``contour``: max/rms/e.i./mean/std of the contour error in mm (whole run);
        ``contour_inside_mm`` / ``contour_outside_mm``: largest cut into / overshoot out
        of the corner; ``tracking_max_mm``: largest |reference - true position| of each
        axis and ``tracking_norm_max_mm`` the largest Euclidean distance between the
        reference point and the true point at the same instant (the time-indexed
        tracking error, lag along the path included; not a contour error, but what the
        published numbers resemble, see docs/cmm.md); ``peak_effort_v``: max |command|
        over both axes and ``peak_effort_axis_v`` per axis; ``saturated_samples``; and
        the experiment's ``info``.

    """
    command = recording.command
    if np.any(np.isnan(command)):
        raise ValueError(f'{experiment.name}: {int(np.isnan(command).sum())} commands '
                         'missing')
    error = contour_error(experiment, recording)
    tracking = recording.reference_position() - true_path(recording)
    limit = experiment.info['output_limit']
    saturated = 0 if limit is None else int(np.count_nonzero(
        np.abs(command) >= float(limit) * (1.0 - 1e-12)))
    return {
        'name': experiment.name,
        **experiment.info,
        'leg_length_mm': 1e3 * corner_leg_length(experiment.info['speed_mm_s'] * 1e-3,
                                                 float(np.median(np.diff(recording.times))),
                                                 experiment.info['leg_length']),
        'contour': error_statistics(error, 'mm', scale=1e3).to_dict(),
        'contour_inside_mm': float(max(0.0, 1e3 * np.max(error))),
        'contour_outside_mm': float(max(0.0, -1e3 * np.min(error))),
        'tracking_max_mm': [float(v) for v in 1e3 * np.max(np.abs(tracking), axis=0)],
        'tracking_norm_max_mm': float(1e3 * np.max(np.hypot(*tracking.T))),
        'peak_effort_v': float(np.max(np.abs(command))),
        'peak_effort_axis_v': [float(v) for v in np.max(np.abs(command), axis=0)],
        'saturated_samples': saturated,
    }


# ------------------------------------------------------------------ design numbers
def design_rows(sample_time=SAMPLE_TIME):
    """
    Return the published design numbers next to ours (SPEC S3), axis 1.

    Returns
    -------
    list of dict
        ``quantity``, ``published``, ``ours`` (strings, ready to print) and ``note``.

    """
    from flexarm_plants.cmm_axis import axis_model
    rows = []

    def add(quantity, published, ours, note=''):
        rows.append({'quantity': quantity, 'published': published, 'ours': ours,
                     'note': note})

    def coeffs(values, scale=1.0):
        return ', '.join(f'{v * scale:.6g}' for v in values)

    rigid = cmm_plant('cmm-rigid', sample_time, printed_units=True)
    flexible = cmm_plant('cmm-flexible', sample_time, printed_units=True)
    poles = np.linalg.eigvals(axis_model(1, 'rigid').A)
    add('rigid plant (36) numerator', '0.00076765, 0.0029404, 0.000720139',
        coeffs(rigid.num[1:]), 'printed unit N*0.3048/(2 pi) m = 7.28 mm')
    add('rigid plant (36) denominator', '(1 - z^-1)(1 - 1.66651 z^-1 + 0.880463 z^-2)',
        coeffs(rigid.den), 'identical; the printed extra "2.54697 z^-3" is a duplicate')
    add('rigid continuous poles', '-', ', '.join(
        f'{p.real:.2f}{p.imag:+.2f}j' for p in sorted(poles, key=lambda p: p.imag)))
    add('flexible plant (38) numerator x 1e4', '0.0034, 0.0836, 0.2005, 0.0756, 0.0028',
        coeffs(flexible.num[1:], 1e4), 'within 1.6 %')
    add('flexible plant (38) denominator', '1, -4.4475, 8.0883, -7.5779, 3.681, -0.7438',
        coeffs(flexible.den), 'the printed one has roots of modulus 1.035 (unstable, no '
        'integrator); ours is the passive physical model')
    for drive, printed in (('rigid', '0.7248 + 0.2752 z^-1'),
                           ('flexible', '0.5216 + 0.478452 z^-1')):
        d = design_ptc(cmm_plant(f'cmm-{drive}', sample_time))
        add(f'{drive} FIR', printed, f'{d.fir[0]:.6g} + {d.fir[1]:.6g} z^-1',
            'least squares, unit DC gain' + (
                '; from the printed zeros 0.52163 + 0.47837' if drive == 'flexible' else ''))
        add(f'{drive} replaced zeros', '-3.5674' if drive == 'rigid' else '-21.7301, -2.1904',
            ', '.join(f'{z.real:.6g}' for z in d.replaced_zeros))
    for drive in DRIVES:
        for axis in (1, 2):
            plant = cmm_plant(f'cmm-{drive}', sample_time, axis=axis)
            ku, pu = ultimate_gain(plant, sample_time)
            kp, ki = ziegler_nichols_pi(plant, sample_time)
            add(f'{drive} axis {axis} PI (Ku, Pu -> kp, ki)', 'not given',
                f'Ku {ku:.4g} V/m, Pu {pu * 1e3:.4g} ms -> kp {kp:.4g} V/m, '
                f'ki {ki:.4g} V/(m s)')
    rigid_pi = ziegler_nichols_pi(cmm_plant('cmm-rigid', sample_time), sample_time)
    cl = closed_loop(cmm_plant('cmm-flexible', sample_time),
                     pi_controller(*rigid_pi, sample_time))
    add('rigid-drive PI gains on the flexible drive', 'PI "barely handles" 3.33 mm/s',
        f'largest closed-loop pole modulus {np.max(np.abs(cl.poles())):.4f}',
        'unstable: the PI must be re-tuned for the flexible drive')
    return rows


# ------------------------------------------------------------------ reporting
def comparison_table(rows):
    """Return Markdown lines: max contour error and peak effort, ours next to published."""
    lines = ['| drive | controller | speed [mm/s] | max contour [mm] | published max [mm] | '
             'rms [mm] | e.i. [mm] | inside / outside [mm] | max abs(r - y) [mm] | '
             'peak effort [V] | published effort [V] |',
             '|---|---|---|---|---|---|---|---|---|---|---|']
    for drive in DRIVES:
        for law, limit in (('pi', None), ('ptc', None), ('ptc', SATURATED_LIMIT)):
            if drive == 'rigid' and limit is not None:
                continue
            for speed in SPEEDS_MM_S:
                row = _find(rows, drive=drive, controller=law, speed_mm_s=speed,
                            output_limit=limit)
                if row is None:
                    continue
                title = LAW_TITLES[law] + ('' if limit is None else f', +-{limit:g} V')
                published = PUBLISHED_CONTOUR_MM.get((drive, law, speed)) \
                    if limit is None else None
                effort = PUBLISHED_EFFORT_V.get((drive, law, speed)) if limit is None else None
                c = row['contour']
                lines.append(
                    f'| {drive} | {title} | {speed:g} | {_fmt(c["max"])} | '
                    f'{_fmt(published)} | {_fmt(c["rms"])} | {_fmt(c["ei"])} | '
                    f'{_fmt(row["contour_inside_mm"])} / {_fmt(row["contour_outside_mm"])} | '
                    f'{_fmt(row["tracking_norm_max_mm"])} | '
                    f'{_fmt(row["peak_effort_v"])} | {_fmt(effort)} |')
    return lines


def design_table(sample_time=SAMPLE_TIME):
    """Return Markdown lines: the published design numbers vs ours."""
    lines = ['| quantity | published | ours | note |', '|---|---|---|---|']
    lines += [f'| {r["quantity"]} | {r["published"]} | {r["ours"]} | {r["note"]} |'
              for r in design_rows(sample_time)]
    return lines


def figure_jobs(rows, traces):
    """
    Return one figure per drive: path at the corner, contour error and effort vs time.

    Parameters
    ----------
    rows : list of dict or None
        Not used (the figures need only the traces).
    traces : dict
        ``(drive, law, speed, limit) -> (t - t_corner, true path (N, 2) - corner, contour
        error (N,), command (N, 2))``, all SI.

    Returns
    -------
    list of (str, callable, tuple)
        ``(cmm_<drive>.png, function, args)`` for each drive run (:func:`.study.draw_figures`).

    """
    return [(f'cmm_{drive}.png', drive_figure,
             (drive, {k: v for k, v in traces.items() if k[0] == drive}))
            for drive in DRIVES if any(k[0] == drive for k in traces)]


def drive_figure(drive, traces, path):
    """Write one drive's figure (the traces of :func:`figure_jobs`), PNG."""
    from flexarm_control.evaluation.report import headless_pyplot, save_figure
    styles = {('pi', None): ('C0', '-'), ('ptc', None): ('C3', '-'),
              ('ptc', SATURATED_LIMIT): ('C2', '--')}
    fig, axes = headless_pyplot().subplots(3, len(SPEEDS_MM_S), figsize=(13, 9.5),
                                           squeeze=False)
    for col, speed in enumerate(SPEEDS_MM_S):
        keys = [k for k in traces if k[0] == drive and k[2] == speed]
        if not keys:
            continue
        width = 1.5e3 * max(np.max(np.abs(traces[k][2])) for k in keys)
        ax_path, ax_err, ax_u = axes[:, col]
        for key in sorted(keys, key=str):
            t, path_points, error, command = traces[key]
            color, style = styles[(key[1], key[3])]
            label = LAW_TITLES[key[1]] + ('' if key[3] is None else f' +-{key[3]:g} V')
            window = (t >= -0.25) & (t <= 2.0)
            ax_path.plot(1e3 * path_points[:, 0], 1e3 * path_points[:, 1], color=color,
                         ls=style, lw=0.9, label=label)
            ax_err.plot(t[window], 1e3 * error[window], color=color, ls=style, lw=0.9,
                        label=label)
            for j in range(2):
                ax_u.plot(t[window], command[window, j], color=color,
                          ls=style if j == 0 else ':', lw=0.8,
                          label=f'{label}, axis {j + 1}')
        ax_path.plot([-4 * width, 0, 0], [0, 0, 4 * width], 'k', lw=0.6, label='path')
        ax_path.set_xlim(-4 * width, width)
        ax_path.set_ylim(-width, 4 * width)
        ax_path.set_aspect('equal', adjustable='box')
        ax_path.set_title(f'{drive}, {speed:g} mm/s')
        ax_path.set_xlabel('axis 1 - corner [mm]')
        ax_path.set_ylabel('axis 2 - corner [mm]')
        ax_err.set_ylabel('contour error [mm] (+ inside)')
        ax_u.set_ylabel('control effort [V]')
        ax_u.set_xlabel('time after the corner [s]')
        if drive == 'flexible':
            ax_u.set_yscale('symlog', linthresh=1.0)
        for ax in (ax_path, ax_err, ax_u):
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=6)
    return save_figure(fig, path, dpi=110)


def trace_of(experiment, recording):
    """Return the figure data of one run (see :func:`figure_jobs`)."""
    ts = float(np.median(np.diff(recording.times)))
    corner = path_of(experiment, ts, extension=False)[1]
    return (recording.times - corner_time(experiment, ts), true_path(recording) - corner,
            contour_error(experiment, recording), recording.command.copy())


def tables(rows, run):
    """Return study.md, study.json and runs.csv of the study (the run's timing in both)."""
    samples = sum(r['contour']['samples'] for r in rows)
    timing = {run_mode(run): (run.runs, samples, run.wall_s)}
    md = ['# CMM corner (SPEC S3): PI vs precision tracking control', '',
          'Contour error = normal distance of the TRUE carriage position (simulator ground '
          'truth) to the corner path, legs continued past start and end; + = inside the '
          'corner. Axes 1 (X, m1..m5) and 2 (vertical, m2..m5, gravity); 0.1 um scales; '
          'T = 4 ms; no voltage limit reached except in the +-10 V rows. Published: SPEC S3 '
          '(the paper gives the rigid-drive numbers at 37.5 and 93.8 mm/s and the '
          'flexible-drive ones at 3.33 and 37.5 mm/s only).', '',
          '## Contour error and effort', '', *comparison_table(rows), '',
          'max abs(r - y): the largest distance between the reference point and the true '
          'point at the same instant (time-indexed tracking error, not a contour error).',
          '',
          '## Design numbers: published vs ours', '', *design_table(), '']
    md += ['## Run time', '', '| mode | runs | samples | wall time [s] |',
           '|---|---|---|---|']
    md += [f'| {mode} | {n} | {samples} | {sec:.1f} |'
           for mode, (n, samples, sec) in timing.items()]
    md.append('')
    published = [{'drive': d, 'controller': c, 'speed_mm_s': s, 'max_contour_mm': v}
                 for (d, c, s), v in PUBLISHED_CONTOUR_MM.items()]
    document = {'runs': rows, 'published_contour': published,
                'published_effort': [{'drive': d, 'controller': c, 'speed_mm_s': s,
                                      'peak_effort_v': v}
                                     for (d, c, s), v in PUBLISHED_EFFORT_V.items()],
                'design': design_rows(), 'timing': timing}
    flat = []
    for row in rows:
        out = {k: v for k, v in row.items() if not isinstance(v, (dict, list))}
        for k, v in row['contour'].items():
            if k != 'unit':
                out[f'contour_{k}_mm' if k != 'samples' else 'samples'] = v
        out['published_max_contour_mm'] = PUBLISHED_CONTOUR_MM.get(
            (row['drive'], row['controller'], row['speed_mm_s'])) \
            if row['output_limit'] is None else None
        flat.append(out)
    return StudyTables(markdown=md, document=document, csv_rows=flat,
                       csv_fields=list(flat[0]) if flat else ['name'])


figures = figure_writer(figure_jobs)


def traces(experiment, recording, evaluation):
    """Return the figure data of a run, keyed ``(drive, law, speed, limit)``."""
    info = experiment.info
    return {(info['drive'], info['controller'], info['speed_mm_s'], info['output_limit']):
            trace_of(experiment, recording)}


def write_reports(experiment, result, recording, output_dir):
    """Write the figure of one run (``flexarm run``): ``cmm_<drive>.png`` in ``output_dir``."""
    figures(None, traces(experiment, recording, result), output_dir)


def study_experiments(names=None):
    """Return the study's runs in name order (``names``: a subset of :func:`experiments`)."""
    table = experiments()
    return [table[n] for n in sorted(names or table)]


run_study = study_runner(__name__)


__all__ = ['DRIVES', 'LAWS', 'SPEEDS_MM_S', 'PUBLISHED_CONTOUR_MM', 'PUBLISHED_EFFORT_V',
           'contour_error', 'design_rows', 'evaluate', 'experiments', 'get_experiment',
           'make_experiment', 'run_study']
