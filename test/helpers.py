"""Helpers the tests share (plain functions; the fixtures are in conftest.py).

ROOT is the repository; lease_domain_id gives a test a ROS domain no other test on the
machine holds; spin_until spins an executor until a condition or a bounded timeout; ros_env
and install_env are the environments of ROS subprocesses (loopback only, own domain);
vendored_package says whether a message package of ../shared/vendor (`make ros-tools`) is
installed, and fails the test where CI requires it.
"""

import fcntl
import gc
import itertools
import os
import signal
import sys
import tempfile
import time
import weakref
from pathlib import Path
from typing import Callable, Dict, List, Set, Tuple

ROOT = Path(__file__).resolve().parents[1]

# Domains 100..199, leased for the duration of a test with an exclusive lock file, so that
# concurrent suites on one machine (two clones, a CI job beside a developer) never share one:
# a test in one would otherwise see the other's nodes. The kernel drops a dead run's locks.
_LEASES = Path(tempfile.gettempdir()) / 'orthowrist_ros-domains'
_START = (int(os.environ.get('ROS_DOMAIN_ID', '0')) * 37 + os.getpid()) % 100
_DOMAINS = itertools.cycle(list(range(100 + _START, 200)) + list(range(100, 100 + _START)))
# A domain rests this long after its lease ends before anyone leases it again. With two suites
# at once the recorder test twice recorded a /motor_node/transition_event no test of its own
# had made; the likely source (not proven) is a participant an earlier test left on that
# domain (a process killed mid-run), which Fast DDS keeps until its liveliness lease (20 s by
# default) runs out.
_REST_S = 25.0


# Domains 200..232 for the tests marked fresh_domain: each leased once per process at most.
_FRESH = list(range(200, 233))

# A node that outlives its test in this process (held by a reference cycle through an
# executor, which the collector cannot see through) keeps its context's DDS participant, and a
# later test on that domain, of this suite or another one, would see it and its
# transient-local messages (a finalized /motor_node's drive_state). So each context a test
# initialises is watched (watch_context; watch_every_context: those it makes itself too), and
# its domain's lease given back only at the next test's start (the last test's: at the
# session's end; release_when_clear, settle_leases), when pytest has let go of the test's
# fixture values: a context still alive then has its nodes destroyed and its handle released
# first; a domain where that failed stays leased until this process ends. LEAKS says which
# test left what.
# domain: [(a context initialised on it, its test)], the fixture's and each a test made itself
_WATCHED: Dict[int, List[Tuple['weakref.ref', str]]] = {}
_HELD: List[Tuple[int, Callable[[], None]]] = []  # (domain, release) awaiting settle_leases
_EXECUTORS: List[object] = []  # EventsExecutors made since the last settle_leases
_TAINTED: Set[int] = set()
LEAKS: List[Tuple[str, int, str]] = []  # (test, domain, what was left: the nodes or an error)
# Whether a gc.freeze() other than settle_leases' own has run since its last call (a
# runtime.settle_gc of a test's executable or bench): what it froze is the test's.
_FROZEN = [False]
_FREEZE = gc.freeze


def _freeze_seen() -> None:
    _FROZEN[0] = True
    _FREEZE()


def watch_context(context, domain: int, test: str) -> None:
    """Watch `context` (of `test`, on `domain`) for outliving its test (named so from now)."""
    watched = [(ref, t) for ref, t in _WATCHED.get(domain, []) if ref() is not context]
    _WATCHED[domain] = watched + [(weakref.ref(context), test)]


def watch_every_context() -> None:
    """Watch every rclpy Context initialised in this process, on the domain it was given.

    A test's own contexts too (a second participant beside the fixture's, a bring-up's):
    rclpy's Context.init is wrapped once; the test is pytest's current one.
    """
    from rclpy.context import Context
    init = Context.init
    if getattr(init, 'watched', False):
        return

    def watched_init(self, *args, **kwargs):
        init(self, *args, **kwargs)
        try:
            domain = self.get_domain_id()
        except Exception:  # no domain to watch it on
            return
        test = os.environ.get('PYTEST_CURRENT_TEST', '').rsplit(' (', 1)[0]
        watch_context(self, domain, test or 'outside a test')

    watched_init.watched = True
    Context.init = watched_init
    gc.freeze = _freeze_seen  # settle_leases thaws only what somebody else froze
    # An EventsExecutor keeps the entities of the nodes added to it, destroyed or not, on the
    # graph for as long as it lives (a C++ object: the collector cannot see a cycle through
    # it), e.g. a destroyed motor_node's transient-local drive_state: each made is shut down
    # at the next settle_leases.
    import rclpy.experimental as experimental
    real = experimental.EventsExecutor

    def tracked_executor(*args, **kwargs):
        executor = real(*args, **kwargs)
        _EXECUTORS.append(executor)
        return executor
    experimental.EventsExecutor = tracked_executor


def release_when_clear(domain: int, release: Callable[[], None]) -> None:
    """Give the lease of `domain` back at settle_leases, once no context of it is alive."""
    _HELD.append((domain, release))


def settle_leases() -> None:
    """Release the held leases, the earlier tests' executors shut down and nodes destroyed.

    The EventsExecutors made since the last call are shut down; the nodes of a context that
    outlived its test destroyed and its handle released.
    """
    from rclpy.node import Node
    if _FROZEN[0]:
        gc.unfreeze()  # what a runtime.settle_gc of an earlier test froze is collectable again
        _FROZEN[0] = False
    for executor in _EXECUTORS:
        try:
            executor.shutdown(timeout_sec=1.0)
        except Exception:  # shut down already
            pass
    _EXECUTORS.clear()
    # The earlier test's garbage is young, mostly: the cheap pass first, the whole heap (a
    # tenth of a second and more, late in the suite) only when a context it watched lives on.
    gc.collect(1)
    if any(ref() is not None for domain, _ in _HELD for ref, _ in _WATCHED.get(domain, ())):
        gc.collect()
    for domain, release in _HELD:
        alive = [(ref(), test) for ref, test in _WATCHED.pop(domain, [])]
        contexts = [context for context, _ in alive if context is not None]
        if not contexts:
            release()
            continue
        test = ', '.join(sorted({t for context, t in alive if context is not None}))
        left = [obj for obj in gc.get_objects() if isinstance(obj, Node)
                and any(obj.context is context for context in contexts)]
        names, error = [], ''
        for node in left:
            try:
                name = node.get_fully_qualified_name()
            except Exception:  # destroyed already: the context's destroy lets go of it
                continue
            try:
                node.destroy_node()
                names.append(name)
            except Exception as exc:
                error = error or f'{name}: {type(exc).__name__}: {exc}'
        for context in contexts:
            try:
                context.destroy()
            except Exception as exc:
                error = error or f'{type(exc).__name__}: {exc}'
        del left, contexts, alive
        if error or names:  # a context alive with no node left holds nothing on the graph
            LEAKS.append((test, domain, error or 'destroyed ' + ', '.join(names)))
        if error:
            _TAINTED.add(domain)  # its lease is never released
        else:
            release()
    _HELD.clear()
    # What lives on now (modules, caches, the session's own objects) is frozen: a full
    # collection at the next call scans what the tests made since, not the whole heap again.
    _FREEZE()


def lease_domain_id(timeout: float = 60.0, fresh: bool = False
                    ) -> Tuple[int, Callable[[], None]]:
    """Lease a ROS domain id no other test on this machine holds; return it and its release.

    fresh: one this process has not leased before (from 200..232).
    """
    _LEASES.mkdir(exist_ok=True)
    deadline = time.monotonic() + timeout
    while True:
        for _ in range(100):
            if fresh:
                if not _FRESH:
                    raise RuntimeError('no fresh ROS domain left in 200..232 for this process')
                domain = _FRESH.pop(0)
            else:
                domain = next(_DOMAINS)
                if domain in _TAINTED:
                    continue
            fd = os.open(_LEASES / f'{domain}.lock', os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                continue
            if not _rested(fd):
                os.close(fd)
                continue
            return domain, lambda fd=fd: _release(fd)
        if time.monotonic() > deadline:
            raise RuntimeError(f'no free ROS domain in 100..199 (leases in {_LEASES}; '
                               f'{len(_TAINTED)} tainted by nodes that outlived their test)')
        time.sleep(0.1)


def _rested(fd: int) -> bool:
    # The lock file holds the wall time its last lease ended (empty: never leased).
    text = os.pread(fd, 64, 0).decode(errors='replace').strip()
    try:
        return time.time() - float(text) >= _REST_S
    except ValueError:
        return True


def _release(fd: int) -> None:
    os.ftruncate(fd, 0)
    os.pwrite(fd, f'{time.time():.3f}'.encode(), 0)
    os.close(fd)  # closing the file drops the lock


def spin_until(executor, condition: Callable[[], bool], timeout: float = 5.0,
               step: float = 0.005) -> bool:
    """Spin `executor` with spin_once until `condition()` holds or `timeout` s pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        executor.spin_once(timeout_sec=step)
    return condition()


def ros_env(domain: int) -> dict:
    """Environment for a ROS subprocess on its own domain, loopback only."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    return env


def latest_status(arrays, name: str):
    """Return the newest DiagnosticStatus called `name` in received DiagnosticArrays, or None."""
    for arr in reversed(arrays):
        for s in arr.status:
            if s.name == name:
                return s
    return None


def install_env(domain: int, prefix: Path) -> dict:
    """ros_env with the colcon install prefix first on AMENT_PREFIX_PATH (as `source` does)."""
    env = ros_env(domain)
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(
        [str(prefix)] + [p for p in env.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p])
    return env


def stop_process(proc, timeout: float = 10.0) -> None:
    """Kill `proc` if it still runs and reap it; close its pipes (a test's clean-up)."""
    if proc.poll() is None:
        proc.kill()
        proc.communicate(timeout=timeout)
    for stream in (proc.stdin, proc.stdout, proc.stderr):
        if stream is not None and not stream.closed:
            stream.close()


def catches(pid: int, signum: int) -> bool:
    """Whether process `pid` has a handler for `signum` (SigCgt of /proc/PID/status)."""
    try:
        with open(f'/proc/{pid}/status') as f:
            for line in f:
                if line.startswith('SigCgt:'):
                    return bool(int(line.split()[1], 16) >> (signum - 1) & 1)
    except (OSError, ValueError, IndexError):
        pass
    return False


def dump_stacks(pids, settle: float = 0.5) -> list:
    """Ask node processes for their threads' stacks (SIGUSR1, runtime.STACKS_SIGNAL).

    Each prints them to its stderr and goes on; a test calls this before it reads the output
    of processes that did not come up or did not stop, so that the failure shows where they
    were. Only a process that catches SIGUSR1 is asked: the signal's default action ends a
    process, and a node still importing (before runtime._begin registers the dump) or any
    other process is left alone. Returns the pids left alone (gone ones are passed over).
    """
    left = []
    for pid in pids:
        if not catches(pid, signal.SIGUSR1):
            left.append(pid)
            continue
        try:
            os.kill(pid, signal.SIGUSR1)
        except (ProcessLookupError, PermissionError):
            pass
    if left:
        print(f'dump_stacks: left alone (SIGUSR1 not caught yet): {left}', file=sys.stderr)
    time.sleep(settle)
    return left


def pids_running(needle: str):
    """Pids of this user's processes whose command line contains `needle` (from /proc).

    Not this process nor its ancestors (the shell or `timeout` that started the tests).
    """
    found, uid, mine = [], os.getuid(), _ancestors()
    for entry in os.listdir('/proc'):
        if not entry.isdigit() or int(entry) in mine:
            continue
        try:
            if os.stat(f'/proc/{entry}').st_uid != uid:
                continue
            with open(f'/proc/{entry}/cmdline', 'rb') as f:
                cmdline = f.read().replace(b'\0', b' ').decode(errors='replace')
        except OSError:
            continue
        if needle in cmdline:
            found.append(int(entry))
    return found


def _ancestors() -> set:
    pids, pid = set(), os.getpid()
    while pid >= 1 and pid not in pids:  # init too, when it is the parent (nohup)
        pids.add(pid)
        try:
            with open(f'/proc/{pid}/stat') as f:
                pid = int(f.read().rsplit(')', 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            break
    return pids


def vendored_package(module: str) -> bool:
    """Whether `module` (tf2_msgs.msg, control_msgs.action) imports; fails the test if not in CI.

    The message packages no wheel has come from `make ros-tools` (../shared/vendor) or a ROS 2
    install; .ci/run installs them and sets ORTHOWRIST_REQUIRE_ROS_TOOLS=1, so a test that
    finds none fails there instead of leaving out what needs them.
    """
    import importlib

    import pytest
    try:
        importlib.import_module(module)
    except ImportError:
        if os.environ.get('ORTHOWRIST_REQUIRE_ROS_TOOLS') == '1':
            pytest.fail(f'{module} is not installed (make ros-tools) and CI requires it')
        return False
    return True


def require_vendored_package(module: str) -> None:
    """Skip the test without `module` (make ros-tools), fail it in CI (vendored_package)."""
    import pytest
    if not vendored_package(module):
        pytest.skip(f'{module} is not installed: `make ros-tools` builds it from '
                    '../shared/vendor (a ROS 2 install has it)')
