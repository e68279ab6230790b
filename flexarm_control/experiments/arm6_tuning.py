"""
Tuning of the four decentralized laws on the 6-joint arm, from the model (no ROS, no runs).

Each joint is tuned on its own, as a decentralized controller is, from the arm's model
(``flexarm_plants/models/arm6.xml`` through MuJoCo) and the plant's sensor settings
(``config/arm6_plant.yaml``); every other joint's motion, and gravity, is left to the law
to reject. The procedure (``docs/arm6.md``):

1. **Effective inertia.** ``J_i = M_ii(q_n)``, the diagonal of the mass matrix with the
   rotor's reflected inertia (``armature``) at the nominal pose ``q_n``
   (:data:`~flexarm_control.trajectories.arm6.NOMINAL_POSE`).
2. **Bandwidth.** Every joint gets the closed-loop poles of the flywheel study's PID,
   scaled: ``s_i * (-10, -40, -80, -300)`` rad/s with the derivative filter ``Tf = 0.02 /
   s_i`` (docs/tuning.md). The velocity is the encoder's backward difference, which moves
   in quanta of ``dv = encoder_step / Ts`` (6.0e-3 rad/s); through the velocity gain
   ``Kv = J_i (sum(-p) - 1/Tf) = 380 s_i J_i`` each quantum is a torque step. ``s_i`` is
   the largest scale, at most :data:`MAX_SCALE` (the flywheel study's), for which that
   step ``Kv dv`` stays within :data:`RIPPLE_FRACTION` of the joint's torque limit. At a
   sample time ``Ts`` longer than the study's :data:`DESIGN_SAMPLE_TIME` (1 ms) the scale
   is also at most ``MAX_SCALE * 1 ms / Ts``: the poles keep the study's size per sample
   (``|p| Ts``), so the sampled loops keep its margins (DDIC's ``ke = Kv Ts / J`` stays
   0.57, Tarokh's gain room ``J/Ts - Kv`` stays positive); at 1 ms this changes nothing.
3. **PID** (cascaded): the pole placement ``tune_cascaded_pid(J_i, poles, Tf)``, velocity
   feed-forward 1, output limit = the drive's torque limit.
4. **Shared PD part** (as in the flywheel study): Tarokh ``lam = Kp, k = Kv``; DIC
   ``c = Kp, l = Kv``; DDIC ``c = Kp, ke = Kv Ts / J_i``.
5. **Disturbance bounds from the model.** With the error small, what DIC's and DDIC's
   estimate must follow is ``psi = tau_ID``, the inverse dynamics of the reference (the
   joint's own inertial torque, gravity, the coupling torques and the viscous friction);
   ``Delta1_i = max |d tau_ID,i / dt|`` over the study's trajectories (the dry friction's
   jumps at velocity reversals have no bounded rate and are left to the switching terms).
   ``T_i = max |tau_ID,i|`` is the torque the joint needs.
6. **Own gains, from the published stability conditions with a margin of 2**
   (docs/controllers.md): DIC ``h = 2 Delta1`` (``h > Delta1``) and
   ``k = 2 J Delta1^2 (1 - ln 2) / (h l)`` (``h l k > J Delta1^2 (1 - ln 2)``), at least
   the flywheel study's ``0.01 J``; DDIC ``k = 2 Delta1 Ts / (1 - |1 - ke|)``, at least
   the flywheel study's ``0.075 J``; both declare ``Delta1`` (``disturbance_rate_bound``)
   so the nodes check the conditions at start-up. Tarokh keeps the flywheel study's
   ``p = 1e6 J``, ``q = 1e3 J`` and the documented integral budget: each growing term
   gets ``(J/Ts - k)/2`` of the sampled loop's gain margin, and the boundary layer is wide
   enough for the third term to supply ``T_i`` (``eps = 2 T_i / (J/Ts - k)``, at least the
   flywheel study's 0.01 rad/s).

:func:`design` returns every number; :func:`controller_document` the YAML of one law;
:func:`write_configs` rewrites ``config/arm6_<law>.yaml`` (``flexarm tune arm6``), or at
another sample time ``config/arm6_<law>_<T>ms.yaml`` (``python -m
flexarm_control.experiments.arm6_tuning --sample-time 0.01``: the real-time demo's).
"""

from dataclasses import dataclass
import math
import os

import numpy as np

from flexarm_control.controllers import tune_cascaded_pid

LAWS = ('pid', 'tarokh', 'dic', 'ddic')
CONTROLLER_TYPES = {'pid': 'cascaded_pid', 'tarokh': 'tarokh', 'dic': 'dic', 'ddic': 'ddic'}
PLANT_CONFIG = 'arm6_plant.yaml'
#: The flywheel study's PID poles (rad/s) and derivative filter (s) at scale 1.
BASE_POLES = (-10.0, -40.0, -80.0, -300.0)
BASE_FILTER_TIME = 0.02
#: Largest bandwidth scale (the flywheel study's 1.5).
MAX_SCALE = 1.5
#: The sample time the procedure was made for (the study's), s.
DESIGN_SAMPLE_TIME = 0.001
#: The velocity quantum's torque step may be at most this fraction of the torque limit.
RIPPLE_FRACTION = 0.05
#: Margin on the stability conditions of DIC and DDIC.
MARGIN = 2.0
#: The flywheel study's choices per unit inertia (docs/tuning.md), used as floors/values.
DIC_K_PER_J = 0.01
DDIC_K_PER_J = 0.075
TAROKH_P_PER_J = 1e6
TAROKH_Q_PER_J = 1e3
TAROKH_MIN_BOUNDARY_LAYER = 0.01


@dataclass(frozen=True)
class JointDesign:
    """
    The design quantities of one joint.

    Attributes
    ----------
    joint : str
        Joint name.
    inertia : float
        ``J = M_ii(q_n)`` with the rotor, kg m^2.
    torque_limit : float
        The drive's limit, N m.
    scale : float
        Bandwidth scale ``s`` of the poles.
    poles : tuple of float
        Closed-loop poles, rad/s.
    filter_time : float
        Derivative filter ``Tf``, s.
    torque_need : float
        ``T = max |tau_ID|`` along the study's references, N m.
    torque_rate : float
        ``Delta1 = max |d tau_ID / dt|``, N m / s.
    pid : dict
        The cascaded PID gains.

    """

    joint: str
    inertia: float
    torque_limit: float
    scale: float
    poles: tuple
    filter_time: float
    torque_need: float
    torque_rate: float
    pid: dict


def _plant():
    from flexarm_control.experiments.runner import build_plant, config_path, _section
    from flexarm_control.experiments.runner import SIMULATOR_NODE
    plant, sample_time = build_plant(_section(config_path(PLANT_CONFIG), SIMULATOR_NODE))
    return plant, sample_time


def velocity_quantum(encoder_step, sample_time):
    """Return the step of a backward-difference velocity, ``encoder_step / Ts`` (rad/s)."""
    return encoder_step / sample_time


def bandwidth_scale(inertia, torque_limit, quantum, sample_time=DESIGN_SAMPLE_TIME):
    """
    Return the largest pole scale whose velocity-quantum torque step fits the limit.

    ``Kv(s) = J (sum(-p) - 1/Tf) s`` at scale 1 times ``s``; ``s = min(MAX_SCALE
    * min(1, DESIGN_SAMPLE_TIME / Ts), RIPPLE_FRACTION * torque_limit / (Kv(1) *
    quantum))``.
    """
    kv_unit = inertia * (-sum(BASE_POLES) - 1.0 / BASE_FILTER_TIME)
    largest = MAX_SCALE * min(1.0, DESIGN_SAMPLE_TIME / sample_time)
    return min(largest, RIPPLE_FRACTION * torque_limit / (kv_unit * quantum))


def reference_torques(physics, trajectory):
    """Inverse dynamics of a reference at its samples, N m (samples, joints)."""
    return np.array([physics.inverse_dynamics(q, v, a) for q, v, a in zip(
        trajectory.positions, trajectory.velocities, trajectory.accelerations)])


def design(sample_time=None, trajectories=None):
    """
    Run the procedure; return one :class:`JointDesign` per joint (plant order).

    Parameters
    ----------
    sample_time : float, optional
        Ts, s (default: the plant config's).
    trajectories : sequence of SampledTrajectory, optional
        References for the disturbance bounds (default: the study's two).

    """
    from flexarm_control.experiments.arm6 import arm6_trajectory
    from flexarm_control.trajectories.arm6 import NOMINAL_POSE, TRAJECTORIES
    plant, plant_ts = _plant()
    ts = plant_ts if sample_time is None else float(sample_time)
    physics = plant.physics
    if trajectories is None:
        trajectories = [arm6_trajectory(name, ts) for name in TRAJECTORIES]
    inertia = np.diag(physics.mass_matrix(NOMINAL_POSE))
    quantum = velocity_quantum(plant.params.encoder_step, ts)
    need = np.zeros(len(inertia))
    rate = np.zeros(len(inertia))
    for trajectory in trajectories:
        tau = reference_torques(physics, trajectory)
        need = np.maximum(need, np.abs(tau).max(axis=0))
        rate = np.maximum(rate, np.abs(np.diff(tau, axis=0)).max(axis=0)
                          / np.diff(trajectory.times).min())
    out = []
    for i, joint in enumerate(plant.joint_names):
        j, limit = float(inertia[i]), float(plant.torque_limit[i])
        scale = bandwidth_scale(j, limit, quantum, ts)
        poles = tuple(scale * p for p in BASE_POLES)
        tf = BASE_FILTER_TIME / scale
        gains = tune_cascaded_pid(j, poles, tf, velocity_feedforward=1.0,
                                  acceleration_feedforward=0.0, output_limit=limit)
        pid = {name: float(getattr(gains, name)) for name in (
            'position_kp', 'position_kd', 'derivative_filter_time', 'velocity_kp',
            'velocity_ki', 'velocity_feedforward', 'acceleration_feedforward',
            'output_limit')}
        out.append(JointDesign(joint, j, limit, scale, poles, tf, float(need[i]),
                               float(rate[i]), pid))
    return out


def law_gains(law, joint_design, sample_time):
    """Return the gains mapping of ``law`` on one joint (steps 3-6 of the procedure)."""
    d = joint_design
    kp, kv, j, limit = d.pid['position_kp'], d.pid['velocity_kp'], d.inertia, d.torque_limit
    if law == 'pid':
        return dict(d.pid)
    margin = j / sample_time - kv  # the sampled loop's gain room beyond the PD part
    if law == 'tarokh':
        p, q = TAROKH_P_PER_J * j, TAROKH_Q_PER_J * j
        eps = max(TAROKH_MIN_BOUNDARY_LAYER, 2.0 * d.torque_need / margin)
        return {'lam': kp, 'k': kv, 'p': p, 'q': q, 'boundary_layer': eps,
                'integral_square_limit': margin / (2.0 * p),
                'integral_abs_limit': margin * eps / (2.0 * q),
                'output_limit': limit, 'inertia': j}
    if law == 'dic':
        h = MARGIN * d.torque_rate
        k = max(DIC_K_PER_J * j, MARGIN * j * d.torque_rate ** 2 * (1.0 - math.log(2.0))
                / (h * kv))
        return {'c': kp, 'l': kv, 'k': k, 'h': h, 'output_limit': limit, 'inertia': j,
                'disturbance_rate_bound': d.torque_rate}
    if law == 'ddic':
        ke = kv * sample_time / j
        k = max(DDIC_K_PER_J * j, MARGIN * d.torque_rate * sample_time
                / (1.0 - abs(1.0 - ke)))
        return {'c': kp, 'ke': ke, 'k': k, 'inertia': j, 'output_limit': limit,
                'disturbance_rate_bound': d.torque_rate}
    raise ValueError(f'law must be one of {", ".join(LAWS)} (got {law!r})')


def _rounded(value):
    # 9 significant digits: the file reads as the design, the runs use the file.
    return float(f'{value:.9g}')


def controller_document(law, designs, sample_time):
    """Return the controller YAML mapping (one node per joint) of ``law``."""
    doc = {}
    for d in designs:
        gains = {k: _rounded(v) for k, v in law_gains(law, d, sample_time).items()}
        doc[f'{d.joint}_controller'] = {'ros__parameters': {
            'joint_name': d.joint, 'controller_type': CONTROLLER_TYPES[law],
            'sample_time': sample_time, 'gains': gains}}
    return doc


def header(law, designs, sample_time=DESIGN_SAMPLE_TIME):
    """Return the comment block of ``config/arm6_<law>.yaml``."""
    if sample_time == DESIGN_SAMPLE_TIME:
        lines = [f'# {law} on the 6-joint arm (PUMA 560, config/arm6_plant.yaml), one node '
                 'per joint.',
                 '# Written by `flexarm tune arm6` (flexarm_control/experiments/arm6_tuning.py; '
                 'the',
                 '# procedure in docs/arm6.md): J = M_ii at the nominal pose, poles '
                 's*(-10,-40,-80,',
                 '# -300) rad/s with s from the velocity-quantum rule, own gains from the '
                 'stability',
                 '# conditions with the model\'s disturbance rate bound. Per joint:']
    else:
        lines = [f'# {law} on the 6-joint arm (PUMA 560, config/arm6_plant.yaml) at Ts = '
                 f'{sample_time * 1e3:g} ms, one node per joint.',
                 '# Written by `python -m flexarm_control.experiments.arm6_tuning --sample-time '
                 f'{sample_time:g}`',
                 '# (the procedure of docs/arm6.md at this Ts): J = M_ii at the nominal pose, '
                 'poles',
                 '# s*(-10,-40,-80,-300) rad/s, s from the velocity-quantum rule and at most',
                 f'# 1.5 * 1 ms / Ts = {MAX_SCALE * DESIGN_SAMPLE_TIME / sample_time:g} '
                 '(the study\'s poles per sample), own gains from the',
                 '# stability conditions with the model\'s disturbance rate bound. Per joint:']
    for d in designs:
        lines.append(f'#   {d.joint}: J {d.inertia:.4g} kg m^2, s {d.scale:.4g}, '
                     f'T {d.torque_need:.4g} N m, Delta1 {d.torque_rate:.4g} N m/s, '
                     f'limit {d.torque_limit:g} N m')
    return '\n'.join(lines) + '\n'


def config_name(law, sample_time=None):
    """Return the file name ``arm6_<law>.yaml`` (``arm6_<law>_<T>ms.yaml`` at another Ts)."""
    if sample_time is None or sample_time == DESIGN_SAMPLE_TIME:
        return f'arm6_{law}.yaml'
    return f'arm6_{law}_{sample_time * 1e3:g}ms.yaml'


def write_configs(laws=LAWS, directory=None, sample_time=None):
    """
    Run :func:`design` and write ``arm6_<law>.yaml`` for each law; return the paths.

    ``directory``: default the project's ``config/``.
    """
    import yaml
    from flexarm_control.experiments.runner import config_dir
    designs = design(sample_time)
    _, ts = _plant()
    ts = ts if sample_time is None else float(sample_time)
    directory = directory or config_dir()
    paths = []
    for law in laws:
        path = os.path.join(directory, config_name(law, sample_time))
        with open(path, 'w', encoding='utf-8') as f:
            f.write(header(law, designs, ts))
            yaml.safe_dump(controller_document(law, designs, ts), f, sort_keys=False)
        paths.append(path)
    return paths


def main(argv=None):
    """Write ``config/arm6_<law>[_<T>ms].yaml`` for a sample time (the command line)."""
    import argparse
    parser = argparse.ArgumentParser(
        prog='python -m flexarm_control.experiments.arm6_tuning',
        description='the arm6 tuning procedure at a sample time (docs/arm6.md)')
    parser.add_argument('--sample-time', type=float, default=DESIGN_SAMPLE_TIME,
                        help='Ts [s] (default 0.001: config/arm6_<law>.yaml)')
    parser.add_argument('--laws', nargs='*', choices=LAWS, default=list(LAWS))
    parser.add_argument('--output', help='folder (default: the project\'s config/)')
    args = parser.parse_args(argv)
    if not 1e-4 <= args.sample_time <= 0.1:
        parser.error('--sample-time must be between 0.0001 and 0.1 s')
    for d in design(args.sample_time):
        print(f'{d.joint}: J {d.inertia:.4g} kg m^2, scale {d.scale:.4g}, poles '
              f'{", ".join(f"{p:.4g}" for p in d.poles)} rad/s, T {d.torque_need:.4g} N m, '
              f'Delta1 {d.torque_rate:.4g} N m/s')
    for path in write_configs(args.laws, args.output, args.sample_time):
        print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
