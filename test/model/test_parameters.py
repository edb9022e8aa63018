"""Parameter table, validators and the YAML loader (messages name parameter and file)."""

import math
from pathlib import Path

import numpy as np
import pytest

from helpers import ROOT
from orthowrist_ros.model import parameters as par
from orthowrist_ros.model.parameters import ConfigError

CONFIG = ROOT / 'config' / 'wrist.yaml'


def assert_same(a: dict, b: dict) -> None:
    """Flat parameter mappings equal (arrays element-wise, to 1e-12 relative)."""
    assert sorted(a) == sorted(b)
    for key in a:
        np.testing.assert_allclose(a[key], b[key], rtol=1e-12, atol=0, err_msg=key)


def write_config(tmp_path: Path, body: str, name: str = 'wrist_test.yaml') -> Path:
    """Write a `/**: ros__parameters:` file with `body` (indented YAML lines) under it."""
    path = tmp_path / name
    lines = ['/**:', '  ros__parameters:'] + ['    ' + line for line in body.splitlines()]
    path.write_text('\n'.join(lines) + '\n')
    return path


def test_shipped_config_equals_the_defaults():
    loaded = par.load_parameters(CONFIG)
    assert_same(loaded.to_flat(), par.default_parameters().to_flat())
    assert loaded.source == str(CONFIG)
    assert par.reasons(loaded.to_flat()) == []


def test_values_are_read_from_the_file(tmp_path):
    path = write_config(tmp_path, 'terminal:\n  mass: 2.5\n  com: [0.0, 0.01, -0.07]\n'
                                  'tool:\n  length: 0.11\nactuators:\n  gear_ratio: 100.0')
    p = par.load_parameters(path)
    terminal = p.bodies[par.BODY_NAMES.index('terminal')]
    assert terminal.mass == 2.5
    np.testing.assert_array_equal(terminal.com, [0.0, 0.01, -0.07])
    assert p.tool_length == 0.11
    assert p.actuators.gear_ratio == 100.0
    assert p.actuators.max_joint_speed == pytest.approx(6500 * 2 * math.pi / 60 / 100)
    # untouched values keep their defaults
    assert p.bodies[0].mass == par.SPECS['proximal_1.mass'].default


def test_inertia_is_assembled_symmetric(tmp_path):
    path = write_config(tmp_path, 'distal:\n  inertia: [3.0e-3, 2.0e-3, 2.5e-3, 1.0e-4, '
                                  '-2.0e-4, 3.0e-4]')
    i = par.load_parameters(path).bodies[3].inertia
    np.testing.assert_array_equal(i, [[3e-3, 1e-4, -2e-4], [1e-4, 2e-3, 3e-4],
                                      [-2e-4, 3e-4, 2.5e-3]])


def test_dump_and_load_round_trip(tmp_path):
    flat = par.default_parameters().to_flat()
    flat['proximal_2.mass'] = 1.7
    flat['distal.inertia'] = [3.0e-3, 2.0e-3, 2.5e-3, 1.0e-4, -2.0e-4, 3.0e-4]
    params = par.WristParameters.from_flat(flat)
    path = tmp_path / 'dumped.yaml'
    path.write_text(par.dump_parameters(params, header='round trip\nsecond line'))
    assert path.read_text().startswith('# round trip\n# second line\n')
    assert_same(par.load_parameters(path).to_flat(), params.to_flat())
    assert par.load_parameters(path).bodies[1].mass == 1.7


@pytest.mark.parametrize('body, name, needle', [
    ('terminal:\n  mass: -0.5', 'terminal.mass', 'below the minimum'),
    ('terminal:\n  mass: 0.0', 'terminal.mass', 'mass must be positive'),
    ('distal:\n  inertia: [1.0e-3, -2.0e-3, 1.0e-3, 0.0, 0.0, 0.0]', 'distal.inertia',
     'not positive definite'),
    ('distal:\n  inertia: [1.0e-3, 1.0e-3, 1.0e-3, 2.0e-3, 0.0, 0.0]', 'distal.inertia',
     'not positive definite'),
    ('proximal_1:\n  inertia: [1.0e-3, 1.0e-3, 3.0e-3, 0.0, 0.0, 0.0]', 'proximal_1.inertia',
     'triangle inequality'),
    ('proximal_2:\n  com: [0.01, 0.02]', 'proximal_2.com', 'expected 3 values, got 2'),
    ('terminal:\n  inertia: [1.0e-3, 1.0e-3, 1.0e-3, 0.0, 0.0, 0.0, 0.0]', 'terminal.inertia',
     'expected 6 values, got 7'),
    ('gravity: [0.0, 0.0]', 'gravity', 'expected 3 values'),
    ('terminal:\n  mass: .nan', 'terminal.mass', 'must be finite'),
    ('proximal_1:\n  com: [0.0, .inf, 0.0]', 'proximal_1.com[1]', 'must be finite'),
    ('distal:\n  inertia: [1.0e-3, 1.0e-3, -.inf, 0.0, 0.0, 0.0]', 'distal.inertia[2]',
     'must be finite'),
    ('terminal:\n  colour: red', 'terminal.colour', 'unknown parameter'),
    ('actuators:\n  max_torqe: 80.0', 'actuators.max_torqe', 'unknown parameter'),
    ('tool:\n  length: fifteen', 'tool.length', 'expected a number'),
    ('terminal:\n  com: 0.1', 'terminal.com', 'expected an array of 3'),
    ('actuators:\n  continuous_torque: 90.0', 'actuators.continuous_torque',
     'exceeds actuators.max_torque'),
    ('workspace:\n  max_tilt: 1.6', 'workspace.max_tilt', 'above the maximum'),
])
def test_loader_rejects_bad_values_naming_parameter_and_file(tmp_path, body, name, needle):
    path = write_config(tmp_path, body)
    with pytest.raises(ConfigError) as err:
        par.load_parameters(path)
    msg = str(err.value)
    assert str(path) in msg
    assert name in msg
    assert needle in msg


def test_triangle_inequality_holds_for_a_rotated_tensor_and_fails_for_its_violation():
    rot, _ = np.linalg.qr(np.random.default_rng(0).normal(size=(3, 3)))
    for moments, ok in (((1e-3, 2e-3, 2.9e-3), True), ((1e-3, 2e-3, 3.2e-3), False)):
        t = rot @ np.diag(moments) @ rot.T
        reason = par.inertia_reason([t[0, 0], t[1, 1], t[2, 2], t[0, 1], t[0, 2], t[1, 2]])
        assert (reason is None) == ok, reason
    # a thin rod is the limit case and allowed
    assert par.inertia_reason([1e-3, 1e-3, 2e-3, 0.0, 0.0, 0.0]) is None


def test_from_flat_and_reason_helpers():
    assert par.parameter_reason('terminal.mass', 1.0) is None
    assert 'unknown parameter' in par.parameter_reason('terminal.volume', 1.0)
    assert 'expected a number' in par.parameter_reason('terminal.mass', True)
    assert par.reasons({'terminal.mass': -1.0, 'tool.length': 0.1}) == [
        'terminal.mass: -1.0 is below the minimum 0.0']
    with pytest.raises(ConfigError, match=r'^my source: distal\.mass'):
        par.WristParameters.from_flat({'distal.mass': float('nan')}, source='my source')
    # names outside the wrist's namespaces belong to the nodes and pass unless strict
    par.WristParameters.from_flat({'rate_hz': 1000.0})


def test_bad_files_name_the_file(tmp_path):
    missing_section = tmp_path / 'no_params.yaml'
    missing_section.write_text('/**:\n  other: 1\n')
    with pytest.raises(ConfigError, match=r'no_params\.yaml.*no ros__parameters'):
        par.load_parameters(missing_section)
    broken = tmp_path / 'broken.yaml'
    broken.write_text('/**:\n  ros__parameters: [unclosed\n')
    with pytest.raises(ConfigError, match=r'broken\.yaml: not valid YAML'):
        par.load_parameters(broken)
    scalar = tmp_path / 'scalar.yaml'
    scalar.write_text('42\n')
    with pytest.raises(ConfigError, match=r'scalar\.yaml: expected a mapping'):
        par.load_parameters(scalar)


def test_node_section_overrides_the_wildcard(tmp_path):
    path = tmp_path / 'two.yaml'
    path.write_text('/**:\n  ros__parameters:\n    tool:\n      length: 0.1\n'
                    'dynamics_node:\n  ros__parameters:\n    tool:\n      length: 0.2\n')
    assert par.load_parameters(path).tool_length == 0.1
    assert par.load_parameters(path, node='dynamics_node').tool_length == 0.2


def test_every_declared_parameter_has_a_valid_default():
    for spec in par.PARAMETERS:
        assert par.parameter_reason(spec.name, spec.default) is None, spec.name
        assert spec.description
