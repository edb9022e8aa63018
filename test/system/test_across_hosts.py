"""The pipeline across two hosts: trajectory and IK in one network namespace, dynamics and
motor in another, joined by a veth pair; a probe on the second host sees torque commands and
joint states derived from the first host's set-points (matched by stamp)."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import ROOT, ros_env

pytestmark = [pytest.mark.ros, pytest.mark.slow]
BIN = Path(sys.executable).parent
CONFIG = ROOT / 'config' / 'wrist.yaml'
ADDRESSES = ('10.231.7.1', '10.231.7.2')

PROBE = r'''
import json, sys, time
import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory
from orthowrist_ros.runtime.spin import COMMAND_QOS

rclpy.init()
node = Node('host_b_probe')
seen = {'tool_setpoint': set(), 'torque_commands': set(), 'joint_states': set()}

def keep(topic):
    return lambda m: seen[topic].add(m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec)
node.create_subscription(MultiDOFJointTrajectory, 'tool_setpoint', keep('tool_setpoint'),
                         COMMAND_QOS)
node.create_subscription(JointState, 'torque_commands', keep('torque_commands'), COMMAND_QOS)
node.create_subscription(JointState, 'joint_states', keep('joint_states'), COMMAND_QOS)
deadline = time.monotonic() + float(sys.argv[1])
while time.monotonic() < deadline:
    rclpy.spin_once(node, timeout_sec=0.01)
    if len(seen['torque_commands'] & seen['tool_setpoint']) >= 500 and \
            len(seen['joint_states'] & seen['tool_setpoint']) >= 500:
        break
sp = seen['tool_setpoint']
print(json.dumps({'setpoints': len(sp), 'torque_commands': len(seen['torque_commands']),
                  'joint_states': len(seen['joint_states']),
                  'torque_from_setpoints': len(seen['torque_commands'] & sp),
                  'states_from_setpoints': len(seen['joint_states'] & sp),
                  'publishers': {t: node.count_publishers(t) for t in seen}}), flush=True)
'''


def _ip(*args):
    return subprocess.run(['ip', *args], capture_output=True, text=True, timeout=10.0)


@pytest.fixture
def two_hosts():
    """Two network namespaces joined by a veth pair; removed afterwards, also on failure."""
    if os.geteuid() != 0:
        pytest.skip('network namespaces need root (ip netns add)')
    if shutil.which('ip') is None:
        pytest.skip('no `ip` command (iproute2) to create network namespaces')
    tag = f'{os.getpid() % 100000}'
    spaces = (f'owA{tag}', f'owB{tag}')
    veth = (f'owa{tag}', f'owb{tag}')
    made = []
    try:
        for ns in spaces:
            r = _ip('netns', 'add', ns)
            if r.returncode != 0:
                if 'Operation not permitted' in r.stderr or 'EPERM' in r.stderr:
                    pytest.skip(f'cannot create a network namespace: {r.stderr.strip()}')
                raise RuntimeError(f'ip netns add {ns}: {r.stderr.strip()}')
            made.append(ns)
        steps = [('link', 'add', veth[0], 'type', 'veth', 'peer', 'name', veth[1])]
        for ns, dev, addr in zip(spaces, veth, ADDRESSES):
            steps += [('link', 'set', dev, 'netns', ns),
                      ('-n', ns, 'addr', 'add', f'{addr}/24', 'dev', dev),
                      ('-n', ns, 'link', 'set', dev, 'up'),
                      ('-n', ns, 'link', 'set', 'lo', 'up')]
        for step in steps:
            r = _ip(*step)
            if r.returncode != 0:
                if 'Operation not permitted' in r.stderr:
                    pytest.skip(f'cannot set up the veth pair: {r.stderr.strip()}')
                raise RuntimeError(f'ip {" ".join(step)}: {r.stderr.strip()}')
        yield spaces
    finally:
        for ns in made:  # deleting a namespace deletes its veth end, and the pair with it
            _ip('netns', 'del', ns)
        leftover = _ip('link', 'show', veth[0])
        if leftover.returncode == 0:
            _ip('link', 'del', veth[0])


def _host_env(domain, peer):
    env = dict(ros_env(domain), PYTHONUNBUFFERED='1')
    # Discovery beyond loopback only towards the other host's address.
    env['ROS_STATIC_PEERS'] = peer
    # The namespaces share /dev/shm: without this Fast DDS could carry the data through shared
    # memory and only discovery would cross the veth link. UDPv4 only makes it a network test.
    env['FASTDDS_BUILTIN_TRANSPORTS'] = 'UDPv4'
    return env


def _node(ns, env, name, *params):
    cmd = ['ip', 'netns', 'exec', ns, str(BIN / name), '--ros-args', '--params-file',
           str(CONFIG)]
    for p in params:
        cmd += ['-p', p]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)


def test_pipeline_across_two_hosts(two_hosts, domain_id, tmp_path):
    host_a, host_b = two_hosts
    env_a = _host_env(domain_id, ADDRESSES[1])
    env_b = _host_env(domain_id, ADDRESSES[0])
    probe_script = tmp_path / 'probe.py'
    probe_script.write_text(PROBE)
    procs = []
    try:
        procs.append(_node(host_b, env_b, 'motor_node'))
        procs.append(_node(host_b, env_b, 'dynamics_node'))
        procs.append(_node(host_a, env_a, 'ik_node'))
        # Autostart: set-points stream from the start; they reach host B once discovered.
        procs.append(_node(host_a, env_a, 'trajectory_node', 'trajectory:=two', 'speed:=0.3',
                           'revolutions:=20.0', 'autostart:=true'))
        probe = subprocess.run(['ip', 'netns', 'exec', host_b, sys.executable,
                                str(probe_script), '40'], env=env_b, capture_output=True,
                               text=True, timeout=60.0)
        assert probe.returncode == 0, probe.stderr[-3000:]
        result = json.loads(probe.stdout.strip().splitlines()[-1])
        print('probe on host B:', result)
        # The set-points come from host A (no trajectory or IK node on B) ...
        assert result['publishers']['tool_setpoint'] == 1
        # ... and the commands and states of host B derive from them, stamp by stamp.
        assert result['torque_from_setpoints'] >= 500
        assert result['states_from_setpoints'] >= 500
        assert all(p.poll() is None for p in procs), [p.args for p in procs if p.poll()]
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()  # SIGTERM: the node executables shut down cleanly on it
        for p in procs:
            try:
                p.communicate(timeout=10.0)
            except subprocess.TimeoutExpired:
                p.kill()
                p.communicate(timeout=5.0)
