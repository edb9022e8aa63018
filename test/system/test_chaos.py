"""Chaos: the running suite (four processes, Traj II at full speed) stalled, flooded, fed by a
second source, refused, killed, deactivated and mis-transitioned, while a monitor checks every
joint_states message: finite, inside the cone plus the command margin (the drive's own stops
and rejoins stay there), efforts within the peak torque, and no safe stop latched (the latch
is the last line, not the usual one). Bounded: about 40 s, every process ended."""

import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint, MultiDOFJointTrajectory

from builders import fill_setpoint, new_setpoint_message
from helpers import ROOT, ros_env
from orthowrist_ros.model.kinematics import actuator_tilt, ik_point
from orthowrist_ros.model.terminal_orientation import terminal_point
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.runtime.spin import COMMAND_QOS, make_executor

pytestmark = [pytest.mark.ros, pytest.mark.slow]
BIN = Path(sys.executable).parent
CONFIG = ROOT / 'config' / 'wrist.yaml'
WRIST = default_parameters()
CONE = WRIST.max_tilt + 0.05  # motor_node envelope.command_margin default
MAX_TORQUE = WRIST.actuators.max_torque
PARAMS = {
    'trajectory_node': ['trajectory:=two', 'speed:=1.0', 'revolutions:=200.0'],
    'motor_node': ['diagnostics_rate:=5.0'],
}
NAMES = ('motor_node', 'dynamics_node', 'ik_node', 'trajectory_node')


def _start(name, domain):
    cmd = [str(BIN / name), '--ros-args', '--params-file', str(CONFIG)]
    for p in PARAMS.get(name, ()):
        cmd += ['-p', p]
    return subprocess.Popen(cmd, env=dict(ros_env(domain), PYTHONUNBUFFERED='1'),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


class _Monitor(Node):
    """Checks every joint_states message against the envelope; keeps the violations."""

    def __init__(self, context):
        super().__init__('chaos_monitor', context=context)
        self.states = 0
        self.violations = []
        self.max_tilt = 0.0
        self.create_subscription(JointState, 'joint_states', self._check, COMMAND_QOS)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._diagnostics, 100)
        self.start = self.create_client(Trigger, '/trajectory_node/start')
        self.change = self.create_client(ChangeState, '/motor_node/change_state')
        self.dynamics = self.create_client(SetParameters, '/dynamics_node/set_parameters')
        self.pubs = {
            'torque_commands': self.create_publisher(JointState, 'torque_commands',
                                                     COMMAND_QOS),
            'joint_commands': self.create_publisher(JointTrajectory, 'joint_commands',
                                                    COMMAND_QOS),
            'tool_setpoint': self.create_publisher(MultiDOFJointTrajectory, 'tool_setpoint',
                                                   COMMAND_QOS),
            'tool_wrench': self.create_publisher(WrenchStamped, 'tool_wrench', COMMAND_QOS),
        }

    def _check(self, msg):
        self.states += 1
        values = (*msg.position, *msg.velocity, *msg.effort)
        if not all(math.isfinite(x) for x in values):
            self.violations.append(('non-finite', values))
            return
        tilt = actuator_tilt(msg.position[0], msg.position[1])
        self.max_tilt = max(self.max_tilt, tilt)
        if tilt > CONE:
            self.violations.append(('outside the cone', tuple(msg.position)))
        elif max(abs(x) for x in msg.effort) > MAX_TORQUE + 1e-9:
            self.violations.append(('beyond the peak torque', tuple(msg.effort)))

    def _diagnostics(self, msg):
        for s in msg.status:
            if 'safe stop latched' in s.message:
                self.violations.append(('safe stop', s.name, s.message))

    def second_source(self, ahead):
        # A valid set-point of another phase of the circle, stamped ahead of the clock.
        v = (math.sin(0.7) * math.cos(2.0), math.sin(0.7) * math.sin(2.0), -math.cos(0.7))
        msg = new_setpoint_message()
        fill_setpoint(msg, *terminal_point(*ik_point(v, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))),
                      v, WRIST.tool_length)
        msg.header.stamp.sec, msg.header.stamp.nanosec = self.stamp(ahead)
        self.pubs['tool_setpoint'].publish(msg)

    def refuse_joint_commands(self, refuse: bool):
        # A parameter change that makes dynamics_node refuse every moving command.
        p = ParameterMsg()
        p.name = 'max_joint_acceleration'
        p.value.type = ParameterType.PARAMETER_DOUBLE
        p.value.double_value = 1.0 if refuse else 1.0e4
        return self.dynamics.call_async(SetParameters.Request(parameters=[p]))

    def stamp(self, ahead=0.0):
        ns = self.get_clock().now().nanoseconds + int(ahead * 1e9)
        return divmod(ns, 1_000_000_000)

    def flood(self, k):
        # One round of bad input on every command topic, cycling through the attacks.
        sec, nsec = self.stamp([0.0, 1000.0, -30.0, 5.0][k % 4])
        tc = JointState()
        tc.header.stamp.sec, tc.header.stamp.nanosec = sec, nsec
        tc.header.frame_id = 'wrist_base'
        tc.name = ['actuator_1', 'actuator_2']
        q, qd, tau = [((0.0, 3.0), (0.0, 0.0), (0.0, 0.0)),
                      ((0.0, 0.0), (1.7e308, 0.0), (0.0, 0.0)),
                      ((math.nan, 0.0), (0.0, 0.0), (0.0, 0.0)),
                      ((0.1, 0.1), (0.0, 1e3), (1e298, 0.0))][k % 4]
        tc.position, tc.velocity, tc.effort = list(q), list(qd), list(tau)
        self.pubs['torque_commands'].publish(tc)
        jc = JointTrajectory()
        jc.header.stamp.sec, jc.header.stamp.nanosec = sec, nsec
        jc.header.frame_id = 'wrist_base'
        jc.joint_names = ['actuator_1', 'actuator_2', 'passive_3', 'passive_4']
        point = JointTrajectoryPoint()
        point.positions = [[0.0, 3.0, 0.0, 0.0], [math.nan] * 4, [0.0] * 4, [1.0] * 4][k % 4]
        point.velocities = [[0.0] * 4, [0.0] * 4, [1e308] * 4, [0.0] * 4][k % 4]
        point.accelerations = [0.0] * 4
        jc.points = [point]
        self.pubs['joint_commands'].publish(jc)
        w = WrenchStamped()
        w.header.stamp.sec, w.header.stamp.nanosec = self.stamp()
        w.header.frame_id = 'wrist_base'
        w.wrench.torque.x = [200.0, math.nan, 1e9, 80.0][k % 4]
        self.pubs['tool_wrench'].publish(w)


def test_chaos_keeps_the_wrist_inside_the_envelope(ros_context, domain_id, spin):
    monitor = _Monitor(ros_context)
    executor = make_executor(ros_context)
    executor.add_node(monitor)
    procs = {}
    attacks = []

    def alive():
        dead = {n: p.returncode for n, p in procs.items() if p.poll() is not None}
        assert not dead, f'processes ended: {dead}'
        return True

    def hold(seconds):
        spin(executor, lambda: not alive(), seconds)

    try:
        for name in NAMES:
            procs[name] = _start(name, domain_id)
        assert spin(executor, lambda: alive() and monitor.start.service_is_ready()
                    and monitor.change.service_is_ready()
                    and monitor.dynamics.service_is_ready()
                    and monitor.count_subscribers('torque_commands') >= 1
                    and monitor.count_publishers('joint_states') >= 1, 30.0)
        future = monitor.start.call_async(Trigger.Request())
        assert spin(executor, future.done, 10.0) and future.result().success
        assert spin(executor, lambda: alive() and monitor.states > 200, 20.0)

        # 1. Stall the drive while it follows (and later the source), 0.7 s each.
        for victim in ('motor_node', 'trajectory_node'):
            procs[victim].send_signal(signal.SIGSTOP)
            time.sleep(0.7)
            procs[victim].send_signal(signal.SIGCONT)
            attacks.append(f'SIGSTOP {victim} 0.7 s')
            hold(1.0)
        # 2. Flood every command topic with what no node may pass (~2000 messages).
        for k in range(700):
            monitor.flood(k)
            if k % 50 == 0:
                executor.spin_once(timeout_sec=0.0)
        attacks.append('flood: 700 rounds of torque_commands, joint_commands, tool_wrench')
        hold(1.0)
        # 3. Transitions the motor's lifecycle does not have in its state.
        for tid, label in ((Transition.TRANSITION_ACTIVATE, ''), (99, ''),
                           (Transition.TRANSITION_CONFIGURE, ''), (0, 'nosuch')):
            req = ChangeState.Request()
            req.transition.id, req.transition.label = tid, label
            future = monitor.change.call_async(req)
            assert spin(executor, future.done, 10.0), (tid, label)
            assert future.result().success is False
        attacks.append('4 invalid lifecycle transitions of motor_node')
        # 4. The set-point source stalls briefly (a stop at full speed, then the owed ticks).
        for _ in range(3):
            procs['trajectory_node'].send_signal(signal.SIGSTOP)
            time.sleep(0.2)
            procs['trajectory_node'].send_signal(signal.SIGCONT)
            hold(1.3)
        attacks.append('SIGSTOP trajectory_node 0.2 s, 3 times')
        # 5. A second source of valid set-points stamped 45 ms ahead, 10 Hz for 3 s.
        for _ in range(30):
            monitor.second_source(0.045)
            hold(0.1)
        attacks.append('a second tool_setpoint source 45 ms ahead, 30 set-points')
        hold(1.0)
        # 6. dynamics_node refuses every command for 0.3 s (a parameter change), twice.
        for _ in range(2):
            for refuse, wait in ((True, 0.3), (False, 1.5)):
                future = monitor.refuse_joint_commands(refuse)
                assert spin(executor, future.done, 10.0)
                assert future.result().results[0].successful, future.result()
                hold(wait)
        attacks.append('dynamics_node refusing for 0.3 s, twice')
        # 7. The drive deactivated for 1 s while the commands move on, then activated.
        for tid in (Transition.TRANSITION_DEACTIVATE, Transition.TRANSITION_ACTIVATE):
            req = ChangeState.Request()
            req.transition.id = tid
            future = monitor.change.call_async(req)
            assert spin(executor, future.done, 10.0) and future.result().success, tid
            hold(1.0)
        attacks.append('motor_node deactivated 1 s, activated')
        # 8. Kill the feed-forward node and start it again.
        victim = procs.pop('dynamics_node')
        victim.kill()
        victim.communicate(timeout=5.0)
        hold(0.5)
        procs['dynamics_node'] = _start('dynamics_node', domain_id)
        attacks.append('SIGKILL dynamics_node, restart')
        before = monitor.states
        assert spin(executor, lambda: alive() and monitor.states > before + 300, 30.0)
        print('attacks:', attacks, 'joint_states checked:', monitor.states,
              f'max tilt {math.degrees(monitor.max_tilt):.2f} deg')
        assert monitor.violations == [], monitor.violations[:5]
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGCONT)
                p.send_signal(signal.SIGINT)
        for p in procs.values():
            try:
                p.communicate(timeout=10.0)
            except subprocess.TimeoutExpired:
                p.kill()
                p.communicate(timeout=5.0)
        executor.remove_node(monitor)
        monitor.destroy_node()
