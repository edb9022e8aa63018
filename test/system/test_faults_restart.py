"""A node process killed (SIGKILL) and restarted mid-run, the executables as separate
processes: the others keep running and flag their inputs STALE, the pipeline resumes after
the restart, and the recorder process keeps everything it received in a readable bag."""

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from helpers import dump_stacks, ROOT, ros_env
from orthowrist_ros.bag.reader import BagReader
from orthowrist_ros.interface import ERROR, OK, STALE
from orthowrist_ros.runtime.diagnostics import level_of
from orthowrist_ros.runtime.spin import COMMAND_QOS, make_executor
from orthowrist_ros.model.drive_modes import FOLLOWING, MODE_TEXT

pytestmark = [pytest.mark.ros, pytest.mark.slow]
BIN = Path(sys.executable).parent
CONFIG = ROOT / 'config' / 'wrist.yaml'
TOPICS = ('tool_setpoint', 'joint_commands', 'torque_commands', 'joint_states')
# Per victim: the statuses that must go STALE while it is down (its downstream inputs).
DOWNSTREAM = {
    'ik_node': ('dynamics_node: joint_commands input', 'motor_node: torque_commands input'),
    'dynamics_node': ('motor_node: torque_commands input',),
}
PARAMS = {
    # Traj II at 0.3 m/s (2 rad/s peak actuator rate): the rejoin onto the moving commands
    # stays below max speed. Revolutions enough for the whole test.
    'trajectory_node': ['trajectory:=two', 'speed:=0.3', 'revolutions:=30.0',
                        'diagnostics_rate:=20.0'],
    'ik_node': ['diagnostics_rate:=20.0'],
    'dynamics_node': ['diagnostics_rate:=20.0'],
    # A stall of a process on a loaded machine is integrated through, not a time jump.
    'motor_node': ['diagnostics_rate:=20.0', 'max_step:=1.0'],
}


def _start(name, domain, extra=()):
    cmd = [str(BIN / name), '--ros-args', '--params-file', str(CONFIG)]
    for p in list(PARAMS.get(name, ())) + list(extra):
        cmd += ['-p', p]
    env = dict(ros_env(domain), PYTHONUNBUFFERED='1')
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)


def _stop(proc, timeout=10.0, interrupt=True):
    """SIGINT, then SIGKILL after `timeout` s; return the output.

    interrupt False: the SIGINT was sent already (one, not two, to a process shutting down).
    """
    if interrupt and proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate(timeout=5.0)
    return out or ''


def _stacks(procs) -> dict:
    # A failure's message: each process's stacks (SIGUSR1), then its output (it is ended).
    dump_stacks([p.pid for p in procs.values() if p.poll() is None])
    out = {}
    for name, proc in procs.items():
        try:
            out[name] = _stop(proc, 2.0)[-3000:]
        except (ValueError, OSError) as exc:  # its output already read (the victim)
            out[name] = repr(exc)
    return out


class _Probe(Node):
    """Counts the pipeline's topics and keeps the latest level of every status."""

    def __init__(self, context):
        super().__init__('fault_probe', context=context)
        self.counts = {t: 0 for t in TOPICS}
        self.levels = {}
        self.messages = {}
        types = (MultiDOFJointTrajectory, JointTrajectory, JointState, JointState)
        for topic, kind in zip(TOPICS, types):
            self.create_subscription(kind, topic, self._counter(topic), COMMAND_QOS)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._diagnostics, 100)
        self.start = self.create_client(Trigger, '/trajectory_node/start')

    def _counter(self, topic):
        def count(_):
            self.counts[topic] += 1
        return count

    def _diagnostics(self, msg):
        for s in msg.status:
            self.levels[s.name] = level_of(s)
            self.messages[s.name] = s.message


@pytest.mark.fresh_domain  # a /motor_node of an earlier test must not answer for the drive
@pytest.mark.parametrize('victim', ['ik_node', 'dynamics_node'])
def test_node_killed_and_restarted(ros_context, domain_id, spin, tmp_path, victim):
    probe = _Probe(ros_context)
    executor = make_executor(ros_context)
    executor.add_node(probe)
    procs = {}
    try:
        procs['recorder'] = _start('recorder_node', domain_id, [
            f'output_dir:={tmp_path}', 'output:=run.mcap', 'flush_interval:=0.2',
            'discovery_period:=0.1'])
        for name in ('motor_node', 'dynamics_node', 'ik_node', 'trajectory_node'):
            procs[name] = _start(name, domain_id)

        def alive():
            dead = {n: p.returncode for n, p in procs.items() if p.poll() is not None}
            assert not dead, f'processes ended: {dead}'
            return True
        assert spin(executor, lambda: alive() and probe.start.service_is_ready()
                    and probe.count_subscribers('torque_commands') >= 3  # motor, recorder, us
                    and probe.count_subscribers('tool_setpoint') >= 3, 30.0), _stacks(procs)
        # motor_node's drive_state (transient local) reaches trajectory_node a little after
        # the drive subscribes: a start before it is refused (cannot_follow); asked again.
        for _ in range(20):
            future = probe.start.call_async(Trigger.Request())
            assert spin(executor, future.done, 10.0)
            if future.result().success:
                break
            spin(executor, lambda: False, 0.25)
        assert future.result().success, future.result()
        following = MODE_TEXT[FOLLOWING]  # the status message of the mode
        assert spin(executor, lambda: alive() and probe.counts['torque_commands'] > 300
                    and probe.messages.get('motor_node: state') == following, 20.0), probe.levels

        procs[victim].kill()  # SIGKILL: no clean shutdown, no goodbye to the graph
        procs[victim].communicate(timeout=5.0)
        before = dict(probe.counts)
        downstream = DOWNSTREAM[victim]
        assert spin(executor, lambda: all(probe.levels.get(n) == STALE for n in downstream)
                    and probe.levels.get('motor_node: state') == ERROR, 10.0), {
                        n: probe.levels.get(n) for n in downstream + ('motor_node: state',)}
        # The others kept running: set-points still stream, the motor process still answers.
        during = dict(probe.counts)
        # (counts with a bounded wait, not rates: a loaded machine slows the processes down)
        assert spin(executor, lambda: probe.counts['tool_setpoint'] > during['tool_setpoint'] + 10
                    and probe.counts['joint_states'] > during['joint_states'] + 10,  # timer
                    10.0), (during, probe.counts)
        assert probe.counts['torque_commands'] - during['torque_commands'] <= 2
        assert all(p.poll() is None for n, p in procs.items() if n != victim)

        procs[victim] = _start(victim, domain_id)
        watched = downstream + ('motor_node: state',)
        assert spin(executor, lambda: all(probe.levels.get(n) == OK for n in watched), 30.0), (
            {n: (probe.levels.get(n), probe.messages.get(n)) for n in watched}, _stacks(procs))
        resumed = dict(probe.counts)
        assert spin(executor, lambda: probe.messages.get('motor_node: state') == following,
                    10.0)
        # The probe is one more subscriber the restarted node must discover; the motor may
        # have matched it first, so wait (bounded) rather than count over a fixed window.
        assert spin(executor, lambda: probe.counts['torque_commands']
                    > resumed['torque_commands'] + 10
                    and probe.counts['joint_states'] > resumed['joint_states'] + 10, 10.0), (
                        resumed, probe.counts, _stacks(procs))
        print(f'{victim} killed after {before} messages; resumed at {resumed}')
        # Back within the drive's ratings once following (a rejoin faster than the stream may
        # latch a speed WARN into the report that covers it; the next reports are OK).
        limits = ('motor_node: actuator_1 torque', 'motor_node: actuator_1 speed')
        assert spin(executor, lambda: all(probe.levels.get(n) == OK for n in limits), 5.0), {
            n: probe.levels.get(n) for n in limits}

        for name, proc in procs.items():  # the nodes end together, then the recorder
            if name != 'recorder' and proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        outputs = {n: _stop(p, interrupt=False) for n, p in procs.items() if n != 'recorder'}
        report = _stop(procs['recorder'])
        summary = json.loads(report.strip().splitlines()[-1])
        print('recorder:', {t: v for t, v in summary['topics'].items() if t.strip('/') in TOPICS})
        assert summary['error'] is None and summary['lost'] == 0
        for topic, t in summary['topics'].items():
            assert t['written'] == t['received'], topic
        for topic in TOPICS:  # before the kill alone there were more than 300 of each
            assert summary['topics'][f'/{topic}']['written'] > 300
        reader = BagReader(tmp_path / 'run.mcap', strict=True)
        in_bag = {}
        for m in reader.messages():
            in_bag[m.channel.topic] = in_bag.get(m.channel.topic, 0) + 1
        assert reader.complete and not reader.damage
        assert in_bag == {t: v['written'] for t, v in summary['topics'].items()
                          if v['written']}
        assert 'controlled stop' in outputs['motor_node']
        assert 'rejoining' in outputs['motor_node']
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
            try:
                p.communicate(timeout=5.0)
            except (subprocess.TimeoutExpired, ValueError):
                pass
        executor.remove_node(probe)
        probe.destroy_node()
