"""The package's layers (README, Layout): what each folder may import, checked on the source.

Every import of every module, at the top or inside a function, is read with ast; a layer may
import only the layers below it, and a node module no other node module.
"""

import ast
from pathlib import Path
from typing import Dict, List, Set, Tuple

from helpers import ROOT

PACKAGE = ROOT / 'orthowrist_ros'
# Each layer and the layers of the package it may import (itself included).
ALLOWED: Dict[str, Set[str]] = {
    'errors': set(),
    'interface': set(),
    'model': {'errors', 'interface', 'model'},
    'bag': {'errors', 'interface', 'bag'},
    'analysis': {'errors', 'interface', 'model', 'bag', 'analysis'},
    'wire': {'errors', 'interface', 'model', 'wire'},
    'runtime': {'errors', 'interface', 'model', 'bag', 'wire', 'runtime'},
    'nodes': {'errors', 'interface', 'model', 'bag', 'wire', 'runtime', 'nodes'},
    'bringup': {'errors', 'interface', 'model', 'bag', 'wire', 'runtime', 'nodes', 'bringup'},
    'bench': {'errors', 'interface', 'model', 'bag', 'analysis', 'wire', 'runtime', 'nodes',
              'bringup', 'bench'},
    'cli': {'errors', 'interface', 'model', 'bag', 'analysis', 'wire', 'runtime', 'nodes',
            'bringup', 'bench', 'cli'},
    '__init__': set(),
}
# Third-party roots the layers without ROS may not import.
ROS_ROOTS = ('rclpy', 'rosidl', 'rcl_interfaces', 'builtin_interfaces', 'std_msgs',
             'sensor_msgs', 'geometry_msgs', 'trajectory_msgs', 'diagnostic_msgs',
             'visualization_msgs', 'std_srvs', 'control_msgs', 'tf2_msgs', 'launch')
WITHOUT_ROS = ('errors', 'interface', 'model', 'bag', 'analysis')


def _module(path: Path) -> List[str]:
    return list(path.relative_to(ROOT).with_suffix('').parts)


def _imports(path: Path) -> List[Tuple[int, str]]:
    """(line, absolute name) of every import in the file: the module, or module.name."""
    here = _module(path)
    package = here[:-1] if here[-1] != '__init__' else here[:-1]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                name = '.'.join(base + ([node.module] if node.module else []))
            else:
                name = node.module
            # from m import a: `a` is a module of m or a name in m; m.a names both.
            out += [(node.lineno, f'{name}.{alias.name}') for alias in node.names]
    return out


def _layer(parts: List[str]) -> str:
    return parts[1] if len(parts) > 1 else parts[0]


def _sources():
    return sorted(PACKAGE.rglob('*.py'))


def test_every_module_is_in_a_layer():
    layers = {_layer(_module(p)) for p in _sources()}
    assert layers <= set(ALLOWED), layers - set(ALLOWED)


def test_each_layer_imports_only_the_layers_below_it():
    wrong = []
    for path in _sources():
        parts = _module(path)
        layer = _layer(parts)
        for line, name in _imports(path):
            root = name.split('.')
            if root[0] == 'orthowrist_ros' and len(root) > 1 and root[1] not in ALLOWED[layer]:
                wrong.append(f'{path.relative_to(ROOT)}:{line} ({layer}) imports {name}')
            if layer in WITHOUT_ROS and root[0] in ROS_ROOTS:
                wrong.append(f'{path.relative_to(ROOT)}:{line} ({layer}, no ROS) imports {name}')
    assert not wrong, '\n'.join(wrong)


def test_node_modules_never_import_each_other():
    wrong = []
    for path in sorted((PACKAGE / 'nodes').glob('*.py')):
        for line, name in _imports(path):
            parts = name.split('.')
            if parts[:2] == ['orthowrist_ros', 'nodes'] and len(parts) > 2:
                wrong.append(f'{path.relative_to(ROOT)}:{line} imports {name}')
    assert not wrong, '\n'.join(wrong)


def test_the_checks_catch_a_wrong_import(tmp_path):
    # The reader resolves relative imports as Python does: one into nodes/ from model/ is seen.
    bad = PACKAGE / 'model' / '_layer_probe.py'
    bad.write_text('from ..nodes import ik_node\nfrom . import kinematics\n')
    try:
        names = [name for _, name in _imports(bad)]
        assert names == ['orthowrist_ros.nodes.ik_node', 'orthowrist_ros.model.kinematics']
        assert 'nodes' not in ALLOWED['model']
    finally:
        bad.unlink()
