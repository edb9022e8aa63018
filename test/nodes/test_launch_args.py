"""The command line of the executables: --help, refused start parameters, no leak report at exit.

The section matching is checked against rclpy's own (a second method: a node created under
each section alone), the help and the refusals on the installed executables as a user runs
them, in an empty directory that must stay empty.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import ROOT, ros_env, stop_process

from orthowrist_ros.model.parameters import PARAMETERS
from orthowrist_ros.runtime import launch_args
from orthowrist_ros.runtime.launch_args import Override, section_matches, start_reason

CONFIG = ROOT / 'config'
BIN = Path(sys.executable).parent
EXECUTABLES = ('trajectory_node', 'ik_node', 'dynamics_node', 'motor_node', 'recorder_node',
               'player_node', 'wrist_bringup', 'visualization_node', 'identifier_node')


def _specs(executable):
    from orthowrist_ros.bringup import wrist_bringup as bringup
    from orthowrist_ros.nodes import (
        dynamics_node, identifier_node, ik_node, motor_node, player_node, recorder_node,
        trajectory_node, visualization_node)
    return {'trajectory_node': [trajectory_node.NODE_SPECS], 'ik_node': [ik_node.NODE_SPECS],
            'dynamics_node': [dynamics_node.NODE_SPECS], 'motor_node': [motor_node.NODE_SPECS],
            'recorder_node': [recorder_node.NODE_SPECS],
            'player_node': [player_node.NODE_SPECS],
            'wrist_bringup': bringup.node_specs(),
            'visualization_node': [visualization_node.NODE_SPECS],
            'identifier_node': [identifier_node.NODE_SPECS]}[executable]


SECTIONS = ('/**', '/**/trajectory_node', '/trajectory_node', '/left/trajectory_node',
            '/*/trajectory_node', '/**/ik_node', '/left/**')
FQNS = ('/trajectory_node', '/left/trajectory_node', '/a/b/trajectory_node')


@pytest.mark.ros
def test_section_matching_is_rclpys(domain_id, tmp_path):
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    for i, section in enumerate(SECTIONS):
        path = tmp_path / f's{i}.yaml'
        path.write_text(f'{section}:\n  ros__parameters:\n    x: 1\n')
        for fqn in FQNS:
            ns, name = fqn.rsplit('/', 1)
            context = Context()
            rclpy.init(args=['t', '--ros-args', '--params-file', str(path)], context=context,
                       domain_id=domain_id)
            try:
                node = Node(name, namespace=ns or '/', context=context,
                            automatically_declare_parameters_from_overrides=True)
                assert node.get_fully_qualified_name() == fqn
                assert section_matches(section, fqn) == node.has_parameter('x'), (section, fqn)
                node.destroy_node()
            finally:
                rclpy.shutdown(context=context)


def test_start_overrides_read_files_and_rules(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    tool:\n      length: 0.2\n'
                    'left:\n  ik_node:\n    ros__parameters:\n      input_timeout: 0.3\n')
    got = launch_args.start_overrides(
        ['ik_node', 'user', '--ros-args', '--params-file', str(path), '-p', 'rate:=5',
         '--param', 'ik_node:input_timeout:=abc', '--', '-p', 'x:=1'])
    assert got == [
        Override('/**', 'tool.length', 0.2, str(path)),
        Override('/left/ik_node', 'input_timeout', 0.3, str(path)),
        Override('/**', 'rate', 5, '-p rate:=5', plain_rule=True),
        Override('/ik_node', 'input_timeout', 'abc', '-p ik_node:input_timeout:=abc')]


def _reason(items, fqn='/ik_node', executable='ik_node'):
    return start_reason(items, [(fqn, spec) for spec in _specs(executable)])


def test_start_reason():
    ok = [Override('/**', 'nosuch', 1, 'f.yaml'), Override('/**', 'input_timeout', 1, 'f.yaml')]
    assert _reason(ok) == (None, [])  # an int for a float; /** is anyone's
    reason, _ = _reason([Override('/ik_node', 'nosuch', 1, '-p ik_node:nosuch:=1')])
    assert "unknown parameter 'nosuch'" in reason and '-p ik_node:nosuch:=1' in reason
    reason, _ = _reason([Override('/**', 'nosuch', 1, '-p nosuch:=1', plain_rule=True)])
    assert "unknown parameter 'nosuch'" in reason and 'ik_node' in reason
    reason, _ = _reason([Override('/**/ik_node', 'input_timeout', 'abc', 'f.yaml')])
    assert "'input_timeout'" in reason and "'abc'" in reason and 'f.yaml' in reason
    reason, _ = _reason([Override('/**', 'gravity', [0, 0, 'g'], 'f.yaml')])
    assert "'gravity'" in reason
    # A bare node key misses the node under a namespace: said, not refused.
    reason, warnings = _reason([Override('/ik_node', 'input_timeout', 0.2, 'f.yaml')],
                               fqn='/left/ik_node')
    assert reason is None and len(warnings) == 1 and '/**/ik_node' in warnings[0]
    # wrist.yaml's /** section reaches the recorder, which declares none of it: no refusal.
    wrist = launch_args.start_overrides(['r', '--ros-args', '--params-file',
                                         str(CONFIG / 'wrist.yaml')])
    assert len(wrist) == len(PARAMETERS)
    assert _reason(wrist, '/recorder', 'recorder_node') == (None, [])
    # A plain rule one node of wrist_bringup declares is not unknown to the process.
    plain = [Override('/**', 'duration', 1.0, '-p duration:=1.0', plain_rule=True)]
    names = {'wrist_bringup': '/wrist_bringup'}
    assert start_reason(plain, [(names.get(s.name, '/' + s.name), s)
                                for s in _specs('wrist_bringup')]) == (None, [])


def _run(args, cwd, domain_id, timeout=60.0, proc=None):
    # (proc: one started already with these args, _start: ended and read here)
    proc = proc or _start(args, cwd, domain_id)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f'{args} did not end in {timeout} s: {err[-2000:]}')
    return proc.returncode, out, err


def _start(args, cwd, domain_id):
    return subprocess.Popen(args, cwd=cwd, env=ros_env(domain_id), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


@pytest.mark.slow
@pytest.mark.parametrize('executable', EXECUTABLES)
def test_help_lists_the_parameters_and_starts_nothing(executable, tmp_path, domain_id):
    # Both started at once: their start-up is the cost.
    procs = {flag: _start([str(BIN / executable), flag], tmp_path, domain_id)
             for flag in ('--help', '-h')}
    try:
        for flag, proc in procs.items():
            code, out, err = _run(proc.args, tmp_path, domain_id, proc=proc)
            assert code == 0, err
            for node in _specs(executable):
                assert f'node {node.name}:' in out
                for spec in node.specs:
                    assert f'  {spec.name} (' in out and spec.description in out, spec.name
                    assert f'default {spec.default!r}' in out, spec.name
    finally:
        for proc in procs.values():
            stop_process(proc)
    assert list(tmp_path.iterdir()) == []  # no bag, no log: nothing ran


@pytest.mark.slow
@pytest.mark.parametrize('executable, rule, words', [
    ('trajectory_node', 'radius:=abc', ("'radius'", "'abc'", 'float')),
    ('trajectory_node', 'nosuch:=1', ("unknown parameter 'nosuch'",)),
    ('recorder_node', 'recorder:nosuch:=1', ("unknown parameter 'nosuch'", '/recorder')),
    ('wrist_bringup', 'trajectory_node:speed:=fast', ("'speed'", "'fast'")),
])
def test_refused_start_parameter(executable, rule, words, tmp_path, domain_id):
    code, out, err = _run([str(BIN / executable), '--ros-args', '--params-file',
                           str(CONFIG / 'wrist.yaml'), '-p', rule], tmp_path, domain_id)
    assert code == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and 'refused to start' in lines[0], err
    assert all(w in lines[0] for w in words), lines[0]
    assert list(tmp_path.iterdir()) == []  # the recorder wrote no bag


@pytest.mark.slow
@pytest.mark.parametrize('executable', ['player_node', 'wrist_bringup'])
def test_arguments_rcl_cannot_parse_end_in_one_line(executable, tmp_path, domain_id):
    # rclpy.init raised RCLError with rcl's parser locations: a traceback, status 1.
    code, out, err = _run([str(BIN / executable), '--ros-args', '-p', 'bag:=x.mcap', '-p',
                           'remap:=[/a:=/b]'], tmp_path, domain_id)
    assert code == 2 and 'Traceback' not in err, err
    ours = [line for line in err.splitlines() if 'refused to start' in line]
    assert ours == [f'{executable}: refused to start: the ROS arguments are not understood: '
                    "Couldn't parse parameter override rule: '-p remap:=[/a:=/b]' (quote the "
                    "items of a list that hold ':=' as YAML strings: -p \"remap:=['/a:=/b']\")"]
    # rcl's own log line is the only other one.
    assert [line for line in err.splitlines() if line.strip() and line not in ours
            and 'Failed to parse global arguments' not in line] == []


def test_the_reason_of_an_rcl_argument_error():
    import rclpy
    from rclpy.context import Context
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

    with pytest.raises(_rclpy.RCLError) as raised:
        rclpy.init(context=Context(), args=['x', '--ros-args', '-p', 'remap:=[/a:=/b]'])
    reason = launch_args.init_reason(str(raised.value))
    assert reason.startswith("the ROS arguments are not understood: Couldn't parse parameter "
                             "override rule: '-p remap:=[/a:=/b]' (quote")
    assert 'parse.c' not in reason and 'arguments.c' not in reason
    assert launch_args.init_reason('failed to initialize rcl: something else, at x.c:1') == (
        'the ROS arguments are not understood: something else')


@pytest.mark.slow
def test_no_leak_report_at_exit(tmp_path, domain_id):
    # `make demo` as it runs, bounded to 1 s and without the bag: ruckig plans are made (the
    # approach move, Traj II), and nanobind reported them "leaked" at every exit.
    code, out, err = _run([str(BIN / 'wrist_bringup'), '--ros-args', '--params-file',
                           str(CONFIG / 'wrist.yaml'), '--params-file', str(CONFIG / 'demo.yaml'),
                           '-p', 'wrist_bringup:duration:=1.0',
                           '-p', 'wrist_bringup:record:=false'], tmp_path, domain_id)
    assert code == 0, err[-2000:]
    assert 'wrist_bringup summary' in out
    assert 'started Traj II' in err  # a plan was made
    assert 'leaked' not in err and 'nanobind' not in err, err[-2000:]


def test_executables_are_the_setup_ones():
    import re
    text = (ROOT / 'setup.py').read_text()
    names = set(re.findall(r"'(\w+)': 'orthowrist_ros\.", text)) - {'orthowrist'}
    assert names == set(EXECUTABLES)
    assert os.access(BIN / 'wrist_bringup', os.X_OK)


_RAISING_TOOL = '''
import sys
from rclpy.node import Node
from orthowrist_ros.runtime.spin import run_until_done


class Boom(Node):
    def __init__(self):
        super().__init__('boom')
        self.create_timer(0.01, self.timer_callback)

    def timer_callback(self):
        raise RuntimeError('boom in a callback')


def finish(node):
    print('FINISHED', flush=True)
    return 0


sys.exit(run_until_done('boom', Boom, [], 'a node that raises', ['boom'], lambda n: False,
                        finish))
'''


def test_a_tool_whose_callback_raises_still_finishes(domain_id):
    # recorder_node's finish closes the bag: an exception out of the spin must not skip it.
    proc = subprocess.run([sys.executable, '-c', _RAISING_TOOL], capture_output=True,
                          text=True, timeout=60, env=ros_env(domain_id))
    assert proc.returncode == 1 and 'boom in a callback' in proc.stderr
    assert proc.stdout.strip() == 'FINISHED'


def test_importing_the_modules_registers_nothing_at_exit():
    # The release of the ruckig plans is registered when an executable starts, not on import
    # (a test of model/ alone, which imports none of it, ended with a leak report).
    import subprocess
    code = ('import atexit; seen = []; register = atexit.register\n'
            'atexit.register = lambda f, *a, **k: (seen.append(getattr(f, "__module__", "")),'
            ' register(f, *a, **k))[1]\n'
            'import orthowrist_ros.runtime.spin, orthowrist_ros.bringup.wrist_bringup\n'
            'import orthowrist_ros.cli, orthowrist_ros.nodes.motor_node\n'
            'print([m for m in seen if (m or "").startswith("orthowrist_ros")])')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=60, check=True).stdout.strip()
    assert out == '[]', out
