"""The plant's integrator against its substeps (bench/plant.py): the default is chosen by error."""

import pytest

from orthowrist_ros.bench.plant import bench_plant


@pytest.fixture(scope='module')
def plant():
    return bench_plant()


def test_motor_default_is_closer_to_20_substeps_than_the_former_default(plant):
    from orthowrist_ros.nodes.motor_node import SPECS

    defaults = {s.name: s.default for s in SPECS}
    chosen = f"{defaults['integrator']} {defaults['internal_rate']:g} Hz"
    for name, case in plant['cases'].items():
        rows = case['candidates']
        mine, former = rows[chosen]['vs_20_substeps'], rows['euler 5000 Hz']['vs_20_substeps']
        # Against 20 Euler substeps and against the second method (RK4 at 20 kHz), in every
        # case (the path, the machining load, the stop and hold at rest).
        assert mine['max_position_error_rad'] < former['max_position_error_rad'], name
        assert mine['max_rate_error_rad_s'] < former['max_rate_error_rad_s'], name
        second = rows[chosen]['vs_rk4_20_khz']['max_position_error_rad']
        assert second <= case['reference_vs_rk4_20_khz']['max_position_error_rad'], name
        assert case['peak_angle_rad'] > 0.5  # the path really moved the wrist


def test_euler_error_is_first_order_and_rk4_converges(plant):
    rows = plant['cases']['traj2']['candidates']
    e1 = rows['euler 1000 Hz']['vs_rk4_20_khz']['max_position_error_rad']
    e2 = rows['euler 2000 Hz']['vs_rk4_20_khz']['max_position_error_rad']
    assert 1.6 < e1 / e2 < 2.4  # half the step, half the error
    r1 = rows['rk4 1000 Hz']['vs_rk4_20_khz']['max_position_error_rad']
    r2 = rows['rk4 2000 Hz']['vs_rk4_20_khz']['max_position_error_rad']
    assert r2 < r1 < e2
