"""The generated URDF, read by an independent library (yourdfpy): structure, FK, inertials."""

import io

import numpy as np
import pytest
import yourdfpy  # requirements.txt pins it: a missing one fails, never skips the checks

from helpers import ROOT
from orthowrist_ros.cli import main
from orthowrist_ros.model import geometry as geo
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.body_kinematics import body_rotations
from orthowrist_ros.model.parameters import load_parameters
from orthowrist_ros.model.urdf import urdf_text

CONFIG = ROOT / 'config' / 'wrist.yaml'


def _load(text):
    return yourdfpy.URDF.load(io.StringIO(text), build_scene_graph=True, load_meshes=False)


@pytest.fixture(scope='module')
def params():
    return load_parameters(CONFIG)


@pytest.fixture(scope='module')
def robot(params):
    return _load(urdf_text(params))


def _workspace_directions(max_tilt, tilts=9, azimuths=24):
    """Directions over the whole cone, from -z to just inside its rim."""
    out = [(0.0, 0.0, -1.0)]
    for tilt in np.linspace(max_tilt / tilts, max_tilt * 0.999, tilts):
        for d in np.linspace(0.0, 2.0 * np.pi, azimuths, endpoint=False):
            out.append((np.sin(tilt) * np.cos(d), np.sin(tilt) * np.sin(d), -np.cos(tilt)))
    return np.array(out)


def test_links_joints_and_axes(robot):
    assert set(robot.link_map) == {'wrist_base', 'proximal_1', 'proximal_2', 'terminal',
                                   'distal', 'tool'}
    assert robot.base_link == 'wrist_base'
    assert robot.actuated_joint_names == ['actuator_1', 'passive_3', 'actuator_2', 'passive_4']
    expected = {'actuator_1': ('wrist_base', 'proximal_1', kin.E1),
                'passive_3': ('proximal_1', 'terminal', kin.E3_BODY),
                'actuator_2': ('wrist_base', 'proximal_2', kin.E2),
                'passive_4': ('proximal_2', 'distal', kin.E4_BODY)}
    for name, (parent, child, axis) in expected.items():
        joint = robot.joint_map[name]
        assert joint.type == 'revolute'
        assert (joint.parent, joint.child) == (parent, child)
        np.testing.assert_array_equal(joint.axis, axis)
        np.testing.assert_array_equal(joint.origin, np.eye(4))
    tool = robot.joint_map['tool_tip']
    assert (tool.type, tool.parent, tool.child) == ('fixed', 'terminal', 'tool')


def test_fk_of_both_branches_gives_the_model_tool_direction(robot, params):
    v = _workspace_directions(params.max_tilt)
    q = kin.inverse_kinematics(v)
    rot = body_rotations(q)
    worst = 0.0
    for i in range(v.shape[0]):
        robot.update_cfg({'actuator_1': q[i, 0], 'passive_3': q[i, 2],
                          'actuator_2': q[i, 1], 'passive_4': q[i, 3]})
        tool = robot.get_transform('tool', 'wrist_base')
        distal = robot.get_transform('distal', 'wrist_base')
        # Branch 1 (actuator_1, passive_3): the tool frame's -z and its origin at L v.
        for got in (-tool[:3, 2], tool[:3, 3] / params.tool_length, -distal[:3, 2]):
            worst = max(worst, float(np.abs(got - v[i]).max()))
        # Whole orientations equal the model's body rotations too.
        for b, link in enumerate(kin.BODY_NAMES):
            got = robot.get_transform(link, 'wrist_base')[:3, :3]
            worst = max(worst, float(np.abs(got - rot[i, b]).max()))
    assert v.shape[0] == 1 + 9 * 24
    assert worst < 1e-9


def test_fk_against_the_closed_form_direct_kinematics(robot):
    # A second method: the tool direction from the actuator angles alone (FK of the model).
    rng = np.random.default_rng(14)
    qa = rng.uniform(-0.9, 0.9, size=(50, 2))
    v = kin.forward_kinematics(qa)
    q = kin.inverse_kinematics(v)
    np.testing.assert_allclose(q[:, :2], qa, atol=1e-12)
    for i in range(qa.shape[0]):
        robot.update_cfg(dict(zip(('actuator_1', 'actuator_2', 'passive_3', 'passive_4'),
                                  q[i])))
        np.testing.assert_allclose(-robot.get_transform('tool', 'wrist_base')[:3, 2], v[i],
                                   atol=1e-9)


def test_inertials_and_limits_from_the_config(robot, params):
    for body in params.bodies:
        inertial = robot.link_map[body.name].inertial
        assert inertial.mass == body.mass
        np.testing.assert_array_equal(inertial.origin[:3, 3], body.com)
        np.testing.assert_array_equal(inertial.origin[:3, :3], np.eye(3))
        np.testing.assert_array_equal(inertial.inertia, body.inertia)
    for name in ('actuator_1', 'actuator_2'):
        limit = robot.joint_map[name].limit
        assert limit.effort == params.actuators.max_torque
        assert limit.velocity == pytest.approx(params.actuators.max_joint_speed, rel=1e-15)
        assert (limit.lower, limit.upper) == (-params.max_tilt, params.max_tilt)
    tip = robot.joint_map['tool_tip'].origin
    np.testing.assert_array_equal(tip[:3, 3], [0.0, 0.0, -params.tool_length])


def test_visual_cylinders_lie_on_the_display_shapes(robot, params):
    # Each cylinder's end points (yourdfpy's origin of the visual, +-length/2 along its z)
    # are the end points of the segment it draws: the rpy of every visual is right.
    segments = {s.name: s for s in geo.HOUSINGS + geo.PINS}
    for arc in geo.ARCS:
        segments.update({s.name: s for s in geo.arc_chords(arc)})
    seen = 0
    for link in robot.link_map.values():
        for visual in link.visuals:
            cyl = visual.geometry.cylinder
            half = visual.origin[:3, :3] @ [0.0, 0.0, cyl.length / 2.0]
            ends = np.array([visual.origin[:3, 3] - half, visual.origin[:3, 3] + half])
            if link.name == 'tool':
                seg = geo.tool_segment(params.tool_length)
                ends = ends + [0.0, 0.0, -params.tool_length]  # tool frame at the tip
            else:
                seg = segments[visual.name]
                assert seg.body == link.name
            want = np.array([seg.a, seg.b])
            if np.abs(ends - want).max() > 1e-9:
                want = want[::-1]
            np.testing.assert_allclose(ends, want, atol=1e-9)
            assert cyl.radius == pytest.approx(seg.diameter / 2.0)
            seen += 1
    assert seen == 2 + 4 * 6 + 3 + 1


def test_installed_urdf_is_the_generators_output_for_config_wrist_yaml(params):
    committed = (ROOT / 'urdf' / 'wrist.urdf').read_text()
    assert committed == urdf_text(params, source='config/wrist.yaml'), (
        'urdf/wrist.urdf is stale: orthowrist urdf --config config/wrist.yaml > urdf/wrist.urdf')


def test_cli_urdf_follows_the_parameter_file(tmp_path, capsys):
    assert main(['urdf', '--config', str(ROOT / 'config' / 'paper_fit.yaml')]) == 0
    text = capsys.readouterr().out
    other = load_parameters(ROOT / 'config' / 'paper_fit.yaml')
    robot = _load(text)
    for body in other.bodies:
        assert robot.link_map[body.name].inertial.mass == body.mass
        np.testing.assert_array_equal(robot.link_map[body.name].inertial.origin[:3, 3],
                                      body.com)
    assert 'paper_fit.yaml' in text.splitlines()[1]
    assert main(['urdf', '--config', str(tmp_path / 'missing.yaml')]) == 2
    assert 'missing.yaml: config file not found' in capsys.readouterr().err
