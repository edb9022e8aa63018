"""Parameters read as typed attributes, and a change runs the handler of each group it rebuilds.

runtime/parameters.py: NodeParameters reads `params.name` (nested for dotted names), typed by the
spec; each spec names what a change rebuilds (Spec.rebuilds), and a node registers one handler a
group. A change of a spec of each group runs that group's handler once and no other.
"""

from collections import Counter

import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter

from orthowrist_ros.model.parameters import PARAMETERS, WRIST
from orthowrist_ros.nodes.dynamics_node import DynamicsNode
from orthowrist_ros.nodes.identifier_node import IdentifierNode
from orthowrist_ros.nodes.ik_node import IkNode
from orthowrist_ros.nodes.motor_node import MotorNode
from orthowrist_ros.nodes.trajectory_node import TrajectoryNode
from orthowrist_ros.nodes.visualization_node import VisualizationNode
from orthowrist_ros.runtime.parameters import NodeParameters, ParameterValues, Spec

pytestmark = pytest.mark.ros

SPECS = (
    Spec('gain', 2.0, 'a gain [-]', 0.0, 10.0, rebuilds='model'),
    Spec('rate', 100, 'a rate [Hz]', 1, 1000, rebuilds=('timer', 'model')),
    Spec('mode', 'a', 'a mode', choices=('a', 'b'), rebuilds='model'),
    Spec('limits.speed', 1.0, 'a speed [rad/s]', 0.0, 5.0, rebuilds='limits'),
    Spec('limits.offset', [0.0, 0.0], 'an offset [rad]', -1.0, 1.0, 2, rebuilds='limits'),
    Spec('verbose', False, 'read where it is used'),
)


class _Node:
    def __init__(self, ros_context, **kwargs):
        self.node = Node('rebuilds_test', context=ros_context)
        self.calls = Counter()
        handlers = {g: (lambda g=g: self.calls.update([g])) for g in ('model', 'timer', 'limits')}
        handlers.update(kwargs.pop('handlers', {}))
        self.params = NodeParameters(self.node, SPECS, shared=False, handlers=handlers,
                                     **kwargs)

    def set(self, *pairs):
        self.calls.clear()
        result = self.node.set_parameters_atomically(
            [Parameter(name, value=value) for name, value in pairs])
        assert result.successful, result.reason
        return dict(self.calls)


@pytest.fixture
def bare(ros_context):
    n = _Node(ros_context)
    yield n
    n.node.destroy_node()


def test_values_read_as_typed_attributes_nested_for_dotted_names(bare):
    p = bare.params
    assert (p.gain, p.rate, p.mode, p.verbose) == (2.0, 100, 'a', False)
    assert [type(x) for x in (p.gain, p.rate, p.mode, p.verbose)] == [float, int, str, bool]
    assert p.limits.speed == p['limits.speed'] == p.limits['speed'] == 1.0
    assert p.limits.offset == [0.0, 0.0] and type(p.limits.offset[0]) is float
    assert isinstance(p.limits, ParameterValues) and dict(p.limits) == {
        'speed': 1.0, 'offset': [0.0, 0.0]}
    assert {'gain', 'limits', 'wrist'} <= set(dir(p))
    bare.set(('limits.speed', 2.0), ('rate', 50))
    assert (p.limits.speed, p.rate) == (2.0, 50) and type(p.rate) is int
    with pytest.raises(AttributeError, match="'limits.nothing'"):
        p.limits.nothing
    with pytest.raises(AttributeError, match="'nothing'"):
        p.nothing


def test_a_change_of_each_group_runs_its_handler_once_and_no_other(bare):
    assert bare.set(('gain', 3.0)) == {'model': 1}
    assert bare.set(('mode', 'b')) == {'model': 1}
    assert bare.set(('limits.speed', 2.0)) == {'limits': 1}
    assert bare.set(('limits.offset', [0.5, -0.5])) == {'limits': 1}
    assert bare.set(('rate', 50)) == {'timer': 1, 'model': 1}  # a spec of two groups
    assert bare.set(('verbose', True)) == {}  # nothing to rebuild: read where used
    # One change of several specs: each group once, however many of its specs changed.
    assert bare.set(('gain', 4.0), ('mode', 'a'), ('limits.speed', 3.0)) == {
        'model': 1, 'limits': 1}
    assert (bare.params.gain, bare.params.mode, bare.params.limits.speed) == (4.0, 'a', 3.0)


def test_a_refused_change_runs_no_handler_and_keeps_the_value(bare):
    bare.calls.clear()
    result = bare.node.set_parameters([Parameter('gain', value=11.0)])[0]
    assert not result.successful and 'gain' in result.reason
    assert bare.calls == Counter() and bare.params.gain == 2.0


def test_the_check_reads_the_candidate_values_as_attributes(ros_context):
    seen = []

    def check(values):
        seen.append((values.gain, values.limits.speed))
        return 'gain above twice the speed' if values.gain > 2 * values.limits.speed else None

    n = _Node(ros_context, check=check)
    try:
        result = n.node.set_parameters([Parameter('gain', value=2.5)])[0]
        assert not result.successful and result.reason == 'gain above twice the speed'
        assert seen[-1] == (2.5, 1.0) and n.params.gain == 2.0
    finally:
        n.node.destroy_node()


@pytest.mark.parametrize('handlers, match', [
    ({'model': None, 'timer': None}, "rebuilds 'limits', which has no handler"),
    ({'model': None, 'timer': None, 'limits': None, 'extra': None}, "'extra': no parameter"),
])
def test_the_handler_table_must_be_whole(ros_context, handlers, match):
    node = Node('rebuilds_table', context=ros_context)
    try:
        with pytest.raises(ValueError, match=match):
            NodeParameters(node, SPECS, shared=False, handlers=handlers)
    finally:
        node.destroy_node()


@pytest.mark.parametrize('name', ['values', 'wrist', 'limits.items', 'gain.speed'])
def test_a_name_that_would_hide_an_attribute_is_refused(ros_context, name):
    node = Node('rebuilds_names', context=ros_context)
    try:
        with pytest.raises(ValueError, match=name.split('.')[0]):
            NodeParameters(node, SPECS[:1] + (Spec(name, 1.0, 'x'),), shared=False)
    finally:
        node.destroy_node()


def test_the_shared_wrist_parameters_rebuild_the_wrist():
    assert {spec.rebuilds for spec in PARAMETERS} == {(WRIST,)}


def _another(spec):
    # A valid value other than the default (within its range; the other choice; flipped).
    d = spec.default
    if isinstance(d, bool):
        return not d
    if isinstance(d, str):
        return next(c for c in spec.choices if c != d) if spec.choices else 'other_topic'
    if isinstance(d, list):
        return [x * 0.9 if x else 0.01 for x in d]
    for v in (d * 0.9, d * 1.1):
        if (spec.lower is None or v >= spec.lower) and (spec.upper is None or v <= spec.upper):
            return type(d)(v)
    raise AssertionError(f'no other value for {spec.name}')


def _node(cls, ros_context):
    node = cls(context=ros_context, **({'start_worker': False} if cls is IdentifierNode else {}))
    if isinstance(node, MotorNode):
        node.trigger_configure()  # the handlers rebuild what configure built
    return node


@pytest.mark.parametrize('cls', [IkNode, DynamicsNode, MotorNode, VisualizationNode,
                                 TrajectoryNode, IdentifierNode])
def test_each_node_runs_the_handler_of_each_group_once(ros_context, cls):
    node = _node(cls, ros_context)
    try:
        params = node.params
        calls = Counter()
        for group, handler in list(params.handlers.items()):
            params.handlers[group] = (lambda g=group, h=handler: (calls.update([g]), h()))
        groups = {}
        for spec in params.specs.values():
            for g in spec.rebuilds:
                groups.setdefault(g, spec)
        assert set(groups) == set(params.handlers)
        for group, spec in groups.items():
            calls.clear()
            value = _another(spec)
            result = node.set_parameters([Parameter(spec.name, value=value)])[0]
            assert result.successful, (spec.name, result.reason)
            assert dict(calls) == {g: 1 for g in spec.rebuilds}, spec.name
            assert params[spec.name] == pytest.approx(value)
    finally:
        node.destroy_node()


def test_parameters_of_several_nodes_are_declared_once():
    from orthowrist_ros.nodes import dynamics_node, trajectory_node, visualization_node

    def spec(module, name):
        return next(s for s in module.SPECS if s.name == name)

    assert spec(dynamics_node, 'max_joint_acceleration') is spec(
        trajectory_node, 'max_joint_acceleration')
    assert spec(dynamics_node, 'rms_window') is spec(visualization_node, 'rms_window')
