"""What motor_node builds of its parameters: the wrist, the simulator, the drive's envelope.

A pure build from a snapshot of the node's values (`build_motor_model`), run off the
executor in the model build thread (runtime/model_swap.py) and installed whole between two
cycles (MotorNode._install): the old model serves until then.
"""

from typing import Any, Dict, NamedTuple, Optional

from ..model.drive_config import drive_envelope, drive_model
from ..model.drive_envelope import DriveEnvelope
from ..model.dynamics import WristModel
from ..model.parameters import WristParameters
from ..model.plant import DriveSensor, plant_model, PlantSpec, SensedSimulator
from ..model.simulator import WristSimulator
from .parameters import ParameterValues, wrist_of
from .wrench_input import resistible_of


class MotorModel(NamedTuple):
    """What motor_node builds of its parameters (build_motor_model), installed whole."""

    wrist: WristParameters
    model: WristModel
    spec: PlantSpec
    sim: WristSimulator
    envelope: DriveEnvelope
    resistible: Optional[float]  # [N m] with a wrist change, else None (unchanged)


def build_motor_model(values: Dict[str, Any], plant_wrist: WristParameters,
                      wrist_changed: bool) -> MotorModel:
    """Return the simulator, drive and envelope of motor_node's `values` (a snapshot).

    plant_wrist: the simulated wrist's own parameters (the body the plant moves); with
    wrist_changed also the moment the drives resist. The sensor is a new one (MotorNode's
    install keeps the running one when it measures alike).
    """
    p = ParameterValues(values)
    wrist = wrist_of(values, 'motor_node parameters')
    if wrist.to_flat() == plant_wrist.to_flat():
        wrist = plant_wrist
    model = WristModel.from_parameters(wrist)
    spec = PlantSpec.from_values(values)
    body = model if wrist is plant_wrist else \
        WristModel.from_parameters(plant_wrist)
    plant = None if spec.same_body and body is model else plant_model(body, spec)
    args = (model, drive_model(wrist, values, spec), p.internal_rate)
    if spec.ideal_sensors:
        sim = WristSimulator(*args, method=p.integrator, plant=plant)
    else:
        sim = SensedSimulator(*args, method=p.integrator, plant=plant,
                              sensor=DriveSensor(spec, wrist.actuators.gear_ratio))
    resistible = resistible_of(wrist) if wrist_changed else None
    return MotorModel(wrist, model, spec, sim, drive_envelope(wrist, values), resistible)


def keep_sensor(sim: WristSimulator, old: WristSimulator, built: MotorModel) -> None:
    """Give the new simulator `sim` the old one's sensor when it measures alike.

    Its noise's state and its quantization go on (a parameter change that leaves the sensors
    alike is no new sensor).
    """
    sensor = getattr(old, 'sensor', None)
    if isinstance(sim, SensedSimulator) and sensor is not None and \
            sensor.same_sensors(built.spec, built.wrist.actuators.gear_ratio):
        sim.sensor = sensor
