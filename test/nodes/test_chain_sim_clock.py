"""The four chain nodes under use_sim_time on a /clock the test publishes: coarse, looping.

A peer publishes /clock at 100 Hz of wall time, 10 ms of sim time a step, as the player does
with `clock_frequency: 100`; trajectory_node runs at 1 kHz on it. The stream must stay gap-free
(no skipped tick, no controlled stop in the motor), and a /clock that loops back or a switch of
use_sim_time must re-anchor the set-points and the drives, not leave them stuck. A clock too
coarse to catch up on skips, counted and reported. In every case the wrist stays in the cone
(no safe stop) and the joint_states keep coming. Nothing is asserted on wall-clock time: every
bound is a count or a time of the sim clock.
"""

import itertools
import math
import os

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from helpers import latest_status
from orthowrist_ros.interface import ERROR, WARN
from orthowrist_ros.runtime.diagnostics import level_of
from orthowrist_ros.nodes.dynamics_node import DynamicsNode
from orthowrist_ros.nodes.ik_node import IkNode
from orthowrist_ros.nodes.motor_node import MotorNode
from orthowrist_ros.runtime.spin import make_executor
from orthowrist_ros.nodes.trajectory_node import TrajectoryNode

pytestmark = pytest.mark.ros

NS = 1_000_000_000
STEP_NS = 10_000_000  # one /clock step: 100 Hz
START_NS = 1000 * NS
_RUNS = itertools.count()


class _Chain:
    def __init__(self, ros_context, sim_time=True, step_ns=STEP_NS, **trajectory):
        self.ns = ns = f'/simclock_{os.getpid()}_{next(_RUNS)}'
        iso = {'context': ros_context, 'namespace': ns,
               'cli_args': ['--ros-args', '-r', f'/clock:={ns}/clock',
                            '-r', f'/diagnostics:={ns}/diagnostics']}
        sim = [Parameter('use_sim_time', value=sim_time)]
        # Timeouts of the sim clock's steps (10 ms) and more: the inputs live, not STALE.
        self.trajectory = TrajectoryNode(**iso, parameter_overrides=sim + [
            Parameter('diagnostics_rate', value=5.0)] + [
            Parameter(k, value=v) for k, v in trajectory.items()])
        self.ik = IkNode(**iso, parameter_overrides=sim)
        self.dynamics = DynamicsNode(**iso, parameter_overrides=sim)
        self.motor = MotorNode(**iso, parameter_overrides=sim)
        self.peer = Node('peer', **iso)
        self.clock_pub = self.peer.create_publisher(Clock, '/clock', 10)
        self.states, self.diagnostics = [], []
        qos = QoSProfile(depth=10000)
        self.peer.create_subscription(JointState, 'joint_states', self.states.append, qos)
        self.peer.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append,
                                      qos)
        self.nodes = [self.trajectory, self.ik, self.dynamics, self.motor, self.peer]
        self.executor = make_executor(ros_context)
        for node in self.nodes:
            self.executor.add_node(node)
        self.motor.trigger_configure()
        self.motor.trigger_activate()
        self.sim_ns = START_NS
        self.step_ns = step_ns
        self.clocking = False
        self.peer.create_timer(STEP_NS * 1e-9, self._tick)  # wall time (the peer's own clock)

    def _tick(self):
        if not self.clocking:
            return
        self.sim_ns += self.step_ns
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(self.sim_ns, NS)
        self.clock_pub.publish(msg)

    def run_until(self, spin, sim_ns, timeout=60.0):
        self.clocking = True
        ok = spin(self.executor, lambda: self.sim_ns >= sim_ns, timeout)
        self.clocking = False
        spin(self.executor, lambda: False, 0.05)
        return ok

    def status_name(self, name):
        # The status names carry the node's namespace (diagnostics.diagnostic_prefix).
        return f'{self.ns[1:]}/{name}'

    def stamps(self, after_ns=0):
        return [s.header.stamp.sec * NS + s.header.stamp.nanosec for s in self.states
                if s.header.stamp.sec * NS + s.header.stamp.nanosec > after_ns]

    def max_tilt(self):
        # The largest tilt of the tool in the joint_states [rad]: v = (s1 c3, s3, -c1 c3).
        return max(math.acos(max(-1.0, min(1.0, math.cos(s.position[0]) * math.cos(
            s.position[2])))) for s in self.states)

    def in_the_cone(self):
        # Every state inside workspace.max_tilt, and the motor's envelope never tripped.
        limit = self.trajectory.params['workspace.max_tilt']
        return self.max_tilt() <= limit and self.motor.safe_stop.trips == 0

    def destroy(self):
        self.executor.shutdown(timeout_sec=1.0)
        for node in self.nodes:
            node.destroy_node()


@pytest.fixture
def chain(ros_context, spin):
    made = []

    def make(**kwargs):
        c = _Chain(ros_context, **kwargs)
        made.append(c)
        clocked = 4 if kwargs.get('sim_time', True) else 0
        assert spin(c.executor, lambda: c.peer.count_subscribers(f'{c.ns}/clock') >= clocked
                    and c.ik.count_publishers('tool_setpoint') == 1
                    and c.motor.count_publishers('torque_commands') == 1, 10.0)
        return c
    yield make
    for c in made:
        c.destroy()


def _gaps(stamps):
    return [b - a for a, b in zip(stamps, stamps[1:])]


def test_a_100_hz_clock_gives_a_gap_free_stream_and_no_controlled_stop(chain, spin):
    # 10 ticks due at every /clock step, at most 5 sent: the backlog grew to max_backlog
    # and the stream skipped it (the motor's 'gap ... controlled stop').
    c = chain(trajectory='two', revolutions=2.0)
    assert c.run_until(spin, START_NS + 20 * STEP_NS)
    ok, message = c.trajectory.start()
    assert ok, message
    started = c.sim_ns
    assert c.run_until(spin, started + 25 * NS // 10)  # 2.5 s of sim time, moving
    assert c.trajectory.state == 'moving'
    assert c.trajectory.skipped_ticks == 0
    assert c.motor.stops == 0 and c.motor.mode == 'following', c.motor.mode
    stamps = c.stamps(started)
    # The joint_states keep coming, a set-point period apart (the command stamps).
    assert len(stamps) > 2000 and max(_gaps(stamps)) <= STEP_NS
    assert stamps[-1] >= c.sim_ns - 3 * STEP_NS
    assert c.in_the_cone()
    assert level_of(latest_status(c.diagnostics, c.status_name('trajectory_node: clock'))) == 0


def test_a_clock_too_coarse_to_catch_up_on_skips_counted_and_reported(chain, spin):
    # 60 ms of sim time a /clock step, 60 set-point periods: the stream skips to the last
    # tick due at each step, counted, the clock status WARN; the wrist stays in the cone and
    # the joint_states keep coming (a controlled stop of the motor may hold it between steps).
    coarse = 60 * STEP_NS // 10
    c = chain(trajectory='two', revolutions=2.0, step_ns=coarse)
    assert c.run_until(spin, START_NS + 20 * coarse)
    assert c.trajectory.start()[0]
    started = c.sim_ns
    assert c.run_until(spin, started + 2 * NS)
    assert c.trajectory.skipped_ticks > 0 and c.trajectory.stream.grid.coarse
    assert spin(c.executor, lambda: (lambda s: s is not None and level_of(s) == WARN
                                     and 'steps by 0.060 s' in s.message)(
        latest_status(c.diagnostics, c.status_name('trajectory_node: clock'))), 5.0)
    stamps = c.stamps(started)
    assert len(stamps) > 20 and stamps[-1] >= c.sim_ns - 3 * coarse
    assert c.motor.mode != 'safe_stop' and c.in_the_cone()


def test_a_clock_that_loops_back_re_anchors_the_stream_and_the_drives(chain, spin):
    # The player's /clock went back to the bag's start: the plan's time stuck until the
    # clock passed the old times and the motor's states, behind the last one, were never sent.
    c = chain(trajectory='two', revolutions=3.0)
    assert c.run_until(spin, START_NS + 20 * STEP_NS)
    assert c.trajectory.start()[0]
    assert c.run_until(spin, START_NS + 15 * NS // 10)
    plan_time, before = c.trajectory.plan_time, max(c.stamps())
    c.sim_ns = START_NS + 13 * STEP_NS  # the loop
    assert c.run_until(spin, START_NS + 13 * STEP_NS + NS)
    # The plan went on from where it was (a second of the new time line, less start-up).
    assert c.trajectory.plan_time > plan_time + 0.8
    assert c.trajectory.stream.grid.jumps == 1 and c.trajectory.skipped_ticks == 0
    # The joint_states came back on the new time line; the drives, put at rest where they
    # were, take the moving stream up again with a blend (no step onto it), no stop.
    after = [s for s in c.stamps() if s < before]
    assert len(after) > 800 and max(_gaps(after)) <= STEP_NS
    for _ in range(8):
        if c.motor.mode == 'following':
            break
        c.run_until(spin, c.sim_ns + NS // 2)
    assert c.motor.mode == 'following' and c.motor.stops == 0 and c.in_the_cone()
    assert c.motor.modes.takeups == 1  # the stream after the jump (the start is at rest)
    # Reported once, WARN, on /diagnostics.
    name = c.status_name('trajectory_node: clock')
    assert spin(c.executor, lambda: any(
        s.name == name and level_of(s) == WARN and 'back' in s.message
        for a in c.diagnostics for s in a.status), 5.0)
    c.run_until(spin, c.sim_ns + NS // 2)
    assert level_of(latest_status(c.diagnostics, c.status_name('trajectory_node: clock'))) == 0


def test_sim_time_switched_on_and_off_brings_the_joint_states_back(chain, spin):
    # After a switch of use_sim_time the motor's last state was on the other time line: every
    # state after it went unpublished (joint_states never came back).
    # 250 Hz: on the wall clock the one process must keep up with the stream by itself (on
    # the sim clock the /clock it publishes paces it).
    c = chain(sim_time=False, trajectory='two', revolutions=50.0, rate=250.0)
    assert c.trajectory.start()[0]
    assert spin(c.executor, lambda: len(c.states) > 100, 10.0)
    wall = max(c.stamps())
    switch = [Parameter('use_sim_time', value=True)]
    for node in (c.trajectory, c.ik, c.dynamics, c.motor):
        assert node.set_parameters(switch)[0].successful
    assert c.run_until(spin, START_NS + NS)
    on_sim = [s for s in c.stamps() if START_NS <= s <= c.sim_ns]
    assert len(on_sim) > 200 and max(_gaps(on_sim[1:])) <= STEP_NS
    assert c.motor.mode == 'following'
    n = len(c.states)
    switch = [Parameter('use_sim_time', value=False)]
    for node in (c.trajectory, c.ik, c.dynamics, c.motor):
        assert node.set_parameters(switch)[0].successful
    assert spin(c.executor, lambda: len([s for s in c.stamps() if s > wall]) > 200
                and c.motor.mode == 'following', 10.0)
    assert len(c.states) > n and c.motor.stops == 0 and c.in_the_cone()
    # Each switch a jump of trajectory_node's clock, re-anchored on (not a skip).
    assert c.trajectory.stream.grid.jumps >= 2 and c.trajectory.skipped_ticks == 0


def test_before_the_first_clock_a_start_is_refused_with_a_diagnostic(chain, spin):
    # Under sim time before any /clock the node clock stands at 0 and no timer runs: a start
    # answered success would stream nothing (a silent halt). It is refused, counted, and the
    # preflight status says why once the clock runs; then a start is accepted.
    c = chain(trajectory='two', revolutions=1.0)
    node = c.trajectory
    reason = 'sim time is on and no /clock has come yet: the node clock stands at 0'
    assert node.start() == (False, reason)
    assert node.go_to((0.0, 0.0, -1.0)) == (False, reason)
    assert node.rejected_requests == {'no_clock': 2} and node.state == 'idle'
    assert c.run_until(spin, START_NS + 50 * STEP_NS)
    status = latest_status(c.diagnostics, c.status_name('trajectory_node: preflight'))
    assert level_of(status) == ERROR and status.message == 'go_to refused: ' + reason
    assert node.published == 0
    assert node.start()[0] and node.rejected_requests == {'no_clock': 2}
    assert c.run_until(spin, c.sim_ns + NS // 2)
    assert node.state == 'moving' and len(c.stamps(START_NS)) > 400 and c.in_the_cone()


def test_an_autostart_under_sim_time_waits_for_the_clock(chain, spin):
    # The autostart at construction is not refused for want of a /clock: it starts at the
    # first tick once the clock runs, and the joint_states follow it.
    c = chain(trajectory='two', revolutions=1.0, autostart=True)
    node = c.trajectory
    spin(c.executor, lambda: False, 0.1)
    assert node.state == 'idle' and node.published == 0 and node.rejected_requests == {}
    assert c.run_until(spin, START_NS + NS)
    assert node.state == 'moving' and node.plan_time > 0.8
    stamps = c.stamps(START_NS)
    assert len(stamps) > 800 and max(_gaps(stamps)) <= STEP_NS
    assert c.motor.mode == 'following' and c.in_the_cone()
