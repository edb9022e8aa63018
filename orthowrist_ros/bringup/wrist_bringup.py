"""wrist_bringup: the whole node suite in one process and one executor, with a run summary.

    wrist_bringup --ros-args --params-file config/wrist.yaml --params-file config/demo.yaml

builds trajectory_node, ik_node, dynamics_node, motor_node (configured and activated),
visualization_node (when `visualization` is true: markers, tool pose, robot_description),
identifier_node (when `identification` is true: online identification, docs/interface.md; a
process of its own, started and ended with the suite),
the recorder (when `record` is true and orthowrist_ros.nodes.recorder_node is importable) and
this node, `wrist_bringup`, which watches the topics for the summary. With `chain` direct (the
default) the four steps are chained in the process (runtime/direct_link.py): the trajectory tick
runs the IK, the dynamics and the motor in its callback, every topic still published; `topics`
sends each message over its topic to the next step instead. Parameter files reach
every node of the process (`/**` sections and per-node sections). It runs until SIGINT /
SIGTERM / SIGHUP or, with `duration` > 0, for that many seconds of node time, then closes the
bag and prints the summary (with the recording's counts; status 1 when it lost messages):
messages per topic, peak joint rates and torques, saturation counts, the RMS tracking error
of the measured actuator angles against the commanded ones (paired by set-point stamp) and
the set-point to torque-command latency, that of the first STARTUP_S of commands (imports,
discovery, the recorder subscribing, the first pass of every code path) apart from the steady
state after it. Its memory does not grow with the run: the latencies are streaming statistics
(streaming_stats.py: p50 and p99 within 0.5 %, max and count exact), the pairing of commands
and states by stamp holds at most MAX_UNPAIRED of each awaiting its pair (the oldest given up
first), the worst levels at most MAX_STATUS_NAMES.
"""

import json
from collections import OrderedDict
from typing import Any, Dict, List, Optional, Sequence, Union

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from ..model.actuators import TrackingError
from ..model.kinematics import JOINT_NAMES
from ..runtime.direct_link import chain_direct, CHAINS, DirectLink, unchain
from ..interface import LEVEL_NAMES
from ..runtime.diagnostics import level_of
from ..nodes.dynamics_node import DynamicsNode
from ..nodes.ik_node import IkNode
from ..runtime.launch_args import ignore_interrupts, NodeSpecs
from ..wire.codec import read_joint_command_data, read_joint_state_data, read_torque_command_data
from ..interface import (
    JOINT_COMMANDS, JOINT_STATES, Refusal, stamp_pair_nanoseconds, TOOL_SETPOINT,
    TORQUE_COMMANDS)
from ..runtime.spin import COMMAND_QOS, make_executor, spin_nodes
from ..nodes.motor_node import MotorNode
from ..runtime.node_base import node_clock_ns
from ..runtime.parameters import NodeParameters, ParameterValues, Spec
from ..runtime.process_exit import bounded_teardown
from ..runtime.realtime import RealtimeOptions, RealtimeRefused, yield_process
from ..runtime.streaming_stats import percentile_ms, StreamStats
from ..nodes.trajectory_node import TrajectoryNode

SPECS = (
    Spec('duration', 0.0, 'Run time [s] of node time (0: until stopped)', 0.0, 1.0e6),
    Spec('record', True, 'Record every topic with the recorder node (when available)'),
    Spec('executor', 'events', 'Executor of the process',
         choices=('events', 'single')),
    Spec('chain', 'direct', 'direct: each step hands its output to the next in the process; '
         'topics: over the topics', choices=CHAINS),
    Spec('summary_json', False, 'Print the summary as JSON instead of text'),
    Spec('visualization', True, 'Run visualization_node: wrist_markers, tool_pose and the URDF '
         'on robot_description'),
    Spec('cpu', -1, 'CPU for every thread of the process (-1: unchanged)', -1, 4095),
    Spec('busy_poll', False, 'The executor polls without sleeping (a whole CPU busy)'),
    Spec('helper_thread_priority', 0, 'SCHED_FIFO priority of every thread but the '
         "executor's (0: unchanged)", 0, 99),
    Spec('identification', False, 'Run identifier_node: online identification, a gated '
         "update of dynamics_node's wrist parameters (a process of its own)"),
)


STARTUP_S = 1.0  # [s] of torque commands reported apart as the start-up
MAX_STATUS_NAMES = 1000  # status names whose worst level the summary keeps; the rest:
OTHER_STATUSES = '(other statuses)'
MAX_UNPAIRED = 10000  # commands, and states, held awaiting their pair; the oldest go first


def realtime_options(values: Union[NodeParameters, ParameterValues]) -> RealtimeOptions:
    """Return the process set-up (runtime/realtime.py): cpu, busy_poll, helper priority."""
    cpu = values.cpu
    return RealtimeOptions((cpu,) if cpu >= 0 else (), values.busy_poll,
                           values.helper_thread_priority)


def _realtime_reason(values: ParameterValues) -> Optional[Refusal]:
    return realtime_options(values).reason()


class SummaryNode(Node):
    """Counts messages and collects peaks, tracking error and latency for the summary."""

    def __init__(self, node_name: str = 'wrist_bringup', subscribe: bool = True,
                 **kwargs) -> None:
        """Declare the bringup parameters and (subscribe) subscribe to the suite's topics."""
        super().__init__(node_name, **kwargs)
        self.params = NodeParameters(self, SPECS, shared=False, check=_realtime_reason)
        self.counts = {t: 0 for t in (TOOL_SETPOINT, JOINT_COMMANDS, TORQUE_COMMANDS,
                                      JOINT_STATES, '/diagnostics')}
        self.cmd_rate_peak = [0.0] * 4
        self.meas_rate_peak = [0.0] * 4
        self.ff_peak = [0.0, 0.0]
        self.delivered_peak = [0.0, 0.0]
        # Awaiting their pair, by stamp, oldest first (_hold).
        self._commanded: 'OrderedDict[int, tuple]' = OrderedDict()
        self._measured: 'OrderedDict[int, tuple]' = OrderedDict()
        self.unpaired = 0  # commands and states given up unpaired (MAX_UNPAIRED)
        self.tracking = TrackingError()
        # Latencies [ns] in fixed memory (streaming_stats.py): steady state, after the first
        # STARTUP_S, and the start-up.
        self.latency_ns = StreamStats()
        self.startup_latency_ns = StreamStats()
        self._first_command_ns: Optional[int] = None
        self.worst: Dict[str, int] = {}
        self.first_time: Optional[float] = None
        self.last_time: Optional[float] = None
        if not subscribe:
            return
        # As bytes, as the pipeline's nodes take them (codec.read_*_data): this node sees
        # every message of the chain, four typed conversions a cycle otherwise.
        self.create_subscription(MultiDOFJointTrajectory, TOOL_SETPOINT,
                                 self.tool_setpoint_callback, COMMAND_QOS, raw=True)
        self.create_subscription(JointTrajectory, JOINT_COMMANDS, self.joint_commands_callback,
                                 COMMAND_QOS, raw=True)
        self.create_subscription(JointState, TORQUE_COMMANDS, self.torque_commands_callback,
                                 COMMAND_QOS, raw=True)
        self.create_subscription(JointState, JOINT_STATES, self.joint_states_callback,
                                 COMMAND_QOS, raw=True)
        self.create_subscription(DiagnosticArray, '/diagnostics', self.diagnostics_callback,
                                 100)

    def _now_ns(self) -> int:
        return node_clock_ns(self)  # per message of the chain: the cheap read

    def tool_setpoint_callback(self, data: bytes) -> None:
        """Count set-points; note the time span of the run."""
        self.counts[TOOL_SETPOINT] += 1
        t = self._now_ns() * 1e-9
        if self.first_time is None:
            self.first_time = t
        self.last_time = t

    def joint_commands_callback(self, data: bytes) -> None:
        """Peak commanded joint rates."""
        self.counts[JOINT_COMMANDS] += 1
        _, _, _, qd, _ = read_joint_command_data(data)  # a refused one: qd = ()
        for i, x in enumerate(qd):
            if abs(x) > self.cmd_rate_peak[i]:
                self.cmd_rate_peak[i] = abs(x)

    def torque_commands_callback(self, data: bytes) -> None:
        """Peak feed-forward torques, latency, the commanded angles by stamp."""
        self.counts[TORQUE_COMMANDS] += 1
        reason, pair, values = read_torque_command_data(data)
        if reason is not None:
            return
        stamp = stamp_pair_nanoseconds(pair)
        if self._first_command_ns is None:
            self._first_command_ns = stamp
        latency = self._now_ns() - stamp
        if stamp - self._first_command_ns < STARTUP_S * 1e9:
            self.startup_latency_ns.add(latency)
        else:
            self.latency_ns.add(latency)
        measured = self._measured.pop(stamp, None)
        if measured is None:
            self._hold(self._commanded, stamp, values[0:2])
        else:
            self.tracking.add(values[0:2], measured)
        for i in range(2):
            if abs(values[4 + i]) > self.ff_peak[i]:
                self.ff_peak[i] = abs(values[4 + i])

    def joint_states_callback(self, data: bytes) -> None:
        """Peak measured rates and torques; tracking error against the command of the stamp."""
        self.counts[JOINT_STATES] += 1
        reason, pair, position, velocity, effort = read_joint_state_data(data)
        if reason is not None or len(position) < 2 or len(effort) < 2:
            return
        for i, x in enumerate(velocity[:4]):
            if abs(x) > self.meas_rate_peak[i]:
                self.meas_rate_peak[i] = abs(x)
        for i in range(2):
            if abs(effort[i]) > self.delivered_peak[i]:
                self.delivered_peak[i] = abs(effort[i])
        # Pair with the command of the same stamp, whichever of the two arrives first.
        stamp = stamp_pair_nanoseconds(pair)
        measured = (position[0], position[1])
        cmd = self._commanded.pop(stamp, None)
        if cmd is None:
            self._hold(self._measured, stamp, measured)
        else:
            self.tracking.add(cmd, measured)

    def _hold(self, held: 'OrderedDict[int, tuple]', stamp: int, values: tuple) -> None:
        # Keep `values` until the pair of `stamp` arrives. Unpaired ones (the motor inactive,
        # states of its own timer, commands with no motor) would pile up for ever: past
        # MAX_UNPAIRED the oldest is given up.
        held[stamp] = values
        if len(held) > MAX_UNPAIRED:
            held.popitem(last=False)
            self.unpaired += 1

    def diagnostics_callback(self, msg: DiagnosticArray) -> None:
        """Worst level seen per status name."""
        self.counts['/diagnostics'] += 1
        for s in msg.status:
            lv = level_of(s)
            name = s.name
            if name not in self.worst and len(self.worst) >= MAX_STATUS_NAMES:
                name = OTHER_STATUSES  # names without end (a source naming by stamp): bounded
            if lv > self.worst.get(name, -1):
                self.worst[name] = lv

    def summary(self, nodes: Sequence[Node] = ()) -> dict:
        """Return the run's summary as a dict (units in the keys)."""
        span = ((self.last_time - self.first_time) if self.first_time is not None
                and self.last_time is not None else 0.0)
        out = {
            'messages': dict(self.counts),
            'setpoint_span_s': span,
            'peak_commanded_rate_rad_s': dict(zip(JOINT_NAMES, self.cmd_rate_peak)),
            'peak_measured_rate_rad_s': dict(zip(JOINT_NAMES, self.meas_rate_peak)),
            'peak_feed_forward_torque_Nm': dict(zip(JOINT_NAMES[:2], self.ff_peak)),
            'peak_delivered_torque_Nm': dict(zip(JOINT_NAMES[:2], self.delivered_peak)),
            'tracking_rms_rad': dict(zip(JOINT_NAMES[:2], self.tracking.rms)),
            'tracking_max_rad': dict(zip(JOINT_NAMES[:2], self.tracking.max)),
            'tracking_pairs': self.tracking.pairs,
            'latency_setpoint_to_torque_ms': percentile_ms(self.latency_ns),
            'startup_latency_setpoint_to_torque_ms': dict(percentile_ms(self.startup_latency_ns),
                                                          first_s=STARTUP_S),
            'worst_diagnostics': {k: LEVEL_NAMES[v] for k, v in sorted(self.worst.items())
                                  if v > 0},
        }
        for node in nodes:
            if isinstance(node, DynamicsNode):
                out['dynamics_saturation_counts'] = {
                    m.name: {'above_limit': m.count_error, 'above_warn': m.count_warn}
                    for m in node.torque + node.torque_rms + node.speed}
            if isinstance(node, MotorNode):
                out['motor_saturated_substeps'] = {
                    'torque': dict(zip(JOINT_NAMES[:2], node.torque_saturated)),
                    'speed': dict(zip(JOINT_NAMES[:2], node.speed_limited)),
                    'controlled_stops': node.stops}
        return out


def format_summary(s: dict) -> str:
    """Human-readable summary text."""
    lines = ['wrist_bringup summary', f"  set-point span: {s['setpoint_span_s']:.3f} s",
             '  messages: ' + ', '.join(f'{k} {v}' for k, v in s['messages'].items())]

    def row(title, d, fmt):
        return f'  {title}: ' + ', '.join(f'{k} {fmt.format(v)}' for k, v in d.items())
    lines += [row('peak commanded rate [rad/s]', s['peak_commanded_rate_rad_s'], '{:.3f}'),
              row('peak measured rate [rad/s]', s['peak_measured_rate_rad_s'], '{:.3f}'),
              row('peak feed-forward torque [N m]', s['peak_feed_forward_torque_Nm'],
                  '{:.3f}'),
              row('peak delivered torque [N m]', s['peak_delivered_torque_Nm'], '{:.3f}'),
              row('tracking RMS [mrad]', {k: v * 1e3 for k, v in s['tracking_rms_rad'].items()},
                  '{:.4f}'),
              row('tracking max [mrad]', {k: v * 1e3 for k, v in s['tracking_max_rad'].items()},
                  '{:.4f}')]
    lat = s['latency_setpoint_to_torque_ms']
    start = s['startup_latency_setpoint_to_torque_ms']
    lines.append('  latency set-point -> torque command [ms], steady state (after the first '
                 f"{start['first_s']:g} s): p50 {lat['p50']:.3f}, p99 {lat['p99']:.3f}, "
                 f"max {lat['max']:.3f}")
    lines.append(f"  the same in the first {start['first_s']:g} s (start-up): p50 "
                 f"{start['p50']:.3f}, p99 {start['p99']:.3f}, max {start['max']:.3f}")
    if 'dynamics_saturation_counts' in s:
        lines.append('  dynamics_node samples above limit / rating: ' + ', '.join(
            f"{k.split(': ')[1]} {v['above_limit']}/{v['above_warn']}"
            for k, v in s['dynamics_saturation_counts'].items()))
    if 'motor_saturated_substeps' in s:
        m = s['motor_saturated_substeps']
        lines.append(f"  motor_node saturated substeps: torque {m['torque']}, speed "
                     f"{m['speed']}, controlled stops {m['controlled_stops']}")
    if 'bag' in s:
        rec = s.get('recording')
        lines.append(f"  recorded to: {s['bag']}" + (
            f" ({rec['written']} of {rec['received']} messages written, {rec['lost']} lost"
            + (f": {rec['error']})" if rec['error'] else ')') if rec else ''))
    worst = s['worst_diagnostics']
    listed = ', '.join(f'{k} {v}' for k, v in worst.items()) if worst else 'none'
    lines.append('  diagnostics above OK: ' + listed)
    return '\n'.join(lines)


class Suite:
    """The nodes of one process: build, chain, run, summarise, destroy."""

    def __init__(self, context=None, overrides: Optional[Dict[str, list]] = None,
                 record: Optional[bool] = None, chain: Optional[str] = None,
                 summary: bool = True, visualization: Optional[bool] = None,
                 chain_cpus: Optional[Sequence[int]] = None) -> None:
        """Create every node on `context` (default context when None).

        overrides: {node name: [rclpy Parameter, ...]} on top of the parameter files.
        record: force the recorder on/off (default: the `record` parameter).
        chain: 'direct' or 'topics' (default: the `chain` parameter).
        summary: False leaves the summary's subscriptions out (the bench has its probe); the
        node still holds the bringup parameters.
        visualization: force visualization_node on/off (default: the `visualization` parameter).
        chain_cpus: the CPUs the chain is pinned to, which identifier_node leaves to it
        (default: the `cpu` parameter's).
        """
        overrides = overrides or {}
        kw = {} if context is None else {'context': context}

        def args(name):
            return dict(kw, parameter_overrides=overrides.get(name, []))
        self.summary_node = SummaryNode(**args('wrist_bringup'), subscribe=summary)
        params = self.summary_node.params
        self.chain = params.chain if chain is None else chain
        if self.chain not in CHAINS:
            raise ValueError(f'chain must be one of {CHAINS}, got {self.chain!r}')
        self.motor = MotorNode(**args('motor_node'))
        self.dynamics = DynamicsNode(**args('dynamics_node'))
        self.ik = IkNode(**args('ik_node'))
        self.nodes: List[Node] = [self.summary_node, self.motor, self.dynamics, self.ik]
        self.visualization = None
        if params.visualization if visualization is None else visualization:
            from ..nodes.visualization_node import VisualizationNode
            self.visualization = VisualizationNode(**args('visualization_node'))
            self.nodes.append(self.visualization)
        self.recorder = None
        if record if record is not None else params.record:
            try:
                from ..nodes.recorder_node import RecorderNode
            except ImportError as exc:
                self.summary_node.get_logger().warning(f'no recorder: {exc}')
            else:
                self.recorder = RecorderNode(**args('recorder'))
                self.nodes.append(self.recorder)
        self.identifier = None  # identifier_node: a process of its own (start_identifier)
        if params.identification:
            self.identifier = start_identifier(
                self.dynamics, overrides.get('identifier_node', []), context,
                chain_cpus=realtime_options(params).cpus if chain_cpus is None else chain_cpus)
        self.motor.trigger_configure()
        self.motor.trigger_activate()
        # Last, so that an autostart finds the motor holding and everything subscribed; the
        # chain before its first tick can run (the timer runs only when spun).
        self.trajectory = TrajectoryNode(**args('trajectory_node'))
        self.nodes.append(self.trajectory)
        self.links: List[DirectLink] = []
        if self.chain == 'direct':
            self.links = chain_direct(self.trajectory, self.ik, self.dynamics, self.motor)
            # The readers that only look (the summary, visualization_node) are handed each
            # message's bytes by its link: no DDS copy and dispatch of it to them.
            for hop in self.links:
                for node in (self.summary_node, self.visualization):
                    if node is not None:
                        hop.observe(node)
            slack = self.links[0].slack if self.links else None
            if slack is not None and self.visualization is not None:
                slack.serve(self.visualization)  # its drawing just after a cycle

    def summary(self) -> dict:
        """Summary of the run so far."""
        out = self.summary_node.summary(self.nodes)
        out['chain'] = self.chain
        if self.links:
            out['direct_links'] = {hop.topic: hop.counts() for hop in self.links}
        return out

    def finish(self) -> Optional[dict]:
        """Close the recorder (returns its report; again: the same) and end identifier_node."""
        report = None
        try:
            if self.recorder is not None:
                report = self.recorder.close()
        finally:
            if self.identifier is not None:
                stop_identifier(self.identifier)
                self.identifier = None
        return report

    def destroy(self) -> Optional[dict]:
        """Finish (the bag closed, identifier_node ended), then destroy every node."""
        try:
            return self.finish()
        finally:
            # Whatever the recorder did: the chain's slack gives the collector back.
            unchain(self.links)
            self.links = []
            for node in self.nodes:
                node.destroy_node()


def start_identifier(dynamics: Node, own: Sequence[Any], context=None,
                     chain_cpus: Sequence[int] = ()):
    """Start identifier_node as a process of its own; return its subprocess.Popen.

    Its numerics would hold the interpreter the 1 kHz chain needs (in this process the chain's
    late cycles and latency grew several times with the identifier as a thread). Its
    parameters: what the process's parameter files and `own` (rclpy Parameters) give a node
    named identifier_node in dynamics' namespace, on top of dynamics' wrist parameters (the
    configured ones, for the rollback) and its use_sim_time; the process's domain and
    namespace. It yields to the chain: niceness IDENTIFIER_NICE, and with the chain pinned
    (`chain_cpus`, wrist_bringup's `cpu`) the machine's other CPUs, if there are any.
    """
    import os
    import subprocess
    import sys

    import rclpy

    from ..runtime.launch_args import write_override_file
    from ..runtime.parameters import shared_values

    kw = {} if context is None else {'context': context}
    ns = dynamics.get_namespace()
    probe = Node('identifier_node', namespace=ns, parameter_overrides=list(own),
                 allow_undeclared_parameters=True,
                 automatically_declare_parameters_from_overrides=True, **kw)
    try:
        values = shared_values(dynamics.params.values)
        values['use_sim_time'] = dynamics.get_parameter('use_sim_time').value
        values.update({name: p.value for name, p in probe.get_parameters_by_prefix('').items()
                       if name != 'use_sim_time' or p.value})
    finally:
        probe.destroy_node()
    path = write_override_file({'/**/identifier_node': values})
    domain = (context or rclpy_default_context()).get_domain_id()
    cmd = [sys.executable, '-m', 'orthowrist_ros.nodes.identifier_node', '--ros-args',
           '--params-file', path] + (['-r', f'__ns:={ns}'] if ns != '/' else [])
    process = subprocess.Popen(cmd, env=dict(os.environ, ROS_DOMAIN_ID=str(domain)))
    # Right after its start, before it makes a thread: its threads inherit both.
    for reason in yield_process(process.pid, IDENTIFIER_NICE, chain_cpus):
        rclpy.logging.get_logger('wrist_bringup').warning(
            f'identifier_node does not yield to the chain: {reason}')
    return process


IDENTIFIER_NICE = 10  # identifier_node's niceness: below the chain (0), still its own share


def stop_identifier(process, timeout: float = 5.0) -> None:
    """End identifier_node's process: SIGTERM (its clean end), SIGKILL after `timeout` s."""
    import subprocess

    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout)


def rclpy_default_context():
    """Return rclpy's default context (the process's)."""
    import rclpy
    return rclpy.get_default_context()


def node_specs() -> List[NodeSpecs]:
    """Return the parameters of every node of the process (`--help`, the start check)."""
    from ..nodes import (dynamics_node, identifier_node, ik_node, motor_node, recorder_node,
                         trajectory_node, visualization_node)
    return [NodeSpecs('wrist_bringup', SPECS), trajectory_node.NODE_SPECS, ik_node.NODE_SPECS,
            dynamics_node.NODE_SPECS, motor_node.NODE_SPECS, recorder_node.NODE_SPECS,
            visualization_node.NODE_SPECS, identifier_node.NODE_SPECS]


def main(args: Optional[Sequence[str]] = None) -> int:
    """Run the suite until stopped or for `duration` s; print the summary; the exit status.

    0; 2 for a start value refused; 1 when the recording lost messages (a write error, a
    full disk: the recorder stopped, the wrist ran on) or its bag could not be created.
    """
    import sys

    import rclpy
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    from ..runtime import launch_args
    from ..runtime.process_exit import release_at_exit

    release_at_exit()
    argv = list(sys.argv if args is None else args)
    specs = node_specs()
    if launch_args.handle_help('wrist_bringup', specs, __doc__.split('\n\n')[0], argv):
        return 0
    status = launch_args.init_ros('wrist_bringup', args)
    if status is not None:
        return status
    context = rclpy.get_default_context()
    suite = None
    try:
        try:
            reason = launch_args.check_start('wrist_bringup', context, specs, argv)
            if reason:
                return launch_args.refuse('wrist_bringup', reason)
            suite = Suite()
        except (InvalidParameterValueException, InvalidParameterTypeException,
                ValueError) as exc:
            return launch_args.refuse('wrist_bringup', str(exc))
        except OSError as exc:  # the recorder's BagWriteError: the bag cannot be created
            print(f'wrist_bringup: {exc}', file=sys.stderr)
            return 1
        node = suite.summary_node
        duration = node.params.duration
        start = node_clock_ns(node)

        def done() -> bool:
            return duration > 0.0 and (node_clock_ns(node) - start) * 1e-9 >= duration
        ignore_interrupts()  # spin_nodes handles the stop signals, then leaves them ignored
        try:
            spin_nodes(suite.nodes, context, make_executor(context, node.params.executor),
                       until=done, realtime=realtime_options(node.params))
        except RealtimeRefused as exc:
            rclpy.logging.get_logger('wrist_bringup').fatal(f'stopped: {exc}')
            return 2
        # the bag closed first: the summary has its counts (what the file holds)
        report = suite.recorder.close() if suite.recorder is not None else None
        summary = suite.summary()
        if report is not None:
            summary['bag'] = report['path']
            summary['recording'] = {k: report[k] for k in ('received', 'written', 'lost',
                                                           'error')}
        print(json.dumps(summary, indent=1) if node.params.summary_json
              else format_summary(summary), flush=True)
        # 1: the bag holds less than the recorder received (a write error, messages lost)
        return 1 if report is not None and (report['error'] or report['lost']) else 0
    finally:
        ignore_interrupts()
        try:
            if suite is not None:
                suite.finish()  # what the run owes, before the bound
        finally:
            with bounded_teardown():
                if suite is not None:
                    suite.destroy()
                rclpy.try_shutdown()


if __name__ == '__main__':
    raise SystemExit(main())
