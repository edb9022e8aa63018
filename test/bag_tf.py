"""A bag's TF frames composed by hand and held against the model (the tests' TF buffer).

decode_topics decodes chosen topics of a bag's messages with mcap_ros2's decoder, built from
the bag's own schema texts (no tf2_msgs install needed); offered_qos reads a channel's
offered QoS profiles as the recorder wrote them; tf_poses composes one /tf with /tf_static
from `wrist_base` down, and tf_deviation says how far those frames are from the model at the
joint angles; bag_tf_deviations does it for every /tf of a bag whose joint state is in it.
Rotations are matrices (3, 3), origins [m] in `wrist_base`.
"""

from typing import Dict, Iterable, List, Sequence, Tuple

import numpy as np
import yaml

from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.body_kinematics import body_rotations
from orthowrist_ros.model.terminal_orientation import quaternion_to_matrix

TF, TF_STATIC, JOINT_STATES = '/tf', '/tf_static', '/joint_states'


def decode_topics(raw: Iterable, topics: Sequence[str]) -> Dict[str, list]:
    """Return the decoded messages of each of `topics` (in bag order) from BagReader messages."""
    from mcap_ros2._dynamic import generate_dynamic

    out: Dict[str, list] = {t: [] for t in topics}
    decoders = {}
    for m in raw:
        if m.channel.topic not in out:
            continue
        if m.channel.id not in decoders:
            decoders[m.channel.id] = generate_dynamic(
                m.channel.type_name, m.channel.definition)[m.channel.type_name]
        out[m.channel.topic].append(decoders[m.channel.id](m.data))
    return out


def offered_qos(channel) -> List[Tuple[str, str]]:
    """Return (durability, reliability) of each QoS profile a channel's publishers offered."""
    return [(p['durability'], p['reliability'])
            for p in yaml.safe_load(channel.qos_profiles_yaml)]


def tf_poses(static, moving) -> Dict[str, Tuple[np.ndarray, np.ndarray]]:
    """Return every frame's (rotation, origin) in wrist_base from two TFMessages, by hand."""
    edges = {}
    for msg in (static, moving):
        for t in msg.transforms:
            r, p = t.transform.rotation, t.transform.translation
            edges[t.child_frame_id] = (t.header.frame_id, quaternion_to_matrix(
                np.array([[r.x, r.y, r.z, r.w]]))[0], np.array([p.x, p.y, p.z]))
    poses = {'wrist_base': (np.eye(3), np.zeros(3))}

    def pose(frame):
        if frame not in poses:
            parent, rot, origin = edges[frame]
            pr, po = pose(parent)
            poses[frame] = (pr @ rot, po + pr @ origin)
        return poses[frame]
    for frame in edges:
        pose(frame)
    return poses


def tf_deviation(poses, q: Sequence[float], tool_length: float) -> float:
    """Return the largest deviation of the TF frames from the model at joint angles q [rad].

    Asserts that the frames are every link of the URDF: wrist_base, the four bodies, tool.
    """
    v = kin.forward_kinematics(np.asarray(q[:2])[None, :])[0]  # the actuators alone
    rot = body_rotations(np.asarray(q)[None, :])[0]
    assert set(poses) == {'wrist_base', 'tool', *kin.BODY_NAMES}
    err = [np.abs(poses['wrist_base'][0] - np.eye(3)).max()]
    for b, link in enumerate(kin.BODY_NAMES):
        err += [np.abs(poses[link][0] - rot[b]).max(), np.abs(poses[link][1]).max()]
    for link in ('terminal', 'distal', 'tool'):
        err.append(np.abs(-poses[link][0][:, 2] - v).max())
    err.append(np.abs(poses['tool'][1] - tool_length * v).max())
    return max(err)


def _stamp(header) -> Tuple[int, int]:
    return header.stamp.sec, header.stamp.nanosec


def bag_tf_deviations(decoded: Dict[str, list], tool_length: float) -> Tuple[List[float], int]:
    """Compose each /tf of a bag with its one /tf_static; return (deviations, first).

    decoded: decode_topics of /tf, /tf_static and /joint_states. first is the index of the
    first /tf whose stamp has a joint state in the bag (visualization_node may draw the first
    states before the recorder subscribed to them); every /tf from it on must have its state,
    and deviations are those /tf's tf_deviation at it.
    """
    assert len(decoded[TF_STATIC]) == 1, len(decoded[TF_STATIC])
    states = {_stamp(m.header): dict(zip(m.name, m.position)) for m in decoded[JOINT_STATES]}
    tf = [(msg, _stamp(msg.transforms[0].header)) for msg in decoded[TF]]
    first = next((k for k, (_, stamp) in enumerate(tf) if stamp in states), len(tf))
    deviations = []
    for msg, stamp in tf[first:]:
        assert stamp in states, f'a /tf at {stamp} has no joint state in the bag'
        q = [states[stamp][n] for n in kin.JOINT_NAMES]
        deviations.append(tf_deviation(tf_poses(decoded[TF_STATIC][0], msg), q, tool_length))
    return deviations, first
