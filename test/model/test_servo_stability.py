"""The drive servo's stable region (model/servo_stability.py) against direct simulation."""

import math

import numpy as np
import pytest

from orthowrist_ros.model.actuators import DriveLimits, DriveModel, Friction, ServoGains
from orthowrist_ros.model.dynamics import WristModel
from orthowrist_ros.model.dynamics_kernel import PointDynamics
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.model.servo_stability import (
    inertia_range, instability, max_stable_kd, max_stable_kp, servo_reason, ServoPlant,
    spectral_radius, step_map)
from orthowrist_ros.model.simulator import CommandReference, least_inertia, WristSimulator

WRIST = default_parameters()
MODEL = WristModel.from_parameters(WRIST)
POINT = PointDynamics(MODEL)
INERTIA = inertia_range(POINT, WRIST.max_tilt)
STEP_INERTIA = least_inertia(POINT)
VISCOUS = 0.05


def _plant(method='rk2', rate=1000.0):
    return ServoPlant(INERTIA, STEP_INERTIA, VISCOUS, rate, method)


def _linear_step(method, k, d, j, h, x):
    # One step of J e'' = -k e - d e' written out stage by stage, as the simulator steps.
    def f(state):
        e, v = state
        return np.array([v, (-k * e - d * v) / j])
    if method == 'euler':
        e, v = x
        v = v + h * (-k * e - d * v) / j
        return np.array([e + h * v, v])
    if method == 'rk2':
        a = f(x)
        b = f(x + h * a)
        return x + 0.5 * h * (a + b)
    a = f(x)
    b = f(x + 0.5 * h * a)
    c = f(x + 0.5 * h * b)
    e = f(x + h * c)
    return x + h / 6.0 * (a + 2.0 * b + 2.0 * c + e)


@pytest.mark.parametrize('method', ['euler', 'rk2', 'rk4'])
def test_step_map_is_the_integrators_step_and_its_radius_the_eigenvalues(method):
    k, d, j, h = 3000.0, 2.0, 0.01, 1e-3
    phi = np.array(step_map(method, k, d, j, h))
    for x in (np.array([1.0, 0.0]), np.array([0.0, 1.0]), np.array([0.3, -2.0])):
        np.testing.assert_allclose(phi @ x, _linear_step(method, k, d, j, h, x), rtol=1e-12,
                                   atol=1e-12)
    for m in (phi, np.array(step_map(method, 4e5, 0.1, j, h))):
        assert spectral_radius(tuple(map(tuple, m))) == pytest.approx(
            max(abs(np.linalg.eigvals(m))), rel=1e-9)


def _step_response(kp, kd, method, rate, speed_limit_gain=50.0, seconds=0.6):
    # The simulated wrist's actuator 1 stepping by 1 mrad: its late speed and torque swing.
    drive = DriveModel(DriveLimits.from_parameters(WRIST.actuators), ServoGains(kp, kd),
                       Friction(VISCOUS, 0.0), compensation=Friction(),
                       speed_limit_gain=speed_limit_gain)
    sim = WristSimulator(MODEL, drive, rate, q=(0.2, -0.1), method=method)
    target = CommandReference(0.0, (0.201, -0.1), (0.0, 0.0),
                              POINT.inverse(0.201, -0.1, 0.0, 0.0, 0.0, 0.0))
    speeds, errors = [], []
    for k in range(1, int(seconds * 1000) + 1):
        sim.advance(k * 1e-3, target)
        if not all(math.isfinite(x) for x in sim.position + sim.velocity):
            return math.inf, math.inf
        if k > seconds * 1000 - 100:
            speeds.append(abs(sim.velocity[0]))
            errors.append(abs(sim.position[0] - 0.201))
    return max(speeds), max(errors)


@pytest.mark.parametrize('method, rate', [('rk2', 1000.0), ('rk4', 1000.0),
                                          ('euler', 5000.0)])
def test_inside_the_region_the_step_converges_outside_it_chatters(method, rate):
    plant = _plant(method, rate)
    kd = 5.0
    kp_max = max_stable_kp(plant, kd)
    assert 400.0 < kp_max < 1.0e6  # the default inside, the declared range's top outside
    assert instability(plant, 0.9 * kp_max, kd, 50.0) is None
    assert instability(plant, 1.1 * kp_max, kd, 50.0) is not None
    speed, error = _step_response(0.9 * kp_max, kd, method, rate)
    assert speed < 1e-3 and error < 1e-4  # settled on the target
    # The margin is a 25 % longer step: the loop itself diverges beyond about 1.25^2 x kp_max
    # (kp scales with the step's square); at 3 x it chatters or runs away.
    speed, error = _step_response(3.0 * kp_max, kd, method, rate)
    assert speed > 0.1 or error > 1e-2


def test_the_trials_gain_is_refused_naming_the_bound_and_what_it_depends_on():
    reason = servo_reason(_plant(), 1.0e5, 5.0, 50.0)
    assert reason.startswith('kp 100000 N m/rad with kd 5 N m s/rad is unstable for the '
                             'Heun (rk2) step 1 ms (internal_rate 1000 Hz)')
    assert f'{INERTIA[0]:.4g} kg m^2' in reason and 'kp at most 1.1' in reason
    speed, _ = _step_response(1.0e5, 5.0, 'rk2', 1000.0)
    assert speed > 1.0
    for method, rate in (('rk2', 1000.0), ('rk4', 1000.0), ('euler', 5000.0)):
        assert servo_reason(_plant(method, rate), 400.0, 5.0, 50.0) is None  # the defaults


def test_a_stiff_velocity_gain_is_bounded_where_the_substeps_run_out():
    # The RK schemes sub-step a stiff damping, at most 64 times an update: beyond that kd
    # diverges, below it the step settles (the bound is set by the cone's lightest mode; at
    # the step's q the mode is heavier, so the divergence is shown a little further out).
    plant = _plant()
    kd_max = max_stable_kd(plant)
    assert 50.0 < kd_max < 1.0e5
    assert 'kd at most' in servo_reason(plant, 0.0, 2.0 * kd_max, 50.0)
    assert _step_response(100.0, 0.8 * kd_max, 'rk2', 1000.0)[0] < 1e-3
    speed, error = _step_response(100.0, 4.0 * kd_max, 'rk2', 1000.0)
    assert speed > 0.02 and error > 5e-3  # chatters, five times the step away


class _Ramp:
    # A reference running beyond the max joint speed: the speed limiter acts.
    def at(self, t):
        return 9.5 * t, 0.0, 9.5, 0.0, 0.0, 0.0


def _limited_speeds(method, rate):
    drive = DriveModel(DriveLimits.from_parameters(WRIST.actuators), ServoGains(400.0, 5.0),
                       Friction(VISCOUS, 0.0))
    sim = WristSimulator(MODEL, drive, rate, method=method)
    speeds = []
    for k in range(1, 101):
        sim.advance(k * 1e-3, _Ramp())
        speeds.append(sim.velocity[0])
    return speeds[-20:]


def test_the_speed_limiter_of_an_euler_step_is_judged_as_it_behaves():
    # Semi-implicit Euler is not sub-stepped: at 1 kHz the limiter's gain 50 on ~0.0075 kg m^2
    # overshoots every step and the speed jumps about the limit; at 10 kHz it holds the limit.
    reason = servo_reason(_plant('euler', 1000.0), 400.0, 5.0, 50.0)
    assert reason.startswith('speed_limit_gain 50 N m s/rad')
    assert 'speed_limit_gain at most' in reason
    assert np.ptp(_limited_speeds('euler', 1000.0)) > 1.0
    assert servo_reason(_plant('euler', 10000.0), 400.0, 5.0, 50.0) is None
    assert np.ptp(_limited_speeds('euler', 10000.0)) < 1e-3


def test_the_inertia_range_spans_the_mass_matrix_over_the_cone():
    low, high = INERTIA
    assert WRIST.actuators.inertia_at_joint < low < high
    # A heavier actuator lowers every mode's stiffness: the bound on kp rises with it.
    heavy = default_parameters().to_flat()
    heavy['actuators.inertia_at_joint'] = 0.05
    from orthowrist_ros.model.parameters import WristParameters
    wrist = WristParameters.from_flat(heavy)
    point = PointDynamics(WristModel.from_parameters(wrist))
    plant = ServoPlant(inertia_range(point, wrist.max_tilt), least_inertia(point), VISCOUS,
                       1000.0, 'rk2')
    assert max_stable_kp(plant, 5.0) > 2.0 * max_stable_kp(_plant(), 5.0)
