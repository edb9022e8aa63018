"""The plant that is not the model (model/plant.py): its bodies, payload, friction, sensors."""

import math

import numpy as np
import pytest

from orthowrist_ros.errors import InputError
from orthowrist_ros.model import dynamics as dyn
from orthowrist_ros.model.dynamics_kernel import PointDynamics
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.actuators import DriveLimits, DriveModel, Friction, ServoGains
from orthowrist_ros.model.parameters import default_parameters, WristParameters
from orthowrist_ros.model.plant import (
    DriveSensor, plant_friction, plant_model, PlantSpec, SensedSimulator)
from orthowrist_ros.model.simulator import CommandReference, WristSimulator

PARAMS = default_parameters()
MODEL = dyn.WristModel.from_parameters(PARAMS)
RNG = np.random.default_rng(7)


def _states(n=20):
    qa = RNG.uniform(-0.7, 0.7, (n, 2))
    qad = RNG.uniform(-3.0, 3.0, (n, 2))
    qadd = RNG.uniform(-30.0, 30.0, (n, 2))
    return qa, qad, qadd


def test_the_default_spec_is_the_model_itself():
    spec = PlantSpec()
    assert spec.is_model and spec.same_body and spec.ideal_sensors
    assert plant_model(MODEL, spec) is MODEL
    comp = Friction(0.05, 0.3)
    assert plant_friction(comp, spec) is comp


def test_scaled_bodies_equal_a_parameter_set_with_the_scaled_values():
    # Second method: the same plant written as WristParameters (masses and COM inertias
    # scaled in the flat values) through the validated loader.
    ms, js = (1.1, 0.9, 1.2, 0.8), (1.3, 0.7, 1.25, 0.75)
    spec = PlantSpec(mass_scale=ms, inertia_scale=js, actuator_inertia_scale=1.4)
    flat = PARAMS.to_flat()
    for b, body in enumerate(kin.BODY_NAMES):
        flat[f'{body}.mass'] *= ms[b]
        flat[f'{body}.inertia'] = [x * js[b] for x in flat[f'{body}.inertia']]
    flat['actuators.inertia_at_joint'] *= 1.4
    other = dyn.WristModel.from_parameters(WristParameters.from_flat(flat))
    qa, qad, qadd = _states()
    got = dyn.inverse_dynamics(plant_model(MODEL, spec), qa, qad, qadd)
    np.testing.assert_allclose(got, dyn.inverse_dynamics(other, qa, qad, qadd),
                               rtol=1e-12, atol=1e-12)
    assert not np.allclose(got, dyn.inverse_dynamics(MODEL, qa, qad, qadd))


def test_a_payload_at_rest_weighs_as_its_force_at_the_tool_axis():
    # Analytic truth: at rest a point mass m at d along v loads the wrist as the force m g
    # applied at d v (its moment about O, d v x m g, through -J_t^T).
    m, d = 0.5, 0.1
    plant = plant_model(MODEL, PlantSpec(payload_mass=m, payload_distance=d))
    qa, _, _ = _states()
    zero = np.zeros_like(qa)
    v = kin.forward_kinematics(qa)
    moment = dyn.tool_tip_moment(v, m * PARAMS.gravity[None, :], d)
    expected = dyn.inverse_dynamics(MODEL, qa, zero, zero, moment)
    np.testing.assert_allclose(dyn.inverse_dynamics(plant, qa, zero, zero), expected,
                               rtol=1e-10, atol=1e-12)


def test_a_payload_adds_m_d_squared_about_axes_across_the_tool():
    # Without gravity, at the zero pose the tool is along -z and both actuator axes are
    # horizontal: each actuator sees m d^2 more inertia.
    m, d = 0.5, 0.1
    flat = PARAMS.to_flat()
    flat['gravity'] = [0.0, 0.0, 0.0]
    base = dyn.WristModel.from_parameters(WristParameters.from_flat(flat))
    plant = plant_model(base, PlantSpec(payload_mass=m, payload_distance=d))
    diff = (dyn.mass_matrix(plant, np.zeros((1, 2))) - dyn.mass_matrix(base, np.zeros((1, 2))))
    np.testing.assert_allclose(diff[0], m * d * d * np.eye(2), atol=1e-14)


def test_the_plant_friction_is_its_own_when_given():
    f = plant_friction(Friction(0.05, 0.3, 0.02), PlantSpec(friction=(0.1, 0.6)))
    assert (f.viscous, f.coulomb, f.smoothing_speed) == (0.1, 0.6, 0.02)


@pytest.mark.parametrize('kwargs, word', [
    ({'mass_scale': (1.0, 1.0, 1.0)}, 'mass_scale'),
    ({'inertia_scale': (1.0, 0.0, 1.0, 1.0)}, 'inertia_scale'),
    ({'payload_mass': -0.1}, 'payload_mass'),
    ({'effort_noise': math.nan}, 'effort_noise'),
    ({'friction': (0.1, -1.0)}, 'friction'),
    ({'encoder_counts': -1}, 'encoder_counts'),
])
def test_a_spec_no_plant_can_have_is_refused_by_name(kwargs, word):
    with pytest.raises(InputError, match=word):
        PlantSpec(**kwargs)


def test_the_encoder_reads_whole_counts_through_the_gear():
    sensor = DriveSensor(PlantSpec(encoder_counts=1 << 17), 80.0)
    assert sensor.resolution == pytest.approx(2.0 * math.pi / (131072 * 80.0), rel=1e-15)
    for q in RNG.uniform(-1.0, 1.0, 50):
        m = sensor.quantize(q)
        assert abs(m - q) <= 0.5 * sensor.resolution * (1.0 + 1e-9)
        assert abs(m / sensor.resolution - round(m / sensor.resolution)) < 1e-6


def test_the_rate_estimate_follows_a_ramp_and_lags_a_step():
    spec = PlantSpec(encoder_counts=1 << 17, velocity_filter=0.0005)
    sensor = DriveSensor(spec, 80.0)
    sensor.reset(0.0, (0.0, 0.0), (0.0, 0.0))
    for k in range(1, 200):
        t = k * 1e-3
        sensor.measure(t, (2.0 * t, -1.0 * t), (2.0, -1.0))
    # A constant rate: the difference of counts is exact to a count per sample.
    res = sensor.resolution / 1e-3
    assert sensor.velocity[0] == pytest.approx(2.0, abs=2 * res)
    assert sensor.velocity[1] == pytest.approx(-1.0, abs=2 * res)
    # One sample after a rate step the first-order filter has taken dt / (tau + dt) of it.
    sensor = DriveSensor(PlantSpec(velocity_filter=0.001), 80.0)
    sensor.reset(0.0, (0.0, 0.0), (0.0, 0.0))
    sensor.measure(0.001, (0.001, 0.0), (1.0, 0.0))
    assert sensor.velocity[0] == pytest.approx(0.5, rel=1e-12)


def test_the_effort_noise_is_seeded_and_of_its_size():
    def draws(seed):
        sensor = DriveSensor(PlantSpec(effort_noise=0.07, noise_seed=seed), 80.0)
        out = []
        for k in range(4000):
            sensor.measure(k * 1e-3, (0.0, 0.0), (0.0, 0.0))
            out.append(sensor.noise)
        return np.array(out)

    a, b, c = draws(3), draws(3), draws(4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.std(a) == pytest.approx(0.07, rel=0.05)
    assert abs(np.mean(a)) < 0.01


def _drive():
    return DriveModel(DriveLimits.from_parameters(PARAMS.actuators), ServoGains(400.0, 5.0),
                      Friction(0.05, 0.3), True, Friction(0.05, 0.3))


def test_the_simulator_moves_the_plant_and_feeds_forward_the_model():
    spec = PlantSpec(inertia_scale=(1.3, 0.7, 1.25, 0.75), payload_mass=0.5,
                     payload_distance=0.1)
    plant = plant_model(MODEL, spec)
    drive = _drive()
    sim = WristSimulator(MODEL, drive, 1000.0, q=(0.2, -0.1), method='euler', plant=plant)
    ref = CommandReference(0.0, (0.2, -0.1), (0.0, 0.0), (0.0, 0.0))
    sim.advance(0.001, ref)
    tau = drive.servo(0.2, 0.0, 0.0, 0.2, 0.0)[0], drive.servo(-0.1, 0.0, 0.0, -0.1, 0.0)[0]
    want = PointDynamics(plant).forward(0.2, -0.1, 0.0, 0.0, *tau)
    assert sim.acceleration == want
    assert sim.acceleration != PointDynamics(MODEL).forward(0.2, -0.1, 0.0, 0.0, *tau)
    # What the drives believe (holds, stops) stays the model's.
    assert sim.point.inverse(0.2, -0.1, 0, 0, 0, 0) == PointDynamics(MODEL).inverse(
        0.2, -0.1, 0, 0, 0, 0)


def test_a_plant_equal_to_the_model_integrates_the_same_bits():
    ref = CommandReference(0.0, (0.1, 0.2), (1.0, -0.5), (0.3, 0.1))
    a = WristSimulator(MODEL, _drive(), 1000.0, method='rk2')
    b = WristSimulator(MODEL, _drive(), 1000.0, method='rk2', plant=MODEL)
    for k in range(1, 50):
        a.advance(k * 1e-3, ref)
        b.advance(k * 1e-3, ref)
    assert (a.position, a.velocity, a.torque) == (b.position, b.velocity, b.torque)


def test_the_sensed_simulator_reports_the_sensors_and_moves_the_truth():
    spec = PlantSpec(encoder_counts=1 << 10, velocity_filter=0.0005, effort_noise=0.05,
                     noise_seed=1)
    sensor = DriveSensor(spec, 80.0)
    plain = WristSimulator(MODEL, _drive(), 1000.0, method='rk2')
    sensed = SensedSimulator(MODEL, _drive(), 1000.0, method='rk2', sensor=sensor)
    ref = CommandReference(0.0, (0.0, 0.0), (1.0, -0.5), (0.0, 0.0))
    for k in range(1, 100):
        plain.advance(k * 1e-3, ref)
        sensed.advance(k * 1e-3, ref)
    # The physics are the same; only what is reported differs, by at most what the sensors do.
    assert sensed.true_position == plain.position
    assert sensed.true_velocity == plain.velocity
    assert sensed.position != plain.position
    res = sensor.resolution
    assert all(abs(m - q) <= 0.5 * res + 1e-15 for m, q in zip(sensed.position, plain.position))
    assert all(abs(m - q) < 0.1 for m, q in zip(sensed.velocity, plain.velocity))
    assert sensed.torque == (plain.torque[0] + sensor.noise[0],
                             plain.torque[1] + sensor.noise[1])
