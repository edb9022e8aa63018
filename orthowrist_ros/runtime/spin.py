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
from typing import Any, Callable, Iterable, Optional, Sequence, Tuple

from rclpy.context import Context
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..interface import COMMAND_DEPTH
from .launch_args import ignore_interrupts
from .process_exit import bounded_teardown, release_at_exit
from .realtime import RealtimeOptions, RealtimeRefused, RealtimeSetup

COMMAND_QOS = QoSProfile(depth=COMMAND_DEPTH, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
# drive_state: the last one kept for a later subscriber (trajectory_node started after motor).
DRIVE_STATE_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)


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
    pipeline takes several periods at 1 kHz).
    """
    gc.collect()
    gc.freeze()


CHECK_PERIOD = 0.01  # [s] between two looks of spin_nodes at the context and until()
# The signals that end the spin of every executable, as Ctrl-C does (SIGHUP: the terminal
# closed), so that what follows the spin (closing the bag, the summary) runs for each.
STOP_SIGNALS = tuple(getattr(signal, name) for name in ('SIGINT', 'SIGTERM', 'SIGHUP')
                     if hasattr(signal, name))


def spin_nodes(nodes: Iterable[Node], context: Context, executor=None,
               until: Optional[Callable[[], bool]] = None, handle_signals: bool = True,
               realtime: Optional[RealtimeOptions] = None, timeout: Optional[float] = None
               ) -> bool:
    """Spin `nodes` with spin_once until SIGINT / SIGTERM / SIGHUP, context shutdown or until().

    The context and until() are looked at every CHECK_PERIOD s (a signal at once); a context
    shut down in between ends the loop too. Return whether a signal ended it. timeout: of each
    spin_once [s] (default the real-time set-up's: short, or zero with busy polling).

    EventsExecutor.spin() runs no callbacks in this build and ignores SIGTERM, so the loop is
    ours: spin_once with a short timeout (zero with realtime.busy_poll), and our own signal
    handlers set a flag. realtime: CPU affinity and helper threads (runtime/realtime.py).
    """
    executor = executor or make_executor(context)
    nodes = list(nodes)
    for node in nodes:
        executor.add_node(node)
    stop = threading.Event()
    previous = {}
    if handle_signals and threading.current_thread() is threading.main_thread():
        for sig in STOP_SIGNALS:
            previous[sig] = signal.signal(sig, lambda *_: stop.set())
    settle_gc()
    setup = RealtimeSetup(realtime or RealtimeOptions())
    setup.start(time.monotonic())
    timeout = setup.timeout if timeout is None else timeout
    spin_once, monotonic = executor.spin_once, time.monotonic
    tick = setup.tick if setup.options.helper_priority else None  # else nothing to do
    check_at = 0.0
    try:
        while not stop.is_set():
            # The context and until() every CHECK_PERIOD, not after every callback: read per
            # callback (a node clock's rclpy Time, rcl's context lock) they took ~15 % of
            # wrist_bringup's main thread in the demo (py-spy).
            now = monotonic()
            if now >= check_at:
                check_at = now + CHECK_PERIOD
                if not context.ok() or (until is not None and until()):
                    break
            try:
                spin_once(timeout_sec=timeout)
            except ExternalShutdownException:
                break  # the context went down since the last look
            except Exception:
                if context.ok():
                    raise
                break  # the single-threaded executor's RCLError of a context shut down
            if tick is not None:
                tick(monotonic())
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


# `kill -USR1 <pid>` makes a node process print every thread's Python stack to stderr and go
# on: faulthandler writes it from the signal handler itself, so a process whose main thread is
# stuck in C (a DDS call that never returns) still answers. The system tests ask for it from a
# process that does not come up or does not stop.
STACKS_SIGNAL = getattr(signal, 'SIGUSR1', None)


def dump_stacks_on(signum: Optional[int]) -> bool:
    """Have signal `signum` print every thread's stack to stderr (faulthandler); False if not."""
    import faulthandler
    import sys
    if signum is None or not hasattr(faulthandler, 'register') or sys.stderr is None:
        return False
    try:
        faulthandler.register(signum, file=sys.stderr, all_threads=True, chain=False)
    except (OSError, RuntimeError, ValueError, AttributeError):  # no usable stderr fd
        return False
    return True


def _begin(executable: Optional[str], specs: Sequence[Any], summary: str,
           args: Optional[Sequence[str]], factory: Callable[[], Any], refused: tuple = (),
           fatal: tuple = ()) -> Tuple[Optional[int], Any]:
    """Start an executable: --help, rclpy.init (our own signal handling), the start check, build.

    Return (None, what factory() built) to go on, or (exit status, None) when the process ends
    here, rclpy shut down again: 0 after --help; 2 for a start value refused by the check or
    by factory() (an rclpy parameter exception, or one of `refused`); 1 for one of `fatal`,
    printed on one line. The executable's name is argv[0]'s unless given.
    """
    import sys

    dump_stacks_on(STACKS_SIGNAL)
    release_at_exit()
    import rclpy
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    from . import launch_args

    argv = list(sys.argv if args is None else args)
    if executable is None:
        executable = os.path.basename(argv[0]) if argv else 'orthowrist_ros'
    if specs and launch_args.handle_help(executable, specs, summary, argv):
        return 0, None
    status = launch_args.init_ros(executable, args)
    if status is not None:
        return status, None
    try:
        reason = launch_args.check_start(executable, rclpy.get_default_context(), specs,
                                         argv) if specs else None
        if not reason:
            return None, factory()
        status = launch_args.refuse(executable, reason)
    except (InvalidParameterValueException, InvalidParameterTypeException, *refused) as exc:
        status = launch_args.refuse(executable, str(exc))
    except tuple(fatal) as exc:
        print(f'{executable}: {exc}', file=sys.stderr)
        status = 1
    except BaseException:
        rclpy.try_shutdown()
        raise
    rclpy.try_shutdown()
    return status, None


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
    import rclpy

    def build():
        return RealtimeOptions.from_environ(os.environ), factory()
    status, built = _begin(None, specs, summary, args, build, refused=(ValueError,))
    if status is not None:
        return status
    realtime, nodes = built
    try:
        context = rclpy.get_default_context()
        # The executor is a property of the process, not of a node: the environment picks it.
        ignore_interrupts()  # spin_nodes handles the stop signals, then leaves them ignored
        try:
            spin_nodes(nodes, context, make_executor(
                context, os.environ.get('ORTHOWRIST_EXECUTOR', 'events')), realtime=realtime)
        except RealtimeRefused as exc:
            rclpy.logging.get_logger('orthowrist').fatal(f'stopped: {exc}')
            return 2
        return 0
    finally:
        ignore_interrupts()
        with bounded_teardown():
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
    a SingleThreadedExecutor, polling every `poll` s, until done(node) or a STOP_SIGNALS one;
    finish(node) gives the exit status, also when a callback's exception ended the spin.
    """
    import rclpy

    status, node = _begin(executable, specs, summary, args, factory, fatal=tuple(fatal))
    if status is not None:
        return status
    try:
        context = rclpy.get_default_context()
        ignore_interrupts()  # spin_nodes handles the stop signals, then leaves them ignored
        try:
            spin_nodes([node], context, make_executor(context, 'single'),
                       until=lambda: done(node), timeout=poll)
        finally:
            # Also when a callback raised: the bag is closed with what it holds.
            status = finish(node)
        return status
    finally:
        with bounded_teardown():
            node.destroy_node()
            rclpy.try_shutdown()
