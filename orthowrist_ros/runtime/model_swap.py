"""A node's model built off the executor and put in force between two cycles (ModelSwap).

A change of the wrist parameters (the identification gate's set, `ros2 param set`, a peer
followed) made dynamics_node and motor_node build their model on the executor: the
kernel's constants, the drive's envelope, the moment the drives resist over the cone, the
simulator; each build a good part of a period up to many periods, a stall of the 1 kHz chain
that shares the executor. With a `ModelSwap` the node's post-set handler only asks for the
build (`request`); a worker thread (one per process, at the lowest priority, with the
interpreter's switch interval short while it builds, so that the executor waits for the
interpreter at most that long) runs the node's `build` into a new object that nothing reads
yet; a timer of the node, running only while a build is pending, looks for it and calls
`install` with it on the executor, a few assignments: between two cycles, since a cycle of the
direct chain is one callback, and, when the node is a step of that chain, in the chain's next
slack slot (runtime/cycle_slack.py) rather than at the timer's phase of the tick grid (at once
when no slot came within the slack's wait: a chain stopped or cycling late). Until then the
old model serves, whole.

Bounded fallback: a build that raises (or whose check refuses) is not installed; the
parameters that asked for it are set back to the values of the model in force (one atomic
set), so that `ros2 param get` shows what is in force, and it is counted and said. A request
made while another builds supersedes it: only the newest build is installed.
"""

import queue
import sys
import threading
from collections import deque
from typing import Any, Callable, Deque, Dict, Optional, Tuple

from rclpy.node import Node
from rclpy.parameter import Parameter

from .fast_log import logger_of
from .realtime import lowest_priority

BUILD_SWITCH_INTERVAL = 2e-4  # [s] the interpreter's switch interval while a build runs
POLL_PERIOD = 0.002  # [s] how often the executor looks for a finished build, while pending

Runner = Callable[[Callable[[], None]], None]


class _Builder:
    """The process's one build thread: jobs in order, at the lowest priority."""

    def __init__(self) -> None:
        self._jobs: 'queue.Queue[Callable[[], None]]' = queue.Queue()
        self._thread: Optional[threading.Thread] = None
        self._lock = threading.Lock()

    def __call__(self, job: Callable[[], None]) -> None:
        """Run `job` on the build thread (started on first use)."""
        with self._lock:
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name='model_build',
                                                daemon=True)
                self._thread.start()
        self._jobs.put(job)

    def _run(self) -> None:
        lowest_priority()  # not allowed: the short switch interval still holds
        while True:
            job = self._jobs.get()
            previous = sys.getswitchinterval()
            sys.setswitchinterval(min(previous, BUILD_SWITCH_INTERVAL))
            try:
                job()  # a job catches its own exceptions (ModelSwap.request)
            finally:
                sys.setswitchinterval(previous)


BUILDER = _Builder()


class ModelSwap:
    """Build a node's model off the executor; install it on the executor, between cycles."""

    def __init__(self, node: Node, values: Dict[str, Any], build: Callable[..., Any],
                 install: Callable[[Any], None], in_force: Callable[[], Dict[str, Any]],
                 runner: Optional[Runner] = None, name: str = 'model') -> None:
        """Swap `node`'s model: build(*args) -> a new model (raises when it cannot).

        values: the node's parameter values (NodeParameters.values); install(model): put it
        in force (on the executor); in_force() -> the parameter values the installed model
        was built from (what a failed build sets back); runner: how a build job runs
        (default the process's build thread; a test runs it by hand).
        """
        self.node = node
        self._values = values
        self._build = build
        self._install = install
        self._in_force = in_force
        self._runner = runner or BUILDER
        self.name = name
        self.generation = 0  # requests made
        self.installed = 0  # the generation in force
        self.swaps = 0
        self.failures = 0
        self.last_failure = ''
        self._done: Deque[Tuple[int, bool, Any]] = deque()
        self._in_slot = False  # an install waits for the chain's slot
        self._slot_since = 0  # when it was handed to the slot (the slack's clock) [ns]
        # The hand-over to the executor: a timer that runs only while a build is pending
        # (this build's EventsExecutor runs no guard condition), made once and reset: the
        # EventsExecutor keeps every timer ever made.
        guarded = getattr(node, 'guarded', None)
        callback = guarded(self.swap_callback) if guarded is not None else self.swap_callback
        self._timer = node.create_timer(POLL_PERIOD, callback)
        self._timer.cancel()

    @property
    def pending(self) -> bool:
        """Whether a requested model is not in force yet."""
        return self.installed != self.generation

    def supersede(self) -> None:
        """Drop what is pending: the caller builds from the newest values itself, now."""
        self.generation += 1
        self.installed = self.generation

    def request(self, *args: Any) -> None:
        """Build a model of `args` off the executor; the newest request is installed."""
        self.generation += 1
        generation = self.generation
        done, build = self._done, self._build

        def job() -> None:
            try:
                done.append((generation, True, build(*args)))
            except Exception as exc:  # the old model stays: said by swap_callback
                done.append((generation, False, exc))
        self._timer.reset()
        self._runner(job)

    def swap_callback(self) -> None:
        """Install the newest build that is done (the executor's timer, while one is pending).

        A step of the direct chain installs in the chain's next slot (once, however often the
        timer looks meanwhile); the slack runs it at once when the chain does not cycle, and
        when it still waits after the slack's max_wait_ns (handed again: slots that do not
        come, a chain that stopped or cycles late in its period, must not hold it).
        """
        slack = getattr(self.node, 'cycle_slack', None)
        if slack is None or not self._done:
            self.install_done()
        elif not self._in_slot:
            self._in_slot = True
            self._slot_since = slack.clock_ns()
            slack.submit(self._slot_install, self._slot_fault)
        elif slack.clock_ns() - self._slot_since > slack.max_wait_ns:
            slack.submit(self._slot_install, self._slot_fault)  # the slack runs it now

    def _slot_install(self) -> None:
        self._in_slot = False
        self.install_done()

    def _slot_fault(self, exc: Exception) -> None:
        # Not an install's (install_done takes those): the timer hands the slot on again.
        self._in_slot = False
        self._fault(exc)

    def _fault(self, exc: Exception) -> None:
        on_fault = getattr(self.node, 'on_fault', None)  # a NodeBase's fault count and log
        if on_fault is not None:
            on_fault(f'{self.name} install raised {type(exc).__name__}: {exc}')

    def install_done(self) -> None:
        """Install the newest build that is done now; stop looking when nothing is pending.

        An install that raises (half done, perhaps) is a failure as a failed build is: the
        parameters are set back to the values in force before it, whose model is then built
        and installed whole again.
        """
        while self._done:
            generation, ok, value = self._done.popleft()
            if generation != self.generation:
                continue  # superseded by a newer request, whose build comes
            if not ok:
                self._failed(generation, value, self._in_force(), 'not built')
                continue
            before = self._in_force()
            try:
                self._install(value)
            except Exception as exc:
                self._failed(generation, exc, before, 'not installed')
                self._fault(exc)
                continue
            self.installed = generation
            self.swaps += 1
        if not self.pending:
            self._timer.cancel()

    def _failed(self, generation: int, exc: Exception, in_force: Dict[str, Any],
                what: str) -> None:
        self.failures += 1
        self.installed = generation  # nothing pending: the model in force stays
        self.last_failure = f'{self.name} {what}: {type(exc).__name__}: {exc}'
        now = self._values
        back = [Parameter(k, value=v) for k, v in in_force.items() if k in now and now[k] != v]
        logger_of(self.node).error(f'{self.last_failure}; the model in force stays, its '
                                   f'parameters set back ({len(back)})')
        if back:
            self.node.set_parameters_atomically(back)
