"""Process set-up for the 1 kHz chain: CPU affinity, busy polling, helper threads (Linux).

What a periodic rclpy pipeline on a shared VM loses time to beyond its own work
(docs/performance.md, "The real-time set-up", has the figures and how they are measured):

- Wake-ups on an idle vCPU. A 1 kHz clock_nanosleep loop in C (tools/wakeup_floor.c) wakes
  more than a period late in some cycles on an idle vCPU, and in none when a busy thread
  keeps its vCPU running (the hypervisor is slow to resume a halted vCPU). Busy polling
  (`busy_poll`: the executor waits with a zero timeout, the timer slack at 1 ns so that wait
  does return) keeps the vCPU running, at the cost of a whole CPU.
- Wake-ups across CPUs: the executor's timer thread, the DDS threads and the executor wake
  each other; on one CPU (`cpus`) no wake-up waits for another vCPU.
- A helper thread woken on a CPU the executor keeps busy waits until the scheduler preempts
  the executor; at SCHED_FIFO (`helper_priority`) it runs at once (`orthowrist bench
  pipeline --cpus 1 --busy-poll --helper-priority 50` against the same without it). The
  executor's own thread stays SCHED_OTHER, so a busy executor never starves the machine.

Nothing here touches ROS: `RealtimeSetup` is driven by the executor loop (runtime.spin_nodes)
and by the pipeline benchmark.
"""

import ctypes
import os
import threading
from dataclasses import dataclass
from typing import Iterable, List, Mapping, Optional, Sequence, Tuple

from ..errors import OrthowristError
from ..interface import BEYOND_BOUND, MALFORMED, Refusal

_PR_SET_TIMERSLACK = 29
_PR_GET_TIMERSLACK = 30


def parse_cpus(text: str) -> Tuple[int, ...]:
    """Return the CPUs of a list like '1', '0,1' or '0-1' (empty: none).

    ValueError names a bad entry.
    """
    cpus = []
    for part in (p.strip() for p in text.split(',')):
        if not part:
            continue
        lo, sep, hi = part.partition('-')
        try:
            first, last = int(lo), int(hi) if sep else int(lo)
        except ValueError:
            raise ValueError(f'CPU list {text!r}: {part!r} is not a CPU number or range')
        if first < 0 or last < first:
            raise ValueError(f'CPU list {text!r}: {part!r} is not a CPU number or range')
        cpus.extend(range(first, last + 1))
    return tuple(sorted(set(cpus)))


def cpus_reason(cpus: Sequence[int]) -> Optional[Refusal]:
    """Why the CPUs cannot take this process (None when they can): absent or not allowed."""
    allowed = os.sched_getaffinity(0)
    bad = [c for c in cpus if c not in allowed]
    if bad:
        return Refusal(f'CPU {bad} not among the CPUs this process may use {sorted(allowed)}',
                       BEYOND_BOUND)
    return None


def pin_threads(cpus: Iterable[int]) -> int:
    """Put every thread of this process on `cpus`; threads started later inherit it.

    Returns the number of threads moved. A thread that ended meanwhile is skipped.
    """
    cpus = set(cpus)
    reason = cpus_reason(sorted(cpus))
    if reason:
        raise ValueError(reason)
    return _set_affinity(cpus)


def _set_affinity(cpus: set) -> int:
    moved = 0
    for tid in os.listdir('/proc/self/task'):
        try:
            os.sched_setaffinity(int(tid), cpus)
            moved += 1
        except ProcessLookupError:
            continue
    return moved


def set_timer_slack(ns: int) -> int:
    """Set this thread's timer slack [ns] (threads it starts later inherit it); return the old.

    Linux only (prctl); raises OSError where the call fails.
    """
    libc = ctypes.CDLL(None, use_errno=True)
    old = libc.prctl(_PR_GET_TIMERSLACK, 0, 0, 0, 0)
    if libc.prctl(_PR_SET_TIMERSLACK, int(ns), 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), f'prctl(PR_SET_TIMERSLACK, {ns}) failed')
    return old


class RealtimeRefused(OrthowristError, RuntimeError):
    """The system refused a real-time setting that the options are valid for (permissions)."""


def helper_priority_reason(priority: int) -> Optional[Refusal]:
    """Why a SCHED_FIFO priority is refused (None when it is not): 0 (off) or 1 - 99."""
    if not isinstance(priority, int) or isinstance(priority, bool):
        return Refusal(f'helper thread priority {priority!r} is not an integer', MALFORMED)
    if priority != 0 and not (os.sched_get_priority_min(os.SCHED_FIFO) <= priority
                              <= os.sched_get_priority_max(os.SCHED_FIFO)):
        return Refusal(f'helper thread priority {priority} is not 0 (off) or a SCHED_FIFO '
                       'priority 1 - 99', BEYOND_BOUND)
    return None


def raise_helper_threads(priority: int, keep: int) -> int:
    """Run every thread of this process but `keep` (a native id) at SCHED_FIFO `priority`.

    Returns how many threads changed. PermissionError (no CAP_SYS_NICE, RLIMIT_RTPRIO too
    low) is raised as RealtimeRefused saying so.
    """
    changed = 0
    param = os.sched_param(priority)
    for tid in (int(t) for t in os.listdir('/proc/self/task')):
        if tid == keep:
            continue
        try:
            if (os.sched_getscheduler(tid) == os.SCHED_FIFO
                    and os.sched_getparam(tid).sched_priority == priority):
                continue
            os.sched_setscheduler(tid, os.SCHED_FIFO, param)
            changed += 1
        except ProcessLookupError:
            continue
        except PermissionError as exc:
            raise RealtimeRefused(
                f'helper threads at SCHED_FIFO {priority}: not permitted ({exc.strerror}; '
                f'needs CAP_SYS_NICE or RLIMIT_RTPRIO >= {priority})') from None
    return changed


def lower_threads(keep: int) -> int:
    """Put every SCHED_FIFO thread of this process but `keep` back to SCHED_OTHER."""
    changed = 0
    for tid in (int(t) for t in os.listdir('/proc/self/task')):
        try:
            if tid != keep and os.sched_getscheduler(tid) == os.SCHED_FIFO:
                os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
                changed += 1
        except ProcessLookupError:
            continue
    return changed


def lowest_priority() -> str:
    """Put the calling thread at the lowest priority there is; return which it got.

    SCHED_IDLE (Linux): it runs only when no other thread of the CPU wants to, and gives the
    CPU up at once when one wakes (a worker beside the 1 kHz chain on a shared core); else
    nice 19; '' when neither is allowed.
    """
    tid = threading.get_native_id()
    try:
        os.sched_setscheduler(tid, os.SCHED_IDLE, os.sched_param(0))
        return 'SCHED_IDLE'
    except (AttributeError, OSError):
        pass
    try:
        os.setpriority(os.PRIO_PROCESS, tid, 19)
        return 'nice 19'
    except (AttributeError, OSError):
        return ''


@dataclass(frozen=True)
class RealtimeOptions:
    """How the process runs its executor loop (all off by default: a plain process).

    cpus: CPUs for every thread of the process (empty: unchanged). busy_poll: the executor
    waits with a zero timeout (a whole CPU busy). helper_priority: SCHED_FIFO priority of
    every thread but the executor's (0: unchanged).
    """

    cpus: Tuple[int, ...] = ()
    busy_poll: bool = False
    helper_priority: int = 0

    def reason(self) -> Optional[Refusal]:
        """Why these options cannot apply here (None when they can)."""
        return (cpus_reason(self.cpus) if self.cpus else None) or helper_priority_reason(
            self.helper_priority)

    @property
    def active(self) -> bool:
        """Whether anything is to be done."""
        return bool(self.cpus) or self.busy_poll or self.helper_priority != 0

    @classmethod
    def from_environ(cls, environ: Mapping[str, str]) -> 'RealtimeOptions':
        """Read $ORTHOWRIST_CPUS, $ORTHOWRIST_BUSY_POLL (0/1), $ORTHOWRIST_HELPER_PRIORITY."""
        cpus = parse_cpus(environ.get('ORTHOWRIST_CPUS', ''))
        poll = environ.get('ORTHOWRIST_BUSY_POLL', '0').strip().lower()
        if poll not in ('0', '1', 'true', 'false', ''):
            raise ValueError(f'ORTHOWRIST_BUSY_POLL={poll!r}: expected 0 or 1')
        text = environ.get('ORTHOWRIST_HELPER_PRIORITY', '0').strip() or '0'
        try:
            priority = int(text)
        except ValueError:
            raise ValueError(f'ORTHOWRIST_HELPER_PRIORITY={text!r}: expected an integer')
        options = cls(cpus, poll in ('1', 'true'), priority)
        reason = options.reason()
        if reason:
            raise ValueError(reason)
        return options


class RealtimeSetup:
    """Applies RealtimeOptions to this process from the thread that runs the executor.

    `start()` pins the threads and sets the timer slack; `tick(now)` (every loop iteration;
    it costs a comparison) raises the helper threads after `settle` s of spinning, when the
    executor, DDS and timer threads exist, and again every `every` s for threads started
    later; `stop()` undoes both. `timeout` is the executor wait to use.
    """

    def __init__(self, options: RealtimeOptions, settle: float = 0.2,
                 every: float = 2.0) -> None:
        """Prepare to apply options (nothing happens before start)."""
        reason = options.reason()
        if reason:
            raise ValueError(reason)
        self.options = options
        self.timeout = 0.0 if options.busy_poll else 0.01
        self._settle, self._every = settle, every
        self._next: Optional[float] = None
        self._thread = 0  # the executor's thread, set by start
        self._affinity: Optional[set] = None  # its CPUs before start
        self._slack: Optional[int] = None
        self.pinned = self.raised = 0

    def start(self, now: float) -> None:
        """Pin every thread (if asked) and, for busy polling, set the timer slack to 1 ns."""
        o = self.options
        self._thread = threading.get_native_id()
        self._affinity = os.sched_getaffinity(0)
        if o.cpus:
            self.pinned = pin_threads(o.cpus)
        self._slack = set_timer_slack(1) if o.busy_poll else None
        self._next = now + self._settle if o.helper_priority else None

    def stop(self) -> None:
        """Undo start and tick for every thread still running (the process goes on)."""
        o = self.options
        self._next = None
        if o.helper_priority:
            lower_threads(self._thread)
        if o.cpus and self._affinity:
            _set_affinity(self._affinity)  # what this thread had: allowed, not re-checked
        if self._slack is not None:
            set_timer_slack(self._slack)
            self._slack = None

    def tick(self, now: float) -> None:
        """Raise helper threads when due (see the class)."""
        if self._next is not None and now >= self._next:
            self._next = now + self._every
            self.raised += raise_helper_threads(self.options.helper_priority, self._thread)


def yield_process(pid: int, nice: int, leave_cpus: Sequence[int] = ()) -> List[str]:
    """Have process `pid` yield: niceness at least `nice`, and the CPUs but `leave_cpus`.

    For a process just started, before it makes a thread (its threads inherit both); a
    niceness already higher is left (an unprivileged process cannot lower it). Returns what
    could not be done, each a short reason (a process gone, CPUs it may not use); nothing is
    raised.
    """
    failed = []
    try:
        if os.getpriority(os.PRIO_PROCESS, pid) < nice:
            os.setpriority(os.PRIO_PROCESS, pid, nice)
    except OSError as exc:
        failed.append(f'niceness: {exc.strerror}')
    others = sorted(set(range(os.cpu_count() or 1)) - set(leave_cpus))
    if leave_cpus and others:
        try:
            os.sched_setaffinity(pid, others)
        except OSError as exc:
            failed.append(f'CPUs {others}: {exc.strerror}')
    return failed
