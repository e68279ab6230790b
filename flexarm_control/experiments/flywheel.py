"""
The two-flywheel experiments (SPEC S2): registry, configuration and the plain loop.

An experiment is a controller configuration, a trajectory and the coupling switch. The
same definition drives the ROS run (``flexarm run``: simulator, one controller process per
joint, recorder) and :func:`run_plain_loop`, which steps the same plant and controller
classes in one Python loop with the same sample clock. The two must give the same samples.
"""

from dataclasses import dataclass, replace
import math
import os
from typing import Optional

import numpy as np
import yaml

from flexarm_control.controllers import (
    InvalidMeasurement, JointMeasurement, make_controller, ReferenceSample)
from flexarm_control.evaluation.recording import Recording
from flexarm_control.timing import (
    sample_stamp, sample_time_ns, seconds_to_stamp, stamp_to_seconds)
from flexarm_control.trajectories import SampledTrajectory
from flexarm_control.trajectories.flywheel_experiments import (
    default_kinematics, flywheel_reference_path, flywheel_trajectory, JOINT_NAMES,
    TRAJECTORIES)
from flexarm_plants.flywheel_rig import FlywheelRig, FlywheelRigParams


def config_dir():
    """Return the folder holding the YAML files (source tree or installed share/)."""
    here = os.path.dirname(os.path.abspath(__file__))
    source = os.path.normpath(os.path.join(here, '..', '..', 'config'))
    if os.path.isdir(source):
        return source
    from ament_index_python.packages import get_package_share_directory
    return os.path.join(get_package_share_directory('flexarm_control'), 'config')


CONTROLLER_CONFIGS = {'pid': 'flywheel_pid.yaml'}


@dataclass(frozen=True)
class FlywheelExperiment:
    """
    One run of the flywheel study.

    Attributes
    ----------
    name : str
        ``flywheel-<controller>-<trajectory>-<coupled|uncoupled>``.
    controller : str
        Key of :data:`CONTROLLER_CONFIGS`.
    trajectory : str
        One of ``point_to_point``, ``linear``, ``circle``.
    coupled : bool
        Spring attached.
    duration : float or None
        Trajectory duration override (the linear sweep), s.
    settle_time : float
        Time recorded after the trajectory ends, s.

    """

    name: str
    controller: str
    trajectory: str
    coupled: bool
    duration: Optional[float] = None
    settle_time: float = 0.5

    @property
    def rig_config(self):
        return os.path.join(config_dir(), 'flywheel_rig.yaml')

    @property
    def controller_config(self):
        return os.path.join(config_dir(), CONTROLLER_CONFIGS[self.controller])


def experiments():
    """Return every registered experiment, by name."""
    out = {}
    for controller in CONTROLLER_CONFIGS:
        for trajectory in TRAJECTORIES:
            for coupled in (True, False):
                name = 'flywheel-{}-{}-{}'.format(
                    controller, trajectory.replace('_', '-'),
                    'coupled' if coupled else 'uncoupled')
                out[name] = FlywheelExperiment(name, controller, trajectory, coupled)
    return out


def get_experiment(name):
    """Look an experiment up by name (ValueError listing the valid names)."""
    table = experiments()
    if name not in table:
        raise ValueError(f'unknown experiment {name!r}; valid: {", ".join(sorted(table))}')
    return table[name]


def load_rig(experiment, params_override=None):
    """Return (FlywheelRigParams, sample_time) for an experiment."""
    with open(experiment.rig_config) as f:
        ros = yaml.safe_load(f)['plant_simulator']['ros__parameters']
    params = FlywheelRigParams.from_dict(ros['rig'])
    params = replace(params, coupled=experiment.coupled, **(params_override or {}))
    return params, float(ros['sample_time'])


def load_controllers(experiment):
    """Return {joint_name: (node_name, controller_type, gains dict, sample_time)}."""
    with open(experiment.controller_config) as f:
        doc = yaml.safe_load(f)
    out = {}
    for node_name, section in doc.items():
        p = section['ros__parameters']
        out[p['joint_name']] = (node_name, p['controller_type'], dict(p.get('gains', {})),
                                float(p['sample_time']))
    missing = set(JOINT_NAMES) - set(out)
    if missing:
        raise ValueError(f'{experiment.controller_config} has no controller for '
                         f'{", ".join(sorted(missing))}')
    return out


def as_transported(trajectory):
    """Round the trajectory's times to whole ns, exactly as a JointTrajectory carries them."""
    times = np.array([stamp_to_seconds(*seconds_to_stamp(t)) for t in trajectory.times])
    return SampledTrajectory(trajectory.joint_names, times, trajectory.positions,
                             trajectory.velocities, trajectory.accelerations)


def reference_trajectory(experiment, sample_time):
    """Return the experiment's reference, as the controllers receive it."""
    return as_transported(flywheel_trajectory(experiment.trajectory, sample_time,
                                              experiment.duration))


def reference_path(experiment):
    """Dense Cartesian polyline of the reference path (None for point-to-point)."""
    return flywheel_reference_path(experiment.trajectory)


def sample_count(experiment, trajectory, sample_time):
    """Return the sample count: trajectory plus settle time, both ends included."""
    return int(round((trajectory.duration + experiment.settle_time) / sample_time)) + 1


def run_plain_loop(experiment, progress=None, rig_override=None):
    """
    Run an experiment without ROS: the same classes, the same clock, one loop.

    Parameters
    ----------
    experiment : FlywheelExperiment
        What to run.
    progress : callable(k, n), optional
        Called every 500 samples.
    rig_override : dict, optional
        FlywheelRigParams fields to replace.

    Returns
    -------
    Recording

    """
    params, ts = load_rig(experiment, rig_override)
    traj = reference_trajectory(experiment, ts)
    ctrl_cfg = load_controllers(experiment)
    controllers = []
    for j, name in enumerate(JOINT_NAMES):
        _, ctype, gains, cts = ctrl_cfg[name]
        if not math.isclose(cts, ts, rel_tol=0, abs_tol=1e-12):
            raise ValueError(f'{name}: controller sample_time {cts} != plant {ts}')
        controllers.append(make_controller(ctype, gains, ts))
    start_pos, _, _ = traj.sample(0.0)
    rig = FlywheelRig(params, ts, initial_position=start_pos)
    n = sample_count(experiment, traj, ts)
    ts_ns = sample_time_ns(ts)
    nj = len(JOINT_NAMES)
    rec = {k: np.full((n, nj), np.nan) for k in
           ('position', 'velocity', 'effort', 'command', 'true_position')}
    times = np.empty(n)
    for k in range(n):
        t = stamp_to_seconds(*sample_stamp(k, ts_ns))
        times[k] = t
        meas = rig.measure()
        rec['position'][k] = meas.position
        rec['velocity'][k] = meas.velocity
        rec['effort'][k] = meas.effort
        rec['true_position'][k] = rig.position
        ref_pos, ref_vel, ref_acc = traj.sample(t)
        command = np.zeros(nj)
        for j, law in enumerate(controllers):
            try:
                out = law.update(ReferenceSample(ref_pos[j], ref_vel[j], ref_acc[j]),
                                 JointMeasurement(meas.position[j], meas.velocity[j],
                                                  meas.effort[j]))
                command[j] = out.effort
            except InvalidMeasurement:
                command[j] = 0.0  # as the simulator's watchdog would apply
        rec['command'][k] = command
        rig.step(command)
        if progress is not None and k % 500 == 0:
            progress(k, n)
    return Recording(joint_names=JOINT_NAMES, times=times, reference=traj,
                     reference_start=0.0, **rec)


def forward_kinematics():
    """Return the SCARA forward kinematics of the study (q (N,2) -> points (N,2), m)."""
    return default_kinematics().forward
