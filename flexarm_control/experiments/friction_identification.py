"""
Friction identification of the flywheel rig, as the paper does it, through the same nodes.

Each run drives both flywheels (spring removed, cascaded PID, no compensation) through a
velocity plateau at +v and then at -v (:mod:`~flexarm_control.trajectories.velocity_plateaus`).
On a plateau the flywheel does not accelerate, so the torque the drive applies (its test
point, as recorded in ``/joint_states`` effort) is the friction torque at that velocity.
The mean torque and the mean tacho velocity over the settled part of each plateau give
one point of the friction curve; a polynomial fitted to the points of all speeds is saved
per joint (``config/flywheel_friction_<joint>.yaml``) and used by every law's
``friction_compensation_file`` option.
"""

from functools import partial
import os

import numpy as np

from flexarm_control.experiments import runner
from flexarm_control.trajectories.flywheel_experiments import JOINT_NAMES
from flexarm_control.trajectories.velocity_plateaus import plateau_trajectory, plateau_windows

#: Plateau speeds, rad/s: from near stiction to near the no-load speed (2.5 rad/s).
SPEEDS = (0.05, 0.1, 0.2, 0.4, 0.7, 1.0, 1.4, 1.8, 2.2)
PLATEAU_TIME = 1.5      # s per plateau
TRANSITION_TIME = 0.5   # s between plateaus
SETTLE_SKIP = 0.7       # s left out at the start of each plateau (PID + 100 Hz filter settle)
#: Polynomial degree in |v| of the fitted friction curve.
FIT_DEGREE = 2
MODEL_FILE = 'flywheel_friction_{joint}.yaml'


def model_path(joint, directory=None):
    """Return the friction-model file of a joint (in config/ unless ``directory``)."""
    name = MODEL_FILE.format(joint=joint)
    return os.path.join(directory, name) if directory else runner.config_path(name)


def _trajectory(speed, sample_time):
    return plateau_trajectory(JOINT_NAMES, (speed, -speed), PLATEAU_TIME, TRANSITION_TIME,
                              sample_time)


def identification_experiments():
    """Return the identification runs by name (``flywheel-friction-id-<v>``)."""
    out = {}
    for speed in SPEEDS:
        name = f'flywheel-friction-id-{speed:g}'
        out[name] = runner.Experiment(
            name=name, plant_config='flywheel_rig.yaml',
            controller_config='flywheel_pid.yaml', trajectory=partial(_trajectory, speed),
            settle_time=0.2, plant_overrides=(('rig.coupled', False),), study='flywheel',
            info={'controller': 'pid', 'trajectory': 'velocity_plateaus', 'speed': speed,
                  'coupled': False, 'friction_compensation': False})
    return out


def friction_points(experiment, recording):
    """
    Return the measured friction points of one run.

    Returns
    -------
    dict
        ``{joint: (velocities, torques)}``: mean tacho velocity and mean torque test
        point over the settled part of each plateau.

    """
    speed = experiment.info['speed']
    out = {}
    for j, joint in enumerate(recording.joint_names):
        v, tau = [], []
        for _, t0, t1 in plateau_windows((speed, -speed), PLATEAU_TIME, TRANSITION_TIME,
                                         SETTLE_SKIP):
            window = (recording.times >= t0) & (recording.times <= t1)
            v.append(float(np.mean(recording.velocity[window, j])))
            tau.append(float(np.mean(recording.effort[window, j])))
        out[joint] = (np.array(v), np.array(tau))
    return out


def identify(recordings, directory=None):
    """
    Fit and save one friction model per joint from the identification recordings.

    Parameters
    ----------
    recordings : dict
        ``{experiment name: Recording}`` of :func:`identification_experiments`.
    directory : str, optional
        Where to write the model files (default ``config/``).

    Returns
    -------
    dict
        ``{joint: (model, velocities, torques, path)}``.

    """
    from flexarm_control.controllers.friction_compensation import fit_friction
    experiments = identification_experiments()
    points = {joint: ([], []) for joint in JOINT_NAMES}
    for name, recording in recordings.items():
        for joint, (v, tau) in friction_points(experiments[name], recording).items():
            points[joint][0].extend(v)
            points[joint][1].extend(tau)
    out = {}
    for joint, (v, tau) in points.items():
        v, tau = np.array(v), np.array(tau)
        model = fit_friction(v, tau, degree=FIT_DEGREE)
        path = model_path(joint, directory)
        model.save(path)
        out[joint] = (model, v, tau, path)
    return out


def plot_identification(result, rig_friction, path):
    """Plot measured points, the fitted model and the rig's true friction curve (PNG)."""
    from flexarm_control.evaluation.report import headless_pyplot, save_figure
    plt = headless_pyplot()
    fig, axes = plt.subplots(1, len(result), figsize=(5 * len(result), 3.6), squeeze=False)
    for ax, (j, (joint, (model, v, tau, _))) in zip(axes[0], enumerate(result.items())):
        grid = np.linspace(-max(SPEEDS) * 1.05, max(SPEEDS) * 1.05, 801)
        ax.plot(grid, [rig_friction(x, j) for x in grid], 'k-', lw=1, label='rig (truth)')
        ax.plot(grid, model.predict(grid), 'C1--', label=f'fit (degree {FIT_DEGREE})')
        ax.plot(v, tau, 'C0o', ms=4, label='measured plateaus')
        ax.set_xlabel('velocity [rad/s]')
        ax.set_ylabel('friction torque [N m]')
        ax.set_title(joint)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    save_figure(fig, path, dpi=120)
