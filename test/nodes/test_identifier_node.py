"""identifier_node: a gated set applied to dynamics_node atomically, reported, rolled back."""

import os

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from helpers import latest_status
from orthowrist_ros.model import dynamics as dyn
from orthowrist_ros.model.dynamics_kernel import PointDynamics
from orthowrist_ros.model.estimator import full_theta
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.excitation import ExcitationTrajectory, PERIOD
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.model.plant import plant_model, PlantSpec
from orthowrist_ros.bringup.wrist_bringup import IDENTIFIER_NICE
from orthowrist_ros.nodes.dynamics_node import DynamicsNode
from orthowrist_ros.nodes.identifier_node import IdentifierNode
from orthowrist_ros.runtime.spin import make_executor
from orthowrist_ros.wire.codec import joint_state_bytes

pytestmark = pytest.mark.ros
PARAMS = default_parameters()
PLANT = plant_model(dyn.WristModel.from_parameters(PARAMS), PlantSpec(
    mass_scale=(1.1, 0.9, 1.1, 0.9), inertia_scale=(1.3, 0.7, 1.3, 0.7), payload_mass=0.5,
    payload_distance=0.1))


def _states(seconds=8.0, seed=0):
    # joint_states of the plant along the excitation: its exact torques (and gear friction
    # 0.1 / 0.6) with a little noise, as the drive would report them with a perfect servo.
    tr = ExcitationTrajectory(cycles=(seconds - 2.0) / PERIOD)
    t = np.arange(0.0, tr.duration, 0.001)
    q, qd, qdd = kin.ik_motion(*tr.sample(t))
    tau = dyn.inverse_dynamics_joints(PLANT, q, qd, qdd)
    tau += 0.1 * qd[:, :2] + 0.6 * np.tanh(qd[:, :2] / 0.01)
    tau += 0.02 * np.random.default_rng(seed).standard_normal(tau.shape)
    for k in range(t.size):
        ns = 1_000_000_000 + k * 1_000_000
        yield joint_state_bytes(divmod(ns, 1_000_000_000), q[k], qd[k],
                                (tau[k, 0], tau[k, 1], 0.0, 0.0))


class _Harness:
    def __init__(self, ros_context):
        self.dynamics = DynamicsNode(context=ros_context)
        self.ident = IdentifierNode(context=ros_context, start_worker=False)
        self.peer = Node('peer', context=ros_context)
        self.diagnostics = []
        self.peer.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append,
                                      100)
        self.rollback = self.peer.create_client(Trigger, 'identifier_node/rollback')
        self.executor = make_executor(ros_context)
        for n in (self.dynamics, self.ident, self.peer):
            self.executor.add_node(n)

    def destroy(self):
        for n in (self.ident, self.dynamics, self.peer):
            n.destroy_node()


def _dynamics_torque(node):
    q, qd, qdd = kin.actuator_motion(np.array([[0.3, -0.2]]), np.array([[2.0, 1.0]]),
                                     np.array([[30.0, -20.0]]))
    return np.array(node.point.torques(q[0], qd[0], qdd[0]))


def test_an_accepted_set_reaches_dynamics_node_and_rollback_restores_it(ros_context, spin):
    h = _Harness(ros_context)
    try:
        assert spin(h.executor, lambda: h.ident._dyn_client.service_is_ready(), 10.0)
        configured = _dynamics_torque(h.dynamics)
        q, qd, qdd = kin.actuator_motion(np.array([[0.3, -0.2]]), np.array([[2.0, 1.0]]),
                                         np.array([[30.0, -20.0]]))
        truth = dyn.inverse_dynamics_joints(PLANT, q, qd, qdd)[0]
        for data in _states():
            h.ident.joint_states_callback(data)
            h.ident.step_worker(10)
            if h.ident._decisions:
                h.executor.spin_once(timeout_sec=0.0)
        assert spin(h.executor, lambda: h.ident.applied >= 1 and h.ident._pending is None,
                    10.0)
        learned = _dynamics_torque(h.dynamics)
        # What dynamics_node believes moved toward the plant, by a ratio.
        assert np.abs(learned - truth).max() < 0.2 * np.abs(configured - truth).max()
        assert h.dynamics.get_parameter('terminal.mass').value != PARAMS.bodies[2].mass
        assert spin(h.executor, lambda: (latest_status(h.diagnostics,
                                                       'identifier_node: decision')
                                         is not None), 10.0)
        # Every decision is on /diagnostics, the last one with its rule and numbers.
        texts = [s.message for a in h.diagnostics for s in a.status
                 if s.name == 'identifier_node: decision']
        assert any(t.startswith('applied: ') for t in texts)
        # Roll back: the configured parameters again.
        assert spin(h.executor, lambda: h.rollback.service_is_ready(), 10.0)
        future = h.rollback.call_async(Trigger.Request())
        assert spin(h.executor, lambda: future.done(), 10.0) and future.result().success
        assert spin(h.executor, lambda: np.allclose(_dynamics_torque(h.dynamics), configured,
                                                    rtol=0.0, atol=1e-12), 10.0)
        ident = h.ident.identifier
        assert spin(h.executor, lambda: (ident.in_force == ident.configured_theta).all(), 10.0)
        assert 'rolled back' in h.ident.decision_text
    finally:
        h.destroy()


def test_holding_still_changes_nothing_and_says_not_exciting_enough(ros_context, spin):
    h = _Harness(ros_context)
    try:
        tau = PointDynamics(PLANT).inverse(0.2, -0.1, 0.0, 0.0, 0.0, 0.0)
        q = kin.actuator_motion_point((0.2, -0.1), (0.0, 0.0), (0.0, 0.0))[0]
        configured = _dynamics_torque(h.dynamics)
        for k in range(3000):
            ns = 1_000_000_000 + k * 1_000_000
            h.ident.joint_states_callback(joint_state_bytes(
                divmod(ns, 1_000_000_000), q, (0.0,) * 4, (tau[0], tau[1], 0.0, 0.0)))
        h.ident.step_worker(10_000)
        assert spin(h.executor, lambda: not h.ident._decisions and h.ident.refused >= 1, 5.0)
        assert h.ident.applied == 0
        assert 'not exciting enough' in h.ident.decision_text
        assert (_dynamics_torque(h.dynamics) == configured).all()
    finally:
        h.destroy()


def test_wrist_bringup_adds_the_identifier_as_a_process_only_when_asked(ros_context, spin):
    from rclpy.parameter import Parameter

    from orthowrist_ros.bringup.wrist_bringup import Suite

    suite = Suite(ros_context, {'wrist_bringup': [Parameter('identification', value=False)]},
                  record=False, visualization=False)
    try:
        assert suite.identifier is None
    finally:
        suite.destroy()
    suite = Suite(ros_context, {'wrist_bringup': [Parameter('identification', value=True)],
                                'identifier_node': [Parameter('apply', value=False)]},
                  record=False, visualization=False, chain_cpus=(0,))
    executor = make_executor(ros_context)
    executor.add_node(suite.summary_node)
    process = suite.identifier
    try:
        assert process is not None and process.poll() is None
        # Its own process on the suite's domain: on the graph, with the suite's values.
        assert spin(executor, lambda: 'identifier_node' in
                    suite.summary_node.get_node_names(), 30.0)
        client = suite.summary_node.create_client(Trigger, 'identifier_node/rollback')
        assert spin(executor, client.service_is_ready, 30.0)
        # Every thread it made (DDS's, the executor's) yields to the chain pinned to CPU 0.
        expected_nice = max(IDENTIFIER_NICE, os.getpriority(os.PRIO_PROCESS, 0))
        tasks = os.listdir(f'/proc/{process.pid}/task')
        assert len(tasks) > 1
        for tid in map(int, tasks):
            assert os.getpriority(os.PRIO_PROCESS, tid) == expected_nice, tid
            if (os.cpu_count() or 1) > 1:
                assert 0 not in os.sched_getaffinity(tid), tid
    finally:
        suite.destroy()
    assert process.wait(10.0) is not None and suite.identifier is None


def test_yield_to_chain_lowers_the_priority_and_leaves_the_chains_cpus():
    import subprocess
    import sys

    from orthowrist_ros.runtime.realtime import yield_process

    def yield_to_chain(pid, cpus=()):
        return yield_process(pid, IDENTIFIER_NICE, cpus)

    child = [sys.executable, '-c', 'import time; time.sleep(60)']
    procs = [subprocess.Popen(child) for _ in range(3)]
    try:
        everything = os.sched_getaffinity(procs[0].pid)
        inherited = os.getpriority(os.PRIO_PROCESS, 0)  # the suite may run niced
        assert yield_to_chain(procs[0].pid) == []
        assert os.getpriority(os.PRIO_PROCESS, procs[0].pid) == max(IDENTIFIER_NICE, inherited)
        assert os.sched_getaffinity(procs[0].pid) == everything  # no chain pinned: unchanged
        if (os.cpu_count() or 1) > 1:  # the machine's other CPUs, not only those inherited
            assert yield_to_chain(procs[1].pid, (0,)) == []
            assert os.sched_getaffinity(procs[1].pid) == set(range(os.cpu_count())) - {0}
        lower = max(15, inherited)
        os.setpriority(os.PRIO_PROCESS, procs[2].pid, lower)  # lower already: left so
        assert yield_to_chain(procs[2].pid) == []
        assert os.getpriority(os.PRIO_PROCESS, procs[2].pid) == lower
        gone = procs[2].pid
        procs[2].kill()
        procs[2].wait(10.0)
        failed = yield_to_chain(gone, (0,))  # gone: said, not raised
        assert failed and failed[0].startswith('niceness: '), failed
    finally:
        for proc in procs:
            proc.kill()
            proc.wait(10.0)


def test_the_bag_holds_every_decision(ros_context, spin, tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rclpy.parameter import Parameter

    from orthowrist_ros.nodes.recorder_node import RecorderNode

    recorder = RecorderNode(context=ros_context, parameter_overrides=[
        Parameter('output_dir', value=str(tmp_path)), Parameter('output', value='r.mcap'),
        Parameter('discovery_period', value=0.05)])
    h = _Harness(ros_context)
    h.executor.add_node(recorder)
    try:
        assert spin(h.executor, lambda: h.ident._dyn_client.service_is_ready(), 10.0)
        assert spin(h.executor, lambda: recorder.received.get('/diagnostics', 0) > 0, 10.0)
        for data in _states(6.0):
            h.ident.joint_states_callback(data)
            h.ident.step_worker(10)
            if h.ident._decisions:
                h.executor.spin_once(timeout_sec=0.0)
        assert spin(h.executor, lambda: not h.ident._decisions and h.ident._pending is None,
                    10.0)
        decided = h.ident.applied + h.ident.refused
        assert decided >= 3
        spin(h.executor, lambda: False, 0.5)
        recorder.close()
    finally:
        recorder.destroy_node()
        h.destroy()
    with open(tmp_path / 'r.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        texts = [s.message for _, c, _, m in reader.iter_decoded_messages()
                 if c.topic == '/diagnostics' for s in m.status
                 if s.name == 'identifier_node: decision']
    # Each decision was published at once: the bag has at least one status per decision, the
    # refusals with their rule and the applied sets.
    assert len([t for t in texts if t != 'no decision yet']) >= decided
    assert any(t.startswith('refused (') for t in texts)
    assert any(t.startswith('applied: ') for t in texts)


def test_a_set_on_dynamics_node_not_made_by_the_gate_is_what_the_gate_judges_from(
        ros_context, spin):
    # `ros2 param set` on dynamics_node (or a peer's change it followed, a failed build set
    # back): the set in force is no longer the one the identifier holds, and the gate's step
    # bound and held-out comparison must start from what is in force, not from a set gone.
    h = _Harness(ros_context)
    try:
        assert spin(h.executor, lambda: h.ident._dyn_client.service_is_ready(), 10.0)
        heavier = [3.0 * x for x in PARAMS.to_flat()['terminal.inertia']]
        assert h.dynamics.set_parameters([Parameter('terminal.inertia',
                                                    value=heavier)])[0].successful
        ident = h.ident
        assert spin(h.executor, lambda: ident.identifier.params.to_flat()['terminal.inertia']
                    == heavier, 10.0)
        expected = full_theta(ident.identifier.params, ident.identifier.friction)
        assert (ident.identifier.in_force == expected).all()
        assert (ident.identifier.in_force != ident.identifier.configured_theta).any()
        assert 'terminal.inertia' in ident.decision_text
    finally:
        h.destroy()


def test_an_application_a_peer_did_not_follow_is_reported_with_the_names_that_differ(
        ros_context, spin):
    # dynamics_node takes a set that a peer's own validation may refuse (motor_node's servo
    # check): the peer keeps its values, and the decision must not read as applied alone.
    from rcl_interfaces.msg import ParameterEvent

    from orthowrist_ros.nodes.identifier_node import CONFIRM_S
    from orthowrist_ros.runtime.model_sync import MODEL_QOS

    ident = IdentifierNode(context=ros_context, start_worker=False)
    peers = {name: Node(name, context=ros_context) for name in ('motor_node', 'ik_node')}
    flat = PARAMS.to_flat()
    heavier = [3.0 * x for x in flat['terminal.inertia']]
    executor = make_executor(ros_context)
    executor.add_node(ident)
    pubs = {}
    for name, node in peers.items():
        executor.add_node(node)
        pubs[name] = node.create_publisher(ParameterEvent, 'model_parameters', MODEL_QOS)

    def publish(name, inertia):
        msg = ParameterEvent(node=f'/{name}')
        msg.new_parameters = [Parameter('terminal.inertia', value=inertia).to_parameter_msg(),
                              Parameter('terminal.mass', value=flat['terminal.mass'])
                              .to_parameter_msg()]
        pubs[name].publish(msg)
    try:
        publish('motor_node', flat['terminal.inertia'])  # refused: its values stay
        publish('ik_node', heavier)  # followed
        assert spin(executor, lambda: len(ident._peer_sets) == 2, 10.0)
        ident.decision_text = 'applied: a set'
        sent = {'terminal.inertia': heavier, 'terminal.mass': flat['terminal.mass']}
        ident.expect_followed(sent, 100.0)
        ident.check_followed(100.0 + 0.5 * CONFIRM_S)  # not due: peers may still follow
        assert ident.unfollowed == 0 and ident.decision_text == 'applied: a set'
        ident.check_followed(100.0 + CONFIRM_S)
        assert ident.unfollowed == 1
        assert ident.decision_text == ('applied: a set; not followed by /motor_node '
                                       '(terminal.inertia differ; its `motor_node: model` '
                                       'says why)')
        ident.check_followed(200.0)  # once per application
        assert ident.unfollowed == 1
        # Followed late (a deferred follow): nothing to report at the next application.
        publish('motor_node', heavier)
        assert spin(executor, lambda: ident._peer_sets['/motor_node']['terminal.inertia']
                    == heavier, 10.0)
        ident.expect_followed(sent, 300.0)
        ident.check_followed(300.0 + CONFIRM_S)
        assert ident.unfollowed == 1
        # A peer gone from the graph holds no model: forgotten, not reported.
        publish('motor_node', flat['terminal.inertia'])
        assert spin(executor, lambda: ident._peer_sets['/motor_node']['terminal.inertia']
                    != heavier, 10.0)
        executor.remove_node(peers['motor_node'])
        peers.pop('motor_node').destroy_node()
        assert spin(executor, lambda: '/motor_node' not in {
            f'{ns.rstrip("/")}/{n}' for n, ns in ident.get_node_names_and_namespaces()}, 10.0)
        ident.expect_followed(sent, 400.0)
        ident.check_followed(400.0 + CONFIRM_S)
        assert ident.unfollowed == 1 and '/motor_node' not in ident._peer_sets
    finally:
        executor.shutdown(timeout_sec=0.5)
        for node in peers.values():
            node.destroy_node()
        ident.destroy_node()
