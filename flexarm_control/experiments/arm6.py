"""
The 6-joint arm study: four decentralized laws on the PUMA 560 (``flexarm study arm6``).

Every experiment ``arm6-<law>-<trajectory>`` is a
:class:`~flexarm_control.experiments.runner.Experiment` on ``config/arm6_plant.yaml`` (the
MuJoCo model of ``flexarm_plants/models/arm6.xml`` with gravity, friction, stops and the
drives' torque limits; 20-bit encoders, differenced velocity, joint torque sensors) and
``config/arm6_<law>.yaml`` (one controller node per joint, each tuned on its own joint by
:mod:`flexarm_control.experiments.arm6_tuning`), on one of the references of
:mod:`flexarm_control.trajectories.arm6` (``joint``: all joints out and back through
gravity and coupling; ``cartesian``: the tool once round a vertical circle, by inverse
kinematics). The arm starts at rest at the reference's first pose.

:func:`evaluate` scores a run with the evaluator (joint errors; the end-effector path
error with the model's kinematics, ``--kinematics mujoco:arm6.xml:tool``), adds the tool's
time-indexed Cartesian error ``|FK(q) - FK(q_ref)|`` and the chattering index of each
joint's torque command (what the law commands; the evaluator's own index is of the
``JointState`` effort, here the torque sensor). It fills in the study interface of
:mod:`flexarm_control.experiments.study`.
"""

import functools
from functools import partial
import os

import numpy as np

from flexarm_control.experiments import runner
from flexarm_control.experiments.study import (
    figure_writer, find_row as _find, format_significant as _fmt, run_mode, StudyTables,
    study_runner)
from flexarm_control.trajectories.arm6 import (
    cartesian_circle, JOINT_NAMES, joint_out_and_back, MODEL_FILE, TOOL_SITE, TRAJECTORIES)

STUDY = 'arm6'
LAWS = ('pid', 'tarokh', 'dic', 'ddic')
LAW_TITLES = {'pid': 'PID', 'tarokh': 'Tarokh', 'dic': 'DIC', 'ddic': 'DDIC'}
PLANT_CONFIG = 'arm6_plant.yaml'
KINEMATICS = f'mujoco:{MODEL_FILE}:{TOOL_SITE}'
SETTLE_TIME = 0.5
CHATTERING_CUTOFF_HZ = 20.0


@functools.lru_cache(maxsize=None)
def model_physics(model_file=MODEL_FILE):
    """Return the model's :class:`~flexarm_plants.mujoco_plant.MujocoPhysics` (for queries)."""
    from flexarm_plants.mujoco_plant import MujocoPhysics
    return MujocoPhysics(model_file, JOINT_NAMES)


@functools.lru_cache(maxsize=16)
def arm6_trajectory(name, sample_time):
    """
    Return the reference named ``name`` (:data:`TRAJECTORIES`) at ``sample_time``.

    Cached: the Cartesian one's inverse kinematics is done once per process.
    """
    if name == 'joint':
        return joint_out_and_back(sample_time)
    if name == 'cartesian':
        return cartesian_circle(sample_time, model_physics())
    raise ValueError(f'arm6 trajectory must be one of {", ".join(TRAJECTORIES)} '
                     f'(got {name!r})')


def experiment_name(law, trajectory):
    """Return ``arm6-<law>-<trajectory>``."""
    return f'arm6-{law}-{trajectory}'


def make_experiment(law, trajectory, settle_time=SETTLE_TIME, reference=None, name=None):
    """
    Build one arm6 experiment.

    Parameters
    ----------
    law : str
        One of :data:`LAWS` (its controllers: ``config/arm6_<law>.yaml``).
    trajectory : str
        One of :data:`~flexarm_control.trajectories.arm6.TRAJECTORIES`.
    settle_time : float
        Time recorded after the reference ends, s.
    reference : callable, optional
        ``reference(sample_time) -> SampledTrajectory`` replacing the named one (e.g. a
        shorter move for a test).
    name : str, optional
        Default :func:`experiment_name`.

    """
    if law not in LAWS:
        raise ValueError(f'law must be one of {", ".join(LAWS)} (got {law!r})')
    if trajectory not in TRAJECTORIES:
        raise ValueError(f'trajectory must be one of {", ".join(TRAJECTORIES)} '
                         f'(got {trajectory!r})')
    return runner.Experiment(
        name=name or experiment_name(law, trajectory), plant_config=PLANT_CONFIG,
        controller_config=f'arm6_{law}.yaml',
        trajectory=reference or partial(arm6_trajectory, trajectory),
        settle_time=settle_time, study=STUDY,
        info={'controller': law, 'trajectory': trajectory})


def experiments():
    """Return every experiment of the study by name (law x trajectory)."""
    out = {}
    for law in LAWS:
        if not os.path.exists(runner.config_path(f'arm6_{law}.yaml')):
            continue
        for trajectory in TRAJECTORIES:
            e = make_experiment(law, trajectory)
            out[e.name] = e
    return out


def get_experiment(name):
    """Look an experiment up by name (ValueError listing the valid names)."""
    return runner.lookup(experiments(), name)


def study_experiments(laws=None):
    """Return the study's runs in name order; ``laws``: a subset of :data:`LAWS`."""
    table = experiments()
    chosen = set(laws or LAWS)
    return [table[n] for n in sorted(table) if table[n].info['controller'] in chosen]


def tool_error(recording):
    """
    Time-indexed tool error ``|FK(q) - FK(q_ref(t))|`` of a run, m (one per sample).

    ``q``: the encoder positions; ``q_ref(t)``: the reference at the sample's time.
    """
    from flexarm_control.evaluation.kinematics import parse_kinematics
    forward = parse_kinematics(KINEMATICS)
    reference, _, _ = recording.reference.sample_many(
        np.asarray(recording.times) - recording.reference_start)
    order = [list(recording.reference.joint_names).index(j) for j in recording.joint_names]
    gap = forward(np.asarray(recording.position)) - forward(reference[:, order])
    return np.sqrt(np.einsum('ij,ij->i', gap, gap))


def evaluate(experiment, recording, chattering_cutoff_hz=CHATTERING_CUTOFF_HZ):
    """
    Score one run: the evaluator's result, the tool error and the command chattering.

    Returns
    -------
    dict
        ``result`` (:class:`~flexarm_control.evaluation.metrics.EvaluationResult`, joints
        and ``path`` in mm), ``tool_error_mm`` (per sample), ``command_chattering``
        (per joint, N m) and ``times`` (s).

    """
    from flexarm_control.evaluation.metrics import chattering_index
    from flexarm_control.evaluation.pipeline import evaluate_recording
    result = evaluate_recording(recording, cutoff_hz=chattering_cutoff_hz,
                                kinematics=KINEMATICS).result
    ts = float(np.median(np.diff(recording.times)))
    command = np.asarray(recording.command, dtype=float)
    chattering = {joint: chattering_index(command[:, j], ts, cutoff_hz=chattering_cutoff_hz)
                  for j, joint in enumerate(recording.joint_names)}
    return {'result': result, 'tool_error_mm': 1e3 * tool_error(recording),
            'command_chattering': chattering,
            'times': np.asarray(recording.times) - recording.times[0]}


def write_reports(experiment, evaluation, recording, output_dir):
    """Write the evaluator's tables and plots of one run (``flexarm run``)."""
    from flexarm_control.evaluation.report import write_reports as write
    write(evaluation['result'], output_dir, title=experiment.name)


def row(experiment, evaluation):
    """Return the run's table row: per joint max/RMS (mrad), tool errors (mm), chattering."""
    result = evaluation['result']
    info = experiment.info
    out = {'name': experiment.name, 'law': info['controller'],
           'trajectory': info['trajectory'], 'samples': result.samples}
    for joint in JOINT_NAMES:
        stats = result.signals[joint]
        out[f'{joint}_max_mrad'] = 1e3 * stats.max
        out[f'{joint}_rms_mrad'] = 1e3 * stats.rms
        out[f'{joint}_chattering'] = float(evaluation['command_chattering'][joint])
    path = result.signals['path']
    out['path_max_mm'] = path.max
    out['path_rms_mm'] = path.rms
    tool = evaluation['tool_error_mm']
    out['tool_max_mm'] = float(np.max(tool))
    out['tool_rms_mm'] = float(np.sqrt(np.mean(tool ** 2)))
    out['chattering'] = float(np.mean(list(evaluation['command_chattering'].values())))
    return out


def traces(experiment, recording, evaluation):
    """Return the figure data of a run: joint errors, tool error and commands."""
    result = evaluation['result']
    errors = np.column_stack([result.error_series[j] for j in JOINT_NAMES])
    return {(experiment.info['controller'], experiment.info['trajectory']): {
        't': evaluation['times'], 'joint_error': errors,
        'tool_error_mm': evaluation['tool_error_mm'],
        'command': np.asarray(recording.command, dtype=float)}}


def _laws(rows):
    return [law for law in LAWS if any(r['law'] == law for r in rows)]


def _best(rows, trajectory, key, laws):
    values = [(r[key], r['law']) for law in laws
              for r in [_find(rows, law=law, trajectory=trajectory)] if r is not None]
    return min(values)[1] if values else None


def law_table(rows, trajectory, laws):
    """Return Markdown: one row per law, joint max/RMS, end-effector errors, chattering."""
    title = {'joint': 'joint-space out-and-back', 'cartesian': 'Cartesian circle'}[trajectory]
    lines = [f'#### {title} (`arm6-<law>-{trajectory}`)', '',
             '| law | ' + ' | '.join(f'j{i} max / RMS (mrad)' for i in range(1, 7))
             + ' | path max / RMS (mm) | tool max / RMS (mm) | chattering (N m) |',
             '|---|' + '---|' * 9]
    for law in laws:
        r = _find(rows, law=law, trajectory=trajectory)
        if r is None:
            continue
        cells = [f'{_fmt(r[f"{j}_max_mrad"])} / {_fmt(r[f"{j}_rms_mrad"])}'
                 for j in JOINT_NAMES]
        cells += [f'{_fmt(r["path_max_mm"])} / {_fmt(r["path_rms_mm"])}',
                  f'{_fmt(r["tool_max_mm"])} / {_fmt(r["tool_rms_mm"])}',
                  _fmt(r['chattering'])]
        lines.append(f'| {LAW_TITLES[law]} | ' + ' | '.join(cells) + ' |')
    lines.append('')
    labels = {'tool_rms_mm': 'tool RMS', 'tool_max_mm': 'tool max',
              'path_rms_mm': 'path RMS', 'chattering': 'chattering'}
    best = {key: _best(rows, trajectory, key, laws) for key in labels}
    lowest = [f'{labels[key]} {LAW_TITLES[law]}' for key, law in best.items()
              if law is not None]
    lines.append('Lowest: ' + ', '.join(lowest) + '.')
    return lines + ['']


def chattering_table(rows, laws):
    """Return Markdown: command chattering index per joint and law (both trajectories)."""
    lines = ['#### Chattering index of the torque command per joint (N m, 20 Hz high-pass)',
             '', '| law | trajectory | ' + ' | '.join(JOINT_NAMES) + ' |',
             '|---|---|' + '---|' * len(JOINT_NAMES)]
    for trajectory in TRAJECTORIES:
        for law in laws:
            r = _find(rows, law=law, trajectory=trajectory)
            if r is not None:
                lines.append(f'| {LAW_TITLES[law]} | {trajectory} | ' + ' | '.join(
                    _fmt(r[f'{j}_chattering']) for j in JOINT_NAMES) + ' |')
    return lines + ['']


def tables(rows, run):
    """Return study.md, study.json and runs.csv of the arm6 study."""
    laws = _laws(rows)
    mode = run_mode(run, 'ROS nodes, lockstep', 'plain-Python loop')
    lines = [f'# arm6 study ({mode}): {len(rows)} runs in {run.wall_s:.0f} s wall', '',
             'PUMA 560 in MuJoCo (flexarm_plants/models/arm6.xml), 1 kHz, every joint under '
             'its own law (config/arm6_<law>.yaml). Joint error = reference - encoder; path '
             '= distance of FK(encoder angles) to the reference path (evaluator, '
             f'--kinematics {KINEMATICS}); tool = |FK(q) - FK(q_ref(t))|; chattering = '
             'mean |high-pass(20 Hz) torque command|, mean of the joints.', '']
    for trajectory in TRAJECTORIES:
        lines += law_table(rows, trajectory, laws)
    lines += chattering_table(rows, laws)
    return StudyTables(markdown=lines, document={'mode': mode, 'wall_s': run.wall_s,
                                                 'runs': rows}, csv_rows=rows, json_indent=1)


def joint_error_figure(trajectory, runs, path):
    """Write the six joint errors of each law's run on one reference, PNG."""
    from flexarm_control.evaluation.report import headless_pyplot, save_figure
    fig, axes = headless_pyplot().subplots(3, 2, figsize=(10, 7.5), sharex=True)
    for j, ax in enumerate(axes.T.reshape(-1)):
        for law, data in runs:
            ax.plot(data['t'][:len(data['joint_error'])], 1e3 * data['joint_error'][:, j],
                    lw=0.7, label=LAW_TITLES[law])
        ax.set_ylabel(f'joint{j + 1} error [mrad]')
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel('time [s]')
    fig.suptitle(f'arm6, {trajectory} reference: joint errors')
    return save_figure(fig, path, dpi=110)


def tool_figure(laws, traces, path):
    """Write the tool error and the joint-2 torque of each law on both references, PNG."""
    from flexarm_control.evaluation.report import headless_pyplot, save_figure
    fig, axes = headless_pyplot().subplots(2, 2, figsize=(10, 6))
    for col, trajectory in enumerate(TRAJECTORIES):
        for law in laws:
            data = traces.get((law, trajectory))
            if data is None:
                continue
            axes[0, col].semilogy(data['t'], np.maximum(data['tool_error_mm'], 1e-4), lw=0.7,
                                  label=LAW_TITLES[law])
            axes[1, col].plot(data['t'], data['command'][:, 1], lw=0.6, label=LAW_TITLES[law])
        axes[0, col].set_title(f'{trajectory} reference')
        axes[0, col].set_ylabel('tool error [mm]')
        axes[1, col].set_ylabel('joint2 torque command [N m]')
        axes[1, col].set_xlabel('time [s]')
        for ax in axes[:, col]:
            ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    return save_figure(fig, path, dpi=110)


def figure_jobs(rows, traces):
    """Return the study's figures as ``(file name, function, args)`` jobs."""
    laws = [law for law in LAWS if any(key[0] == law for key in traces)]
    # The longest first (0.55 s against 0.33 s each): two workers draw the three in 0.66 s
    # instead of 0.88 s (the cluster takes the jobs in this order).
    jobs = [('arm6_tool_error_and_torque.png', tool_figure, (laws, traces))]
    for trajectory in TRAJECTORIES:
        runs = [(law, traces[(law, trajectory)]) for law in laws if (law, trajectory) in traces]
        if runs:
            jobs.append((f'arm6_{trajectory}_joint_errors.png', joint_error_figure,
                         (trajectory, runs)))
    return jobs


figures = figure_writer(figure_jobs)


run_study = study_runner(__name__)
