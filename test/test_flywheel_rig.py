"""Tests of the ROS-free two-flywheel rig plant model."""

import dataclasses
import math
import os

import numpy as np
from numpy.testing import assert_allclose
import pytest

from flexarm_plants.flywheel_rig import FlywheelRig, FlywheelRigParams, RigMeasurement

TS = 1e-3
CONFIG = os.path.join(os.path.dirname(__file__), '..', 'config', 'flywheel_rig.yaml')


def make_rig(sample_time=TS, **overrides):
    return FlywheelRig(FlywheelRigParams(**overrides), sample_time)


# ------------------------------------------------------------------ energy
def test_energy_conserved_without_friction():
    rig = FlywheelRig(FlywheelRigParams(friction=False), TS,
                      initial_position=(1.0, -2.0), initial_velocity=(0.5, -0.3))
    energy0 = rig.total_energy()
    assert rig.spring_potential(rig.position) > 0.01  # start really is displaced
    energies = []
    for _ in range(10000):  # 10 s
        rig.step((0.0, 0.0))
        energies.append(rig.total_energy())
    # RK4 with h = 1e-4 s drifts ~1e-13 relative over 10 s here; 1e-9 leaves
    # a wide margin yet catches any wrong sign/factor in the spring torque.
    assert_allclose(energies, energy0, rtol=1e-9, atol=0.0)
    # The motion must not be trivial: energy sloshes between kinetic and spring.
    assert rig.position[0] != pytest.approx(1.0, abs=1e-3)


# ------------------------------------------------------------------ spring
def test_spring_torque_is_minus_gradient_of_potential():
    rig = make_rig()
    rng = np.random.default_rng(42)
    eps = 1e-6
    for _ in range(20):
        q = rng.uniform(-math.pi, math.pi, size=2)
        grad = np.zeros(2)
        for i in range(2):
            dq = np.zeros(2)
            dq[i] = eps
            grad[i] = (rig.spring_potential(q + dq) - rig.spring_potential(q - dq)) / (2 * eps)
        assert_allclose(rig.spring_torque(q), -grad, rtol=1e-6, atol=1e-9)


def test_spring_length_matches_paper_formula():
    p = FlywheelRigParams()
    rig = FlywheelRig(p, TS)
    k, r, d, l0 = p.spring_stiffness, p.pin_radius, p.centre_distance, p.rest_length
    for alpha, beta in [(0.3, -1.2), (2.0, 0.5), (-2.5, 3.0)]:
        l_sq = (d * d + 2 * d * r * math.cos(beta) - 2 * d * r * math.cos(alpha)
                - 2 * r * r * math.cos(beta - alpha) + 2 * r * r)
        expected = 0.5 * k * (math.sqrt(l_sq) - l0) ** 2
        assert_allclose(rig.spring_potential((alpha, beta)), expected, rtol=1e-12, atol=0.0)


def test_not_coupled_has_no_spring():
    rig = make_rig(coupled=False)
    for q in [(0.0, 0.0), (1.0, -2.0), (3.0, 0.5)]:
        assert rig.spring_potential(q) == 0.0
        assert_allclose(rig.spring_torque(q), [0.0, 0.0], rtol=0, atol=0)
    coupled = make_rig()
    assert np.any(np.abs(coupled.spring_torque((1.0, -2.0))) > 1e-3)


# ----------------------------------------------------------------- sensors
def test_encoder_is_quantized_and_within_half_step():
    rig = FlywheelRig(FlywheelRigParams(), TS, initial_position=(0.123456789, -2.3456789))
    step = rig.params.encoder_step
    for _ in range(200):
        rig.step((1.0, -0.5))
        m = rig.measure()
        counts = m.position / step
        assert_allclose(counts, np.round(counts), rtol=0, atol=1e-9)
        assert np.all(np.abs(m.position - rig.position) <= 0.5 * step * (1 + 1e-9))


def test_tacho_noise_is_seeded_and_measure_is_pure():
    def run(seed):
        rig = make_rig(seed=seed)
        out = []
        for _ in range(50):
            rig.step((0.5, 0.2))
            out.append(rig.measure().velocity)
        return np.array(out), rig

    a, rig_a = run(3)
    b, _ = run(3)
    c, _ = run(4)
    assert_allclose(a, b, rtol=0, atol=0)
    assert np.max(np.abs(a - c)) > 1e-5
    m1, m2 = rig_a.measure(), rig_a.measure()
    for field in ('position', 'velocity', 'effort'):
        assert_allclose(getattr(m1, field), getattr(m2, field), rtol=0, atol=0)


def test_tacho_noise_std_and_reset_restores_rng():
    rig = make_rig(friction=False, coupled=False)
    samples = []
    for _ in range(4000):
        samples.append(rig.measure().velocity - rig.velocity)
        rig.step((0.0, 0.0))
    samples = np.array(samples)
    assert_allclose(samples.std(axis=0), rig.params.tacho_noise_std, rtol=0.05, atol=0)
    rig.reset((0.0, 0.0), (0.0, 0.0))
    assert_allclose(rig.measure().velocity - rig.velocity, samples[0], rtol=0, atol=0)
    assert rig.time == 0.0


def test_measurement_type():
    m = make_rig().measure()
    assert isinstance(m, RigMeasurement)
    assert m.position.shape == m.velocity.shape == m.effort.shape == (2,)


# ------------------------------------------------------------ drive limits
def test_huge_command_saturates_at_rest():
    rig = make_rig()
    p = rig.params
    assert_allclose(rig.limit_torque((1e6, -1e6), (0.0, 0.0)),
                    [p.torque_limit[0], -p.torque_limit[1]], rtol=0, atol=0)
    rig.step((1e6, -1e6))
    assert_allclose(rig.applied_torque, [p.torque_limit[0], -p.torque_limit[1]],
                    rtol=0, atol=0)


def test_speed_limit_line():
    rig = make_rig()
    p = rig.params
    w0 = np.array(p.no_load_speed)
    limit = np.array(p.torque_limit)
    # At no-load speed no torque is available in the direction of motion.
    assert_allclose(rig.limit_torque((1e3, -1e3), (w0[0], -w0[1])), [0.0, 0.0],
                    rtol=0, atol=0)
    # Half speed: half the torque in the direction of motion.
    assert_allclose(rig.limit_torque((1e3, 1e3), 0.5 * w0), 0.5 * limit, rtol=1e-12, atol=0)
    # Braking is limited only by torque_limit, even above the no-load speed.
    assert_allclose(rig.limit_torque((-1e3, 1e3), (w0[0], -1.2 * w0[1])),
                    [-limit[0], limit[1]], rtol=0, atol=0)
    # Small commands pass unchanged.
    assert_allclose(rig.limit_torque((0.1, -0.2), (0.3, 0.4)), [0.1, -0.2], rtol=0, atol=0)


def test_full_torque_converges_to_no_load_speed():
    rig = make_rig(friction=False, coupled=False)
    p = rig.params
    for _ in range(2000):  # 2 s >> J w0 / L (<= 0.063 s)
        rig.step((1e3, -1e3))
    assert_allclose(rig.velocity, [p.no_load_speed[0], -p.no_load_speed[1]],
                    rtol=1e-6, atol=0)
    assert np.all(np.abs(rig.velocity) <= np.array(p.no_load_speed) * (1 + 1e-9))


# ------------------------------------------------------- test-point filter
def test_torque_test_point_first_order_response():
    rig = make_rig()
    torque = np.array([0.5, -0.3])
    n = np.arange(1, 51)
    efforts = []
    for _ in n:
        rig.step(torque)
        efforts.append(rig.measure().effort)
    t = n * TS
    expected = (1.0 - np.exp(-2 * math.pi * 100.0 * t))[:, None] * torque[None, :]
    assert_allclose(np.array(efforts), expected, rtol=1e-12, atol=1e-15)
    assert_allclose(rig.measure().effort, torque, rtol=0, atol=1e-10)


# ---------------------------------------------------------------- friction
def test_friction_opposes_motion_and_high_speed_value():
    rig = make_rig()
    p = rig.params
    for v in [(0.01, -0.01), (-0.5, 0.7), (2.0, -2.0)]:
        g = rig.friction_torque(v)
        assert np.all(np.sign(g) == np.sign(v))
    v = np.array([2.0, -2.5])
    expected = np.sign(v) * np.array(p.coulomb) + np.array(p.viscous) * v
    # exp(-(v/vs)^2) ~ 0 and tanh(v/v_eps) ~ 1 at 40 vs.
    assert_allclose(rig.friction_torque(v), expected, rtol=1e-12, atol=1e-12)
    # Breakaway value just above the smoothing velocity.
    v_small = 5 * p.friction_smoothing_velocity  # << stribeck_velocity
    assert_allclose(rig.friction_torque((v_small, v_small)), p.static, rtol=0.01, atol=0)
    assert_allclose(rig.friction_torque((0.0, 0.0)), [0.0, 0.0], rtol=0, atol=0)


def test_friction_off_is_zero():
    rig = make_rig(friction=False)
    assert_allclose(rig.friction_torque((1.0, -3.0)), [0.0, 0.0], rtol=0, atol=0)


def test_friction_holds_a_small_torque():
    # A torque below breakaway (spring off) must keep the flywheel practically still.
    rig = make_rig(coupled=False)
    for _ in range(1000):
        rig.step((0.5 * rig.params.coulomb[0], -0.5 * rig.params.coulomb[1]))
    assert np.all(np.abs(rig.velocity) < 2 * rig.params.friction_smoothing_velocity)


# ------------------------------------------------------------- validation
@pytest.mark.parametrize('field, value', [
    ('inertia', (-1.0, 0.1)),
    ('spring_stiffness', -5.0),
    ('rest_length', 0.25),
    ('static', (0.01, 0.01)),
    ('integration_substeps', 0),
    ('coupled', 1),
    ('torque_limit', (1.0,)),
])
def test_invalid_params_raise_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        FlywheelRigParams(**{field: value})


def test_zero_sample_time_raises():
    with pytest.raises(ValueError, match='sample_time'):
        FlywheelRig(FlywheelRigParams(), 0.0)


def test_non_finite_command_raises():
    rig = make_rig()
    with pytest.raises(ValueError, match='command'):
        rig.step((math.nan, 0.0))


def test_from_dict_rejects_unknown_keys_and_round_trips():
    with pytest.raises(ValueError, match='bogus'):
        FlywheelRigParams.from_dict({'bogus': 1.0})
    p = FlywheelRigParams(inertia=(0.3, 0.1), coupled=False, seed=7)
    d = p.to_dict()
    assert d['inertia'] == [0.3, 0.1]
    assert FlywheelRigParams.from_dict(d) == p
    assert FlywheelRigParams.from_dict({'inertia': [1, 2]}).inertia == (1.0, 2.0)


def test_from_yaml_equals_defaults():
    assert FlywheelRigParams.from_yaml(CONFIG) == FlywheelRigParams()


def test_params_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        FlywheelRigParams().seed = 3


def test_properties_and_time():
    rig = FlywheelRig(FlywheelRigParams(), TS, initial_position=(0.1, 0.2))
    pos = rig.position
    pos[0] = 99.0
    assert rig.position[0] == 0.1
    for _ in range(5):
        rig.step((0.0, 0.0))
    assert_allclose(rig.time, 5 * TS, rtol=1e-12, atol=0)
    assert rig.sample_time == TS
    assert rig.joint_names == ('joint1', 'joint2')


def test_torque_sensor_noise_has_its_std_and_leaves_the_tacho_noise_alone():
    # The S2 sensitivity sweep's torque-sensor noise: white, of the given std, on the test
    # point only, from its own generator (the nominal rig, std 0, is unchanged).
    from flexarm_plants.flywheel_rig import FlywheelRig, FlywheelRigParams
    quiet = FlywheelRig(FlywheelRigParams(), 0.001)
    noisy = FlywheelRig(FlywheelRigParams(torque_noise_std=0.05), 0.001)
    efforts, velocities = [], []
    for _ in range(4000):
        a, b = quiet.measure(), noisy.measure()
        efforts.append(np.subtract(b.effort, a.effort))
        velocities.append((tuple(a.velocity), tuple(b.velocity)))
        quiet.step((0.5, 0.2))
        noisy.step((0.5, 0.2))
    assert all(va == vb for va, vb in velocities)
    assert_allclose(np.std(efforts, axis=0), 0.05, rtol=0.05)  # 4000 draws: ~1.1 % spread
    assert_allclose(np.mean(efforts, axis=0), 0.0, atol=0.005)
    with pytest.raises(ValueError, match='torque_noise_std'):
        FlywheelRigParams(torque_noise_std=-1.0)


@pytest.mark.parametrize('experiment', ['flywheel-pid-circle-coupled',
                                        'cmm-flexible-pi-3.33',
                                        'arm-gpi-omega0.7x-coulomb'])
def test_prefetching_the_noise_changes_no_sample(experiment):
    # The real-time simulator draws the next noise block after a publish (Plant.prefetch)
    # instead of inside the step: the same draws in the same order, every sample equal.
    from flexarm_control.experiments import get_experiment
    from flexarm_control.experiments.runner import build_plant, resolved_parameters
    from flexarm_plants.plant_interface import NoiseStream
    params = resolved_parameters(get_experiment(experiment))['plant_simulator']
    plain, prefetched = build_plant(params)[0], build_plant(params)[0]
    assert plain._noise_streams  # the plant has noise to prefetch
    commands = np.random.default_rng(3).normal(scale=0.1, size=(3 * NoiseStream.BLOCK, 2))
    for k, u in enumerate(commands):
        u = list(u[:len(plain.joint_names)])
        plain.step(u)
        prefetched.step(u)
        if k % 3:
            prefetched.prefetch()
        assert repr(prefetched.sense()) == repr(plain.sense()), k
