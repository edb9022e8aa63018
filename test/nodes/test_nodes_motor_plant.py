"""motor_node's plant (plant.*): the defaults are the model, config/mismatch.yaml is not."""

import time

import pytest
from rclpy.parameter import Parameter

from helpers import ROOT
from orthowrist_ros.model.parameters import read_ros_parameters
from orthowrist_ros.model.plant import PlantSpec, SensedSimulator
from orthowrist_ros.model.simulator import WristSimulator
from orthowrist_ros.nodes.motor_node import MotorNode

pytestmark = pytest.mark.ros


def _configured(ros_context, overrides=()):
    motor = MotorNode(context=ros_context, parameter_overrides=list(overrides))
    motor.trigger_configure()
    return motor


def test_the_default_plant_is_the_model_with_exact_sensors(ros_context):
    motor = _configured(ros_context)
    try:
        assert motor.plant_spec == PlantSpec()
        assert type(motor.sim) is WristSimulator
        assert motor.sim.plant is motor.sim.point
        assert motor.sim.drive.friction == motor.sim.drive.compensation
    finally:
        motor.destroy_node()


def test_the_mismatch_preset_makes_a_plant_that_differs_and_a_payload_step_at_runtime(
        ros_context):
    values = read_ros_parameters(ROOT / 'config' / 'mismatch.yaml', '/**/motor_node')
    motor = _configured(ros_context, [Parameter(k, value=v) for k, v in values.items()])
    try:
        spec = motor.plant_spec
        assert spec.payload_mass == 0.5 and spec.payload_distance == 0.1
        assert spec.friction == (0.1, 0.6) and spec.encoder_counts == 1 << 17
        sim = motor.sim
        assert isinstance(sim, SensedSimulator) and sim.plant is not sim.point
        assert (sim.drive.friction.viscous, sim.drive.compensation.viscous) == (0.1, 0.05)
        q = (0.3, -0.2)
        loaded = sim.plant.inverse(*q, 0.0, 0.0, 0.0, 0.0)
        assert loaded != sim.point.inverse(*q, 0.0, 0.0, 0.0, 0.0)
        sensor = sim.sensor
        # A payload step: the simulator is rebuilt on the same state, the sensors kept.
        sim.reset(sim.t, (0.1, 0.05), (0.2, -0.1))
        assert motor.set_parameters([Parameter('plant.payload.mass', value=1.0)])[0].successful
        # Built off the executor, installed between two cycles: the old model serves until.
        assert motor.sim is sim and motor.model_swap.pending
        deadline = time.monotonic() + 30.0  # a failure bound
        while motor.model_swap.pending and time.monotonic() < deadline:
            time.sleep(0.01)
            motor.model_swap.swap_callback()
        new = motor.sim
        assert new is not sim and new.sensor is sensor
        assert (new.true_position, new.true_velocity) == ((0.1, 0.05), (0.2, -0.1))
        heavier = new.plant.inverse(*q, 0.0, 0.0, 0.0, 0.0)
        assert heavier != loaded and new.point.inverse(*q, 0, 0, 0, 0) == \
            sim.point.inverse(*q, 0, 0, 0, 0)
    finally:
        motor.destroy_node()
