"""URDF of the wrist, generated from the wrist parameters (plain Python, no ROS).

    orthowrist urdf [--config FILE] > wrist.urdf

URDF holds trees only, so the closed chain is written as its two serial branches,
wrist_base -> proximal_1 -> terminal -> tool (actuator_1, passive_3, the fixed tool_tip joint)
and wrist_base -> proximal_2 -> distal (actuator_2, passive_4); the terminal-distal joint about
the tool axis closes the loop and is left out. joint_states carries all four joints, so
robot_state_publisher gives the whole TF tree. Every joint origin is at O with the body frames
of model.kinematics (identity at the zero configuration); axes e1 = -y, e2 = +x, e3 = +x (in
proximal_1), e4 = -y (in proximal_2); the tool frame sits at the tool tip, L along v = -z of the
terminal. Masses, centres of mass and inertias about the COM (body frames) come from the
parameters; visuals are the display shapes of model.geometry (arcs as chords of cylinders).
"""

import math
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

from . import geometry as geo
from .kinematics import BODY_NAMES
from .parameters import BodyParameters, WristParameters

ROBOT_NAME = 'orthowrist_wrist'

# RGBA per link (the markers and the animation use the same).
LINK_COLOURS = {
    'wrist_base': (0.35, 0.35, 0.40, 1.0),
    'proximal_1': (0.20, 0.45, 0.80, 1.0),
    'proximal_2': (0.85, 0.45, 0.15, 1.0),
    'terminal': (0.55, 0.30, 0.70, 1.0),
    'distal': (0.25, 0.65, 0.65, 1.0),
    'tool': (0.80, 0.80, 0.80, 1.0),
}

# name, parent, child, axis in the parent's frame (= child's at the zero configuration)
JOINTS = (
    ('actuator_1', 'wrist_base', 'proximal_1', (0.0, -1.0, 0.0)),
    ('passive_3', 'proximal_1', 'terminal', (1.0, 0.0, 0.0)),
    ('actuator_2', 'wrist_base', 'proximal_2', (1.0, 0.0, 0.0)),
    ('passive_4', 'proximal_2', 'distal', (0.0, -1.0, 0.0)),
)
TOOL_JOINT = 'tool_tip'
ROOT_LINK = 'wrist_base'
ZERO = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class UrdfJoint:
    """One joint of the URDF: what its <joint> element says.

    kind: 'revolute' or 'fixed'; xyz [m] and rpy [rad] of the origin in the parent link's
    frame; axis: unit rotation axis in the joint frame (revolute; ZERO for a fixed joint).
    """

    name: str
    kind: str
    parent: str
    child: str
    xyz: Tuple[float, float, float] = ZERO
    rpy: Tuple[float, float, float] = ZERO
    axis: Tuple[float, float, float] = ZERO


def urdf_joints(params: WristParameters) -> Tuple[UrdfJoint, ...]:
    """Return the joints the URDF of `params` has, in its order (the moving ones first)."""
    moving = tuple(UrdfJoint(name, 'revolute', parent, child, axis=axis)
                   for name, parent, child, axis in JOINTS)
    return moving + (UrdfJoint(TOOL_JOINT, 'fixed', 'terminal', 'tool',
                               xyz=(0.0, 0.0, -params.tool_length)),)


def link_names() -> Tuple[str, ...]:
    """Return the URDF's link names, the root first (the TF frames have these names)."""
    return tuple(LINK_COLOURS)


def _f(x: float) -> str:
    # Shortest text that reads back as the same double (the FK test asks 1e-9); no '-0'.
    x = float(x)
    return repr(0.0 if x == 0.0 else x)


def _g(x: float) -> str:
    # Display shapes: 12 significant digits are plenty (and read better).
    return _f(float(f'{float(x):.12g}'))


def _v(values: Sequence[float], fmt=_f) -> str:
    return ' '.join(fmt(c) for c in values)


def _cylinder(seg: geo.Segment, frame_offset: Sequence[float] = (0.0, 0.0, 0.0),
              material: Optional[str] = None) -> List[str]:
    a = [seg.a[i] - frame_offset[i] for i in range(3)]
    b = [seg.b[i] - frame_offset[i] for i in range(3)]
    d = [b[i] - a[i] for i in range(3)]
    length = math.sqrt(sum(c * c for c in d))
    unit = [c / length for c in d]
    centre = [(a[i] + b[i]) / 2.0 for i in range(3)]
    return [f'    <visual name="{seg.name}">',
            f'      <origin xyz="{_v(centre, _g)}" rpy="{_v(geo.direction_rpy(unit), _g)}"/>',
            f'      <geometry><cylinder radius="{_g(seg.diameter / 2.0)}" '
            f'length="{_g(length)}"/></geometry>',
            f'      <material name="{material or seg.body}_colour"/>',
            '    </visual>']


def _inertial(body: BodyParameters) -> List[str]:
    i = body.inertia
    return ['    <inertial>',
            f'      <origin xyz="{_v(body.com)}" rpy="0.0 0.0 0.0"/>',
            f'      <mass value="{_f(body.mass)}"/>',
            f'      <inertia ixx="{_f(i[0, 0])}" ixy="{_f(i[0, 1])}" ixz="{_f(i[0, 2])}" '
            f'iyy="{_f(i[1, 1])}" iyz="{_f(i[1, 2])}" izz="{_f(i[2, 2])}"/>',
            '    </inertial>']


def urdf_text(params: WristParameters, source: Optional[str] = None,
              robot_name: str = ROBOT_NAME) -> str:
    """Return the URDF (XML text) of the wrist described by `params`.

    source: what the parameters came from, written in the header comment.
    """
    bodies = {b.name: b for b in params.bodies}
    act = params.actuators
    lines = ['<?xml version="1.0"?>',
             f'<!-- Orthoglide 5-axis spherical parallel wrist, generated by `orthowrist urdf`'
             f' from {source or params.source}. Do not edit: generate it again. -->',
             '<!-- The closed chain as two serial branches; the terminal-distal joint about '
             'the tool axis (v = -z) closes the loop and is not written. -->',
             f'<robot name="{robot_name}">']
    for link, rgba in LINK_COLOURS.items():
        lines.append(f'  <material name="{link}_colour"><color rgba="{_v(rgba)}"/></material>')
    # The base: the two actuator housings.
    lines.append('  <link name="wrist_base">')
    for seg in geo.HOUSINGS:
        lines += _cylinder(seg)
    lines.append('  </link>')
    for name in BODY_NAMES:
        lines.append(f'  <link name="{name}">')
        lines += _inertial(bodies[name])
        for seg in geo.arc_chords(geo.ARC_OF[name]):
            lines += _cylinder(seg)
        for seg in geo.PINS:
            if seg.body == name:
                lines += _cylinder(seg)
        lines.append('  </link>')
    # The tool frame is at the tip (tool_tip's origin); its cylinder runs back along +z.
    tip = (0.0, 0.0, -params.tool_length)
    lines.append('  <link name="tool">')
    if params.tool_length > geo.ARC_OF['terminal'].radius:
        lines += _cylinder(geo.tool_segment(params.tool_length), frame_offset=tip,
                           material='tool')
    lines.append('  </link>')
    for joint in urdf_joints(params):
        lines += [f'  <joint name="{joint.name}" type="{joint.kind}">',
                  f'    <parent link="{joint.parent}"/>',
                  f'    <child link="{joint.child}"/>',
                  f'    <origin xyz="{_v(joint.xyz)}" rpy="{_v(joint.rpy)}"/>']
        if joint.kind == 'revolute':
            actuated = joint.name.startswith('actuator')
            # Passive joints carry no drive torque; every joint moves within the cone's
            # tilt (|q_i| <= tilt < max_tilt for each of the four closed-form angles).
            lines += [f'    <axis xyz="{_v(joint.axis)}"/>',
                      f'    <limit lower="{_f(-params.max_tilt)}" '
                      f'upper="{_f(params.max_tilt)}" '
                      f'effort="{_f(act.max_torque if actuated else 0.0)}" '
                      f'velocity="{_f(act.max_joint_speed)}"/>']
        lines.append('  </joint>')
    lines.append('</robot>')
    return '\n'.join(lines) + '\n'
