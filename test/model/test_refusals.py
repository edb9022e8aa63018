"""Every check of the model returns one shape of reason: interface.Refusal (a str with a kind).

The node counts a refusal by its kind and logs its text; a tuple, an empty string or a plain str
would lose one or the other.
"""

import math

from orthowrist_ros import interface
from orthowrist_ros.interface import Refusal
from orthowrist_ros.model.command_envelope import CommandBounds, joint_command_reason
from orthowrist_ros.model.drive_envelope import DriveEnvelope, stamp_window_reason
from orthowrist_ros.model.kinematics import check_direction_point
from orthowrist_ros.model.parameters import (
    inertia_reason, parameter_reason, reasons, set_reason)
from orthowrist_ros.model.servo_stability import servo_reason, ServoPlant

KINDS = {v for k, v in vars(interface).items() if k.isupper() and isinstance(v, str)}
ENVELOPE = DriveEnvelope(math.radians(75.0), 0.05, 0.15, 21.3, 2000.0, 34.0, 74.0)


def _refusal(reason, kind):
    assert isinstance(reason, Refusal) and reason.kind == kind and reason.kind in KINDS, reason
    assert str(reason)  # the text, as logged
    return reason


def test_parameter_checks_give_refusals_of_their_class():
    _refusal(parameter_reason('no.such', 1.0), interface.MALFORMED)
    _refusal(parameter_reason('gravity', [0.0, 0.0]), interface.MALFORMED)
    _refusal(parameter_reason('tool.length', math.nan), interface.NON_FINITE)
    _refusal(parameter_reason('tool.length', 3.0), interface.BEYOND_BOUND)
    _refusal(parameter_reason('terminal.mass', 0.0), interface.BEYOND_BOUND)
    r = _refusal(parameter_reason('terminal.inertia', [1.0, 1.0, 3.0, 0.0, 0.0, 0.0]),
                 interface.INCONSISTENT)
    assert r.startswith('terminal.inertia: breaks the triangle inequality')
    _refusal(inertia_reason([-1.0, 1.0, 1.0, 0.0, 0.0, 0.0]), interface.INCONSISTENT)
    _refusal(set_reason({'actuators.continuous_torque': 80.0, 'actuators.max_torque': 74.0}),
             interface.INCONSISTENT)
    assert [r.kind for r in reasons({'tool.length': -1.0})] == [interface.BEYOND_BOUND]
    assert parameter_reason('tool.length', 0.2) is None and reasons({}) == []


def test_command_and_state_checks_give_refusals_of_their_class():
    bounds = CommandBounds(math.radians(75.0), 20.0, 1.0e4)
    zeros = (0.0,) * 4
    _refusal(joint_command_reason((math.nan, 0.0, 0.0, 0.0), zeros, zeros, bounds),
             interface.NON_FINITE)
    _refusal(joint_command_reason((0.0, 0.0, 0.0, 0.0), (30.0, 0.0, 0.0, 0.0), zeros, bounds),
             interface.BEYOND_BOUND)
    _refusal(ENVELOPE.command_reason((0.0, 3.0), (0.0, 0.0), (0.0, 0.0)),
             interface.OUTSIDE_WORKSPACE)
    _refusal(ENVELOPE.state_reason((0.0, 0.0), (0.0, 40.0)), interface.BEYOND_BOUND)
    _refusal(ENVELOPE.state_reason((math.nan, 0.0), (0.0, 0.0)), interface.NON_FINITE)
    _refusal(stamp_window_reason(10.0, 9.0, 0.1, 1.0), interface.STAMP_WINDOW)
    _refusal(stamp_window_reason(7.0, 9.0, 0.1, 1.0), interface.STAMP_WINDOW)
    assert stamp_window_reason(9.0, 9.0, 0.1, 1.0) is None
    _refusal(check_direction_point((0.0, 0.0, -2.0), 1.0), interface.NOT_UNIT)
    _refusal(check_direction_point((1.0, 0.0, 0.0), 1.0), interface.OUTSIDE_WORKSPACE)
    _refusal(check_direction_point((math.inf, 0.0, 0.0), 1.0), interface.NON_FINITE)


def test_an_unstable_servo_is_a_refusal():
    plant = ServoPlant((0.01, 0.02), 0.01, 0.05, 1000.0, 'rk2')
    _refusal(servo_reason(plant, 1.0e6, 5.0, 50.0), interface.INCONSISTENT)
    assert servo_reason(plant, 400.0, 5.0, 50.0) is None
