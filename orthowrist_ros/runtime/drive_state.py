"""motor_node's `drive_state`: what the upstream nodes read of the drive (DiagnosticStatus).

Reliable and transient local (spin.DRIVE_STATE_QOS), so a node that starts later reads the
drive's present state; published when the mode, the lifecycle state or the reason changes.
"""

from typing import Optional, Tuple

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from ..interface import DRIVE_STATE, ERROR, OK, WARN
from ..model.drive_modes import MODE_TEXT, RESUMING, SAFE_STOP, STOPPED, STOPPING
from .spin import DRIVE_STATE_QOS


class DriveStateTopic:
    """The drive_state publisher of one motor_node: one message per change of state."""

    def __init__(self, node) -> None:
        """Create `node`'s drive_state publisher; nothing is sent yet."""
        self.sent: Optional[Tuple[str, str]] = None  # the (mode, reason) last published
        self._name = f'{node.get_fully_qualified_name()}: state'
        self._pub = node.create_publisher(DiagnosticStatus, DRIVE_STATE, DRIVE_STATE_QOS)

    def publish(self, mode: str, reason: str) -> bool:
        """Publish (mode, reason) unless it is what was last published; say whether it was."""
        if (mode, reason) == self.sent:
            return False
        self.sent = (mode, reason)
        level = (ERROR if mode in (STOPPING, STOPPED, SAFE_STOP) else WARN if mode == RESUMING
                 else OK)
        self._pub.publish(DiagnosticStatus(
            level=bytes((level,)), name=self._name, message=MODE_TEXT.get(mode, mode),
            hardware_id='orthowrist',
            values=[KeyValue(key='mode', value=mode), KeyValue(key='reason', value=reason)]))
        return True
