"""The URDF's transforms from joint positions, as robot_state_publisher computes them (no ROS).

Each URDF joint places its child link in its parent link: T = origin (xyz, rpy) composed with
the joint's own motion, for a revolute joint a rotation by its position about its axis (in
the joint frame). robot_state_publisher sends the fixed joints once (/tf_static) and the
moving ones for every joint state (/tf); composing them from the root, parent to child, gives
every link's pose in the root frame, `wrist_base`. A transform is (translation [m], rotation
as a unit quaternion (x, y, z, w)), the form of geometry_msgs/Transform; plain floats, so a
joint state costs a few multiplications per joint and no array.
"""

import math
from typing import Dict, Iterable, List, Sequence, Tuple

from ..errors import InputError
from .urdf import UrdfJoint

Vec3 = Tuple[float, float, float]
Quat = Tuple[float, float, float, float]
Transform = Tuple[Vec3, Quat]
IDENTITY: Transform = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))


def quaternion_multiply(a: Quat, b: Quat) -> Quat:
    """Return the Hamilton product a b of quaternions (x, y, z, w): rotation b, then a."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def rotate(q: Quat, v: Vec3) -> Vec3:
    """Return the vector v rotated by the unit quaternion q (x, y, z, w)."""
    x, y, z, w = q
    vx, vy, vz = v
    # v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
    return (vx + w * tx + y * tz - z * ty,
            vy + w * ty + z * tx - x * tz,
            vz + w * tz + x * ty - y * tx)


def compose(a: Transform, b: Transform) -> Transform:
    """Return a b: the frame b (given in frame a) in the frame a is given in."""
    (ta, qa), (tb, qb) = a, b
    r = rotate(qa, tb)
    return ((ta[0] + r[0], ta[1] + r[1], ta[2] + r[2]), quaternion_multiply(qa, qb))


def rpy_quaternion(rpy: Sequence[float]) -> Quat:
    """Return the quaternion of URDF roll, pitch, yaw [rad]: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = (0.5 * float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), \
        math.cos(y), math.sin(y)
    return (sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def axis_angle_quaternion(axis: Sequence[float], angle: float) -> Quat:
    """Return the quaternion of a rotation by `angle` [rad] about the unit `axis`."""
    s, c = math.sin(0.5 * angle), math.cos(0.5 * angle)
    return (axis[0] * s, axis[1] * s, axis[2] * s, c)


def rotation_matrix(q: Quat) -> Tuple[float, ...]:
    """Return the rotation matrix of a unit quaternion (x, y, z, w), 9 floats by rows."""
    x, y, z, w = q
    return (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w),
            2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w),
            2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y))


class TfTree:
    """The transforms of a URDF's joints: the fixed ones once, the moving ones per state.

    joints: the URDF's joints (model.urdf.urdf_joints); position_names: the order of the
    positions `moving` takes (the joint_states order, kinematics.JOINT_NAMES). Every
    revolute joint must be named there; the links must form one tree.
    """

    def __init__(self, joints: Iterable[UrdfJoint], position_names: Sequence[str]) -> None:
        """Check the tree, fix the order of the transforms, precompute the origins."""
        self.joints = tuple(joints)
        kinds = {j.kind for j in self.joints} - {'revolute', 'fixed'}
        if kinds:
            raise InputError(f'joint kinds {sorted(kinds)} are not handled (revolute, fixed)')
        children = [j.child for j in self.joints]
        twice = sorted({c for c in children if children.count(c) > 1})
        if twice:
            raise InputError(f'links {twice} have more than one parent joint')
        roots = sorted({j.parent for j in self.joints} - set(children))
        if len(roots) != 1:
            raise InputError(f'the joints form {len(roots)} trees (roots {roots}), not one')
        self.root = roots[0]
        self.fixed = tuple(j for j in self.joints if j.kind == 'fixed')
        self.moving = tuple(j for j in self.joints if j.kind == 'revolute')
        index = {name: i for i, name in enumerate(position_names)}
        missing = [j.name for j in self.moving if j.name not in index]
        if missing:
            raise InputError(f'moving joints {missing} are not among the positions '
                             f'{list(position_names)}')
        self._index = tuple(index[j.name] for j in self.moving)
        self._origin = {j.name: (tuple(float(c) for c in j.xyz), rpy_quaternion(j.rpy))
                        for j in self.joints}
        self._identity_rotation = tuple(self._origin[j.name][1] == IDENTITY[1]
                                        for j in self.moving)
        self.links = (self.root,) + tuple(children)

    def static_transforms(self) -> List[Tuple[str, str, Transform]]:
        """Return (parent, child, transform) of every fixed joint (/tf_static)."""
        return [(j.parent, j.child, self._origin[j.name]) for j in self.fixed]

    def moving_frames(self) -> List[Tuple[str, str]]:
        """Return (parent, child) of every moving joint, in the order of `moving_values`."""
        return [(j.parent, j.child) for j in self.moving]

    def moving_values(self, positions: Sequence[float]) -> List[float]:
        """Return translation (3) and rotation (4) of each moving joint, flat (7 n floats).

        positions [rad] in the order of position_names; the transforms in moving_frames'.
        """
        out: List[float] = []
        for joint, i, plain in zip(self.moving, self._index, self._identity_rotation):
            t, r = self._origin[joint.name]
            q = axis_angle_quaternion(joint.axis, positions[i])
            out += t
            out += q if plain else quaternion_multiply(r, q)
        return out

    def moving_transforms(self, positions: Sequence[float]) -> List[Tuple[str, str, Transform]]:
        """Return (parent, child, transform) of every moving joint for `positions` [rad]."""
        v = self.moving_values(positions)
        return [(parent, child, (tuple(v[7 * k:7 * k + 3]), tuple(v[7 * k + 3:7 * k + 7])))
                for k, (parent, child) in enumerate(self.moving_frames())]

    def link_transforms(self, positions: Sequence[float]) -> Dict[str, Transform]:
        """Return every link's pose in the root frame: the joints composed parent to child."""
        return compose_tree(self.root, self.static_transforms()
                            + self.moving_transforms(positions))


def compose_tree(root: str, edges: Iterable[Tuple[str, str, Transform]]) -> Dict[str, Transform]:
    """Return each frame's pose in `root` from (parent, child, transform) edges, as a TF buffer.

    A frame that no chain of edges joins to `root` is left out.
    """
    by_parent: Dict[str, List[Tuple[str, Transform]]] = {}
    for parent, child, transform in edges:
        by_parent.setdefault(parent, []).append((child, transform))
    out = {root: IDENTITY}
    todo = [root]
    while todo:
        parent = todo.pop()
        for child, transform in by_parent.get(parent, ()):
            if child not in out:
                out[child] = compose(out[parent], transform)
                todo.append(child)
    return out
