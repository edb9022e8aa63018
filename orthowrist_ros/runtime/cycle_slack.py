"""Work that can wait a few ms, run in the slack of the direct chain's period (CycleSlack).

The direct chain (direct_link.py) runs a whole cycle in the trajectory's tick; what is not
part of a cycle (diagnostics publication, the links' graph watch, the cyclic collector) goes
to slots after a cycle instead of its own timers, which fire at any phase of the tick grid.
"""

import gc
import time
from collections import deque
from typing import Callable, Deque, List, Optional, Sequence, Tuple

GC_OVERDUE = 10  # a collection waits for a slot without a job up to this many thresholds
# The slacks that hold the cyclic collector now: one gc per process, so with two chains
# (two suites) off is theirs while any of them holds it, and every holder collects.
_GC_HOLDERS: List['CycleSlack'] = []
SLOT_PERIOD = 0.01  # [s] about: the slack's slots come every this many ticks' periods
# [ns] a slot runs the jobs waiting, oldest first, until this much of it is spent: the slot
# comes right after a cycle, so a quarter of a 1 kHz period still leaves the next tick alone.
SLOT_BUDGET_NS = 250_000


class CycleSlack:
    """Work that can wait a few ms, run in the slack of the direct chain's period.

    What it takes off the 1 kHz path: a step's diagnostics publication, a link's graph watch
    and the cyclic collector's passes, each a good part of a period once the caches are cold
    (docs/performance.md, "The chain's slack"). On their own timers they fire
    at any phase of the tick grid, often just before or inside a cycle, which they delay.

    The slack runs them in *slots*: a timer of about SLOT_PERIOD, a whole number of the
    trajectory's tick periods, created right after a cycle that ended within the first half of
    its period, so that it fires at that phase of every tenth tick or so: after the cycle and
    after the executor has handed its messages to the process's own readers (a job run inside
    the tick would delay those). Each slot runs the jobs waiting, oldest first, until
    SLOT_BUDGET_NS of it is spent, or else a garbage collection that is due; an exception goes
    to the job's on_fault. A slot that comes more than half a tick after the last cycle ended
    runs nothing and has the slots set anew. The timers of the diagnostics publishers and of
    the links submit here while attached.

    The reports matter most when the chain stops (a hung source: every input goes STALE), so a
    job never waits for cycles that do not come: it runs at once when no cycle ended within
    `max_wait_ns` (clock_ns, steady), and a job submitted again while it still waits runs
    then. The queue holds at most one job per submitter. While attached the slack turns
    automatic collection off and collects, in slots without a job, the generation CPython
    would have (gc's own counts and thresholds); a chain that stops cycling gives collection
    back at the next job submitted, the next cycle takes it again, and detach gives it back.
    """

    def __init__(self, max_wait_ns: int = 50_000_000,
                 clock_ns: Callable[[], int] = time.monotonic_ns) -> None:
        """Start with no job; jobs wait for a slot while a cycle ended within max_wait_ns."""
        self._jobs: Deque[Tuple[Callable[[], None], Callable[[Exception], None]]] = deque()
        self.max_wait_ns = max_wait_ns
        self.clock_ns = clock_ns
        self._last_cycle_ns: Optional[int] = None
        self.run = 0  # jobs run in a slot
        self.run_at_once = 0  # jobs run when submitted: no cycle to wait for
        self.steps: List = []  # nodes whose diagnostics publish in the slots
        self.trajectory = None
        self.collections = [0, 0, 0]  # collections run in the slack, per generation
        self._gc_taken = False
        self._slot_timer = None
        self._tick_ns = 0  # the tick period the slot timer was made for [ns]
        self._rephase = False
        self.missed_slots = 0  # slots that came too long after a cycle, skipped
        self.slot_callback: Callable[[], None] = self.slot  # what the slot timers call (the
        # bench wraps it to account the slots' CPU; each new slot timer takes it)

    def submit(self, job: Callable[[], None], on_fault: Callable[[Exception], None]) -> None:
        """Run `job` in a coming slot, or now if the chain is not cycling."""
        for k, (queued, _) in enumerate(self._jobs):
            if queued == job:  # still waiting a whole period later: no slot comes
                del self._jobs[k]
                self._run_at_once(job, on_fault)
                return
        last = self._last_cycle_ns
        if last is None or self.clock_ns() - last > self.max_wait_ns:
            if self._gc_taken:
                gc.enable()  # no cycle to collect after: CPython's own collection again
            self._run_at_once(job, on_fault)
            return
        self._jobs.append((job, on_fault))

    def after_cycle(self) -> None:
        """Note that a cycle ended (trajectory_node.after_tick); start the slots if not yet."""
        self._last_cycle_ns = self.clock_ns()
        if self._gc_taken and gc.isenabled():
            gc.disable()
        traj = self.trajectory
        tick = getattr(traj, 'tick_period_ns', 0)
        if (tick != self._tick_ns or self._rephase) and hasattr(traj, 'create_timer'):
            # First cycle, a new tick rate, or slots that came at a bad phase: new slots at
            # this phase, if this cycle ended early in its period (a late one would put the
            # slots just before the next tick).
            stamp = traj.last_stamp_ns
            if tick > 0 and stamp is not None and traj.clock_ns() - stamp > tick // 2:
                return
            if self._slot_timer is not None and tick == self._tick_ns:
                # The same slots at this phase: a reset (now + period), not a new timer (the
                # EventsExecutor keeps every timer ever made on the clock).
                self._slot_timer.reset()
                self._rephase = False
                return
            if self._slot_timer is not None:
                traj.destroy_timer(self._slot_timer)
            self._tick_ns, self._rephase = tick, False
            period = tick * max(1, round(SLOT_PERIOD * 1e9 / tick)) if tick > 0 else 1e7
            self._slot_timer = traj.create_timer(period * 1e-9, self.slot_callback)

    def slot(self) -> None:
        """Run the jobs waiting, oldest first, within SLOT_BUDGET_NS, else collect if due.

        Right after a cycle only; a job that starts within the budget runs to its end.
        """
        last = self._last_cycle_ns
        if self._tick_ns > 0 and (last is None or self.clock_ns() - last > self._tick_ns // 2):
            # Not just after a cycle (the slot's phase drifted, the chain stalled): nothing
            # now; the next cycle that ends early sets the slots anew.
            self.missed_slots += 1
            self._rephase = True
            return
        ran = False
        start = self.clock_ns()
        while self._jobs:
            job, on_fault = self._jobs.popleft()
            self.run += 1
            self._call(job, on_fault)
            ran = True
            if self.clock_ns() - start >= SLOT_BUDGET_NS:
                break
        if self._gc_taken and not gc.isenabled():
            # After a job only when far overdue (jobs in every slot).
            self._collect_if_due(GC_OVERDUE if ran else 1)

    def _collect_if_due(self, factor: int) -> None:
        # CPython's choice (gcmodule.c, collect_generations) by gc's counts and thresholds:
        # the oldest generation whose count exceeds its threshold, once the youngest's does.
        t0, t1, t2 = self._thresholds
        c0, c1, c2 = gc.get_count()
        if t0 <= 0 or c0 <= factor * t0:
            return
        generation = 2 if (c1 > t1 and c2 > t2) else 1 if c1 > t1 else 0
        gc.collect(generation)
        self.collections[generation] += 1

    def _run_at_once(self, job, on_fault) -> None:
        self.run_at_once += 1
        self._call(job, on_fault)

    @staticmethod
    def _call(job, on_fault) -> None:
        try:
            job()
        except Exception as exc:  # a slot must not fail for a report
            on_fault(exc)

    def attach(self, trajectory, steps: Sequence) -> None:
        """Hear each cycle of `trajectory`'s tick; take the steps' diagnostics."""
        trajectory.after_tick = self.after_cycle
        self.trajectory = trajectory
        self.steps = list(steps)
        for node in self.steps:
            node.cycle_slack = self  # what their DiagnosticsPublisher reads (now or made later)
        # A process with collection off keeps it off (not ours to run), unless another slack
        # turned it off.
        if gc.isenabled() or _GC_HOLDERS:
            self._thresholds = gc.get_threshold()
            self._gc_taken = True
            _GC_HOLDERS.append(self)
            gc.disable()

    def serve(self, node) -> None:
        """Also run `node`'s slack-aware work in the slots (visualization_node's drawing)."""
        if node not in self.steps:
            self.steps.append(node)
        node.cycle_slack = self  # cleared by detach, as the steps'

    def detach(self) -> None:
        """Give each publisher its timer's publication and CPython its collection back."""
        if self._gc_taken:
            self._gc_taken = False
            _GC_HOLDERS.remove(self)
            if not _GC_HOLDERS:  # else another chain's slots collect
                gc.enable()
        if self._slot_timer is not None:
            self.trajectory.destroy_timer(self._slot_timer)
            self._slot_timer = None
        if self.trajectory is not None and self.trajectory.after_tick == self.after_cycle:
            self.trajectory.after_tick = None
        for node in self.steps:
            if getattr(node, 'cycle_slack', None) is self:
                node.cycle_slack = None
        self.steps = []
        while self._jobs:  # what waits runs now (not through slot(): it may skip at any phase)
            job, on_fault = self._jobs.popleft()
            self._run_at_once(job, on_fault)
