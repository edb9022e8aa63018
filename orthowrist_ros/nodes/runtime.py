"""The process around the nodes: QoS of the chain, the executor loop, run_main.

Every node executable's main() calls `run_main`; wrist_bringup, the bench and the tools spin
through `spin_nodes`, the one loop (EventsExecutor.spin() runs no callback in this build, so
the loop is ours: spin_once, our own signal handling, the real-time set-up of realtime.py).
"""

import gc
import os
import signal
import threading
import time
from typing import Any, Callable, Iterable, Optional, Sequence

from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..interface import COMMAND_DEPTH
from .launch_args import ignore_interrupts
from .realtime import RealtimeOptions, RealtimeRefused, RealtimeSetup

COMMAND_QOS = QoSProfile(depth=COMMAND_DEPTH, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)


def make_executor(context: Context, kind: str = 'events'):
    """Make an executor on `context`: 'events' (rclpy.experimental.EventsExecutor) or 'single'."""
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    if kind == 'single':
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor(context=context)
    raise ValueError(f"executor must be 'events' or 'single', got {kind!r}")


def settle_gc() -> None:
    """Collect once and freeze the survivors (modules, nodes, models: built to stay).

    The cyclic collector then no longer scans them: an older-generation collection during
    the run costs what the run allocated, not the whole heap (a full one of the one-process
    pipeline: 14 - 16 ms, several periods at 1 kHz).
    """
    gc.collect()
    gc.freeze()


def spin_nodes(nodes: Iterable[Node], context: Context, executor=None,
               until: Optional[Callable[[], bool]] = None, handle_signals: bool = True,
               realtime: Optional[RealtimeOptions] = None, timeout: Optional[float] = None
               ) -> bool:
    """Spin `nodes` with spin_once until SIGINT/SIGTERM, context shutdown or until().

    Return whether a signal ended it. timeout: of each spin_once [s] (default the real-time
    set-up's: short, or zero with busy polling).

    EventsExecutor.spin() runs no callbacks in this build and ignores SIGTERM, so the loop is
    ours: spin_once with a short timeout (zero with realtime.busy_poll), and our own signal
    handlers set a flag. realtime: CPU affinity and helper threads (nodes/realtime.py).
    """
    executor = executor or make_executor(context)
    nodes = list(nodes)
    for node in nodes:
        executor.add_node(node)
    stop = threading.Event()
    previous = {}
    if handle_signals and threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, lambda *_: stop.set())
    settle_gc()
    setup = RealtimeSetup(realtime or RealtimeOptions())
    setup.start(time.monotonic())
    timeout = setup.timeout if timeout is None else timeout
    spin_once = executor.spin_once
    tick = setup.tick if setup.options.helper_priority else None  # else nothing to do
    try:
        while not stop.is_set() and context.ok():
            if until is not None and until():
                break
            spin_once(timeout_sec=timeout)
            if tick is not None:
                tick(time.monotonic())
    finally:
        setup.stop()
        for node in nodes:
            executor.remove_node(node)
        executor.shutdown(timeout_sec=0.5)
        # Last: a second SIGINT (ros2 launch forwards Ctrl-C to a group that already got it)
        # must not raise inside the shutdown.
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return stop.is_set()


def run_main(factory: Callable[[], Sequence[Node]], args: Optional[Sequence[str]] = None,
             specs: Sequence[Any] = (), summary: str = '') -> int:
    """Body of every node executable: help, init (our own signal handling), spin, clean up.

    specs: the parameters of the nodes factory() builds (launch_args.NodeSpecs): `--help`
    prints them and exits 0 before anything starts; a start value of the wrong type or an
    unknown one addressed to a node ends the process with one line and status 2, as does a
    value factory() refuses. factory() builds the nodes after rclpy.init (so parameter files
    apply). $ORTHOWRIST_EXECUTOR chooses the executor ('events', the default, or 'single');
    $ORTHOWRIST_CPUS, $ORTHOWRIST_BUSY_POLL and $ORTHOWRIST_HELPER_PRIORITY the real-time
    set-up (realtime.RealtimeOptions.from_environ).
    """
    import sys

    import rclpy
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    from rclpy.signals import SignalHandlerOptions

    from . import launch_args

    argv = list(sys.argv if args is None else args)
    executable = os.path.basename(argv[0]) if argv else 'orthowrist_ros'
    if specs and launch_args.handle_help(executable, specs, summary, argv):
        return 0
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    context = rclpy.get_default_context()
    nodes: Sequence[Node] = ()
    try:
        try:
            reason = launch_args.check_start(executable, context, specs, argv) if specs \
                else None
            if reason:
                return launch_args.refuse(executable, reason)
            realtime = RealtimeOptions.from_environ(os.environ)
            nodes = factory()
        except (InvalidParameterValueException, InvalidParameterTypeException,
                ValueError) as exc:
            return launch_args.refuse(executable, str(exc))
        # The executor is a property of the process, not of a node: the environment picks it.
        ignore_interrupts()  # spin_nodes handles SIGINT, then leaves it ignored for the end
        try:
            spin_nodes(nodes, context, make_executor(
                context, os.environ.get('ORTHOWRIST_EXECUTOR', 'events')), realtime=realtime)
        except RealtimeRefused as exc:
            rclpy.logging.get_logger('orthowrist').fatal(f'stopped: {exc}')
            return 2
        return 0
    finally:
        ignore_interrupts()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


def run_until_done(executable: str, factory: Callable[[], Node], specs: Sequence[Any],
                   summary: str, args: Optional[Sequence[str]], done: Callable[[Node], bool],
                   finish: Callable[[Node], int], fatal: Sequence[type] = (),
                   poll: float = 0.05) -> int:
    """Body of a tool executable (recorder_node, player_node): one node that ends by itself.

    As run_main for help, the start check and a refused parameter (status 2); an exception of
    a `fatal` class from factory() is printed on one line and is status 1. The node spins on
    a SingleThreadedExecutor, polling every `poll` s, until done(node) or SIGINT / SIGTERM;
    finish(node) gives the exit status.
    """
    import sys

    import rclpy
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
    from rclpy.signals import SignalHandlerOptions

    from . import launch_args

    argv = list(sys.argv if args is None else args)
    if launch_args.handle_help(executable, specs, summary, argv):
        return 0
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    context = rclpy.get_default_context()
    node = None
    try:
        reason = launch_args.check_start(executable, context, specs, argv)
        if reason:
            return launch_args.refuse(executable, reason)
        try:
            node = factory()
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            return launch_args.refuse(executable, str(exc))
        except tuple(fatal) as exc:
            print(f'{executable}: {exc}', file=sys.stderr)
            return 1
        ignore_interrupts()  # spin_nodes handles SIGINT, then leaves it ignored for the end
        try:
            spin_nodes([node], context, make_executor(context, 'single'),
                       until=lambda: done(node), timeout=poll)
        finally:
            # Also when a callback raised: the bag is closed with what it holds.
            status = finish(node)
        return status
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
