"""
The flexible-arm study (SPEC S1): two-stage GPI vs PI vs integral control of the tip.

Every experiment is a :class:`~flexarm_control.experiments.runner.Experiment` on
``config/flexible_arm.yaml`` (the arm, Coulomb friction on, truth = the controller's
estimates) with one controller configuration per law (:data:`CONTROLLER_CONFIGS`), the
delayed exponential tip reference, and overrides for the robustness grid:

* the true link frequency at 0.7, 1 and 1.3 times the estimate ``omega0 = 9 rad/s``
  (``rig.tip_inertia = c / omega0^2``; the controllers keep the estimate);
* Coulomb friction on (0.36 V) or off (``rig.coulomb_friction``);
* the GPI with the poles its printed controllers correspond to (a = 10, p = 95) and, as
  the ``gpi-stated`` variant, with the poles the paper's text states (a = 35, p = 60).

:func:`evaluate` measures the tip error ``theta_t* - theta_t`` (reference minus the true
tip angle of the simulator's ground truth), the time in saturation and the chattering of
the command; :func:`run_study` runs the grid (through ROS or the plain loop) and writes the
tables, the published design numbers next to ours, and the paper's comparison figure.
"""

from functools import partial

import numpy as np

from flexarm_control.design.gpi_design import (
    cascade_polynomial, gpi_design, PAPER_A, PAPER_B, PAPER_OMEGA0, STATED_INNER_POLE,
    STATED_OUTER_POLE)
from flexarm_control.evaluation.metrics import chattering_index, error_statistics
from flexarm_control.experiments import runner
from flexarm_control.experiments.study import (
    figure_writer, find_row as _find, format_fixed as _fmt, run_mode, StudyTables,
    study_runner)
from flexarm_control.trajectories.delayed_exponential import delayed_exponential

STUDY = 'flexible-arm'
PLANT_CONFIG = 'flexible_arm.yaml'
NODE = 'arm_controller'
#: Law name -> controller YAML. ``gpi-stated`` is the GPI file with a = 35, p = 60.
CONTROLLER_CONFIGS = {
    'gpi': 'flexible_arm_gpi.yaml',
    'gpi-stated': 'flexible_arm_gpi.yaml',
    'pi': 'flexible_arm_pi.yaml',
    'integral': 'flexible_arm_integral.yaml',
}
LAWS = tuple(CONTROLLER_CONFIGS)
LAW_TITLES = {'gpi': 'GPI (a=10, p=95)', 'gpi-stated': 'GPI (a=35, p=60)', 'pi': 'PI',
              'integral': 'integral (I-P)'}
OMEGA0_FACTORS = (0.7, 1.0, 1.3)
#: Stiffness of the link (config/flexible_arm.yaml); the tip mass sets omega0.
STIFFNESS = 1.584
SETTLE_TIME = 1.0
#: The final tip error is taken over this last part of the run, s.
FINAL_WINDOW = 0.5
CHATTERING_CUTOFF_HZ = 20.0


def experiment_name(law, omega0_factor=1.0, coulomb_friction=True):
    """Return ``arm-<law>-omega<f>x-<coulomb|frictionless>``."""
    return (f'arm-{law}-omega{omega0_factor:g}x-'
            f'{"coulomb" if coulomb_friction else "frictionless"}')


def make_experiment(law, omega0_factor=1.0, coulomb_friction=True, settle_time=SETTLE_TIME,
                    name=None, controller_overrides=(), **trajectory_options):
    """
    Build one flexible-arm experiment.

    Parameters
    ----------
    law : str
        Key of :data:`CONTROLLER_CONFIGS`.
    omega0_factor : float
        True link frequency / the controller's estimate (9 rad/s).
    coulomb_friction : bool
        Coulomb friction of the motor on (0.36 V) or off.
    settle_time : float
        Time recorded after the reference ends, s.
    name : str, optional
        Experiment name; default :func:`experiment_name`.
    controller_overrides : tuple of (str, value)
        Extra ``(parameter, value)`` overrides of the controller node.
    **trajectory_options
        Keyword arguments of
        :func:`~flexarm_control.trajectories.delayed_exponential.delayed_exponential`.

    Returns
    -------
    runner.Experiment

    """
    if law not in CONTROLLER_CONFIGS:
        raise ValueError(f'law must be one of {", ".join(LAWS)} (got {law!r})')
    omega0 = float(omega0_factor) * PAPER_OMEGA0
    overrides = tuple((NODE, k, v) for k, v in controller_overrides)
    if law == 'gpi-stated':
        overrides = ((NODE, 'gains.outer_pole', STATED_OUTER_POLE),
                     (NODE, 'gains.inner_pole', STATED_INNER_POLE)) + overrides
    return runner.Experiment(
        name=name or experiment_name(law, omega0_factor, coulomb_friction),
        plant_config=PLANT_CONFIG, controller_config=CONTROLLER_CONFIGS[law],
        trajectory=partial(delayed_exponential, **trajectory_options),
        settle_time=settle_time,
        plant_overrides=(('rig.tip_inertia', STIFFNESS / omega0 ** 2),
                         ('rig.coulomb_friction', bool(coulomb_friction))),
        controller_overrides=overrides, study=STUDY,
        info={'controller': law, 'omega0_factor': float(omega0_factor),
              'coulomb_friction': bool(coulomb_friction)})


def experiments():
    """Return every experiment of the study by name: each law x omega0 factor x friction."""
    out = {}
    for law in LAWS:
        for factor in OMEGA0_FACTORS:
            for friction in (True, False):
                e = make_experiment(law, factor, friction)
                out[e.name] = e
    return out


def get_experiment(name):
    """Look an experiment up by name (ValueError listing the valid names)."""
    return runner.lookup(experiments(), name)


def _plant_parameters(experiment):
    return runner.resolved_parameters(experiment)[runner.SIMULATOR_NODE]


def tip_error(recording):
    """Return the tip error ``theta_t* - theta_t`` (rad, (N,)) from the ground truth."""
    return recording.reference_position()[:, 0] - recording.truth('tip')


def evaluate(experiment, recording):
    """
    Return the study's metrics of one run.

    Parameters
    ----------
    experiment : runner.Experiment
        The run (its plant parameters give the voltage limit and the encoder step).
    recording : Recording
        Its samples (plain loop or bag).

    Returns
    -------
    dict
        ``tip``: max/rms/e.i./mean/std of the tip error in mrad; ``motor``: the same for
        ``theta_t* - theta_m`` (encoder side); ``final_tip_error_steps``: max |tip error|
        over the last :data:`FINAL_WINDOW` s in encoder steps; ``max_command`` (V);
        ``saturation_time`` (s with |u| at the limit); ``chattering`` (V, command
        high-passed at :data:`CHATTERING_CUTOFF_HZ`); and the experiment's ``info``.

    """
    rig = _plant_parameters(experiment)['rig']
    limit = float(rig['voltage_limit'])
    step = float(rig['encoder_step'])
    ts = float(np.median(np.diff(recording.times)))
    error = tip_error(recording)
    motor_error = recording.reference_position()[:, 0] - recording.truth('motor')
    command = recording.command[:, 0]
    if np.any(np.isnan(command)):
        raise ValueError(f'{experiment.name}: {int(np.isnan(command).sum())} commands '
                         'missing')
    final = recording.times >= recording.times[-1] - FINAL_WINDOW
    return {
        'name': experiment.name,
        **experiment.info,
        'tip': error_statistics(error, 'mrad', scale=1e3).to_dict(),
        'motor': error_statistics(motor_error, 'mrad', scale=1e3).to_dict(),
        'final_tip_error_steps': float(np.max(np.abs(error[final])) / step),
        'max_command': float(np.max(np.abs(command))),
        'saturation_time': float(np.count_nonzero(np.abs(command) >= limit * (1 - 1e-12))
                                 * ts),
        'chattering': chattering_index(command, ts, CHATTERING_CUTOFF_HZ),
    }


# ------------------------------------------------------------------ reporting
def published_design_rows():
    """
    Return the paper's printed design numbers next to ours (SPEC S1).

    Returns
    -------
    list of dict
        ``quantity``, ``published`` (as printed), ``ours`` (our design; the poles in
        ``note``) and ``note``.

    """
    printed = gpi_design(PAPER_A, PAPER_B, PAPER_OMEGA0, 10.0, 95.0)
    stated = gpi_design(PAPER_A, PAPER_B, PAPER_OMEGA0, STATED_OUTER_POLE, STATED_INNER_POLE)
    rows = []

    def add(quantity, published, ours, stated_value, note):
        rows.append({'quantity': quantity, 'published': published, 'ours': ours,
                     'ours_stated_poles': stated_value, 'note': note})

    add('outer gamma1', '2.7 (printed "+")', printed.gamma1, stated.gamma1,
        'a = 10 matches; the sign is lost in print, +2.7 is unstable')
    add('outer gamma0', 17.7, printed.gamma0, stated.gamma0, 'a = 10 matches')
    add('outer gamma2', 30.0, printed.gamma2, stated.gamma2, 'gamma2 = 3a: a = 10, not 35')
    add('inner beta2', 798.0, printed.beta2, stated.beta2, 'p = 95 matches, not 60')
    add('inner beta1', 56000.0, printed.beta1, stated.beta1, 'p = 95 matches')
    add('inner beta0', 1.3e6, printed.beta0, stated.beta0, 'p = 95 matches')
    add('inner beta3', 365.0, printed.beta3, stated.beta3, 'beta3 = 4p - B: p = 95')
    add('feed-forward 1/A', 0.02, printed.feedforward[0], stated.feedforward[0],
        '0.02 is 1/A = 0.01636 rounded to 1 digit')
    add('feed-forward B/A', 0.25, printed.feedforward[1], stated.feedforward[1],
        'B/A = 0.2478 rounded')
    add('flat reference 1/omega0^2', 0.123, printed.flat_reference, stated.flat_reference,
        'decimal slip: 1/81 = 0.0123')
    return rows


def cascade_pole_rows():
    """Return the slowest cascade pole (max real part) of both designs for each omega0."""
    rows = []
    for law, (a, p) in (('gpi', (10.0, 95.0)),
                        ('gpi-stated', (STATED_OUTER_POLE, STATED_INNER_POLE))):
        d = gpi_design(PAPER_A, PAPER_B, PAPER_OMEGA0, a, p)
        for factor in OMEGA0_FACTORS:
            roots = np.roots(cascade_polynomial(d, PAPER_A, PAPER_B, factor * PAPER_OMEGA0))
            slowest = roots[np.argmax(roots.real)]
            rows.append({'controller': law, 'omega0_factor': factor,
                         'slowest_pole_real': float(slowest.real),
                         'slowest_pole_imag': float(abs(slowest.imag))})
    return rows


def comparison_table(rows):
    """Return Markdown: the three laws (and the stated-pole GPI) on the nominal arm."""
    lines = ['| controller | friction | tip max [mrad] | tip rms [mrad] | tip e.i. [mrad] | '
             'final tip error [steps] | max abs u [V] | saturated [s] | chattering [V] |',
             '|---|---|---|---|---|---|---|---|---|']
    for friction in (True, False):
        for law in LAWS:
            row = _find(rows, controller=law, omega0_factor=1.0, coulomb_friction=friction)
            if row is None:
                continue
            tip = row['tip']
            lines.append(
                f'| {LAW_TITLES[law]} | {"Coulomb" if friction else "none"} | '
                f'{_fmt(tip["max"])} | {_fmt(tip["rms"])} | {_fmt(tip["ei"])} | '
                f'{_fmt(row["final_tip_error_steps"], 2)} | {_fmt(row["max_command"])} | '
                f'{_fmt(row["saturation_time"])} | {_fmt(row["chattering"], 4)} |')
    return lines


def robustness_table(rows):
    """Return Markdown: tip error vs the true omega0 for every law, with and without friction."""
    header = ['| controller | friction | ' + ' | '.join(
        f'{f:g} omega0: max [mrad] / final [steps]' for f in OMEGA0_FACTORS) + ' |',
        '|---|---|' + '---|' * len(OMEGA0_FACTORS)]
    lines = list(header)
    for law in LAWS:
        for friction in (True, False):
            cells = []
            for factor in OMEGA0_FACTORS:
                row = _find(rows, controller=law, omega0_factor=factor,
                            coulomb_friction=friction)
                cells.append('–' if row is None else
                             f'{_fmt(row["tip"]["max"])} / '
                             f'{_fmt(row["final_tip_error_steps"], 1)}')
            lines.append(f'| {LAW_TITLES[law]} | {"Coulomb" if friction else "none"} | '
                         + ' | '.join(cells) + ' |')
    return lines


def design_table():
    """Return Markdown: published controller numbers vs our design."""
    lines = ['| quantity | published | ours (a=10, p=95) | ours (a=35, p=60, as stated) | '
             'note |', '|---|---|---|---|---|']
    for row in published_design_rows():
        lines.append(f'| {row["quantity"]} | {_fmt(row["published"])} | '
                     f'{_fmt(row["ours"], 4)} | {_fmt(row["ours_stated_poles"], 4)} | '
                     f'{row["note"]} |')
    return lines


def cascade_table():
    """Return Markdown: slowest pole of the full linear cascade (motor dynamics included)."""
    lines = ['| design | ' + ' | '.join(f'{f:g} omega0' for f in OMEGA0_FACTORS) + ' |',
             '|---|' + '---|' * len(OMEGA0_FACTORS)]
    rows = cascade_pole_rows()
    for law in ('gpi', 'gpi-stated'):
        cells = []
        for factor in OMEGA0_FACTORS:
            r = _find(rows, controller=law, omega0_factor=factor)
            cells.append(f'{r["slowest_pole_real"]:.2f} ± {r["slowest_pole_imag"]:.2f}j')
        lines.append(f'| {LAW_TITLES[law]} | ' + ' | '.join(cells) + ' |')
    return lines


def write_comparison_figure(traces, path):
    """
    Write the paper's comparison figure: tip tracking error and motor voltage per law.

    Parameters
    ----------
    traces : dict
        ``law -> (times, reference, tip, command)`` of the nominal runs with friction.
    path : str
        PNG file to write.

    """
    from flexarm_control.evaluation.report import headless_pyplot, save_figure
    plt = headless_pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(8, 8.5), sharex=True)
    for law in ('gpi', 'pi', 'integral'):
        if law not in traces:
            continue
        t, ref, tip, command = traces[law]
        axes[0].plot(t, tip, lw=0.9, label=LAW_TITLES[law])
        axes[1].plot(t, 1e3 * (ref - tip), lw=0.9, label=LAW_TITLES[law])
        axes[2].plot(t, command, lw=0.8, label=LAW_TITLES[law])
    if traces:
        t, ref, _, _ = next(iter(traces.values()))
        axes[0].plot(t, ref, 'k--', lw=0.8, label='reference')
    axes[0].set_ylabel('tip angle [rad]')
    axes[1].set_ylabel('tip error [mrad]')
    axes[1].set_yscale('symlog', linthresh=0.1)
    axes[2].set_ylabel('motor voltage [V]')
    axes[2].set_xlabel('time [s]')
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_title('flexible arm, delayed exponential, Coulomb friction, true omega0 = '
                      'estimate')
    save_figure(fig, path, dpi=120)


def write_robustness_figure(traces, path):
    """Write the GPI tip error for each true omega0 (printed and stated poles), PNG."""
    from flexarm_control.evaluation.report import headless_pyplot, save_figure
    plt = headless_pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for ax, law in zip(axes, ('gpi', 'gpi-stated')):
        for factor in OMEGA0_FACTORS:
            key = (law, factor)
            if key in traces:
                t, err = traces[key]
                ax.plot(t, 1e3 * err, lw=0.8, label=f'true omega0 = {factor:g} x estimate')
        ax.set_ylabel('tip error [mrad]')
        ax.set_yscale('symlog', linthresh=0.1)
        ax.set_title(f'{LAW_TITLES[law]}, Coulomb friction')
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[-1].set_xlabel('time [s]')
    save_figure(fig, path, dpi=120)


def tables(rows, run):
    """Return study.md, study.json and runs.csv of the study (the run's timing in both)."""
    timing = {run_mode(run): (run.runs, run.wall_s)}
    md = ['# Flexible arm (SPEC S1): two-stage GPI vs PI vs integral', '',
          'Tip error = reference - true tip angle (simulator ground truth). Encoder step '
          '= 2 pi / 200000 rad = 0.0314 mrad. Final tip error: max over the last '
          f'{FINAL_WINDOW:g} s. Saturation at 2 V. Chattering: mean |command| above '
          f'{CHATTERING_CUTOFF_HZ:g} Hz.', '',
          '## Nominal arm (true omega0 = estimate = 9 rad/s)', '', *comparison_table(rows),
          '', '## Robustness: true omega0 / estimate', '', *robustness_table(rows), '',
          '## Slowest pole of the full linear cascade (no friction), 1/s', '',
          *cascade_table(), '',
          '## Design numbers: published vs ours', '', *design_table(), '']
    md += ['## Run time', '', '| mode | runs | wall time [s] |', '|---|---|---|']
    md += [f'| {mode} | {n} | {sec:.1f} |' for mode, (n, sec) in timing.items()]
    md.append('')
    document = {'runs': rows, 'design': published_design_rows(),
                'cascade': cascade_pole_rows(), 'timing': timing}
    flat = []
    for row in rows:
        out = {k: v for k, v in row.items() if not isinstance(v, dict)}
        for group in ('tip', 'motor'):
            for k, v in row[group].items():
                if k != 'unit':
                    out[f'{group}_{k}_mrad' if k != 'samples' else f'{group}_samples'] = v
        flat.append(out)
    return StudyTables(markdown=md, document=document, csv_rows=flat,
                       csv_fields=list(flat[0]) if flat else ['name'])


def study_experiments(laws=None):
    """Return the study's runs in name order (``laws``: a subset of :data:`LAWS`)."""
    laws = list(laws or LAWS)
    table = experiments()
    return [table[n] for n in sorted(table) if table[n].info['controller'] in laws]


def traces(experiment, recording, evaluation):
    """
    Return the figure data of a run (Coulomb friction only).

    ``('comparison', law)``: times, reference, tip and command of the nominal arm;
    ``('robustness', law, omega0 factor)``: times and tip error.
    """
    info = experiment.info
    out = {}
    if info['coulomb_friction']:
        if info['omega0_factor'] == 1.0:
            out[('comparison', info['controller'])] = (
                recording.times, recording.reference_position()[:, 0],
                recording.truth('tip'), recording.command[:, 0])
        out[('robustness', info['controller'], info['omega0_factor'])] = (
            recording.times, tip_error(recording))
    return out


def figure_jobs(rows, traces):
    """Return ``comparison.png`` and ``robustness.png`` as ``(file name, function, args)``."""
    comparison = {key[1]: value for key, value in traces.items() if key[0] == 'comparison'}
    robustness = {key[1:]: value for key, value in traces.items() if key[0] == 'robustness'}
    return [('comparison.png', write_comparison_figure, (comparison,)),
            ('robustness.png', write_robustness_figure, (robustness,))]


figures = figure_writer(figure_jobs)


run_study = study_runner(__name__)


__all__ = ['CONTROLLER_CONFIGS', 'LAWS', 'evaluate', 'experiments', 'get_experiment',
           'make_experiment', 'run_study']
