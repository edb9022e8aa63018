"""The real ROS 2 tools against the colcon build: ros2 launch, param, service, lifecycle, topic.

As a user runs them: `ros2 launch orthowrist_ros wrist.launch.py` under a namespace, then
`ros2 service call` start / pause, `ros2 param set` good and bad values, `ros2 lifecycle set`
motor_node deactivate / activate (the pipeline recovers), `ros2 topic hz` of joint_states, and
Ctrl-C (SIGINT to the process group, as a terminal sends it) ends every process cleanly; the
same for bringup.launch.py. The tools come from a Jazzy install or from `make ros-tools`
(../shared/vendor/install-ros-tools.sh into .venv); without them the tests skip and say so,
or fail where $ORTHOWRIST_REQUIRE_ROS_TOOLS is 1 (.ci/run). Every process is bounded in
time: SIGINT, then SIGKILL.
"""

import importlib.util
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helpers import dump_stacks, install_env, pids_running, ROOT

pytestmark = [pytest.mark.slow, pytest.mark.ros]

# No daemon (it would outlive the test); a fresh process waits this long for discovery, and
# _tool asks again when it still says 'Node not found' (the default 0.5 s missed the nodes on
# a loaded machine).
FRESH = ('--no-daemon', '--spin-time', '1.5')
# `ros2 param` waits for the node by name itself (--timeout, polling the graph) and then for
# its parameter services, each a wait until found: the spin time (spent twice, in two fresh
# participants) needs to be no longer than a first look.
PARAM = ('--no-daemon', '--spin-time', '0.2', '--timeout', '10')
MAX_SPIN_TIME = 10.0  # [s] the longest discovery a retried call waits (_tool)
RATE = 200.0  # [Hz] set-points and the motor's own ticks in the launch test
PIPELINE = ('trajectory_node', 'ik_node', 'dynamics_node', 'motor_node', 'visualization_node',
            'recorder_node')


def _ros2() -> str:
    beside = Path(sys.executable).parent / 'ros2'
    if beside.is_file() and all(importlib.util.find_spec(m) for m in ('launch_ros', 'ros2cli')):
        return str(beside)
    found = shutil.which('ros2')
    if found:
        return found
    reason = ('no ros2 command-line tools (ros2cli, launch_ros): install them with '
              '`make ros-tools` (../shared/vendor/install-ros-tools.sh .venv) or source a '
              'ROS 2 Jazzy install')
    if os.environ.get('ORTHOWRIST_REQUIRE_ROS_TOOLS') == '1':  # .ci/run: they must run
        pytest.fail(reason)
    pytest.skip(reason)


def _stop(proc: subprocess.Popen, timeout: float = 20.0) -> None:
    # SIGINT to the whole group (what Ctrl-C does), then SIGKILL.
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10.0)
    except ProcessLookupError:
        proc.wait(timeout=10.0)


def _tool(env, *args, timeout: float = 45.0, attempts: int = 5) -> str:
    """Run `ros2 ARGS...` to its end (bounded); return stdout + stderr.

    A call that did not discover its node yet ('Node not found', or `ros2 param`'s 'Wait for
    service timed out') runs again, `attempts` times, 1.5 s apart, each time with twice the
    `--spin-time` (at most MAX_SPIN_TIME s): a fresh
    participant of a loaded host may need more than 1.5 s to discover the launched nodes'
    services (CI once saw three misses in a row; a clean-clone CI run here, five in a row of
    `ros2 lifecycle get` right after a `lifecycle set` that found the node).
    """
    args = list(args)
    for attempt in range(attempts):
        if attempt:
            time.sleep(1.5)
            if '--spin-time' in args:
                k = args.index('--spin-time') + 1
                args[k] = f'{min(MAX_SPIN_TIME, 2.0 * float(args[k])):g}'
        out = _tool_once(env, *args, timeout=timeout)
        if not out.startswith(('Node not found', 'Wait for service timed out')):
            break
    return out


def _tool_once(env, *args, timeout: float) -> str:
    start = time.monotonic()
    proc = subprocess.Popen([_ros2(), *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        _stop(proc, 5.0)
        out, _ = proc.communicate()
        pytest.fail(f'ros2 {" ".join(args)} did not end in {timeout} s:\n{out[-2000:]}')
    print(f'ros2 {" ".join(args)}: {time.monotonic() - start:.1f} s', file=sys.stderr)
    return out


class Probe:
    """A node of the test that watches the launched pipeline's topics (typed messages)."""

    def __init__(self, domain_id: int, namespace: str) -> None:
        """Subscribe to NAMESPACE/joint_states, torque_commands and /diagnostics.

        And to what visualization_node publishes: robot_description, wrist_markers, /tf.
        """
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.context import Context
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String
        from tf2_msgs.msg import TFMessage
        from visualization_msgs.msg import MarkerArray

        from orthowrist_ros.runtime.spin import COMMAND_QOS, make_executor
        from orthowrist_ros.nodes.visualization_node import DESCRIPTION_QOS, TF_QOS

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node('tools_probe', namespace=namespace, context=self.context)
        self.states, self.torques, self.diagnostics = [], [], []
        self.node.create_subscription(JointState, 'joint_states', self.states.append,
                                      COMMAND_QOS)
        self.node.create_subscription(JointState, 'torque_commands', self.torques.append,
                                      COMMAND_QOS)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics.append,
                                      100)
        self.descriptions, self.markers, self.tf = [], [], []
        self.node.create_subscription(String, 'robot_description', self.descriptions.append,
                                      DESCRIPTION_QOS)
        self.node.create_subscription(MarkerArray, 'wrist_markers', self.markers.append, 10)
        self.node.create_subscription(TFMessage, '/tf', self.tf.append, TF_QOS)
        self.executor = make_executor(self.context)
        self.executor.add_node(self.node)

    def spin_until(self, condition, timeout: float, proc: subprocess.Popen) -> bool:
        """Spin until condition() holds, `timeout` s pass or the launch ends."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and proc.poll() is None:
            if condition():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return condition()

    def spin_for(self, seconds: float) -> None:
        """Take what arrives for `seconds` s (so the lists hold the present)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        """Destroy the node and shut the context down."""
        import rclpy
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _launch(env, tmp_path: Path, launch_file: str, *args: str) -> subprocess.Popen:
    log = open(tmp_path / f'{launch_file}.log', 'w')
    try:
        return subprocess.Popen([_ros2(), 'launch', 'orthowrist_ros', launch_file, *args],
                                env=env, cwd=tmp_path, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True)
    finally:
        log.close()


def _log(tmp_path: Path, launch_file: str) -> str:
    return (tmp_path / f'{launch_file}.log').read_text(errors='replace')


def _stuck(tmp_path: Path, launch_file: str, prefix: Path) -> str:
    # A failure's message: the launched nodes' stacks (SIGUSR1; launch logs their stderr),
    # then the log's end.
    dump_stacks(pids_running(str(prefix / 'lib' / 'orthowrist_ros')))
    return _log(tmp_path, launch_file)[-6000:]


def test_wrist_launch_and_the_ros2_tools(colcon_install, domain_id, tmp_path):
    _ros2()
    env = install_env(domain_id, colcon_install)
    # A long Traj II that waits for ~/start, so the services meet it moving; at 200 Hz, so
    # that five processes leave the tools some CPU (at 1 kHz each call took 5 - 15 s on a
    # loaded 2-CPU VM).
    params = tmp_path / 'test.yaml'
    params.write_text('/**/trajectory_node:\n  ros__parameters:\n'
                      f'    revolutions: 100.0\n    rate: {RATE}\n'
                      f'/**/motor_node:\n  ros__parameters:\n    rate: {RATE}\n')
    proc = _launch(env, tmp_path, 'wrist.launch.py', 'namespace:=left', 'autostart:=false',
                   f'extra_params_file:={params}', f'bag_dir:={tmp_path / "bags"}')
    probe = None
    try:
        probe = Probe(domain_id, '/left')
        # motor_node holds (joint_states of its own timer) until commands come.
        assert probe.spin_until(lambda: len(probe.states) > 10, 60.0, proc), \
            _stuck(tmp_path, 'wrist.launch.py', colcon_install)
        assert not probe.torques, 'commands before ~/start'
        # visualization_node: the URDF (transient local), the markers and /tf of the states.
        assert probe.spin_until(lambda: probe.descriptions and probe.markers and probe.tf,
                                30.0, proc), _stuck(tmp_path, 'wrist.launch.py', colcon_install)
        assert probe.descriptions[0].data.startswith('<?xml')
        assert [t.child_frame_id for t in probe.tf[-1].transforms] == [
            'proximal_1', 'terminal', 'proximal_2', 'distal']

        out = _tool(env, 'service', 'call', '/left/trajectory_node/start',
                    'std_srvs/srv/Trigger')
        assert 'success=True' in out, out
        assert probe.spin_until(lambda: len(probe.torques) > 50, 30.0, proc), \
            'no commands: ' + _stuck(tmp_path, 'wrist.launch.py', colcon_install)
        out = _tool(env, 'service', 'call', '/left/trajectory_node/pause',
                    'std_srvs/srv/SetBool', '{data: true}')
        assert 'success=True' in out and 'pausing' in out, out
        out = _tool(env, 'service', 'call', '/left/trajectory_node/pause',
                    'std_srvs/srv/SetBool', '{data: false}')
        assert 'success=True' in out and 'resuming' in out, out

        # Parameters: a good value is taken, a bad one refused with the reason, the old kept.
        out = _tool(env, 'param', 'set', *PARAM, '/left/ik_node', 'input_timeout', '0.2')
        assert 'Set parameter successful' in out, out
        out = _tool(env, 'param', 'set', *PARAM, '/left/ik_node', 'input_timeout',
                    '100.0')
        assert 'Setting parameter failed' in out and 'input_timeout' in out, out
        out = _tool(env, 'param', 'get', *PARAM, '/left/ik_node', 'input_timeout')
        assert 'Double value is: 0.2' in out, out
        # A model parameter set on one process is followed by its peers (runtime/model_sync).
        out = _tool(env, 'param', 'set', *PARAM, '/left/visualization_node', 'tool.length',
                    '0.25')
        assert 'Set parameter successful' in out, out
        out = _tool(env, 'param', 'get', *PARAM, '/left/dynamics_node', 'tool.length')
        assert 'Double value is: 0.25' in out, out

        # Lifecycle: deactivate, then activate; the motor follows the commands again.
        out = _tool(env, 'lifecycle', 'set', *FRESH,
                    '/left/motor_node', 'deactivate')
        assert 'Transitioning successful' in out, out
        out = _tool(env, 'lifecycle', 'get', *FRESH,
                    '/left/motor_node')
        assert out.startswith('inactive'), out
        out = _tool(env, 'lifecycle', 'set', *FRESH,
                    '/left/motor_node', 'activate')
        assert 'Transitioning successful' in out, out
        probe.states.clear()
        probe.torques.clear()

        def following() -> bool:
            # joint_states carry the stamps of the torque commands they answer
            commanded = {_stamp(m) for m in probe.torques}
            return sum(_stamp(m) in commanded for m in probe.states) > 50
        assert probe.spin_until(following, 30.0, proc), (
            len(probe.states), len(probe.torques), _stuck(tmp_path, 'wrist.launch.py',
                                                          colcon_install))

        # ros2 topic hz: it prints its average rate (once a second, when it has found the
        # topic) until stopped.
        hz_log = tmp_path / 'hz.log'
        with open(hz_log, 'w') as out:
            hz = subprocess.Popen([_ros2(), 'topic', 'hz', '/left/joint_states', '--window',
                                   '200'], env=env, stdout=out, stderr=subprocess.STDOUT,
                                  start_new_session=True)
        try:
            deadline = time.monotonic() + 40.0
            while time.monotonic() < deadline and hz.poll() is None \
                    and len(re.findall('average rate', hz_log.read_text())) < 3:
                probe.spin_for(0.5)  # keep the probe's queue drained meanwhile
        finally:
            _stop(hz, 10.0)
        text = hz_log.read_text()
        rates = [float(x) for x in re.findall(r'average rate: ([0-9.]+)', text)]
        assert rates, text[-2000:]
        # RATE sent (the motor answers each command, its timer is off meanwhile); a loaded
        # machine delays some, but the rate is that one, not the 1 Hz of diagnostics.
        assert 0.5 * RATE < max(rates) < 1.5 * RATE, rates
    finally:
        if probe is not None:
            probe.close()
        _stop(proc, 30.0)
    log = _log(tmp_path, 'wrist.launch.py')
    assert proc.returncode == 0, log[-3000:]
    for name in PIPELINE:
        assert re.search(rf'\[{name}-\d+\]: process has finished cleanly', log), \
            (name, log[-3000:])
    assert 'process has died' not in log and 'Traceback' not in log, log[-3000:]
    # The launch counts its own tool_setpoint subscribers (ik_node, the recorder).
    assert 'tool_setpoint subscriptions' not in log, log[-3000:]
    assert list((tmp_path / 'bags').glob('*.mcap')), 'the recorder wrote no bag'


def test_bringup_launch(colcon_install, domain_id, tmp_path):
    _ros2()
    env = install_env(domain_id, colcon_install)
    proc = _launch(env, tmp_path, 'bringup.launch.py', 'namespace:=right', 'record:=false')
    probe = None
    try:
        probe = Probe(domain_id, '/right')
        assert probe.spin_until(lambda: len(probe.torques) > 50 and len(probe.states) > 50,
                                60.0, proc), _stuck(tmp_path, 'bringup.launch.py',
                                                    colcon_install)
    finally:
        if probe is not None:
            probe.close()
        _stop(proc, 30.0)
    log = _log(tmp_path, 'bringup.launch.py')
    assert proc.returncode == 0, log[-3000:]
    assert re.search(r'\[wrist_bringup-\d+\]: process has finished cleanly', log), log[-3000:]
    assert 'wrist_bringup summary' in log, log[-3000:]
    assert 'Traceback' not in log and 'leaked' not in log, log[-3000:]
    assert 'tool_setpoint subscriptions' not in log, log[-3000:]  # ik_node and the summary
    assert not (tmp_path / 'bags').exists()  # record:=false reached the namespaced node


def _launch_module(name: str):
    import importlib.util as util
    if util.find_spec('launch_ros') is None:
        _ros2()  # skips (or fails in CI) with the reason
    spec = util.spec_from_file_location(
        name.replace('.', '_'), ROOT / 'launch' / name)
    module = util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _evaluate(module, **arguments):
    from launch import LaunchContext
    from launch.actions import DeclareLaunchArgument

    written = []
    module.write_override_file = lambda sections: written.append(sections) or 'x.yaml'
    context = LaunchContext()
    for action in module.generate_launch_description().entities:
        if isinstance(action, DeclareLaunchArgument):
            context.launch_configurations[action.name] = arguments.get(
                action.name, action.default_value[0].text)
    return module._nodes(context), written


def test_launch_arguments_become_node_sections(colcon_install, monkeypatch):
    # The defaults name the installed config/ files: find the package as `ros2 launch` does.
    monkeypatch.setenv('AMENT_PREFIX_PATH', install_env(0, colcon_install)['AMENT_PREFIX_PATH'])
    wrist = _launch_module('wrist.launch.py')
    nodes, (sections,) = _evaluate(wrist, use_sim_time='true', trajectory='one',
                                   record='false', bag_dir='/tmp/b')
    assert len(nodes) == 5  # no recorder; visualization_node
    # autostart whatever file replaces demo.yaml; the launch's own tool_setpoint subscribers.
    assert sections['/**/trajectory_node'] == {'use_sim_time': True, 'trajectory': 'one',
                                               'autostart': True, 'start_subscribers': 1}
    assert all(sections[f'/**/{n}']['use_sim_time'] is True
               for n in wrist.PIPELINE + (wrist.VISUALIZATION,))
    nodes, (sections,) = _evaluate(wrist)
    assert len(nodes) == 6
    assert sections['/**/recorder'] == {'use_sim_time': False, 'output_dir': 'bags'}
    assert sections['/**/trajectory_node']['start_subscribers'] == 2
    nodes, (sections,) = _evaluate(wrist, autostart='false', visualization='false')
    assert len(nodes) == 5 and '/**/visualization_node' not in sections
    assert sections['/**/trajectory_node']['autostart'] is False
    bringup = _launch_module('bringup.launch.py')
    nodes, (sections,) = _evaluate(bringup, use_sim_time='true', record='false',
                                   duration='2.5', trajectory='waypoints')
    assert len(nodes) == 1
    assert sections['/**'] == {'use_sim_time': True}
    assert sections['/**/wrist_bringup'] == {'record': False, 'duration': 2.5,
                                             'identification': False}
    assert sections['/**/trajectory_node'] == {'trajectory': 'waypoints', 'autostart': True,
                                               'start_subscribers': 2}
    with pytest.raises(ValueError, match='record: expected true or false'):
        _evaluate(bringup, record='maybe')


def test_a_call_that_did_not_discover_its_node_retries_with_a_longer_spin(monkeypatch):
    # (No ros2 needed: the calls are recorded, the first three 'not found'.)
    import test_ros_tools as me
    calls = []

    def once(env, *args, timeout):
        calls.append(args)
        return 'Node not found\n' if len(calls) <= 3 else 'inactive [2]\n'
    monkeypatch.setattr(me, '_tool_once', once)
    monkeypatch.setattr(me.time, 'sleep', lambda s: None)
    out = me._tool({}, 'lifecycle', 'get', *FRESH, '/left/motor_node')
    assert out.startswith('inactive')
    assert [c[c.index('--spin-time') + 1] for c in calls] == ['1.5', '3', '6', '10']
    assert all(c[-1] == '/left/motor_node' and c[0] == 'lifecycle' for c in calls)
    calls.clear()
    outs = iter(['Wait for service timed out waiting for parameter services for node x\n',
                 'Set parameter successful\n'])
    monkeypatch.setattr(me, '_tool_once', lambda env, *args, timeout: calls.append(args)
                        or next(outs))
    out = me._tool({}, 'param', 'set', *PARAM, '/left/ik_node', 'input_timeout', '0.2')
    assert out.startswith('Set parameter successful')
    assert [c[c.index('--spin-time') + 1] for c in calls] == ['0.2', '0.4']
    monkeypatch.setattr(me, '_tool_once', once)
    calls.clear()
    assert me._tool({}, 'topic', 'list', attempts=2).startswith('Node not found')
    assert calls == [('topic', 'list'), ('topic', 'list')]  # without a spin time: as given
