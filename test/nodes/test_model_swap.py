"""ModelSwap on dynamics_node: the new model built apart, the old one serving until the swap.

The build jobs are run by the test (the runner a list), so every step is in the test's order:
no cycle can meet a half-built model, whatever the timing.
"""

import numpy as np
import pytest
from rclpy.parameter import Parameter

from orthowrist_ros.interface import JointCommand
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.nodes import dynamics_node as dn
from orthowrist_ros.nodes.dynamics_node import DynamicsNode

pytestmark = pytest.mark.ros
PARAMS = default_parameters()


def _command(node, k=0):
    q, qd, qdd = kin.actuator_motion_point((0.3, -0.2), (2.0, 1.0), (30.0, -20.0))
    now = node.clock_seconds()
    sec, nsec = divmod(int((now + 1e-3 * k) * 1e9), 1_000_000_000)
    return JointCommand((sec, nsec), tuple(q), tuple(qd), tuple(qdd)), now + 1e-3 * k


def _torques(node, k):
    command, now = _command(node, k)
    return np.array(node.step(command, now).tau)


def _heavier(scale):
    # The terminal body's inertia scaled: a set the feed-forward's torques show.
    flat = PARAMS.to_flat()
    return [Parameter('terminal.inertia', value=[scale * x for x in flat['terminal.inertia']])]


@pytest.fixture
def node(ros_context):
    n = DynamicsNode(context=ros_context)
    jobs = []
    n.model_swap._runner = jobs.append  # the test runs each build when it chooses
    n.jobs = jobs
    yield n
    n.destroy_node()


def test_the_old_model_serves_until_the_new_one_is_built_and_swapped(node):
    before = _torques(node, 0)
    assert node.set_parameters_atomically(_heavier(1.5)).successful
    # Accepted (ros2 param get shows it), built apart: nothing of it serves yet.
    assert node.get_parameter('terminal.inertia').value[0] == pytest.approx(
        1.5 * PARAMS.to_flat()['terminal.inertia'][0])
    assert node.model_swap.pending and len(node.jobs) == 1
    np.testing.assert_array_equal(_torques(node, 1), before)
    node.jobs.pop(0)()  # built: still not in force until the executor installs it
    np.testing.assert_array_equal(_torques(node, 2), before)
    node.model_swap.swap_callback()
    assert not node.model_swap.pending and node.model_swap.swaps == 1
    after = _torques(node, 3)
    motion = kin.actuator_motion_point((0.3, -0.2), (2.0, 1.0), (30.0, -20.0))
    expected = dn.build_model(node.params.values).point.torques(*[tuple(x) for x in motion])
    np.testing.assert_allclose(after, expected, rtol=1e-12)
    assert np.abs(after - before).max() > 1e-3
    assert node.wrist_in_force.bodies[2].inertia[0, 0] == pytest.approx(
        1.5 * PARAMS.bodies[2].inertia[0, 0])


def test_a_newer_request_supersedes_one_still_building(node):
    assert node.set_parameters_atomically(_heavier(1.2)).successful
    assert node.set_parameters_atomically(_heavier(1.4)).successful
    first, second = node.jobs
    second()
    first()  # the older build ends last: never installed
    node.model_swap.swap_callback()
    assert node.model_swap.swaps == 1 and not node.model_swap.pending
    assert node.wrist_in_force.bodies[2].inertia[0, 0] == pytest.approx(
        1.4 * PARAMS.bodies[2].inertia[0, 0])


def test_a_failed_build_leaves_the_old_model_and_sets_its_parameters_back(node, monkeypatch):
    before = _torques(node, 0)
    old = list(node.get_parameter('terminal.inertia').value)

    def fails(values):
        raise dn.ConfigError('a build that cannot be made')
    monkeypatch.setattr(node.model_swap, '_build', fails)
    assert node.set_parameters_atomically(_heavier(1.5)).successful
    node.jobs.pop(0)()
    node.model_swap.swap_callback()
    swap = node.model_swap
    assert swap.failures == 1 and swap.swaps == 0 and 'cannot be made' in swap.last_failure
    np.testing.assert_array_equal(_torques(node, 1), before)
    # ros2 param get shows the model in force again (one atomic set back, whose own
    # rebuild of the values in force is requested like any).
    assert list(node.get_parameter('terminal.inertia').value) == old
    assert node.params.values['terminal.inertia'] == old


def test_the_executor_installs_a_build_the_thread_finished(ros_context, spin):
    # The default runner: the process's build thread; the executor's timer swaps it in.
    from orthowrist_ros.runtime.spin import make_executor
    n = DynamicsNode(context=ros_context)
    executor = make_executor(ros_context)
    executor.add_node(n)
    try:
        before = _torques(n, 0)
        assert n.set_parameters_atomically(_heavier(1.5)).successful
        assert spin(executor, lambda: not n.model_swap.pending, 10.0)
        assert n.model_swap.swaps == 1 and np.abs(_torques(n, 1) - before).max() > 1e-3
    finally:
        executor.remove_node(n)
        n.destroy_node()


@pytest.fixture
def motor(ros_context):
    from orthowrist_ros.nodes.motor_node import MotorNode
    n = MotorNode(context=ros_context)
    jobs = []
    n.model_swap._runner = jobs.append
    n.jobs = jobs
    n.trigger_configure()
    yield n
    n.destroy_node()


def _motor_point(node):
    return node.sim.point.inverse(0.3, -0.2, 1.0, 0.5, 10.0, -5.0)


def test_motor_node_swaps_the_drive_model_whole_and_carries_the_state_over(motor):
    point, plant = _motor_point(motor), motor.sim.plant.inverse(0.3, -0.2, 1.0, 0.5, 10.0, -5.0)
    old_sim = motor.sim
    assert motor.set_parameters_atomically(_heavier(1.5)).successful
    assert motor.model_swap.pending and len(motor.jobs) == 1
    motor.jobs.pop(0)()
    # Built, not in force: the running simulator (its model, its state) is the old one.
    assert motor.sim is old_sim and _motor_point(motor) == point
    old_sim.reset(old_sim.t + 0.25, (0.1, -0.05), (0.2, 0.0))  # the wrist moved meanwhile
    motor.model_swap.swap_callback()
    assert motor.sim is not old_sim and not motor.model_swap.pending
    assert _motor_point(motor) != point  # the drive believes the new model
    assert motor.sim.plant.inverse(0.3, -0.2, 1.0, 0.5, 10.0, -5.0) == plant  # the wrist stays
    # The state at the swap carried over, not the state when the build began.
    assert motor.sim.t == old_sim.t and motor.sim.true_position == old_sim.true_position
    assert motor.wrist.bodies[2].inertia[0, 0] == pytest.approx(
        1.5 * PARAMS.bodies[2].inertia[0, 0])


def test_a_drive_change_builds_off_the_executor_too_with_the_wrist_build_pending(motor):
    from orthowrist_ros.runtime.wrench_input import resistible_of

    old_sim = motor.sim
    assert motor.set_parameters_atomically(_heavier(1.5)).successful
    assert motor.model_swap.pending and len(motor.jobs) == 1
    # kp: a drive rebuild, off the executor as well (a gate's set changes the friction
    # compensation with the wrist), from every value: the new wrist's too.
    assert motor.set_parameters_atomically([Parameter('kp', value=300.0)]).successful
    assert motor.model_swap.pending and len(motor.jobs) == 2
    assert motor.sim is old_sim  # the old model serves until the build is installed
    motor.jobs.pop(0)()  # the wrist's build ends: superseded, never installed
    motor.model_swap.swap_callback()
    assert motor.sim is old_sim and motor.model_swap.pending
    motor.jobs.pop(0)()
    motor.model_swap.swap_callback()
    assert not motor.model_swap.pending and motor.model_swap.swaps == 1
    assert motor.sim is not old_sim and motor.sim.drive.gains.kp == 300.0
    assert motor.wrist.bodies[2].inertia[0, 0] == pytest.approx(
        1.5 * PARAMS.bodies[2].inertia[0, 0])
    # the moment the new wrist's drives resist, built with it
    assert motor.wrench.resistible == resistible_of(motor.wrist)


def test_a_failed_drive_build_sets_the_drive_parameter_back(motor):
    # Not only the wrist's: the drive's values in force are what a failure sets back, so
    # `ros2 param get` never shows a gain the drive does not run with.
    old_sim, kp = motor.sim, motor.params.values['kp']

    def refused(*_):
        raise ValueError('no drive of these values')
    motor.model_swap._build = refused
    assert motor.set_parameters_atomically([Parameter('kp', value=kp + 50.0)]).successful
    motor.jobs.pop(0)()
    motor.model_swap.swap_callback()
    assert motor.sim is old_sim and motor.model_swap.failures == 1
    assert motor.params.values['kp'] == kp and motor.get_parameter('kp').value == kp


def test_a_drive_change_alone_builds_no_resistible_moment(motor):
    resistible = motor.wrench.resistible
    assert motor.set_parameters_atomically([Parameter('kd', value=3.0)]).successful
    motor.jobs.pop(0)()
    motor.model_swap.swap_callback()
    assert motor.sim.drive.gains.kd == 3.0 and motor.wrench.resistible is resistible


def test_a_wrist_build_pending_at_cleanup_is_dropped_and_configure_builds_the_new_values(
        motor):
    # A set while active, the lifecycle cleaned up before the build is installed: the
    # unconfigured node gets no simulator from it (sim None before configure), and the next
    # configure builds from the values, the new wrist among them.
    assert motor.trigger_activate() is not None
    assert motor.set_parameters_atomically(_heavier(1.5)).successful
    motor.trigger_deactivate()
    motor.trigger_cleanup()
    motor.jobs.pop(0)()
    motor.model_swap.swap_callback()
    assert motor.sim is None and motor.mode == 'inactive' and not motor.model_swap.pending
    assert motor.model_swap.swaps == 0
    motor.trigger_configure()
    assert motor.wrist.bodies[2].inertia[0, 0] == pytest.approx(
        1.5 * PARAMS.bodies[2].inertia[0, 0])
    assert motor.model_swap.swaps == 0  # configure's own build, on the executor


class _Slack:
    """A chain's slack as ModelSwap sees it: jobs wait until the test runs the slot."""

    max_wait_ns = 50_000_000

    def __init__(self):
        self.jobs = []

    def clock_ns(self):
        return 0  # no time passes: the slot comes before the slack's wait is over

    def submit(self, job, on_fault):
        self.jobs.append((job, on_fault))

    def slot(self):
        jobs, self.jobs = self.jobs, []
        for job, on_fault in jobs:
            try:
                job()
            except Exception as exc:
                on_fault(exc)


def test_a_step_of_the_chain_installs_in_the_slot_once_however_often_the_timer_looks(node):
    before = _torques(node, 0)
    node.cycle_slack = slack = _Slack()
    assert node.set_parameters_atomically(_heavier(1.5)).successful
    node.model_swap.swap_callback()  # nothing built yet: nothing to hand the slot
    assert slack.jobs == [] and node.model_swap.pending
    node.jobs.pop(0)()
    for _ in range(3):  # the timer looks again before the slot comes
        node.model_swap.swap_callback()
    assert len(slack.jobs) == 1
    np.testing.assert_array_equal(_torques(node, 1), before)  # not between the timer's looks
    slack.slot()
    assert not node.model_swap.pending and node.model_swap.swaps == 1
    assert np.abs(_torques(node, 2) - before).max() > 1e-3


def test_an_install_that_raises_is_a_failure_the_model_in_force_built_again(node, monkeypatch):
    before = _torques(node, 0)
    old = list(node.get_parameter('terminal.inertia').value)
    node.cycle_slack = slack = _Slack()
    swap = node.model_swap
    real = swap._install
    calls = []

    def raises_once(model):
        calls.append(model)
        if len(calls) == 1:
            node.point = None  # half installed, then it raises
            raise RuntimeError('an install that cannot be made')
        real(model)
    monkeypatch.setattr(swap, '_install', raises_once)
    faults = node.faults
    assert node.set_parameters_atomically(_heavier(1.5)).successful
    node.jobs.pop(0)()
    swap.swap_callback()
    slack.slot()
    assert node.faults == faults + 1 and swap.failures == 1
    assert 'not installed' in swap.last_failure and 'cannot be made' in swap.last_failure
    # The parameters set back; their model (the one in force before) built and installed.
    assert list(node.get_parameter('terminal.inertia').value) == old
    assert swap.pending and len(node.jobs) == 1
    node.jobs.pop(0)()
    swap.swap_callback()
    slack.slot()
    assert not swap.pending and swap.swaps == 1 and len(calls) == 2
    np.testing.assert_array_equal(_torques(node, 1), before)


def test_visualization_builds_its_markers_urdf_and_tf_tree_apart_and_installs_them_whole(
        ros_context):
    from orthowrist_ros.nodes.visualization_node import (
        build_visual, TFMessage, VisualizationNode)

    node = VisualizationNode(context=ros_context)
    jobs = []
    node.model_swap._runner = jobs.append
    sent = []
    node._description_pub.publish = sent.append  # what the install publishes
    try:
        builder, tree = node.builder, getattr(node, 'tf_tree', None)  # (tf2_msgs: ros-tools)
        assert node.set_parameters([Parameter('tool.length', value=0.2)])[0].successful
        assert node.model_swap.pending and len(jobs) == 1
        assert node.builder is builder and node.wrist.tool_length == 0.15
        assert getattr(node, 'tf_tree', None) is tree
        jobs.pop(0)()
        assert node.builder is builder and sent == []  # built, not yet in force
        node.model_swap.swap_callback()
        assert not node.model_swap.pending and node.wrist.tool_length == 0.2
        assert node.builder is not builder
        assert TFMessage is None or node.tf_tree is not tree
        assert len(sent) == 1 and '<origin xyz="0.0 0.0 -0.2"' in sent[0].data
        # The same as built on the executor (the second method: build_visual of the values).
        fresh = build_visual(dict(node.params.values), node.get_fully_qualified_name())
        assert sent[0].data == fresh.description
        if TFMessage is not None:
            assert node.tf_tree.moving_values((0.3, -0.2, 0.1, 0.05)) == \
                fresh.tf[0].moving_values((0.3, -0.2, 0.1, 0.05))
    finally:
        node.destroy_node()


@pytest.mark.parametrize('stall', ['stopped', 'late'])
def test_an_install_handed_to_a_slot_that_does_not_come_is_made_once_the_slack_waited(
        node, stall):
    # The chain's real slack on a clock of the test's: a cycle ended, the install is handed
    # to the next slot, and then the chain stops cycling (a paused /clock) or cycles late
    # in its period (a loaded core), so that no slot runs a job. The install must not wait
    # for slots that do not come (as a diagnostics publication does not).
    from orthowrist_ros.runtime.cycle_slack import CycleSlack
    now = [1_000_000_000]
    slack = CycleSlack(max_wait_ns=50_000_000, clock_ns=lambda: now[0])
    slack.after_cycle()
    slack._tick_ns = 1_000_000  # the slots' tick period, as the chain's first cycle sets it
    node.cycle_slack = slack
    before = _torques(node, 0)
    assert node.set_parameters_atomically(_heavier(1.5)).successful
    node.jobs.pop(0)()
    node.model_swap.swap_callback()
    assert node.model_swap.pending  # waits for a slot
    for _ in range(100):  # the timer's looks, 2 ms apart, over 200 ms
        now[0] += 2_000_000
        if stall == 'late':
            slack.after_cycle()  # cycles, but each slot comes too long after one
            now[0] += 600_000
            slack.slot()
        node.model_swap.swap_callback()
    assert not node.model_swap.pending and node.model_swap.swaps == 1
    assert np.abs(_torques(node, 1) - before).max() > 1e-3
