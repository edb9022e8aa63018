"""The URDF's transforms composed parent to child against the kinematics and the geometry."""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from helpers import ROOT
from orthowrist_ros.errors import InputError
from orthowrist_ros.model import geometry as geo
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.body_kinematics import body_rotations
from orthowrist_ros.model import tf_tree as tf
from orthowrist_ros.model.parameters import load_parameters
from orthowrist_ros.model.urdf import urdf_joints, urdf_text, UrdfJoint

SAMPLES = 200


@pytest.fixture(scope='module')
def params():
    return load_parameters(ROOT / 'config' / 'wrist.yaml')


@pytest.fixture(scope='module')
def tree(params):
    return tf.TfTree(urdf_joints(params), kin.JOINT_NAMES)


def _directions(max_tilt, n=SAMPLES, seed=23):
    # Uniform over the cone's solid angle, to just inside its rim.
    rng = np.random.default_rng(seed)
    cos_tilt = rng.uniform(math.cos(0.999 * max_tilt), 1.0, n)
    azimuth = rng.uniform(0.0, 2.0 * math.pi, n)
    s = np.sqrt(1.0 - cos_tilt ** 2)
    return np.stack([s * np.cos(azimuth), s * np.sin(azimuth), -cos_tilt], axis=1)


def _matrix(q):
    return np.array(tf.rotation_matrix(q)).reshape(3, 3)


def test_the_tree_has_the_urdf_links_and_joints(params, tree):
    # Read back from the URDF's text: the frames are its link names, every link is covered.
    robot = ET.fromstring(urdf_text(params))
    links = {e.get('name') for e in robot.findall('link')}
    assert set(tree.links) == links and len(tree.links) == len(links) == 6
    assert tree.root == 'wrist_base'
    for e in robot.findall('joint'):
        joint = next(j for j in tree.joints if j.name == e.get('name'))
        assert (joint.kind, joint.parent, joint.child) == (
            e.get('type'), e.find('parent').get('link'), e.find('child').get('link'))
        origin = e.find('origin')
        assert joint.xyz == tuple(float(c) for c in origin.get('xyz').split())
        assert joint.rpy == tuple(float(c) for c in origin.get('rpy').split())
        if joint.kind == 'revolute':
            assert joint.axis == tuple(float(c) for c in e.find('axis').get('xyz').split())
    assert [c for _, c, _ in tree.static_transforms()] == ['tool']
    assert [c for _, c in tree.moving_frames()] == ['proximal_1', 'terminal', 'proximal_2',
                                                    'distal']


def test_composed_transforms_give_the_model_for_every_link(params, tree):
    v = _directions(params.max_tilt)
    q = kin.inverse_kinematics(v)
    rot = body_rotations(q)
    length = params.tool_length
    worst = {link: 0.0 for link in tree.links}
    for i in range(SAMPLES):
        poses = tree.link_transforms(q[i].tolist())
        assert set(poses) == set(tree.links)
        # A second method: geometry's multiplied-out rotations of the same q.
        values = np.array(geo.body_rotation_values(q[i])).reshape(4, 3, 3)
        for link, (t, r) in poses.items():
            m = _matrix(r)
            err = [abs(math.sqrt(sum(c * c for c in r)) - 1.0)]
            if link == 'wrist_base':
                err.append(np.abs(m - np.eye(3)).max())
            elif link == 'tool':
                # The tool frame: its -z is v (the model's FK of the actuators) and it
                # sits at the tip L v.
                err += [np.abs(-m[:, 2] - v[i]).max(),
                        np.abs(np.array(t) - length * v[i]).max(),
                        np.abs(m - rot[i, geo.BODY_INDEX['terminal']]).max()]
            else:
                b = geo.BODY_INDEX[link]
                err += [np.abs(m - rot[i, b]).max(), np.abs(m - values[b]).max(),
                        np.abs(np.array(t)).max()]
                if link in ('terminal', 'distal'):
                    err.append(np.abs(m @ kin.TOOL_AXIS_BODY - v[i]).max())
            worst[link] = max(worst[link], max(err))
    assert max(worst.values()) < 1e-9, worst


def test_the_tool_axis_against_the_closed_form_forward_kinematics(tree):
    rng = np.random.default_rng(5)
    qa = rng.uniform(-0.9, 0.9, size=(SAMPLES, 2))
    v = kin.forward_kinematics(qa)
    q = kin.inverse_kinematics(v)
    for i in range(SAMPLES):
        poses = tree.link_transforms(q[i].tolist())
        for link in ('terminal', 'distal', 'tool'):
            got = -_matrix(poses[link][1])[:, 2]
            np.testing.assert_allclose(got, v[i], atol=1e-9)


def test_rpy_and_axis_quaternions_against_matrices():
    rng = np.random.default_rng(3)
    for rpy in rng.uniform(-math.pi, math.pi, size=(50, 3)):
        r, p, y = rpy
        rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
        ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
        rz = np.array([[math.cos(y), -math.sin(y), 0], [math.sin(y), math.cos(y), 0], [0, 0, 1]])
        np.testing.assert_allclose(_matrix(tf.rpy_quaternion(rpy)), rz @ ry @ rx, atol=1e-12)
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(-3.0, 3.0)
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        rodrigues = np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k
        np.testing.assert_allclose(_matrix(tf.axis_angle_quaternion(axis, angle)), rodrigues,
                                   atol=1e-12)


def test_an_origin_with_a_rotation_and_an_offset():
    # robot_state_publisher: origin then the joint's rotation about its axis in the joint frame.
    joints = [UrdfJoint('j', 'revolute', 'a', 'b', xyz=(1.0, 2.0, 3.0),
                        rpy=(0.0, 0.0, math.pi / 2), axis=(1.0, 0.0, 0.0)),
              UrdfJoint('f', 'fixed', 'b', 'c', xyz=(0.0, 1.0, 0.0))]
    tree = tf.TfTree(joints, ['j'])
    poses = tree.link_transforms([math.pi / 2])
    np.testing.assert_allclose(poses['b'][0], (1.0, 2.0, 3.0), atol=1e-15)
    # b's y (rotated by the joint about x onto z) then the yaw: c is 1 m along b's y = base z.
    np.testing.assert_allclose(poses['c'][0], (1.0, 2.0, 4.0), atol=1e-15)
    np.testing.assert_allclose(_matrix(poses['b'][1]) @ [1.0, 0.0, 0.0], (0.0, 1.0, 0.0),
                               atol=1e-15)


def test_trees_that_are_not_one_tree_are_refused():
    a = UrdfJoint('a', 'revolute', 'base', 'x', axis=(1.0, 0.0, 0.0))
    with pytest.raises(InputError, match='more than one parent'):
        tf.TfTree([a, UrdfJoint('b', 'fixed', 'other', 'x')], ['a'])
    with pytest.raises(InputError, match='2 trees'):
        tf.TfTree([a, UrdfJoint('b', 'fixed', 'other', 'y')], ['a'])
    with pytest.raises(InputError, match='not among the positions'):
        tf.TfTree([a], ['actuator_1'])
    with pytest.raises(InputError, match='kinds'):
        tf.TfTree([UrdfJoint('p', 'prismatic', 'base', 'x')], [])
