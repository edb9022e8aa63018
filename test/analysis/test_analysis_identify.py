"""Parameter identification: regressor exactness, recovery from a synthesised bag, bad input."""

import io
import json
import math
from contextlib import redirect_stdout

import numpy as np
import pytest

from orthowrist_ros.analysis import bagdata
from orthowrist_ros.analysis import identify as idf
from orthowrist_ros.model import identification as pv
from orthowrist_ros.cli import main
from orthowrist_ros.model import dynamics as dyn
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.parameters import WristParameters, default_parameters, load_parameters
from orthowrist_ros.model.limits import RampLimits
from orthowrist_ros.model.moves import waypoints
from orthowrist_ros.model.path_laws import traj_two


def _random_params(rng: np.random.Generator) -> WristParameters:
    flat = default_parameters().to_flat()
    for body in kin.BODY_NAMES:
        flat[f'{body}.mass'] = float(rng.uniform(0.4, 2.0))
        flat[f'{body}.com'] = rng.uniform(-0.06, 0.06, 3).tolist()
        flat[f'{body}.inertia'] = (rng.uniform(1.2e-3, 2.2e-3, 3).tolist()
                                   + rng.uniform(-1e-4, 1e-4, 3).tolist())
    flat['actuators.inertia_at_joint'] = float(rng.uniform(1e-3, 6e-3))
    return WristParameters.from_flat(flat, source='random truth')


def _unit(x, y):
    return [x, y, -math.sqrt(1.0 - x * x - y * y)]


TRAIN = [traj_two(0.10, math.radians(30.0), ramp=RampLimits()),
         traj_two(0.20, math.radians(60.0), ramp=RampLimits()),
         waypoints([_unit(0, 0), _unit(0.5, 0), _unit(0, 0.6), _unit(-0.4, -0.4),
                    _unit(0, 0)])]
HELD_OUT = [traj_two(0.15, math.radians(45.0), ramp=RampLimits()),
            waypoints([_unit(0, 0), _unit(-0.3, 0.5), _unit(0.2, -0.6)])]


@pytest.fixture(scope='module')
def truth():
    return _random_params(np.random.default_rng(7))


@pytest.fixture(scope='module')
def train_bag(tmp_path_factory, truth):
    path = tmp_path_factory.mktemp('identify') / 'train.mcap'
    bagdata.write_model_bag(path, truth, TRAIN, seed=11)
    return path


def test_regressor_reproduces_the_inverse_dynamics():
    rng = np.random.default_rng(3)
    qa = rng.uniform(-0.6, 0.6, (40, 2))
    q, qd, qdd = kin.actuator_motion(qa, rng.normal(0, 4, (40, 2)), rng.normal(0, 60, (40, 2)))
    for _ in range(3):
        params = _random_params(rng)
        y = idf.regressor(q, qd, qdd, params.gravity, params)
        tau = dyn.inverse_dynamics_joints(dyn.WristModel.from_parameters(params), q, qd, qdd)
        np.testing.assert_allclose(y @ pv.theta_from_params(params), tau, rtol=0, atol=1e-10)
        back = pv.params_from_theta(pv.theta_from_params(params), params)
        np.testing.assert_allclose(pv.theta_from_params(back), pv.theta_from_params(params),
                                   rtol=0, atol=1e-14)
    # The mass columns are zero (bodies rotate about O): masses are never identifiable.
    assert np.all(y[:, :, [0, 10, 20, 30]] == 0.0)


def test_pseudo_inertia_coordinates_round_trip_and_flag_unphysical():
    theta = pv.theta_from_params(default_parameters())
    np.testing.assert_allclose(pv.from_pseudo(pv.to_pseudo(theta)), theta, atol=1e-15)
    assert pv.physical_violation(theta) == 0.0
    bad = theta.copy()
    bad[4] = 10.0  # proximal_1 I_O_xx far above the other two: triangle inequality broken
    assert pv.physical_violation(bad) > 0.0


def test_identified_config_predicts_held_out_motion_within_one_percent(train_bag, truth,
                                                                       tmp_path):
    out_yaml = tmp_path / 'identified.yaml'
    out = io.StringIO()
    with redirect_stdout(out):
        code = main(['identify', str(train_bag), '--out', str(out_yaml), '--json', '--quiet'])
    assert code == 0
    report = json.loads(out.getvalue())
    assert report['physical'] is True
    assert report['rank'] < pv.N_PARAMS
    for body in kin.BODY_NAMES:
        assert f'{body}.mass' in report['unidentifiable']
    assert report['holdout']['relative_rms'] < 0.01
    identified = load_parameters(out_yaml)  # validated: a physical, loadable config
    assert 'Held-out relative RMS torque error' in out_yaml.read_text()

    # Held-out motion of another kind, evaluated on the exact commanded motion.
    run = bagdata.model_run(truth, HELD_OUT)
    pred = dyn.inverse_dynamics_joints(dyn.WristModel.from_parameters(identified), run['q'],
                                       run['qd'], run['qdd'])
    rel = np.sqrt(np.mean((pred - run['tau']) ** 2)) / np.sqrt(np.mean(run['tau'] ** 2))
    assert rel < 0.01
    # The prior alone does not predict it: the fit did the work.
    prior = dyn.inverse_dynamics_joints(dyn.WristModel.from_parameters(default_parameters()),
                                        run['q'], run['qd'], run['qdd'])
    assert np.sqrt(np.mean((prior - run['tau']) ** 2)) / np.sqrt(
        np.mean(run['tau'] ** 2)) > 0.2


def test_predict_bag_from_recorded_efforts(train_bag, truth, tmp_path):
    held = tmp_path / 'held.mcap'
    bagdata.write_model_bag(held, truth, HELD_OUT[:1], seed=5)
    assert idf.predict_bag(str(held), truth)['relative_rms'] < 0.01


def test_gear_friction_is_identified_along(truth, tmp_path):
    path = tmp_path / 'friction.mcap'
    bagdata.write_model_bag(path, truth, TRAIN, seed=12, friction=(0.05, 0.3, 0.01))
    result = idf.identify_bags([str(path)], default_parameters())
    f = result['friction']
    for a in (1, 2):
        assert f[f'actuator_{a}.viscous'] == pytest.approx(0.05, rel=0.05)
        assert f[f'actuator_{a}.coulomb'] == pytest.approx(0.3, rel=0.05)
    assert result['holdout']['relative_rms'] < 0.01
    run = bagdata.model_run(truth, HELD_OUT)
    pred = dyn.inverse_dynamics_joints(dyn.WristModel.from_parameters(result['params']),
                                       run['q'], run['qd'], run['qdd'])
    assert np.sqrt(np.mean((pred - run['tau']) ** 2)) < 0.01 * np.sqrt(np.mean(run['tau'] ** 2))
    # Without the friction columns the rigid-body model cannot explain the efforts.
    rigid = idf.identify_bags([str(path)], default_parameters(), friction=False)
    assert rigid['holdout']['relative_rms'] > 5 * result['holdout']['relative_rms']


def test_bad_bags_are_clear_errors(tmp_path, truth):
    empty = tmp_path / 'empty.mcap'
    empty.write_bytes(b'')
    with pytest.raises(bagdata.BagDataError, match='empty.mcap'):
        bagdata.load_bag(empty)
    missing = tmp_path / 'missing.mcap'
    with pytest.raises(bagdata.BagDataError, match='missing.mcap: bag file not found'):
        bagdata.load_bag(missing)
    text = tmp_path / 'text.mcap'
    text.write_text('not a bag at all')
    with pytest.raises(bagdata.BagDataError, match='text.mcap: not a readable'):
        bagdata.load_bag(text)
    # A bag with commands only: joint_states is missing and named.
    from orthowrist_ros.bag.writer import Rosbag2McapWriter
    from mcap_ros2._dynamic import serialize_dynamic
    from orthowrist_ros.bag.schema import full_definition

    only = tmp_path / 'commands_only.mcap'
    type_name = 'trajectory_msgs/msg/JointTrajectory'
    encode = serialize_dynamic(type_name, full_definition(type_name))[type_name]
    with Rosbag2McapWriter(only) as writer:
        ch = writer.add_topic('/joint_commands', type_name)
        writer.write(ch, encode({'header': {'stamp': {'sec': 1, 'nanosec': 0}, 'frame_id': ''},
                                 'joint_names': list(kin.JOINT_NAMES), 'points': []}), 10**9)
    err = io.StringIO()
    from contextlib import redirect_stderr
    with redirect_stderr(err):
        code = main(['identify', str(only), '--out', str(tmp_path / 'x.yaml'), '--quiet'])
    assert code == 2
    assert 'commands_only.mcap: missing topic joint_states' in err.getvalue()
    assert not (tmp_path / 'x.yaml').exists()
