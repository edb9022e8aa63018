"""Start values of the right number but the wrong YAML/CLI type are taken as numbers."""

import pytest
from rclpy.exceptions import InvalidParameterValueException
from rclpy.parameter import Parameter

from orthowrist_ros.nodes.ik_node import IkNode

pytestmark = pytest.mark.ros


def test_integer_start_values_of_float_parameters_are_widened(ros_context):
    node = IkNode(context=ros_context, parameter_overrides=[
        Parameter('input_timeout', value=1),  # INTEGER, as `-p input_timeout:=1` gives
        Parameter('gravity', value=[0, 0, -9]),  # INTEGER_ARRAY
        Parameter('terminal.mass', value=2)])
    try:
        assert node.params.input_timeout == 1.0
        assert isinstance(node.params.input_timeout, float)
        assert node.params.gravity == [0.0, 0.0, -9.0]
        assert all(isinstance(x, float) for x in node.params.gravity)
        assert isinstance(node.params.terminal.mass, float)
        assert node.params.wrist().bodies[2].mass == 2.0
        assert node.get_parameter('input_timeout').type_ == Parameter.Type.DOUBLE
    finally:
        node.destroy_node()


def test_widened_values_are_still_validated(ros_context):
    with pytest.raises(InvalidParameterValueException, match='terminal.mass'):
        IkNode(context=ros_context, parameter_overrides=[Parameter('terminal.mass', value=-1)])


def test_parameters_read_as_attributes_follow_runtime_changes(ros_context):
    node = IkNode(context=ros_context, parameter_overrides=[
        Parameter('input_timeout', value=0.25)])
    try:
        p = node.params
        assert p.input_timeout == p['input_timeout'] == 0.25
        assert p.workspace.max_tilt == p['workspace.max_tilt']  # a dotted name nests
        assert p.actuators['max_torque'] == p.actuators.max_torque == 74.0
        assert node.set_parameters([Parameter('input_timeout', value=0.5),
                                    Parameter('workspace.max_tilt', value=1.0)])[0].successful
        assert p.input_timeout == 0.5
        assert p.workspace.max_tilt == 1.0
        with pytest.raises(AttributeError, match="'no_such'"):
            p.no_such
        with pytest.raises(AttributeError, match="'workspace.no_such'"):
            p.workspace.no_such
    finally:
        node.destroy_node()


def test_integer_runtime_values_of_float_parameters_are_widened_as_at_start(ros_context):
    # `ros2 param set /ik_node input_timeout 1` sends an INTEGER, as -p does at start.
    node = IkNode(context=ros_context)
    try:
        result = node.set_parameters([Parameter('input_timeout', value=1)])[0]
        assert result.successful, result.reason
        assert node.params['input_timeout'] == 1.0
        assert node.get_parameter('input_timeout').type_ == Parameter.Type.DOUBLE
        assert node.set_parameters_atomically(
            [Parameter('gravity', value=[0, 0, -9])]).successful
        assert node.params['gravity'] == [0.0, 0.0, -9.0]
        # Still validated; a string stays a wrong type; an integer parameter is not widened.
        bad = node.set_parameters([Parameter('input_timeout', value=100)])[0]
        assert not bad.successful and 'input_timeout' in bad.reason
        assert not node.set_parameters([Parameter('input_timeout', value='x')])[0].successful
        assert node.params['input_timeout'] == 1.0
    finally:
        node.destroy_node()
