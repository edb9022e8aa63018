"""~/controller_state (control_msgs/msg/JointTrajectoryControllerState) as CDR bytes.

The two shapes trajectory_node's FollowJointTrajectory server sends (runtime/
follow_joint_trajectory.py): the actuators' reference and output (positions, velocities,
accelerations) and, once a joint state came, the measured feedback and the error (positions,
velocities), else those two empty; no multi-DOF joints, every time_from_start zero. Packed with
struct into the bytes rclpy would serialize (tested against it): the report at
`controller_state_rate` runs in the chain's slack.
"""

from typing import Optional, Sequence, Tuple

from . import cdr

_FULL = ('positions', 'velocities', 'accelerations')
_STATE = ('positions', 'velocities')
_ARRAYS = ('positions', 'velocities', 'accelerations', 'effort')
_MULTI_DOF = ('multi_dof_reference', 'multi_dof_feedback', 'multi_dof_error',
              'multi_dof_output')
_ZERO_TIME = (0, 0)


def _point(layout: cdr.FixedLayout, name: str, filled: Sequence[str], joints: int) -> None:
    # A trajectory_msgs/JointTrajectoryPoint: each array of `filled` holds one value a joint.
    for array in _ARRAYS:
        count = joints if array in filled else 0
        layout.doubles([f'{name}.{array}[{i}]' for i in range(count)], f'{name}.{array}')
    layout.time(f'{name}.time_from_start')


def controller_state_layout(joints: Sequence[str], measured: bool) -> cdr.FixedLayout:
    """Return the layout of a controller state of `joints`, with or without the feedback."""
    layout = cdr.FixedLayout('control_msgs/msg/JointTrajectoryControllerState')
    layout.time('header.stamp').string('', 'header.frame_id').strings(joints, 'joint_names')
    state = _STATE if measured else ()
    for name, filled in (('reference', _FULL), ('feedback', state), ('error', state),
                         ('output', _FULL)):
        _point(layout, name, filled, len(joints))
    layout.strings((), 'multi_dof_joint_names')
    for name in _MULTI_DOF:
        for array in ('transforms', 'velocities', 'accelerations'):
            layout.uint32(0, f'{name}.{array} length')
        layout.time(f'{name}.time_from_start')
    return layout.doubles(['speed_scaling_factor']).build()


class ControllerStateBytes:
    """Packs the controller states of a set of joints (the two layouts built once)."""

    def __init__(self, joints: Sequence[str]) -> None:
        """Build the layouts of `joints` (actuator_1, actuator_2)."""
        self.joints = tuple(joints)
        self._with = controller_state_layout(self.joints, True).pack
        self._without = controller_state_layout(self.joints, False).pack

    def pack(self, stamp_ns: int, q: Sequence[float], qd: Sequence[float],
             qdd: Sequence[float], measured: Optional[Tuple[Sequence[float], Sequence[float]]],
             speed_scaling: float) -> bytes:
        """Return a controller state's bytes (header stamp [ns], reference, feedback).

        reference = output = (q, qd, qdd) [rad, rad/s, rad/s^2]; `measured`: the feedback
        (q, qd), the error reference - feedback, or None (both empty).
        """
        n = len(self.joints)
        stamp = divmod(stamp_ns, 1_000_000_000)
        full = (*map(float, q[:n]), *map(float, qd[:n]), *map(float, qdd[:n]), *_ZERO_TIME)
        if measured is None:
            return self._without(*stamp, *full, *_ZERO_TIME, *_ZERO_TIME, *full,
                                 *_ZERO_TIME * 4, float(speed_scaling))
        mq, mqd = measured
        fb = (*map(float, mq[:n]), *map(float, mqd[:n]), *_ZERO_TIME)
        err = (*(float(a) - float(b) for a, b in zip(q[:n], mq[:n])),
               *(float(a) - float(b) for a, b in zip(qd[:n], mqd[:n])), *_ZERO_TIME)
        return self._with(*stamp, *full, *fb, *err, *full, *_ZERO_TIME * 4,
                          float(speed_scaling))
