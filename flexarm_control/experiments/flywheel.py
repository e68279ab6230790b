"""
The two-flywheel experiments (SPEC S2): registry and evaluation.

Every experiment is a :class:`~flexarm_control.experiments.runner.Experiment`: the rig
configuration ``config/flywheel_rig.yaml``, one controller configuration per law
(:data:`CONTROLLER_CONFIGS`), a trajectory, the spring on or off and friction compensation
on or off. The same definition drives the ROS run (``flexarm run``: simulator, one
controller process per joint, recorder) and the plain loop; the two give the same samples.
"""

from functools import partial
import os

from flexarm_control.experiments import runner
from flexarm_control.trajectories.flywheel_experiments import (
    default_kinematics, flywheel_reference_path, flywheel_trajectory, JOINT_NAMES,
    LINEAR_SWEEP_DURATIONS, TRAJECTORIES)

STUDY = 'flywheel'
RIG_CONFIG = 'flywheel_rig.yaml'
#: Law name -> controller YAML (one node per joint). Laws without a file are left out.
CONTROLLER_CONFIGS = {
    'pid': 'flywheel_pid.yaml',
    'tarokh': 'flywheel_tarokh.yaml',
    'dic': 'flywheel_dic.yaml',
    'ddic': 'flywheel_ddic.yaml',
}
CONTROLLER_NODES = {'joint1_controller': 'joint1', 'joint2_controller': 'joint2'}


def friction_models_exist():
    """Return True when the identified friction model of every joint is in config/."""
    from flexarm_control.experiments.friction_identification import model_path
    return all(os.path.exists(model_path(j)) for j in CONTROLLER_NODES.values())


def available_controllers():
    """Return the laws whose controller configuration exists, in the paper's order."""
    return [c for c, f in CONTROLLER_CONFIGS.items()
            if os.path.exists(runner.config_path(f))]


def experiment_name(controller, trajectory, coupled, friction_compensation=False,
                    duration=None):
    """Return ``flywheel-<law>-<trajectory>[-<T>s]-<coupled|uncoupled>[-fc]``."""
    parts = ['flywheel', controller, trajectory.replace('_', '-')]
    if duration is not None:
        parts.append(f'{duration:g}s')
    parts.append('coupled' if coupled else 'uncoupled')
    if friction_compensation:
        parts.append('fc')
    return '-'.join(parts)


def make_experiment(controller, trajectory, coupled, friction_compensation=False,
                    duration=None, settle_time=0.5):
    """
    Build one flywheel experiment.

    Parameters
    ----------
    controller : str
        Key of :data:`CONTROLLER_CONFIGS`.
    trajectory : {'point_to_point', 'linear', 'circle'}
        Reference motion.
    coupled : bool
        Spring attached.
    friction_compensation : bool
        Add the identified friction model of each joint
        (:mod:`~flexarm_control.experiments.friction_identification`) to its law.
    duration : float, optional
        Trajectory duration override (the linear sweep), s.
    settle_time : float
        Time recorded after the trajectory ends, s.

    """
    overrides = ()
    if friction_compensation:
        from flexarm_control.experiments.friction_identification import model_path
        overrides = tuple((node, 'friction_compensation_file', model_path(joint))
                          for node, joint in CONTROLLER_NODES.items())
    return runner.Experiment(
        name=experiment_name(controller, trajectory, coupled, friction_compensation,
                             duration),
        plant_config=RIG_CONFIG, controller_config=CONTROLLER_CONFIGS[controller],
        trajectory=partial(_trajectory, trajectory, duration), settle_time=settle_time,
        plant_overrides=(('rig.coupled', bool(coupled)),), controller_overrides=overrides,
        study=STUDY, info={'controller': controller, 'trajectory': trajectory,
                           'coupled': bool(coupled),
                           'friction_compensation': bool(friction_compensation),
                           'duration': duration})


def _trajectory(name, duration, sample_time):
    return flywheel_trajectory(name, sample_time, duration)


def experiments(controllers=None):
    """
    Return every registered experiment, by name.

    Each law × trajectory × coupled/uncoupled × without/with friction compensation (the
    latter only once the friction models exist), the linear-duration sweep (2 s ... 5.5 s;
    6 s is the base linear run) and the friction identification runs.
    """
    from flexarm_control.experiments.friction_identification import (
        identification_experiments)
    controllers = available_controllers() if controllers is None else controllers
    with_fc = [False, True] if friction_models_exist() else [False]
    out = dict(identification_experiments())
    for controller in controllers:
        for trajectory in TRAJECTORIES:
            for coupled in (True, False):
                for fc in with_fc:
                    e = make_experiment(controller, trajectory, coupled, fc)
                    out[e.name] = e
        for duration in LINEAR_SWEEP_DURATIONS:
            if duration == 6.0:
                continue  # the base linear experiment
            for coupled in (True, False):
                e = make_experiment(controller, 'linear', coupled, duration=duration)
                out[e.name] = e
    return out


def get_experiment(name):
    """Look an experiment up by name (ValueError listing the valid names)."""
    return runner.lookup(experiments(), name)


def reference_path(experiment):
    """Dense Cartesian polyline of the reference path (None for point-to-point)."""
    return flywheel_reference_path(experiment.info['trajectory'])


def evaluate(experiment, recording, chattering_cutoff_hz=20.0):
    """Return the study's metrics: joint errors, path error (mm), chattering index."""
    from flexarm_control.evaluation.pipeline import evaluate_recording
    kinematics = 'none' if experiment.info.get('trajectory') == 'point_to_point' else 'scara'
    return evaluate_recording(recording, cutoff_hz=chattering_cutoff_hz,
                              kinematics=kinematics).result


def write_reports(experiment, result, recording, output_dir):
    """Write the metric tables (CSV/JSON/Markdown) and the tracking plots of one run."""
    from flexarm_control.evaluation.report import write_reports as write
    write(result, output_dir, title=experiment.name)


def forward_kinematics():
    """Return the SCARA forward kinematics of the study (q (N,2) -> points (N,2), m)."""
    return default_kinematics().forward


__all__ = ['CONTROLLER_CONFIGS', 'JOINT_NAMES', 'evaluate', 'experiments',
           'get_experiment', 'make_experiment']
