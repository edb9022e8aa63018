"""motor_node's drive from its parameter values: the envelope, the servo's plant, the rules.

Pure functions of a candidate set of values (the node's and the shared wrist parameters, by
name), so that a refused change names its reason before the node rebuilds anything.
"""

from typing import Any, Mapping, Optional

from .actuators import DriveLimits, DriveModel, Friction, ServoGains
from .drive_envelope import DriveEnvelope
from .dynamics import WristModel
from .dynamics_kernel import PointDynamics
from .parameters import PARAMETERS, WristParameters
from .plant import plant_friction, plant_model, PlantSpec
from .servo_stability import inertia_range, servo_reason, ServoPlant
from .simulator import least_inertia
from ..interface import INCONSISTENT, Refusal

_SHARED = frozenset(spec.name for spec in PARAMETERS)  # the wrist's own parameters


def drive_envelope(wrist: WristParameters, values: Mapping[str, Any]) -> DriveEnvelope:
    """Return the drive's envelope of the wrist and motor_node's values (ValueError if none)."""
    act = wrist.actuators
    return DriveEnvelope(
        wrist.max_tilt, values['envelope.command_margin'], values['envelope.state_margin'],
        values['envelope.speed_factor'] * act.max_joint_speed,
        values['envelope.max_acceleration'],
        values['envelope.state_speed_factor'] * act.max_joint_speed, act.max_torque)


def drive_model(wrist: WristParameters, values: Mapping[str, Any], spec: PlantSpec
                ) -> DriveModel:
    """Return the drives of the wrist and motor_node's values; the gear's friction the plant's.

    The compensation is the drive's friction model (`friction.*`), the gear's true friction
    the plant's (`plant.friction.*` with plant.own_friction, else the same).
    """
    friction = Friction(values['friction.viscous'], values['friction.coulomb'],
                        values['friction.smoothing_speed'])
    return DriveModel(DriveLimits.from_parameters(wrist.actuators),
                      ServoGains(values['kp'], values['kd']), plant_friction(friction, spec),
                      bool(values['feed_forward']),
                      friction if values['friction_compensation'] else Friction(),
                      values['speed_limit_gain'])


def _envelope_reason(values: Mapping[str, Any]) -> Optional[Refusal]:
    # Why no envelope can be built from a candidate set of values, or None. Each value in its
    # range may still give none (workspace.max_tilt, actuators.max_torque or the max motor
    # speed at 0): the rebuild after the change would raise in rclpy's post-set callback, out
    # of the parameter service into the executor (the process dies, the value stays set).
    try:
        drive_envelope(WristParameters.from_flat(
            {k: v for k, v in values.items() if k in _SHARED}), values)
    except ValueError as exc:
        return Refusal(str(exc), INCONSISTENT)
    return None


_PLANTS: dict = {}  # the inertias of a wrist (its flat values as the key): one entry or so


def _servo_plant(wrist: WristParameters, values: Mapping[str, Any]) -> ServoPlant:
    # The inertias are grid searches over M(q), dear for a parameter check: computed once per
    # wrist and plant.
    spec = PlantSpec.from_values(values) if 'plant.mass_scale' in values else PlantSpec()
    key = tuple(sorted((k, tuple(v) if isinstance(v, list) else v)
                       for k, v in wrist.to_flat().items())) + (spec,)
    inertias = _PLANTS.get(key)
    if inertias is None:
        # The servo acts on the plant's inertia (the model's unless plant.* differ).
        point = PointDynamics(plant_model(WristModel.from_parameters(wrist), spec))
        inertias = (inertia_range(point, wrist.max_tilt), least_inertia(point))
        _PLANTS.clear()  # a wrist's parameters change rarely: keep the last one only
        _PLANTS[key] = inertias
    return ServoPlant(inertias[0], inertias[1], float(values['friction.viscous']),
                      float(values['internal_rate']), str(values['integrator']))


def _servo_reason(wrist: WristParameters, values: Mapping[str, Any]) -> Optional[Refusal]:
    # Why the servo gains are unstable for the integrator, its step and the wrist, or None.
    plant = _servo_plant(wrist, values)
    return servo_reason(plant, float(values['kp']), float(values['kd']),
                        float(values['speed_limit_gain']),
                        f'; actuators.inertia_at_joint {wrist.actuators.inertia_at_joint:g} '
                        'kg m^2 and the bodies')


def drive_parameters_reason(values: Mapping[str, Any]) -> Optional[Refusal]:
    """Return why a complete candidate set of motor_node's values is refused, or None.

    The node's cross-parameter rule: an envelope can be built, and the drive servo is stable
    on the simulated wrist (start values and changes alike).
    """
    reason = _envelope_reason(values)
    if reason is not None:
        return reason
    try:
        wrist = WristParameters.from_flat(
            {k: v for k, v in values.items() if k in _SHARED})
    except ValueError as exc:
        return Refusal(str(exc), INCONSISTENT)
    return _servo_reason(wrist, values)
