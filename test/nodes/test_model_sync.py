"""One model set on every node (runtime/model_sync.py): a change on one is applied by its peers.

Nodes in one executor on a private context: `set_parameters` on one (a single change, and an
atomic multi-parameter set as identifier_node's gate makes) and the others show the same
values through get_parameter; a value a peer refuses leaves it as it was with an ERROR
`<node>: model` naming the parameter, the peer and both values; a node started with another
tool.length is an ERROR at once and nothing follows; motor_node's plant.* differing is OK.
And in wrist_bringup's one process, the direct chain.
"""

import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from hypothesis import given, HealthCheck, settings, strategies as st
from rcl_interfaces.msg import ParameterEvent
from rclpy.node import Node
from rclpy.parameter import Parameter

from helpers import latest_status
from orthowrist_ros.interface import ERROR, OK
from orthowrist_ros.model.model_set import (
    digest, FOLLOW_LIMIT, FRICTION_NAMES, RETURN_LIMIT, SETTLE_S)
from orthowrist_ros.model.dynamics import WristModel
from orthowrist_ros.model.dynamics_kernel import PointDynamics
from orthowrist_ros.model.parameters import default_parameters, WristParameters
from orthowrist_ros.nodes.dynamics_node import DynamicsNode
from orthowrist_ros.nodes.identifier_node import inertial_parameters
from orthowrist_ros.nodes.ik_node import IkNode
from orthowrist_ros.nodes.motor_node import MotorNode
from orthowrist_ros.nodes.trajectory_node import TrajectoryNode
from orthowrist_ros.nodes.visualization_node import VisualizationNode
from orthowrist_ros.runtime import model_sync
from orthowrist_ros.runtime.drive_parameters import DRIVE_SPECS
from orthowrist_ros.runtime.spin import make_executor

pytestmark = pytest.mark.ros
LEVEL = {OK: b'\x00', ERROR: b'\x02'}


class _Nodes:
    """Nodes in one executor, destroyed together; a peer that collects /diagnostics."""

    def __init__(self, ros_context, *nodes):
        self.nodes = list(nodes)
        self.executor = make_executor(ros_context)
        self.arrays = []
        self.peer = Node('peer', context=ros_context)
        self.peer.create_subscription(DiagnosticArray, '/diagnostics', self.arrays.append, 100)
        for node in self.nodes + [self.peer]:
            self.executor.add_node(node)

    def destroy(self):
        for node in self.nodes + [self.peer]:
            node.destroy_node()


@pytest.fixture
def made(ros_context):
    made = []

    def make(*nodes):
        made.append(_Nodes(ros_context, *nodes))
        return made[-1]
    yield make
    for group in made:
        group.destroy()


def _value(node, name):
    value = node.get_parameter(name).value
    return value if isinstance(value, (float, bool, str)) else [float(x) for x in value]


def _agree(nodes, peers):
    """Whether every node reports OK, with the same digest, every other node as agreeing."""
    reports = [n.model_sync.report() for n in nodes]
    values = [dict((kv.key, kv.value) for kv in r.values) for r in reports]
    return (all(r.level == LEVEL[OK] for r in reports)
            and len({v['digest'] for v in values}) == 1
            and all(len(v['agreeing'].split(', ')) == peers for v in values))


def test_a_change_on_one_node_is_applied_by_its_peers_and_their_statuses_agree(
        made, ros_context, spin):
    dynamics, ik = DynamicsNode(context=ros_context), IkNode(context=ros_context)
    vis = VisualizationNode(context=ros_context)
    # A wrist in another namespace is no peer of these.
    other = IkNode(context=ros_context, namespace='left')
    g = made(dynamics, ik, vis, other)
    chain = (dynamics, ik, vis)
    assert spin(g.executor, lambda: all(len(n.model_sync.peers) == 2 for n in chain), 10.0)
    assert spin(g.executor, lambda: _agree(chain, 2), 10.0)
    # The first case: dynamics_node's max_torque set alone.
    assert dynamics.set_parameters([Parameter('actuators.max_torque', value=50.0)])[0].successful
    assert spin(g.executor, lambda: all(_value(n, 'actuators.max_torque') == 50.0
                                        for n in (ik, vis)), 10.0)
    assert ik.params.wrist().actuators.max_torque == 50.0  # in force, not only declared
    # visualization_node builds its markers off the executor, installed whole by it.
    assert spin(g.executor, lambda: not vis.model_swap.pending, 10.0)
    assert vis.limits == (23.0, 50.0)  # its torque colours' peak rating
    # The second: visualization_node's tool.length, and the URDF it publishes with it.
    assert vis.set_parameters([Parameter('tool.length', value=0.25)])[0].successful
    assert spin(g.executor, lambda: all(_value(n, 'tool.length') == 0.25
                                        for n in (dynamics, ik)), 10.0)
    assert spin(g.executor, lambda: _agree(chain, 2), 10.0)
    flat = dict(default_parameters().to_flat(), **{'actuators.max_torque': 50.0,
                                                   'tool.length': 0.25})
    report = dynamics.model_sync.report()
    assert report.message.startswith(f'model {digest(flat)}, as on /ik_node, '
                                     '/visualization_node')
    # Each follower applied each change once; nothing came back (no echo), nothing reached
    # the other namespace.
    spin(g.executor, lambda: False, 0.3)
    assert [n.model_sync.view.followed for n in chain] == [1, 2, 1]
    assert _value(other, 'actuators.max_torque') == 74.0 and _value(other, 'tool.length') == 0.15
    assert other.model_sync.peers == []


def _learned():
    flat = default_parameters().to_flat()
    flat.update({'terminal.mass': 1.2, 'distal.com': [0.03, -0.02, -0.045],
                 'proximal_1.inertia': [2.6e-3, 1.5e-3, 2.1e-3, 0.0, 1.5e-4, 0.0],
                 'actuators.inertia_at_joint': 0.003})
    return WristParameters.from_flat(flat)


def test_the_gates_atomic_set_is_applied_by_each_peer_as_one_and_the_plant_stays(
        made, ros_context, spin):
    dynamics = DynamicsNode(context=ros_context)
    motor = MotorNode(context=ros_context)
    trajectory = TrajectoryNode(context=ros_context)
    g = made(dynamics, motor, trajectory)
    motor.trigger_configure()
    plant_before = motor.sim.plant.inverse(0.3, -0.2, 1.0, 0.5, 10.0, -5.0)
    point_before = motor.sim.point.inverse(0.3, -0.2, 1.0, 0.5, 10.0, -5.0)
    assert spin(g.executor, lambda: len(dynamics.model_sync.peers) == 2, 10.0)
    learned = inertial_parameters(_learned())
    result = dynamics.set_parameters_atomically(learned)  # as identifier_node's gate does
    assert result.successful, result.reason
    expected = {p.name: p.value for p in learned}
    assert spin(g.executor, lambda: all(_value(n, k) == v for n in (motor, trajectory)
                                        for k, v in expected.items()), 10.0)
    # One atomic set each (one event, one apply).
    assert motor.model_sync.view.followed == trajectory.model_sync.view.followed == 1
    # Built off the executor (runtime/model_swap.py), installed whole by the executor.
    assert spin(g.executor, lambda: not (motor.model_swap.pending
                                         or dynamics.model_swap.pending), 10.0)
    assert motor.model_swap.swaps == dynamics.model_swap.swaps == 1
    # motor_node's drive believes the new model; the simulated wrist is what it was.
    assert motor.sim.point.inverse(0.3, -0.2, 1.0, 0.5, 10.0, -5.0) != point_before
    assert motor.sim.plant.inverse(0.3, -0.2, 1.0, 0.5, 10.0, -5.0) == plant_before
    assert spin(g.executor, lambda: _agree((dynamics, motor, trajectory), 2), 10.0)


def test_a_value_a_peer_refuses_leaves_it_as_it_was_with_an_error_naming_it(
        made, ros_context, spin):
    # A heavy actuator with a stiff servo: motor_node refuses the light one back (its servo
    # would be unstable), dynamics_node and ik_node take it.
    heavy = [Parameter('actuators.inertia_at_joint', value=0.05)]
    dynamics = DynamicsNode(context=ros_context, parameter_overrides=heavy)
    ik = IkNode(context=ros_context, parameter_overrides=heavy)
    motor = MotorNode(context=ros_context,
                      parameter_overrides=heavy + [Parameter('kp', value=25000.0)])
    g = made(dynamics, ik, motor)
    motor.trigger_configure()  # its /diagnostics
    assert spin(g.executor, lambda: len(motor.model_sync.peers) == 2, 10.0)
    assert dynamics.set_parameters([Parameter('actuators.inertia_at_joint',
                                              value=0.00262)])[0].successful
    assert spin(g.executor, lambda: _value(ik, 'actuators.inertia_at_joint') == 0.00262, 10.0)
    assert spin(g.executor, lambda: motor.model_sync.view.refusals == 1, 10.0)
    assert _value(motor, 'actuators.inertia_at_joint') == 0.05
    assert motor.params.wrist().actuators.inertia_at_joint == 0.05
    report = motor.model_sync.report()
    assert report.level == LEVEL[ERROR]
    assert report.message.startswith("refused /dynamics_node's actuators.inertia_at_joint = "
                                     '0.00262 (here 0.05): ')
    assert 'kp 25000 N m/rad' in report.message  # motor_node's own validator's reason
    # On /diagnostics at once, and the others see motor_node differ once settled.
    assert spin(g.executor, lambda: (latest_status(g.arrays, 'motor_node: model') is not None
                                     and latest_status(g.arrays, 'motor_node: model').level
                                     == LEVEL[ERROR]), 10.0)
    assert spin(g.executor, lambda: ik.model_sync.report().message == (
        'differs from /motor_node: actuators.inertia_at_joint 0.05 (here 0.00262)'),
        SETTLE_S + 10.0)


def test_a_node_started_with_another_tool_length_is_an_error_and_nothing_follows(
        made, ros_context, spin):
    dynamics = DynamicsNode(context=ros_context)
    g = made(dynamics)
    spin(g.executor, lambda: False, 0.2)
    vis = VisualizationNode(context=ros_context,
                            parameter_overrides=[Parameter('tool.length', value=0.25)])
    g.executor.add_node(vis)
    g.nodes.append(vis)
    assert spin(g.executor, lambda: vis.model_sync.report().level == LEVEL[ERROR], 10.0)
    assert vis.model_sync.report().message == \
        'differs from /dynamics_node: tool.length 0.15 (here 0.25)'
    assert spin(g.executor, lambda: dynamics.model_sync.report().message == (
        'differs from /visualization_node: tool.length 0.25 (here 0.15)'), 10.0)
    values = {kv.key: kv.value for kv in dynamics.model_sync.report().values}
    assert values['differing'] == '/visualization_node: tool.length'
    # Start values are no change: each keeps its own.
    assert _value(dynamics, 'tool.length') == 0.15 and _value(vis, 'tool.length') == 0.25
    # visualization_node's status is on /diagnostics (its own publisher).
    assert spin(g.executor, lambda: (latest_status(g.arrays, 'visualization_node: model')
                                     is not None and latest_status(
                                         g.arrays, 'visualization_node: model').message
                                     == vis.model_sync.report().message), 10.0)


def test_the_plant_parameters_differing_is_ok_and_never_followed(made, ros_context, spin):
    dynamics = DynamicsNode(context=ros_context)
    motor = MotorNode(context=ros_context, parameter_overrides=[
        Parameter('plant.payload.mass', value=0.5), Parameter('plant.payload.distance',
                                                              value=0.1),
        Parameter('plant.mass_scale', value=[1.1, 0.9, 1.1, 0.9])])
    g = made(dynamics, motor)
    assert spin(g.executor, lambda: _agree((dynamics, motor), 1), SETTLE_S + 10.0)
    assert motor.set_parameters([Parameter('plant.payload.mass', value=1.0)])[0].successful
    spin(g.executor, lambda: False, 0.3)
    assert _agree((dynamics, motor), 1)
    assert dynamics.model_sync.view.followed == motor.model_sync.view.followed == 0
    # The friction compensation is in motor_node's model set (only it holds it here).
    values = {kv.key: kv.value for kv in motor.model_sync.report().values}
    assert {n for n in FRICTION_NAMES} <= set(values)
    assert {n for n in FRICTION_NAMES} <= {s.name for s in DRIVE_SPECS}


def test_two_peers_set_to_different_values_at_once_stop_following_within_the_bound(
        made, ros_context, spin):
    dynamics, ik = DynamicsNode(context=ros_context), IkNode(context=ros_context)
    g = made(dynamics, ik)
    assert spin(g.executor, lambda: len(ik.model_sync.peers) == 1, 10.0)
    # Both set before either hears the other: each follows the other's, and again.
    assert dynamics.set_parameters([Parameter('tool.length', value=0.2)])[0].successful
    assert ik.set_parameters([Parameter('tool.length', value=0.3)])[0].successful
    spin(g.executor, lambda: False, 1.0)
    follows = [n.model_sync.view.followed for n in (dynamics, ik)]
    spin(g.executor, lambda: False, 1.0)
    # The loop ended: no follow in the last second, none beyond the bound (the first follow,
    # then at most RETURN_LIMIT back to a value held).
    assert [n.model_sync.view.followed for n in (dynamics, ik)] == follows
    assert max(follows) <= 1 + RETURN_LIMIT
    reports = [n.model_sync.report() for n in (dynamics, ik)]
    if _value(dynamics, 'tool.length') != _value(ik, 'tool.length'):
        assert all(r.level == LEVEL[ERROR] and 'tool.length' in r.message for r in reports)


def test_in_wrist_bringup_one_change_reaches_every_node_of_the_direct_chain(
        ros_context, spin):
    from orthowrist_ros.bringup.wrist_bringup import Suite

    suite = Suite(context=ros_context, record=False, chain='direct', visualization=True)
    executor = make_executor(ros_context)
    chain = (suite.trajectory, suite.ik, suite.dynamics, suite.motor, suite.visualization)
    try:
        assert suite.chain == 'direct' and suite.links
        for node in suite.nodes:
            executor.add_node(node)
        assert spin(executor, lambda: _agree(chain, 4), SETTLE_S + 20.0)
        assert suite.visualization.set_parameters(
            [Parameter('tool.length', value=0.25)])[0].successful
        assert suite.dynamics.set_parameters(
            [Parameter('actuators.max_torque', value=50.0)])[0].successful
        assert spin(executor, lambda: all(
            _value(n, 'tool.length') == 0.25 and _value(n, 'actuators.max_torque') == 50.0
            for n in chain), 20.0)
        # In force (dynamics and motor build theirs off the executor, installed whole by it):
        # the drive's saturation, the feed-forward's clamp, the IK's tool.
        assert spin(executor, lambda: not (suite.motor.model_swap.pending
                                           or suite.dynamics.model_swap.pending), 10.0)
        assert suite.motor.sim.drive.limits.max_torque == 50.0
        assert suite.dynamics.limits.max_torque == 50.0
        assert suite.dynamics.params.wrist().actuators.max_torque == 50.0
        assert suite.ik.params.wrist().tool_length == 0.25
        assert spin(executor, lambda: _agree(chain, 4), SETTLE_S + 20.0)
    finally:
        suite.destroy()


def _rogue_event(node: str, name: str, value) -> ParameterEvent:
    # A ParameterEvent anyone may publish on /parameter_events, naming a peer as its node.
    msg = ParameterEvent(node=node)
    msg.changed_parameters = [Parameter(name, value=value).to_parameter_msg()]
    return msg


def test_a_flood_of_parameter_events_is_followed_and_reported_within_bounds(
        made, ros_context, monkeypatch):
    dynamics = DynamicsNode(context=ros_context)
    made(dynamics)
    sync = dynamics.model_sync
    now = [100.0]
    sync.clock = lambda: now[0]
    published, logged = [], []
    monkeypatch.setattr(dynamics.diagnostics, 'publish', lambda: published.append(now[0]))

    class _Log:
        def error(self, text):
            logged.append(text)

        def info(self, text):
            pass
    monkeypatch.setattr(model_sync, 'logger_of', lambda node: _Log())
    # A rogue publisher names /ik_node: new values, far faster than a gate's ten a second.
    asked = [0.2 + 0.001 * (i % 50) for i in range(500)]
    for value in asked:
        sync.parameter_events_callback(_rogue_event('/ik_node', 'tool.length', value))
    assert sync.view.followed == FOLLOW_LIMIT  # the follow bound
    held = asked[FOLLOW_LIMIT - 1]  # the value followed last: equal ones ask nothing
    assert _value(dynamics, 'tool.length') == held
    # One this node held before (as a late follow of an earlier set would be: an echo) is
    # neither followed nor refused; each new one past the bound is refused.
    refused = sum(v > held for v in asked[FOLLOW_LIMIT:])
    assert refused == 300
    assert sync.view.refusals == refused
    # Reported at once once, not per event: one log line, one immediate publication.
    assert len(logged) == 1 and len(published) == 1
    report = sync.report()
    assert report.level == LEVEL[ERROR] and 'followed 20 times within 1 s' in report.message
    # A period later the next refusal is reported at once again, counting those in between.
    now[0] += model_sync.REPORT_PERIOD
    sync.parameter_events_callback(_rogue_event('/ik_node', 'tool.length', math.nan))
    assert len(published) == 2
    assert logged[-1].endswith(f'(and {refused - 1} more refused since the last logged)')


@pytest.mark.parametrize('value', [math.nan, 'abc', [0.2, 0.3], True])
def test_a_parameter_event_of_no_number_or_a_wrong_type_is_refused_and_nothing_changes(
        made, ros_context, value):
    dynamics = DynamicsNode(context=ros_context)
    made(dynamics)
    sync = dynamics.model_sync
    sync.parameter_events_callback(_rogue_event('/ik_node', 'tool.length', value))
    assert _value(dynamics, 'tool.length') == default_parameters().tool_length
    assert sync.view.refusals == 1 and sync.faults == 0
    report = sync.report()
    assert report.level == LEVEL[ERROR] and "refused /ik_node's tool.length" in report.message


def test_two_wrists_in_two_namespaces_never_follow_each_other(made, ros_context, spin):
    left = [DynamicsNode(context=ros_context, namespace='left'),
            IkNode(context=ros_context, namespace='left')]
    right = [DynamicsNode(context=ros_context, namespace='right'),
             IkNode(context=ros_context, namespace='right')]
    g = made(*left, *right)
    assert spin(g.executor, lambda: all(len(n.model_sync.peers) == 1 for n in left + right),
                10.0)
    assert left[1].model_sync.peers == ['/left/dynamics_node']
    assert left[0].set_parameters([Parameter('tool.length', value=0.2)])[0].successful
    assert spin(g.executor, lambda: _value(left[1], 'tool.length') == 0.2, 10.0)
    spin(g.executor, lambda: False, SETTLE_S)
    assert [_value(n, 'tool.length') for n in right] == [default_parameters().tool_length] * 2
    assert all(n.model_sync.view.followed == 0 for n in right)
    assert _agree(left, 1) and _agree(right, 1)


PEERS = ('/ik_node', '/motor_node', '/trajectory_node', '/visualization_node')


@given(sets=st.integers(2, 12), order=st.permutations(range(4 * 12)))
@settings(max_examples=15, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])  # a node per example
def test_peers_following_earlier_sets_of_a_fast_origin_are_echoes_never_followed_back(
        ros_context, sets, order):
    # dynamics_node set many times before its peers' follows come back (a gate, `ros2 param
    # set` in a loop, a peer on another host): each peer's /parameter_events says it took
    # an earlier set. Those are echoes of this node's own sets, in whatever order they
    # interleave: the node keeps its newest set and follows none of them (each follow back
    # would be a rebuild of the model in force to a stale set, and a return the bound counts).
    dynamics = DynamicsNode(context=ros_context)
    try:
        sync = dynamics.model_sync
        for peer in PEERS:  # each peer's start values (model_parameters)
            sync.view.hear(peer, dict(sync.view.own), sync.clock(), whole=True)
        values = [0.16 + 0.01 * k for k in range(sets)]
        for value in values:
            assert dynamics.set_parameters([Parameter('tool.length', value=value)])[
                0].successful
        # Each peer's follows come in its own order (one publisher's events stay in order);
        # the peers' streams interleave as `order` says.
        streams = {peer: list(values) for peer in PEERS}
        for k in order:
            peer = PEERS[k % 4]
            if streams[peer]:
                sync.parameter_events_callback(
                    _rogue_event(peer, 'tool.length', streams[peer].pop(0)))
        for peer in PEERS:
            for value in streams[peer]:
                sync.parameter_events_callback(_rogue_event(peer, 'tool.length', value))
        assert _value(dynamics, 'tool.length') == values[-1]
        assert sync.view.followed == 0 and sync.view.refusals == 0
        assert sync.report().level == LEVEL[OK]
    finally:
        dynamics.destroy_node()


def test_changes_past_the_follow_rate_are_followed_once_the_window_passed(made, ros_context):
    # An origin set faster than FOLLOW_LIMIT a second (a script of `ros2 param set`, a gate
    # with a short update_period beside a user): past the bound the node keeps its value,
    # but once the sets stop it must not stay on a stale one for ever: the peer's newest
    # change is followed when the window has passed.
    dynamics = DynamicsNode(context=ros_context)
    made(dynamics)
    sync = dynamics.model_sync
    now = [100.0]
    sync.clock = lambda: now[0]
    sync.view.hear('/ik_node', dict(sync.view.own), now[0], whole=True)
    # No timer until a follow is deferred: one per model node more on the clock makes the
    # EventsExecutor's timers manager print a warning on stdout (a bench's --json output).
    assert sync._deferred_timer is None
    asked = [0.2 + 0.001 * i for i in range(FOLLOW_LIMIT + 10)]
    for value in asked:
        sync.parameter_events_callback(_rogue_event('/ik_node', 'tool.length', value))
    assert _value(dynamics, 'tool.length') == asked[FOLLOW_LIMIT - 1]
    timer = sync._deferred_timer
    assert timer is not None and not timer.is_canceled()
    assert sync.report().level == LEVEL[ERROR]
    now[0] += model_sync.FOLLOW_WINDOW_S
    sync.deferred_callback()  # the node's timer, once the window passed
    assert _value(dynamics, 'tool.length') == asked[-1]
    assert sync.view.followed == FOLLOW_LIMIT + 1
    assert sync.report().level == LEVEL[OK]
    sync.deferred_callback()  # nothing left to follow
    assert sync.view.followed == FOLLOW_LIMIT + 1
    assert sync._deferred_timer is timer and timer.is_canceled()  # made once, reset after


def test_in_the_direct_chain_sets_faster_than_the_follows_end_on_one_model_in_force(
        ros_context, spin):
    from orthowrist_ros.bringup.wrist_bringup import Suite

    suite = Suite(context=ros_context, record=False, chain='direct', visualization=True)
    executor = make_executor(ros_context)
    chain = (suite.trajectory, suite.ik, suite.dynamics, suite.motor, suite.visualization)
    swaps = (suite.dynamics.model_swap, suite.motor.model_swap,
             suite.visualization.model_swap)
    try:
        for node in suite.nodes:
            executor.add_node(node)
        assert spin(executor, lambda: all(len(n.model_sync.peers) == 4 for n in chain), 20.0)
        # Atomic sets on dynamics_node, as the gate makes them, faster than the follow bound
        # (25 a second against 20), while the chain runs. Not faster than the follows come
        # back: the echo rule (model_set.echoes) reads a peer's /parameter_events against its
        # model_parameters, which DDS does not order across topics, and sets at 100 a second
        # can walk a peer back into the return bound (docs/interface.md says so).
        base = default_parameters().to_flat()
        last = None
        for k in range(2 * FOLLOW_LIMIT):
            last = {'terminal.mass': base['terminal.mass'] + 0.01 * (k + 1),
                    'actuators.inertia_at_joint': 0.0026 + 1e-6 * (k + 1)}
            assert suite.dynamics.set_parameters_atomically(
                [Parameter(n, value=v) for n, v in last.items()]).successful
            spin(executor, lambda: False, 0.04)

        def settled():
            return (all(_value(n, name) == v for n in chain for name, v in last.items())
                    and not any(s.pending for s in swaps) and _agree(chain, 4))
        assert spin(executor, settled, SETTLE_S + 20.0)
        # The model in force on each node is the one its parameters show.
        for wrist in (suite.dynamics.wrist_in_force, suite.motor.wrist,
                      suite.visualization.wrist):
            flat = wrist.to_flat()
            assert {n: flat[n] for n in last} == last
        assert suite.motor.sim.drive.limits.max_torque == base['actuators.max_torque']
        assert suite.motor.sim.point.inverse(0.3, -0.2, 0.0, 0.0, 0.0, 0.0) == \
            PointDynamics(WristModel.from_parameters(suite.motor.wrist)).inverse(
                0.3, -0.2, 0.0, 0.0, 0.0, 0.0)
    finally:
        suite.destroy()
