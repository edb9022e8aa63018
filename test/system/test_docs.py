"""docs/interface.md says what the code declares: every node's parameter list as generated
from its Spec rows (tools/parameter_tables.py), every topic name of interface.py."""

import importlib.util
import re

from helpers import ROOT
from orthowrist_ros import interface

DOC = (ROOT / 'docs' / 'interface.md').read_text()


def _tables():
    spec = importlib.util.spec_from_file_location('parameter_tables',
                                                  ROOT / 'tools' / 'parameter_tables.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_node_parameter_list_is_in_the_interface_doc(capsys):
    _tables().main()
    generated = capsys.readouterr().out
    parts = re.split(r'^### ', generated, flags=re.M)[1:]
    assert len(parts) >= 9
    for part in parts:
        head, _, body = part.partition('\n')
        if head.startswith('Shared'):
            continue
        assert body.strip() in DOC, f'docs/interface.md: the {head} list is out of date ' \
            '(regenerate it with tools/parameter_tables.py)'


def test_every_topic_name_is_documented():
    for name in ('TOOL_SETPOINT', 'TOOL_DIRECTION_GOAL', 'JOINT_COMMANDS', 'TOOL_WRENCH',
                 'TORQUE_COMMANDS', 'JOINT_STATES', 'DIAGNOSTICS', 'DRIVE_STATE'):
        assert f'`{getattr(interface, name)}`' in DOC, name
    for topic in ('wrist_markers', 'tool_pose', 'robot_description', '/tf', '/tf_static'):
        assert f'`{topic}`' in DOC, topic
