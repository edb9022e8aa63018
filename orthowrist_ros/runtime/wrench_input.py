"""The tool-tip wrench as the nodes see it: its parameters, validation, freshness, diagnostics.

`tool_wrench` (geometry_msgs/WrenchStamped, wrist_base, force [N] and torque [N m] at the tool
tip L v) is an optional input: no machining force is a valid state. dynamics_node adds its
moment to the feed-forward; motor_node applies it to the simulated plant, as the real cutting
load acts on the real wrist. Both read it through `ToolWrenchInput`, declared with the same
`WRENCH_SPECS`.

Accepted: frame wrist_base (or empty), every field finite, |f| <= max_tool_force, |m| <=
max_tool_moment and, whatever those say, |m| + L |f| (the largest moment about O the wrench
can make in any tool direction) within the moment the drives can resist everywhere in the
cone at rest: (actuators.max_torque - the peak gravity torque) / the largest actuator torque
per N m of external moment (model.envelope.resistible_moment; 43.1 N m with the defaults,
i.e. 287 N of force at L = 0.15 m). A wrench beyond it would push the wrist out of the cone
(an accepted 80 N m tilted it to 161 deg).
"""

import math
from typing import Optional, Sequence, Tuple

from geometry_msgs.msg import WrenchStamped

from ..model.dynamics import WristModel
from ..model.dynamics_kernel import PointDynamics, tool_tip_moment_point
from ..model.command_envelope import resistible_moment
from ..model.parameters import WristParameters
from ..interface import ERROR, OK
from .diagnostics import InputMonitor, status, Status
from ..wire.codec import wrench_reason
from ..interface import Refusal, TOOL_WRENCH
from .parameters import NodeParameters, Spec

# The group wrench_timeout rebuilds (Spec.rebuilds): a node's handler is
# ToolWrenchInput.timeout_changed. The bounds are read per message.
WRENCH = 'wrench'
WRENCH_SPECS = (
    Spec('wrench_timeout', 0.5,
         'A tool_wrench older than this no longer counts (zero load) [s]', 0.001, 3600.0,
         rebuilds=WRENCH),
    Spec('max_tool_force', 2000.0,
         'A tool_wrench force beyond this is refused [N] (and beyond what the drives resist '
         'at the tool length, whatever this says)', 0.0, 1.0e5),
    Spec('max_tool_moment', 200.0,
         'A tool_wrench torque beyond this is refused [N m] (and beyond what the drives '
         'resist, whatever this says)', 0.0, 1.0e4),
)


def resistible_of(wrist: WristParameters, point: Optional[PointDynamics] = None) -> float:
    """Return the moment about O [N m] the drives of `wrist` resist everywhere in the cone.

    point: the wrist's kernel when already built (else built here).
    """
    point = point or PointDynamics(WristModel.from_parameters(wrist))
    return resistible_moment(point, wrist.actuators.max_torque, wrist.max_tilt)


class ToolWrenchInput:
    """The latest valid tool-tip wrench with its time; refusals counted per reason."""

    def __init__(self, node_name: str, params: NodeParameters) -> None:
        """Monitor `tool_wrench` for node `node_name` with the WRENCH_SPECS in `params`."""
        self._params = params
        self.monitor = InputMonitor(f'{node_name}: tool_wrench input', TOOL_WRENCH,
                                    params.wrench_timeout)
        self.value: Optional[Tuple[float, ...]] = None  # (fx, fy, fz, mx, my, mz)
        self.time = -math.inf
        self._set_resistible()

    def _set_resistible(self) -> None:
        wrist = self._params.wrist()
        self.take_wrist(wrist.tool_length, resistible_of(wrist))

    def take_wrist(self, tool_length: float, resistible: float) -> None:
        """Take a wrist's tool length [m] and the moment its drives resist [N m] (built apart)."""
        self.tool_length = tool_length
        self.resistible = resistible

    def timeout_changed(self) -> None:
        """Take a new wrench_timeout (the group WRENCH's handler)."""
        self.monitor.timeout = self._params.wrench_timeout

    def wrist_changed(self) -> None:
        """Take the new wrist: the tool length and the moment the drives resist."""
        self._set_resistible()

    def update(self, msg: WrenchStamped, now: float) -> Optional[Refusal]:
        """Take a wrench received at `now` [s]; a refused one leaves the previous in force."""
        reason = wrench_reason(msg, self._params.max_tool_force,
                               self._params.max_tool_moment, self.tool_length,
                               self.resistible)
        if reason is not None:
            self.monitor.reject(reason)
            return reason
        f, m = msg.wrench.force, msg.wrench.torque
        self.monitor.received(now)
        self.value = (f.x, f.y, f.z, m.x, m.y, m.z)
        self.time = now
        return None

    def moment(self, v: Sequence[float], tool_length: float,
               now: float) -> Optional[Tuple[float, float, float]]:
        """Moment about O [N m] of the wrench at the tool tip L v, or None (none or stale)."""
        w = self.value
        if w is None or now - self.time > self.monitor.timeout:
            return None
        return tool_tip_moment_point(v, w[:3], tool_length, w[3:])

    def report(self, now: float) -> Status:
        """Return the input's status; OK while none ever came (zero load), counts kept."""
        report = self.monitor.report(now)
        if self.monitor.last is None and report.level != bytes([ERROR]):
            report = status(report.name, OK, 'no tool_wrench received (zero load)',
                            {kv.key: kv.value for kv in report.values})
        return report
