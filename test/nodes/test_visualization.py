"""Display geometry against the model; visualization_node's markers, pose, URDF; the bag."""

import contextlib
import math

import numpy as np
import pytest
from rclpy.parameter import Parameter

from bag_tf import bag_tf_deviations, decode_topics, offered_qos, tf_deviation, tf_poses
from helpers import ROOT

from orthowrist_ros.model import geometry as geo
from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.body_kinematics import body_rotations, passive_axes
from orthowrist_ros.model.terminal_orientation import quaternion_to_matrix
from orthowrist_ros.model.parameters import default_parameters

# Configurations: zero, a Traj II point (gamma 45 deg), one near the rim of the 75 deg cone.
DIRECTIONS = [(0.0, 0.0, -1.0),
              (math.sin(math.radians(45)) * math.cos(1.0),
               math.sin(math.radians(45)) * math.sin(1.0), -math.cos(math.radians(45))),
              (math.sin(math.radians(74)) * math.cos(-2.3),
               math.sin(math.radians(74)) * math.sin(-2.3), -math.cos(math.radians(74)))]


def _expected(v):
    """What the model says about the bodies at tool direction v (independent of geometry)."""
    q = kin.inverse_kinematics(np.array(v))[0]
    e3, e4 = (a[0] for a in passive_axes(q[None, :]))
    v_fk = kin.forward_kinematics(q[None, :2])[0]  # from the actuators alone
    rot = body_rotations(q[None, :])[0]
    return q, e3, e4, v_fk, rot


@pytest.mark.parametrize('v', DIRECTIONS)
def test_shapes_sit_on_the_models_joint_axes(v):
    params = default_parameters()
    q, e3, e4, v_fk, rot = _expected(v)
    pose = geo.mechanism_pose(q, params.tool_length,
                              {b.name: b.com for b in params.bodies}, arc_points=9)
    r = {a.body: a.radius for a in geo.ARCS}
    # Each arc runs from one joint axis of its body to the other, at its radius about O.
    ends = {'proximal_1': (kin.E1, e3), 'proximal_2': (kin.E2, e4),
            'terminal': (e3, v_fk), 'distal': (e4, v_fk)}
    for body, (a, b) in ends.items():
        pts = pose.arcs[body]
        np.testing.assert_allclose(pts[0], r[body] * np.asarray(a), atol=1e-12)
        np.testing.assert_allclose(pts[-1], r[body] * np.asarray(b), atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(pts, axis=1), r[body], atol=1e-12)
        normal = np.cross(a, b)
        np.testing.assert_allclose(pts @ normal, 0.0, atol=1e-12)
    # Pins on the passive axes and on the tool axis; the tool from the terminal arc to L v.
    for name, axis in (('passive_3', e3), ('passive_4', e4), ('tool_axis', v_fk)):
        seg = pose.pins[name]
        np.testing.assert_allclose(np.cross(seg, axis), 0.0, atol=1e-12)
        assert (seg @ axis > 0).all()
    np.testing.assert_allclose(pose.tool_tip, params.tool_length * v_fk, atol=1e-12)
    np.testing.assert_allclose(pose.tool[1], params.tool_length * v_fk, atol=1e-12)
    np.testing.assert_allclose(pose.distal_direction, v_fk, atol=1e-12)
    # Housings stay on the base axes; centres of mass turn with their bodies.
    np.testing.assert_allclose(np.cross(pose.housings['actuator_1'], kin.E1), 0.0, atol=1e-15)
    np.testing.assert_allclose(np.cross(pose.housings['actuator_2'], kin.E2), 0.0, atol=1e-15)
    for i, body in enumerate(params.bodies):
        np.testing.assert_allclose(pose.coms[body.name], rot[i] @ body.com, atol=1e-15)


def test_plain_body_rotations_and_a_mechanism_of_many_poses():
    params = default_parameters()
    coms = {b.name: b.com for b in params.bodies}
    mechanism = geo.Mechanism(params.tool_length, coms, arc_points=9)
    rng = np.random.default_rng(12)
    for q in rng.uniform(-math.pi, math.pi, (50, 4)):
        rot = body_rotations(q[None, :])[0]
        np.testing.assert_allclose(np.reshape(geo.body_rotation_values(q), (4, 3, 3)), rot,
                                   rtol=0.0, atol=1e-15)
        # One Mechanism for many poses places the shapes as a fresh one does.
        once, fresh = mechanism.pose(q), geo.mechanism_pose(q, params.tool_length, coms, 9)
        for name in ('arcs', 'pins', 'housings', 'coms'):
            a, b = getattr(once, name), getattr(fresh, name)
            assert list(a) == list(b)
            for key in a:
                np.testing.assert_array_equal(a[key], b[key])
        np.testing.assert_allclose(once.tool_direction, rot[2] @ (0.0, 0.0, -1.0), atol=1e-15)
        np.testing.assert_allclose(once.distal_direction, rot[3] @ (0.0, 0.0, -1.0),
                                   atol=1e-15)
    with pytest.raises(ValueError, match='unknown bodies'):
        geo.Mechanism(0.15, {'elbow': (0.0, 0.0, 0.0)})


def test_torque_levels_and_the_trail():
    cont, peak = 23.0, 74.0
    assert geo.torque_level(10.0, 10.0, cont, peak) == geo.OK
    assert geo.torque_level(-30.0, 22.9, cont, peak) == geo.OK  # instant over 23: RMS rules
    assert geo.torque_level(10.0, 23.5, cont, peak) == geo.WARN
    assert geo.torque_level(-74.5, 5.0, cont, peak) == geo.ERROR
    assert geo.torque_level(math.nan, 0.0, cont, peak) == geo.ERROR
    trail = geo.TipTrail(1.0)
    for k in range(30):
        trail.add(0.125 * k, (0.125 * k, 0.0, 0.0))  # exact binary times
    # Points at most 1 s old: t = 2.625 .. 3.625 (9 of them), opacity rising to 1.
    assert len(trail) == 9
    np.testing.assert_array_equal(trail.points()[:, 0], 0.125 * np.arange(21, 30))
    alphas = trail.alphas(3.625)
    assert alphas[-1] == 1.0 and alphas[0] == pytest.approx(0.0, abs=1e-9)
    assert np.all(np.diff(alphas) > 0)
    trail.add(0.5, (0.0, 0.0, 0.0))  # time went back (a replay): the trail restarts
    assert len(trail) == 1


# --------------------------------------------------------------------------------------------
# The node

def _joint_state(stamp_ns, q, effort, shuffle=False):
    from sensor_msgs.msg import JointState

    names = list(kin.JOINT_NAMES)
    values = list(q)
    efforts = list(effort) + [0.0, 0.0]
    if shuffle:  # another joint order, read by name
        names, values, efforts = names[::-1], values[::-1], efforts[::-1]
    msg = JointState(name=names, position=values, velocity=[0.0] * 4, effort=efforts)
    msg.header.frame_id = 'wrist_base'
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return msg


def _markers_by_ns(array):
    out = {}
    for m in array.markers:
        out.setdefault(m.ns, {})[m.id] = m
    return out


@contextlib.contextmanager
def _visualization_rig(ros_context, **params):
    """Yield (visualization_node, a probe, its joint_states publisher, the markers it got,
    the executor spinning both); `params` are the node's parameter overrides."""
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from visualization_msgs.msg import MarkerArray

    from orthowrist_ros.nodes.visualization_node import VisualizationNode
    from orthowrist_ros.runtime.spin import COMMAND_QOS, make_executor

    node = VisualizationNode(context=ros_context, parameter_overrides=[
        Parameter(name, value=value) for name, value in params.items()])
    probe = Node('visualization_probe', context=ros_context)
    markers = []
    probe.create_subscription(MarkerArray, 'wrist_markers', markers.append, 10)
    pub = probe.create_publisher(JointState, 'joint_states', COMMAND_QOS)
    executor = make_executor(ros_context)
    executor.add_node(node)
    executor.add_node(probe)
    try:
        yield node, probe, pub, markers, executor
    finally:
        executor.shutdown(timeout_sec=0.5)
        probe.destroy_node()
        node.destroy_node()


@pytest.mark.ros
def test_node_markers_pose_levels_and_robot_description(ros_context, spin):
    from geometry_msgs.msg import PoseStamped
    from std_msgs.msg import String

    from orthowrist_ros.model.urdf import urdf_text
    from orthowrist_ros.nodes.visualization_node import DESCRIPTION_QOS
    from orthowrist_ros.wire.markers import z_to_quaternion

    with _visualization_rig(ros_context, rate=50.0, trail_duration=5.0) as (
            node, probe, pub, markers, executor):
        poses, descriptions = [], []
        probe.create_subscription(PoseStamped, 'tool_pose', poses.append, 10)
        # A subscriber that comes after the publication still gets the URDF (transient local).
        spin(executor, lambda: False, 0.2)
        probe.create_subscription(String, 'robot_description', descriptions.append,
                                  DESCRIPTION_QOS)
        assert spin(executor, lambda: descriptions, 10.0)
        assert descriptions[0].data == urdf_text(
            node.params.wrist(), source='the parameters of /visualization_node')
        params = node.params.wrist()
        t0 = 1_000_000_000_000
        for k, v in enumerate(DIRECTIONS):
            q, e3, e4, v_fk, rot = _expected(v)
            count = len(markers)
            pub.publish(_joint_state(t0 + k * 10_000_000, q, (1.0, -2.0), shuffle=k == 1))
            assert spin(executor, lambda: len(markers) > count and len(poses) > count, 10.0)
            got = _markers_by_ns(markers[-1])
            assert all(m.header.frame_id == 'wrist_base' for m in markers[-1].markers)
            assert markers[-1].markers[0].header.stamp.nanosec == (k * 10_000_000)
            arcs = [np.array([[p.x, p.y, p.z] for p in got['links'][i].points])
                    for i in range(4)]
            r = [a.radius for a in geo.ARCS]
            for i, (a, b) in enumerate(((kin.E1, e3), (kin.E2, e4), (e3, v_fk), (e4, v_fk))):
                np.testing.assert_allclose(arcs[i][0], r[i] * np.asarray(a), atol=1e-12)
                np.testing.assert_allclose(arcs[i][-1], r[i] * np.asarray(b), atol=1e-12)
            tool = got['tool'][0]
            centre = np.array([tool.pose.position.x, tool.pose.position.y,
                               tool.pose.position.z])
            np.testing.assert_allclose(centre, (0.07 + params.tool_length) / 2 * v_fk,
                                       atol=1e-12)
            assert tool.scale.z == pytest.approx(params.tool_length - 0.07)
            o = tool.pose.orientation
            axis = quaternion_to_matrix(np.array([[o.x, o.y, o.z, o.w]]))[0][:, 2]
            np.testing.assert_allclose(axis, v_fk, atol=1e-12)
            coms = np.array([[p.x, p.y, p.z] for p in got['coms'][0].points])
            np.testing.assert_allclose(coms, [rot[i] @ b.com for i, b in
                                              enumerate(params.bodies)], atol=1e-15)
            pose = poses[-1].pose
            tip = np.array([pose.position.x, pose.position.y, pose.position.z])
            np.testing.assert_allclose(tip, params.tool_length * v_fk, atol=1e-12)
            o = pose.orientation
            np.testing.assert_allclose(
                quaternion_to_matrix(np.array([[o.x, o.y, o.z, o.w]]))[0], rot[2],
                atol=1e-12)
            # Small torques: both housings green.
            for i in range(2):
                c = got['actuators'][i].color
                assert (c.r, c.g, c.b) == pytest.approx(geo.LEVEL_COLOURS[geo.OK][:3])
        trail = got['trail'][0]
        assert len(trail.points) == len(DIRECTIONS)
        assert [c.a for c in trail.colors][-1] == 1.0
        # 1.2 s of stamps at 30 N m on actuator_1 (RMS above the continuous 23 N m: amber)
        # and 80 N m on actuator_2 (above the 74 N m peak: red).
        q = kin.inverse_kinematics(np.array(DIRECTIONS[1]))[0]
        for k in range(13):
            pub.publish(_joint_state(t0 + 10**9 + k * 100_000_000, q, (30.0, -80.0)))
        last = t0 + 10**9 + 12 * 100_000_000
        assert spin(executor, lambda: markers and markers[-1].markers[0].header.stamp.sec
                    == last // 10**9 and markers[-1].markers[0].header.stamp.nanosec
                    == last % 10**9, 10.0)
        got = _markers_by_ns(markers[-1])
        for i, level in enumerate((geo.WARN, geo.ERROR)):
            c = got['actuators'][i].color
            assert (c.r, c.g, c.b) == pytest.approx(geo.LEVEL_COLOURS[level][:3])
        assert got['labels'][1].text == 'actuator_2 -80.00 N m'
        # The same turn as the tool's cylinder for an axis along -z (the singular case).
        assert z_to_quaternion((0.0, 0.0, -1.0)) == (1.0, 0.0, 0.0, 0.0)


@pytest.mark.ros
def test_node_refuses_a_state_without_every_joint(ros_context, spin):
    from sensor_msgs.msg import JointState

    with _visualization_rig(ros_context, rate=50.0) as (node, probe, pub, markers, executor):
        bad = JointState(name=['actuator_1', 'actuator_2'], position=[0.1, 0.2])
        pub.publish(bad)
        assert spin(executor, lambda: node.rejected == 1, 10.0)
        nan = _joint_state(5, (0.1, math.nan, 0.0, 0.0), (0.0, 0.0))
        pub.publish(nan)
        assert spin(executor, lambda: node.rejected == 2, 10.0)
        spin(executor, lambda: False, 0.1)
        assert markers == [] and node.published == 0


@pytest.mark.ros
def test_node_tf_static_latched_and_tf_decimated_by_stamp(ros_context, spin):
    from helpers import require_vendored_package
    require_vendored_package('tf2_msgs.msg')
    from tf2_msgs.msg import TFMessage

    from orthowrist_ros.nodes.visualization_node import TF_QOS, TF_STATIC_QOS

    with _visualization_rig(ros_context, tf_rate=50.0) as (node, probe, pub, _, executor):
        tf, static = [], []
        probe.create_subscription(TFMessage, '/tf', tf.append, TF_QOS)
        spin(executor, lambda: False, 0.2)
        # A subscriber that comes after the publication gets /tf_static (transient local).
        probe.create_subscription(TFMessage, '/tf_static', static.append, TF_STATIC_QOS)
        assert spin(executor, lambda: static, 10.0)
        assert [(t.header.frame_id, t.child_frame_id) for t in static[0].transforms] == [
            ('terminal', 'tool')]
        assert spin(executor, lambda: pub.get_subscription_count() > 0 and
                    probe.count_publishers('/tf') > 0, 10.0)
        # 100 states 1 ms apart (0.1 s of stamps): /tf at 50 Hz by the stamps, 5 messages.
        params = node.params.wrist()
        t0 = 2_000_000_000_000
        sent = {}
        for k in range(100):
            v = np.array([0.3 * math.sin(0.05 * k), 0.2 * math.cos(0.07 * k), -1.0])
            q = kin.inverse_kinematics(v / np.linalg.norm(v))[0]
            sent[t0 + k * 1_000_000] = q
            pub.publish(_joint_state(t0 + k * 1_000_000, q, (1.0, 2.0)))
            spin(executor, lambda: False, 0.002)
        assert spin(executor, lambda: len(tf) >= 5, 10.0)
        spin(executor, lambda: False, 0.3)
        stamps = [t.transforms[0].header.stamp.sec * 10**9
                  + t.transforms[0].header.stamp.nanosec for t in tf]
        assert stamps == [t0 + k * 20_000_000 for k in range(5)]
        for msg, stamp in zip(tf, stamps):
            assert [(t.header.frame_id, t.child_frame_id) for t in msg.transforms] == [
                ('wrist_base', 'proximal_1'), ('proximal_1', 'terminal'),
                ('wrist_base', 'proximal_2'), ('proximal_2', 'distal')]
            assert {t.header.stamp.nanosec for t in msg.transforms} == {stamp % 10**9}
            worst = tf_deviation(tf_poses(static[0], msg), sent[stamp], params.tool_length)
            assert worst < 1e-9
        # A stamp that goes back (a looping replay) is published at once.
        pub.publish(_joint_state(t0 - 10**9, sent[t0], (0.0, 0.0)))
        assert spin(executor, lambda: len(tf) == 6, 10.0)
        assert tf[-1].transforms[0].header.stamp.sec == (t0 - 10**9) // 10**9
        assert node.tf_published == 6


@pytest.mark.ros
def test_without_tf2_msgs_tf_is_off_and_said_once(ros_context, spin, monkeypatch):
    from orthowrist_ros.nodes import visualization_node as viz

    monkeypatch.setattr(viz, 'TFMessage', None)
    warned = []
    with _visualization_rig(ros_context, rate=50.0) as (node, probe, pub, markers, executor):
        monkeypatch.setattr(node._log, 'warning', lambda key, text: warned.append(text))
        node.set_parameters([Parameter('tf_rate', value=20.0)])  # builds the TF part again
        q = kin.inverse_kinematics(np.array(DIRECTIONS[1]))[0]
        assert spin(executor, lambda: pub.get_subscription_count() > 0, 10.0)
        pub.publish(_joint_state(10**12, q, (1.0, 2.0)))
        assert spin(executor, lambda: markers, 10.0)  # the markers go on
        assert warned == [viz.TF_MISSING] and 'tf2_msgs' in warned[0]
        assert node.tf_published == 0 and node.count_publishers('/tf') == 0


# --------------------------------------------------------------------------------------------
# A recorded bringup run

@pytest.mark.ros
@pytest.mark.slow
def test_bringup_records_the_new_topics(tmp_path, domain_id):
    import subprocess
    import sys
    from pathlib import Path

    import yaml
    from mcap_ros2._dynamic import generate_dynamic

    from helpers import ros_env, vendored_package
    from orthowrist_ros.bag.reader import BagReader
    from orthowrist_ros.model.parameters import load_parameters
    from orthowrist_ros.model.urdf import urdf_text

    root = ROOT
    exe = Path(sys.executable).parent / 'wrist_bringup'
    cmd = [str(exe), '--ros-args', '--params-file', str(root / 'config' / 'wrist.yaml'),
           '--params-file', str(root / 'config' / 'demo.yaml'),
           '-p', 'wrist_bringup:duration:=1.5', '-p', f'recorder:output_dir:={tmp_path}',
           '-p', 'recorder:output:=viz.mcap', '-p', 'recorder:discovery_period:=0.05',
           '-p', 'visualization_node:tf_rate:=500.0']
    proc = subprocess.Popen(cmd, env=ros_env(domain_id), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        out, _ = proc.communicate(timeout=90)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate(timeout=10)
    assert proc.returncode == 0, out[-3000:]
    reader = BagReader(tmp_path / 'viz.mcap')
    raw = list(reader.messages())
    assert reader.complete and not reader.damage
    channels = {c.topic: c for c in reader.channels.values()}
    want = {'/wrist_markers': 'visualization_msgs/msg/MarkerArray',
            '/tool_pose': 'geometry_msgs/msg/PoseStamped',
            '/robot_description': 'std_msgs/msg/String',
            '/joint_states': 'sensor_msgs/msg/JointState'}
    have_tf = vendored_package('tf2_msgs.msg')  # else no /tf: the rest stands (CI has it)
    if have_tf:
        want.update({'/tf': 'tf2_msgs/msg/TFMessage', '/tf_static': 'tf2_msgs/msg/TFMessage'})
    for topic, type_name in want.items():
        assert topic in channels, f'{topic} not recorded: {sorted(channels)}'
        assert channels[topic].type_name == type_name
    for topic in ('/robot_description', '/tf_static')[:2 if have_tf else 1]:
        assert offered_qos(channels[topic]) == [('transient_local', 'reliable')], topic
    decoded = decode_topics(raw, want)
    params = load_parameters(root / 'config' / 'wrist.yaml')
    assert [d.data for d in decoded['/robot_description']] == [
        urdf_text(params, source='the parameters of /visualization_node')]
    assert len(decoded['/wrist_markers']) > 5 and len(decoded['/tool_pose']) > 5
    for msg in decoded['/tool_pose']:
        p = msg.pose.position
        assert msg.header.frame_id == 'wrist_base'
        assert math.sqrt(p.x ** 2 + p.y ** 2 + p.z ** 2) == pytest.approx(params.tool_length)
    assert {m.header.frame_id for a in decoded['/wrist_markers'] for m in a.markers} == {
        'wrist_base'}
    # A TF buffer filled from the bag alone: /tf_static once, each /tf composed with it by
    # hand gives the model at the joint state of the same stamp, every link of the URDF.
    assert have_tf or not any(m.channel.topic in ('/tf', '/tf_static') for m in raw)
    if have_tf:
        deviations, first = bag_tf_deviations(decoded, params.tool_length)
        assert len(deviations) >= 200 and first < len(decoded['/tf']) / 2, (
            first, len(decoded['/tf']))
        assert max(deviations) < 1e-9
    # Every topic docs/foxglove-layout.json draws is in such a bag (the script's output aside),
    # and its script reads statuses the bag has.
    import json
    layout = json.loads((root / 'docs' / 'foxglove-layout.json').read_text())
    used = set()
    for config in layout['configById'].values():
        used |= {p['value'].split('.')[0] for p in config.get('paths', [])}
        used |= set(config.get('topics', {}))
        if 'topicToRender' in config:
            used.add(config['topicToRender'])
        used |= {layer['topic'] for layer in config.get('layers', {}).values()
                 if 'topic' in layer}
    assert used - set(channels) == {'/studio_script/torque_limits'}
    # The 3D panel draws the URDF of robot_description, moved by the recorded TF frames.
    panel = layout['configById']['3D!wrist']
    assert [(layer['sourceType'], layer['topic']) for layer in panel['layers'].values()
            if layer['layerId'] == 'foxglove.Urdf'] == [('topic', '/robot_description')]
    assert panel['followTf'] == 'wrist_base'
    assert {k.split(':', 1)[1] for k in panel['transforms']} == {'wrist_base', 'tool',
                                                                 *kin.BODY_NAMES}
    names = set()
    for m in raw:
        if m.channel.topic == '/diagnostics':
            decode = generate_dynamic(m.channel.type_name, m.channel.definition)
            names |= {s.name for s in decode[m.channel.type_name](m.data).status}
    script = layout['userNodes']['torque-limits']['sourceCode']
    assert 'dynamics_node: (actuator_[12]) (torque|torque_rms)' in script
    assert {f'dynamics_node: actuator_{i} {k}' for i in (1, 2)
            for k in ('torque', 'torque_rms')} <= names
    # The script's pattern (the same syntax in JavaScript and Python) takes the statuses of a
    # namespaced wrist too ('left/dynamics_node: ...'), and no other node's.
    import re
    pattern = re.compile(re.search(r'const match = /(.*?)/\.exec', script).group(1))
    assert {n for n in names if pattern.match(n)} == {
        f'dynamics_node: actuator_{i} {k}' for i in (1, 2) for k in ('torque', 'torque_rms')}
    assert pattern.match('left/dynamics_node: actuator_2 torque_rms').groups() == (
        'actuator_2', 'torque_rms')
    assert not pattern.match('motor_node: actuator_1 torque')
    assert not pattern.match('left/dynamics_node: actuator_1 speed')

    # rosbags (another decoder, with the bag's own rosbag2 metadata and schema texts) reads the
    # new topics too.
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    with open(tmp_path / 'viz.mcap', 'rb') as stream:
        meta = [m for m in make_reader(stream).iter_metadata() if m.name == 'rosbag2'][0]
    info = yaml.safe_load(meta.metadata['serialized_metadata'])
    bagdir = tmp_path / 'rosbags'
    bagdir.mkdir()
    (bagdir / 'viz.mcap').symlink_to(tmp_path / 'viz.mcap')
    (bagdir / 'metadata.yaml').write_text(yaml.safe_dump({'rosbag2_bagfile_information': info}))
    seen = {}
    with AnyReader([bagdir]) as reader:
        wanted = [c for c in reader.connections if c.topic in want]
        for conn, _, data in reader.messages(connections=wanted):
            msg = reader.deserialize(data, conn.msgtype)
            seen[conn.topic] = msg
    assert set(seen) == set(want)
    assert seen['/robot_description'].data.startswith('<?xml')
    if have_tf:
        assert seen['/tf'].transforms[0].child_frame_id == 'proximal_1'
    assert {m.ns for m in seen['/wrist_markers'].markers} >= {
        'links', 'pins', 'tool', 'actuators', 'tool_axis', 'trail', 'workspace', 'coms'}


@pytest.mark.ros
def test_a_wrist_parameter_change_republishes_the_urdf(ros_context, spin):
    from rclpy.node import Node
    from std_msgs.msg import String

    from orthowrist_ros.runtime.spin import make_executor
    from orthowrist_ros.nodes.visualization_node import DESCRIPTION_QOS, VisualizationNode

    node = VisualizationNode(context=ros_context)
    probe = Node('visualization_probe', context=ros_context)
    descriptions = []
    probe.create_subscription(String, 'robot_description', descriptions.append,
                              DESCRIPTION_QOS)
    executor = make_executor(ros_context)
    executor.add_node(node)
    executor.add_node(probe)
    try:
        assert spin(executor, lambda: len(descriptions) == 1, 10.0)
        assert '<origin xyz="0.0 0.0 -0.15"' in descriptions[0].data
        result = node.set_parameters([Parameter('tool.length', value=0.2)])[0]
        assert result.successful, result.reason
        assert spin(executor, lambda: len(descriptions) == 2, 10.0)
        assert '<origin xyz="0.0 0.0 -0.2"' in descriptions[1].data
        # A refused value changes nothing and publishes nothing; a rate change publishes no URDF.
        bad = node.set_parameters([Parameter('tool.length', value=-1.0)])[0]
        assert not bad.successful and 'tool.length' in bad.reason
        assert node.set_parameters([Parameter('rate', value=10.0)])[0].successful
        spin(executor, lambda: False, 0.2)
        assert len(descriptions) == 2 and node.wrist.tool_length == 0.2
    finally:
        executor.shutdown(timeout_sec=0.5)
        probe.destroy_node()
        node.destroy_node()
