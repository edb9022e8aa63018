"""Display geometry of the wrist, shared by the URDF, the markers and the animation (no ROS).

Every body only rotates about the wrist centre O, so a shape is drawn in its body frame and
turned by the body rotation of model.kinematics (body frames coincide with `wrist_base` at the
zero configuration). The shapes are for display only (the dynamics uses the inertial
parameters): each moving link is a quarter arc about O between the directions of its two
joint axes, at its own radius so that the nested arcs do not overlap:

    proximal_1  r 0.09 m  from e1 = -y (actuator_1) to e3 = +x (passive_3)
    proximal_2  r 0.11 m  from e2 = +x (actuator_2) to e4 = -y (passive_4)
    terminal    r 0.07 m  from e3 = +x (passive_3) to v = -z (tool axis)
    distal      r 0.13 m  from e4 = -y (passive_4) to v = -z (tool axis)

A pin (short cylinder along a joint axis) joins two arcs of different radii; the tool is a
cylinder along v from the terminal arc to the tool tip at `tool.length`; each actuator is a
housing on the base, along its axis, outside its proximal arc. All lengths in metres, points
in the frame named (body frame or `wrist_base`).
"""

import math
from collections import deque
from dataclasses import dataclass
from typing import Deque, Dict, Sequence, Tuple

import numpy as np

from . import kinematics as kin
from ..errors import InputError

Vec = Tuple[float, float, float]

X: Vec = (1.0, 0.0, 0.0)
MINUS_Y: Vec = (0.0, -1.0, 0.0)
MINUS_Z: Vec = (0.0, 0.0, -1.0)

LINK_THICKNESS = 0.012  # diameter of the arcs and pins [m]
TOOL_DIAMETER = 0.010
HOUSING_DIAMETER = 0.036
HOUSING_LENGTH = 0.05


@dataclass(frozen=True)
class Arc:
    """A quarter arc of `radius` about O from unit `start` to unit `end` (perpendicular)."""

    body: str
    radius: float
    start: Vec
    end: Vec

    def points(self, n: int = 17) -> np.ndarray:
        """Return n samples (n, 3) along the arc in its body frame [m], start to end."""
        t = np.linspace(0.0, math.pi / 2.0, n)[:, None]
        return self.radius * (np.cos(t) * np.array(self.start) + np.sin(t) * np.array(self.end))


@dataclass(frozen=True)
class Segment:
    """A cylinder from `a` to `b` [m] in the frame of `body` ('wrist_base' for the base)."""

    name: str
    body: str
    a: Vec
    b: Vec
    diameter: float


ARCS: Tuple[Arc, ...] = (
    Arc('proximal_1', 0.09, MINUS_Y, X),
    Arc('proximal_2', 0.11, X, MINUS_Y),
    Arc('terminal', 0.07, X, MINUS_Z),
    Arc('distal', 0.13, MINUS_Y, MINUS_Z),
)
ARC_OF: Dict[str, Arc] = {arc.body: arc for arc in ARCS}


def _along(axis: Vec, r0: float, r1: float) -> Tuple[Vec, Vec]:
    return (tuple(r0 * c for c in axis), tuple(r1 * c for c in axis))


# Pins: each drawn in the body that carries the joint's outer end.
PINS: Tuple[Segment, ...] = (
    Segment('passive_3', 'proximal_1', *_along(X, 0.07, 0.09), LINK_THICKNESS),
    Segment('passive_4', 'proximal_2', *_along(MINUS_Y, 0.11, 0.13), LINK_THICKNESS),
    Segment('tool_axis', 'distal', *_along(MINUS_Z, 0.07, 0.13), LINK_THICKNESS),
)

# Actuator housings on the base, along e1 and e2, just outside their proximal arc.
HOUSINGS: Tuple[Segment, ...] = (
    Segment('actuator_1', 'wrist_base', *_along(MINUS_Y, 0.095, 0.095 + HOUSING_LENGTH),
            HOUSING_DIAMETER),
    Segment('actuator_2', 'wrist_base', *_along(X, 0.115, 0.115 + HOUSING_LENGTH),
            HOUSING_DIAMETER),
)


def tool_segment(tool_length: float) -> Segment:
    """Return the tool: a cylinder along v (terminal frame) from the terminal arc to the tip."""
    r0 = min(ARC_OF['terminal'].radius, tool_length)
    return Segment('tool', 'terminal', *_along(MINUS_Z, r0, tool_length), TOOL_DIAMETER)


def arc_chords(arc: Arc, count: int = 6) -> Tuple[Segment, ...]:
    """Return the arc as `count` straight cylinders (chords) in its body frame (URDF)."""
    p = arc.points(count + 1)
    return tuple(Segment(f'{arc.body}_arc_{i}', arc.body, tuple(p[i]), tuple(p[i + 1]),
                         LINK_THICKNESS) for i in range(count))


# --------------------------------------------------------------------------------------------
# The mechanism at one configuration

BODY_INDEX = {name: i for i, name in enumerate(kin.BODY_NAMES)}


@dataclass
class MechanismPose:
    """Every drawn point of the wrist at joint angles q, in `wrist_base` [m].

    rotations: (4, 3, 3) body orientations in kin.BODY_NAMES order; arcs: body -> (n, 3);
    pins, housings: name -> (2, 3) end points; tool: (2, 3); tool_tip (3,) = L v;
    tool_direction: v (3,) of the terminal (chain 1); distal_direction: v of the distal
    (chain 2; equal to tool_direction on a closed chain); coms: body -> (3,).
    """

    q: Tuple[float, float, float, float]
    rotations: np.ndarray
    arcs: Dict[str, np.ndarray]
    pins: Dict[str, np.ndarray]
    housings: Dict[str, np.ndarray]
    tool: np.ndarray
    tool_tip: np.ndarray
    tool_direction: np.ndarray
    distal_direction: np.ndarray
    coms: Dict[str, np.ndarray]


def _rotation(rotations: np.ndarray, body: str) -> np.ndarray:
    return np.eye(3) if body == 'wrist_base' else rotations[BODY_INDEX[body]]


def segment_points(seg: Segment, rotations: np.ndarray) -> np.ndarray:
    """End points (2, 3) of a segment in wrist_base for body rotations (4, 3, 3)."""
    return np.array([seg.a, seg.b]) @ _rotation(rotations, seg.body).T


def body_rotation_values(q: Sequence[float]) -> Tuple[float, ...]:
    """Return the 36 entries of body_kinematics.body_rotations for one q (body, row, column).

    R_p1 = Ry(-q1), R_p2 = Rx(q2), R_t = R_p1 Rx(th3), R_d = R_p2 Ry(-th4), multiplied out.
    """
    q1, q2, q3, q4 = (float(x) for x in q)
    c1, s1, c2, s2 = math.cos(q1), math.sin(q1), math.cos(q2), math.sin(q2)
    c3, s3, c4, s4 = math.cos(q3), math.sin(q3), math.cos(q4), math.sin(q4)
    return (c1, 0.0, -s1, 0.0, 1.0, 0.0, s1, 0.0, c1,
            1.0, 0.0, 0.0, 0.0, c2, -s2, 0.0, s2, c2,
            c1, -s1 * s3, -s1 * c3, 0.0, c3, -s3, s1, c1 * s3, c1 * c3,
            c4, 0.0, -s4, -s2 * s4, c2, -s2 * c4, c2 * s4, s2, c2 * c4)


class Mechanism:
    """The drawn shapes of one wrist, placed for any joint angles by `pose`.

    Every body-frame point (arc samples, the segment the body carries, its centre of mass,
    the tool axis -z) is stacked once, so a pose is one batched product.
    """

    def __init__(self, tool_length: float, coms: Dict[str, Sequence[float]] = None,
                 arc_points: int = 17) -> None:
        """Stack the shapes for `tool_length` [m], optional centres of mass (body frames)."""
        self.tool_length = float(tool_length)
        self.arc_points = n = int(arc_points)
        self.coms = {b: np.asarray(c, dtype=float) for b, c in (coms or {}).items()}
        unknown = set(self.coms) - set(BODY_INDEX)
        if unknown:
            raise InputError(f'centres of mass of unknown bodies {sorted(unknown)}')
        tool = tool_segment(self.tool_length)
        # Each body carries one segment: a pin, or the tool.
        self.segments = {seg.body: seg for seg in PINS + (tool,)}
        local = np.zeros((len(kin.BODY_NAMES), n + 4, 3))
        for i, body in enumerate(kin.BODY_NAMES):
            seg = self.segments[body]
            local[i, :n] = ARC_OF[body].points(n)
            local[i, n:n + 2] = seg.a, seg.b
            if body in self.coms:
                local[i, n + 2] = self.coms[body]
            local[i, n + 3] = MINUS_Z
        self._local = local
        self.housings = {seg.name: segment_points(seg, None) for seg in HOUSINGS}
        for ends in self.housings.values():
            ends.setflags(write=False)  # shared by every pose

    def pose(self, q: Sequence[float]) -> MechanismPose:
        """Place every shape for joint angles q = (q1, q2, th3, th4) [rad]."""
        n = self.arc_points
        rot = np.array(body_rotation_values(q)).reshape(4, 3, 3)
        # Rows of local @ R^T are R p: every point of every body at once.
        world = np.matmul(self._local, rot.transpose(0, 2, 1))
        ends = {body: world[i, n:n + 2] for i, body in enumerate(kin.BODY_NAMES)}
        terminal, distal = BODY_INDEX['terminal'], BODY_INDEX['distal']
        return MechanismPose(
            tuple(float(x) for x in q), rot,
            {body: world[i, :n] for i, body in enumerate(kin.BODY_NAMES)},
            {seg.name: ends[seg.body] for seg in PINS}, self.housings,
            ends['terminal'], world[terminal, n + 1], world[terminal, n + 3],
            world[distal, n + 3], {b: world[BODY_INDEX[b], n + 2] for b in self.coms})


def mechanism_pose(q: Sequence[float], tool_length: float,
                   coms: Dict[str, Sequence[float]] = None, arc_points: int = 17
                   ) -> MechanismPose:
    """Place every shape for joint angles q = (q1, q2, th3, th4) [rad].

    coms: body -> centre of mass in its body frame [m] (WristParameters.bodies), optional.
    (Mechanism keeps the stacked shapes for many poses of one wrist.)
    """
    q4 = np.asarray(q, dtype=float).reshape(4)
    return Mechanism(tool_length, coms, arc_points).pose(q4)


def workspace_rim(max_tilt: float, length: float, n: int = 48) -> np.ndarray:
    """Return the closed rim (n + 1, 3) of the workspace cone (half-angle max_tilt) at `length`."""
    d = np.linspace(0.0, 2.0 * math.pi, n + 1)
    s, c = math.sin(max_tilt), math.cos(max_tilt)
    return length * np.stack([s * np.cos(d), s * np.sin(d), np.full_like(d, -c)], axis=1)


# --------------------------------------------------------------------------------------------
# Torque margin levels (as the diagnostics: dynamics_node's torque and torque_rms statuses)

OK, WARN, ERROR = 0, 1, 2
# Green / amber / red, RGBA in [0, 1].
LEVEL_COLOURS = {OK: (0.20, 0.70, 0.30, 1.0), WARN: (1.00, 0.65, 0.00, 1.0),
                 ERROR: (0.90, 0.10, 0.10, 1.0)}


def torque_level(torque: float, rms: float, continuous: float, peak: float) -> int:
    """Level of one actuator: ERROR when |torque| > peak, WARN when rms > continuous [N m].

    The diagnostics' rules (interface.md): the peak rating bounds the instantaneous torque,
    the continuous rating the RMS over a sliding window. A non-finite torque is ERROR.
    """
    if not (math.isfinite(torque) and math.isfinite(rms)):
        return ERROR
    if abs(torque) > peak:
        return ERROR
    if rms > continuous:
        return WARN
    return OK


class TipTrail:
    """Tool-tip positions of the last `duration` s, oldest first (time passed explicitly)."""

    def __init__(self, duration: float, max_points: int = 2000) -> None:
        """Keep points younger than `duration` [s], at most `max_points` of them."""
        if not (math.isfinite(duration) and duration >= 0.0):
            raise InputError(f'trail duration must be finite and >= 0, got {duration}')
        self.duration = float(duration)
        # (t, x, y, z) as plain floats; one array of them is made when asked for.
        self._points: Deque[Tuple[float, float, float, float]] = deque(
            maxlen=max(1, int(max_points)))
        self._array = None  # (n, 4) of _points, until the next add

    def add(self, t: float, point: Sequence[float]) -> None:
        """Add the tip at time t [s]; a time before the last restarts the trail (a replay)."""
        t = float(t)
        if self._points and t < self._points[-1][0]:
            self._points.clear()
        x, y, z = point
        self._points.append((t, float(x), float(y), float(z)))
        start = t - self.duration
        while self._points[0][0] < start:
            self._points.popleft()
        self._array = None

    def __len__(self) -> int:
        """Return the number of points held."""
        return len(self._points)

    def _rows(self) -> np.ndarray:
        if self._array is None:
            self._array = (np.array(self._points) if self._points else np.zeros((0, 4)))
        return self._array

    def points(self) -> np.ndarray:
        """Return the trail (n, 3), oldest first."""
        return self._rows()[:, 1:]

    def alphas(self, now: float) -> np.ndarray:
        """Opacity (n,) of each point: 1 for a point at `now`, fading to 0 at `duration` old."""
        age = now - self._rows()[:, 0]
        if self.duration <= 0.0:
            return np.ones(age.size)
        return np.clip(1.0 - age / self.duration, 0.0, 1.0)


def direction_rpy(d: Sequence[float]) -> Vec:
    """URDF roll, pitch, yaw [rad] (yaw 0) of a frame whose z axis points along unit d.

    With yaw 0, Rz Ry(p) Rx(r) z = (cos r sin p, -sin r, cos r cos p).
    """
    dx, dy, dz = (float(c) for c in d)
    return (math.atan2(-dy, math.hypot(dx, dz)), math.atan2(dx, dz), 0.0)


def z_to_direction(d: Sequence[float]) -> np.ndarray:
    """Rotation matrix (3, 3) turning +z onto unit d (the frame of direction_rpy)."""
    r, p, _ = direction_rpy(d)
    cr, sr, cp, sp = math.cos(r), math.sin(r), math.cos(p), math.sin(p)
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return ry @ rx
