"""
The 6-joint arm study: tuning procedure, references, kinematics, closed loop, lockstep.

The plain-loop runs are the study's own (the full references, 3.5 s and 3 s at 1 kHz);
the lockstep run through the nodes is a short out-and-back (401 samples) so that the
test starts its ROS processes for well under 30 s.
"""

from functools import partial
import math

import numpy as np
from numpy.testing import assert_allclose
import pytest
import yaml

from conftest import unique_domain_id
from flexarm_control.controllers import make_controller
from flexarm_control.controllers.base import JointMeasurement, ReferenceSample
from flexarm_control.controllers.cascaded_pid import (
    cascade_characteristic_polynomial, CascadedPidGains)
from flexarm_control.evaluation.kinematics import parse_kinematics
from flexarm_control.evaluation.path_error import path_distance
from flexarm_control.experiments import arm6, arm6_tuning, get_experiment, study_module
from flexarm_control.experiments.arm6 import arm6_trajectory, model_physics
from flexarm_control.experiments.runner import (
    config_path, resolved_parameters, run_plain_loop, SIMULATOR_NODE)
from flexarm_control.trajectories.arm6 import CIRCLE_RADIUS, joint_out_and_back, NOMINAL_POSE

TS = 0.001
ENCODER_STEP = 2 * math.pi / 2 ** 20  # config/arm6_plant.yaml
LIMITS = (97.6, 186.4, 89.4, 24.2, 20.1, 21.3)


@pytest.fixture(scope='module')
def designs():
    return arm6_tuning.design()


def _gains(law):
    with open(config_path(arm6_tuning.config_name(law)), encoding='utf-8') as f:
        doc = yaml.safe_load(f)
    return {section['ros__parameters']['joint_name']: section['ros__parameters']['gains']
            for section in doc.values()}


# ------------------------------------------------------------------ tuning procedure
def test_committed_configs_are_what_the_procedure_gives(designs):
    for law in arm6_tuning.LAWS:
        with open(config_path(arm6_tuning.config_name(law)), encoding='utf-8') as f:
            committed = yaml.safe_load(f)
        assert committed == arm6_tuning.controller_document(law, designs, TS), law


def test_the_10ms_configs_are_the_procedure_at_10ms_with_the_studys_poles_per_sample():
    ts = 0.01
    slow = arm6_tuning.design(ts)
    for law in arm6_tuning.LAWS:
        with open(config_path(arm6_tuning.config_name(law, ts)), encoding='utf-8') as f:
            committed = yaml.safe_load(f)
        assert committed == arm6_tuning.controller_document(law, slow, ts), law
    for d in slow:
        # The cap 1.5 * 1 ms / Ts binds on every joint (the velocity quantum is 10 times
        # smaller at 10 ms): the fastest pole has the study's largest size per sample.
        assert d.scale == pytest.approx(0.15)
        assert max(abs(p) for p in d.poles) * ts == pytest.approx(300 * 1.5 * TS)
        ddic = arm6_tuning.law_gains('ddic', d, ts)
        assert 0 < ddic['ke'] < 1  # |1 - ke| < 1: the DDIC loop's condition
        tarokh = arm6_tuning.law_gains('tarokh', d, ts)
        assert d.inertia / ts - tarokh['k'] > 0


def test_effective_inertia_is_the_mass_matrix_diagonal_with_the_rotor(designs):
    physics = model_physics()
    inertia = np.array([d.inertia for d in designs])
    assert_allclose(inertia, np.diag(physics.mass_matrix(NOMINAL_POSE)), rtol=1e-12)
    # The rotors' reflected inertia is part of it (Jm G^2, docs/arm6.md).
    assert np.all(inertia > physics.model.dof_armature)


def test_bandwidth_rule_keeps_the_velocity_quantum_torque_step_small(designs):
    quantum = ENCODER_STEP / TS
    for d in designs:
        step = d.pid['velocity_kp'] * quantum
        assert step <= arm6_tuning.RIPPLE_FRACTION * d.torque_limit * (1 + 1e-9), d.joint
        # Either the rule binds or the scale is the cap.
        assert (math.isclose(step, arm6_tuning.RIPPLE_FRACTION * d.torque_limit, rel_tol=1e-9)
                or d.scale == arm6_tuning.MAX_SCALE), d.joint
    scales = {d.joint: d.scale for d in designs}
    assert scales['joint1'] < scales['joint2'] < scales['joint3'] == arm6_tuning.MAX_SCALE


def _closed_loop_matrix(law, inertia):
    """Transition matrix of the implemented PID + the exact ZOH of J q'' = u (probed)."""
    n = 2 + len(law.state_names)
    a = np.zeros((n, n))
    for i in range(n):
        x = np.zeros(n)
        x[i] = 1.0
        law.set_state(x[2:])
        u = law.update(ReferenceSample(0.0), JointMeasurement(x[0], x[1])).effort
        a[:, i] = np.concatenate([[x[0] + TS * x[1] + 0.5 * TS ** 2 * u / inertia,
                                   x[1] + TS * u / inertia], law.state()])
    return a


def test_tuned_pid_gains_give_the_designed_poles_on_each_joint(designs):
    gains = _gains('pid')
    for d in designs:
        g = CascadedPidGains(**gains[d.joint])
        roots = np.sort(np.roots(cascade_characteristic_polynomial(d.inertia, g)).real)
        assert_allclose(roots, np.sort(d.poles), rtol=1e-6, err_msg=d.joint)
        # The implemented discrete law on the joint's model (probed): stable, the three
        # slow poles log(z)/Ts within 5 % of the design and the dominant two within 3 %
        # (backward Euler; the derivative filter's pole, |p| Ts up to 0.45, moves faster).
        law = make_controller('cascaded_pid', dict(gains[d.joint], output_limit=1e9), TS)
        z = np.linalg.eigvals(_closed_loop_matrix(law, d.inertia))
        z = z[np.abs(z) > 1e-12]
        assert np.all(np.abs(z) < 1.0), d.joint
        poles = np.sort(np.log(z).real / TS)
        design = np.sort(d.poles)
        assert poles.shape == (4,)
        assert poles[0] <= design[0], d.joint
        assert_allclose(poles[1:], design[1:], rtol=0.05, err_msg=d.joint)
        assert_allclose(poles[2:], design[2:], rtol=0.03, err_msg=d.joint)


def test_every_law_shares_the_pid_linear_part_and_meets_its_conditions(designs):
    pid, tarokh, dic, ddic = (_gains(law) for law in arm6_tuning.LAWS)
    for d in designs:
        kp, kv = pid[d.joint]['position_kp'], pid[d.joint]['velocity_kp']
        assert tarokh[d.joint]['lam'] == kp and tarokh[d.joint]['k'] == kv
        assert dic[d.joint]['c'] == kp and dic[d.joint]['l'] == kv
        assert ddic[d.joint]['c'] == kp
        # DDIC's implicit linear gain ke J / Ts is the PID's Kv.
        assert_allclose(ddic[d.joint]['ke'] * ddic[d.joint]['inertia'] / TS, kv, rtol=1e-8)
        g = dic[d.joint]
        delta1 = g['disturbance_rate_bound']
        assert g['h'] > delta1
        assert g['h'] * g['l'] * g['k'] > g['inertia'] * delta1 ** 2 * (1 - math.log(2))
        g = ddic[d.joint]
        assert g['k'] > g['disturbance_rate_bound'] * TS / (1 - abs(1 - g['ke']))
        g = tarokh[d.joint]
        # The budget keeps the total gain on eta inside the sampled loop's 2 J / Ts.
        total = (g['k'] + g['p'] * g['integral_square_limit']
                 + g['q'] * g['integral_abs_limit'] / g['boundary_layer'])
        assert total < 2 * g['inertia'] / TS
    # The conditions are enforced: each law builds (and would refuse a violation).
    for law in arm6_tuning.LAWS:
        e = arm6.make_experiment(law, 'joint')
        for node, p in resolved_parameters(e).items():
            if node != SIMULATOR_NODE:
                make_controller(p['controller_type'], p['gains'], TS)


def test_disturbance_rate_bound_is_the_reference_torque_rate(designs):
    physics = model_physics()
    reference = arm6_trajectory('joint', TS)
    tau = arm6_tuning.reference_torques(physics, reference)
    rate = np.abs(np.diff(tau, axis=0)).max(axis=0) / TS
    assert np.all(rate <= np.array([d.torque_rate for d in designs]) * (1 + 1e-12))
    # Gravity dominates the shoulder: its reference torque reaches the horizontal arm's.
    assert 40.0 < designs[1].torque_need < LIMITS[1]


# ------------------------------------------------------------------ references
def test_joint_reference_is_rest_to_rest_and_returns():
    r = arm6_trajectory('joint', TS)
    assert r.duration == 3.5 and len(r) == 3501
    assert_allclose(r.positions[0], NOMINAL_POSE, atol=0)
    assert_allclose(r.positions[-1], NOMINAL_POSE, atol=1e-12)
    assert_allclose(r.velocities[[0, -1]], 0.0, atol=1e-12)
    fd = np.gradient(r.positions, TS, axis=0)
    assert_allclose(fd[1:-1], r.velocities[1:-1], atol=1e-5)


def test_cartesian_reference_puts_the_tool_on_the_circle_with_its_orientation():
    r = arm6_trajectory('cartesian', TS)
    physics = model_physics()
    site = physics.site_id('tool')
    poses = [physics.site_kinematics(q, site) for q in r.positions[::25]]
    points = np.array([p for p, _, _ in poses])
    start_rotation = poses[0][1]
    for _, rotation, _ in poses:
        assert_allclose(rotation, start_rotation, atol=1e-11)
    # A circle: one plane (vertical), one centre, the radius; closed.
    mean = points.mean(axis=0)
    basis = np.linalg.svd(points - mean)[2]
    normal = basis[-1]
    assert_allclose((points - mean) @ normal, 0.0, atol=1e-10)
    assert abs(normal[2]) < 1e-10
    plane = (points - mean) @ basis[:2].T
    # |x - c|^2 = R^2 is linear in (c, R^2 - |c|^2): least squares.
    a = np.column_stack([2 * plane, np.ones(len(plane))])
    (cx, cy, k), *_ = np.linalg.lstsq(a, (plane ** 2).sum(axis=1), rcond=None)
    radii = np.linalg.norm(plane - [cx, cy], axis=1)
    assert_allclose(radii, CIRCLE_RADIUS, rtol=1e-9)
    assert_allclose(points[-1], points[0], atol=1e-11)
    # Joint velocities are the IK path's (Jacobian), consistent with the positions.
    fd = np.gradient(r.positions, TS, axis=0)
    assert_allclose(fd[1:-1], r.velocities[1:-1], atol=2e-5)


# ------------------------------------------------------------------ kinematics
def test_mujoco_kinematics_is_the_plants_tool_site():
    e = arm6.make_experiment('pid', 'joint', settle_time=0.0,
                             reference=partial(joint_out_and_back, move_time=0.1,
                                               hold_time=0.01))
    rec = run_plain_loop(e)
    forward = parse_kinematics(arm6.KINEMATICS)
    assert forward.joint_count == 6
    columns = [rec.truth_names.index(f'tool_{c}') for c in 'xyz']
    assert_allclose(forward(rec.true_position[:, :6]), rec.true_position[:, columns],
                    rtol=0, atol=1e-12)


def test_path_distance_in_space_equals_a_brute_force_search():
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 3 * np.pi, 700)
    helix = np.column_stack([np.cos(t), np.sin(t), 0.2 * t])
    points = rng.normal(scale=0.6, size=(400, 3)) + [0.0, 0.0, 1.0]
    start, delta = helix[:-1], np.diff(helix, axis=0)
    rel = points[:, None, :] - start[None]
    u = np.clip(np.einsum('ijk,jk->ij', rel, delta) / np.einsum('jk,jk->j', delta, delta), 0, 1)
    brute = np.linalg.norm(rel - u[..., None] * delta, axis=2).min(axis=1)
    assert_allclose(path_distance(points, helix), brute, rtol=0, atol=1e-14)


@pytest.mark.parametrize('spec, message', [
    ('mujoco:', 'mujoco:MODEL[:SITE] expected'),
    ('mujoco:no_such_model.xml', 'no such file'),
    ('mujoco:arm6.xml:wrist', "has no site 'wrist'"),
])
def test_bad_mujoco_kinematics_is_refused_in_one_line(spec, message):
    with pytest.raises(ValueError, match='kinematics') as info:
        parse_kinematics(spec)
    assert message in str(info.value) and '\n' not in str(info.value)


# ------------------------------------------------------------------ closed loop (plain)
@pytest.fixture(scope='module')
def study_runs():
    # The study's eight plain-loop runs, two at a time (as flexarm study arm6 --plain).
    from flexarm_control.experiments.execution import run_many
    out = {}

    def keep(e, rec, ev):
        out[(e.info['controller'], e.info['trajectory'])] = (e, rec, ev)
    run_many(arm6.study_experiments(), keep, through_ros=False, cluster='local:2',
             progress=None, evaluate=arm6.evaluate)
    return out


def test_the_study_has_every_law_on_both_references():
    names = sorted(arm6.experiments())
    assert names == sorted(f'arm6-{law}-{t}' for law in arm6.LAWS
                           for t in ('joint', 'cartesian'))
    assert get_experiment('arm6-ddic-cartesian').controller_config == 'arm6_ddic.yaml'
    assert study_module('arm6') is arm6


@pytest.mark.parametrize('law', arm6.LAWS)
def test_every_law_tracks_both_references_and_settles(study_runs, law):
    for trajectory in ('joint', 'cartesian'):
        _, rec, ev = study_runs[(law, trajectory)]
        result = ev['result']
        # Never at the drive limit: the decentralized loops are linear where they act.
        assert np.all(np.abs(rec.applied_command) < np.array(LIMITS))
        # Bounded: within 2 mrad on every joint and 2 mm at the tool, the whole run.
        for j in arm6.JOINT_NAMES:
            assert result.signals[j].max < 2e-3, (trajectory, j)
        assert np.max(ev['tool_error_mm']) < 2.0
        if law == 'tarokh':
            continue  # no integral of the error: a standing error (the next test)
        # Converging: in the last 0.1 s of the settle time (the arm at rest at the end
        # pose, gravity still acting) the errors are a small part of their maximum.
        # (Or within 5 encoder steps: the joints' Coulomb friction can hold a joint a
        # few steps off, as it holds DIC's wrist joint 6 four steps off.)
        times = result.times
        tail = times > times[-1] - 0.1
        for j in arm6.JOINT_NAMES:
            error = np.abs(result.error_series[j])
            assert error[tail].max() < max(0.5 * error.max(), 5 * ENCODER_STEP), (
                trajectory, j)
        tool = ev['tool_error_mm']
        assert tool[-100:].max() < 0.3 * tool.max(), trajectory


def test_disturbance_estimating_laws_beat_the_pid_at_the_tool(study_runs):
    # What docs/arm6.md states: DIC and DDIC, whose estimate follows the reference's
    # inverse dynamics, have the lower RMS tool error on both references.
    for trajectory in ('joint', 'cartesian'):
        rms = {law: float(np.sqrt(np.mean(study_runs[(law, trajectory)][2]['tool_error_mm']
                                          ** 2))) for law in arm6.LAWS}
        assert max(rms['dic'], rms['ddic']) < 0.6 * rms['pid'], (trajectory, rms)


def test_tarokh_holds_a_standing_error_against_gravity(study_runs):
    # Tarokh's integral terms are adaptive gains on eta, not an integral of the error: at
    # rest its shoulder holds gravity with a standing error, where the laws that
    # integrate (PID) or estimate (DIC, DDIC) the disturbance come back to a few steps.
    def tail_error(law):
        result = study_runs[(law, 'joint')][2]['result']
        return np.abs(result.error_series['joint2'][result.times > result.times[-1] - 0.1])
    assert tail_error('tarokh').min() > 20 * ENCODER_STEP
    for law in ('pid', 'dic', 'ddic'):
        assert tail_error(law).max() < 5 * ENCODER_STEP, law


def test_tarokh_chatters_most(study_runs):
    for trajectory in ('joint', 'cartesian'):
        chattering = {law: np.mean(list(study_runs[(law, trajectory)][2]
                                        ['command_chattering'].values()))
                      for law in arm6.LAWS}
        assert max(chattering, key=chattering.get) == 'tarokh', chattering


def test_study_tables_and_figures(study_runs, tmp_path):
    from flexarm_control.experiments.study import StudyRun, write_tables
    rows = sorted((arm6.row(e, ev) for e, _, ev in study_runs.values()),
                  key=lambda r: r['name'])
    traces = {}
    for law in ('pid', 'ddic'):  # two laws suffice to draw every figure
        for trajectory in ('joint', 'cartesian'):
            traces.update(arm6.traces(*study_runs[(law, trajectory)]))
    paths = write_tables(arm6.tables(rows, StudyRun(str(tmp_path), False)), str(tmp_path))
    text = open(paths['markdown'], encoding='utf-8').read()
    for law in ('PID', 'Tarokh', 'DIC', 'DDIC'):
        assert f'| {law} |' in text
    figures = arm6.figures(rows, traces, str(tmp_path))
    assert len(figures) == 3 and all(p.endswith('.png') for p in figures)


# ------------------------------------------------------------------ lockstep (ROS)
def test_lockstep_ros_run_equals_the_plain_loop(tmp_path):
    from flexarm_control.evaluation.pipeline import evaluate_bag, evaluate_recording
    from flexarm_control.evaluation.recording import read_recording
    from flexarm_control.experiments.ros_run import run_through_ros
    e = arm6.make_experiment('ddic', 'joint', settle_time=0.05, name='arm6-ddic-joint-short',
                             reference=partial(joint_out_and_back, move_time=0.15,
                                               hold_time=0.05))
    bag = run_through_ros(e, str(tmp_path), domain_id=unique_domain_id(), timeout=120,
                          verbose=False, layout='shared')
    ros, plain = read_recording(bag), run_plain_loop(e)
    assert ros.position.shape == (401, 6)
    for name in ('position', 'velocity', 'effort', 'command', 'true_position'):
        assert_allclose(getattr(ros, name), getattr(plain, name), rtol=0, atol=1e-9,
                        err_msg=name)
    # The evaluator on the bag, with the model's kinematics, gives the plain loop's numbers.
    from_bag = evaluate_bag(bag, kinematics=arm6.KINEMATICS).result
    from_loop = evaluate_recording(plain, kinematics=arm6.KINEMATICS).result
    assert 'path' in from_bag.signals
    for name, stats in from_loop.signals.items():
        assert_allclose(from_bag.signals[name].rms, stats.rms, rtol=1e-9, err_msg=name)
        assert_allclose(from_bag.signals[name].max, stats.max, rtol=1e-9, err_msg=name)
