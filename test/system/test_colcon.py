"""colcon build into a temporary tree; start ik_node the way `ros2 run` resolves it."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helpers import install_env, ROOT

pytestmark = [pytest.mark.slow, pytest.mark.ros]
EXECUTABLES = ('trajectory_node', 'ik_node', 'dynamics_node', 'motor_node', 'recorder_node',
               'player_node', 'wrist_bringup', 'visualization_node', 'identifier_node',
               'orthowrist')


def test_colcon_install_tree_runs_ik_node(colcon_install, domain_id):
    prefix = colcon_install
    for exe in EXECUTABLES:
        assert (prefix / 'lib' / 'orthowrist_ros' / exe).is_file(), exe
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages'
            / 'orthowrist_ros').is_file()
    # The default URDF, as committed (test_urdf.py keeps it equal to the generator's output).
    assert ((prefix / 'share' / 'orthowrist_ros' / 'urdf' / 'wrist.urdf').read_text()
            == (ROOT / 'urdf' / 'wrist.urdf').read_text())
    for launch_file in ('wrist.launch.py', 'bringup.launch.py'):
        assert (prefix / 'share' / 'orthowrist_ros' / 'launch' / launch_file).is_file()
    # The Foxglove layout docs/interface.md ("Foxglove") points a user of the install to.
    assert ((prefix / 'share' / 'orthowrist_ros' / 'docs' / 'foxglove-layout.json').read_text()
            == (ROOT / 'docs' / 'foxglove-layout.json').read_text())

    env = install_env(domain_id, prefix)
    # Resolve as `ros2 run orthowrist_ros ik_node` does, in a fresh interpreter.
    resolve = subprocess.run(
        [sys.executable, '-c', 'from ament_index_python.packages import get_package_prefix;'
         "print(get_package_prefix('orthowrist_ros'))"],
        env=env, capture_output=True, text=True, timeout=60)
    assert resolve.returncode == 0, resolve.stderr
    exe = Path(resolve.stdout.strip()) / 'lib' / 'orthowrist_ros' / 'ik_node'
    assert exe.resolve() == (prefix / 'lib' / 'orthowrist_ros' / 'ik_node').resolve()

    proc = subprocess.Popen([str(exe)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        _answers(domain_id, proc)
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5.0)
    assert proc.returncode == 0, proc.stdout.read()[-2000:]


def _answers(domain_id, proc):
    """Publish set-points to the process until a joint command comes back."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

    from builders import fill_setpoint, new_setpoint_message
    from orthowrist_ros.model.kinematics import ik_point
    from orthowrist_ros.model.terminal_orientation import terminal_point
    from orthowrist_ros.runtime.spin import COMMAND_QOS, make_executor

    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        node = Node('colcon_probe', context=context)
        got = []
        node.create_subscription(JointTrajectory, 'joint_commands', got.append, COMMAND_QOS)
        pub = node.create_publisher(MultiDOFJointTrajectory, 'tool_setpoint', COMMAND_QOS)
        v = (0.3, 0.0, -0.9539392014169457)
        msg = new_setpoint_message()
        fill_setpoint(msg, *terminal_point(*ik_point(v, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))),
                      v, 0.15)
        ex = make_executor(context)
        ex.add_node(node)
        deadline = time.monotonic() + 30.0
        while not got and time.monotonic() < deadline and proc.poll() is None:
            msg.header.stamp = node.get_clock().now().to_msg()
            pub.publish(msg)
            end = time.monotonic() + 0.1
            while time.monotonic() < end and not got:
                ex.spin_once(timeout_sec=0.01)
        assert got, 'ik_node from the install tree did not answer'
        assert got[0].points[0].positions[0] == pytest.approx(0.30469265, abs=1e-6)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_package_xml_names_rosdep_keys_and_documents_the_pip_only_ones():
    import xml.etree.ElementTree as ET
    root = ROOT
    keys = [e.text for e in ET.parse(root / 'package.xml').getroot()
            if e.tag.endswith('depend')]
    # Keys without a rosdep rule (rosdistro rosdep/*.yaml): `rosdep install` fails on them.
    for key in ('python3-ruckig-pip', 'python3-mcap-pip', 'python3-mcap-ros2-support-pip',
                'python3-pydocstyle'):
        assert key not in keys, key
    readme = (root / 'README.md').read_text()
    requirements = (root / 'requirements.txt').read_text()
    for pip_only in ('ruckig', 'mcap', 'zstandard'):
        assert f'\n{pip_only}==' in requirements, pip_only
        assert not any(pip_only in k for k in keys if k != 'mcap-ros2-support'), pip_only
    assert 'ruckig, mcap and zstandard are **pip only**' in readme
