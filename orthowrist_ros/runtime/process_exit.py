"""The end of a process: the model's ruckig plans let go, the middleware's teardown bounded.

nanobind reports every instance still alive at shutdown as "leaked": the ruckig trajectories
of the plans and profiles of model/ that a node, a benchmark or a test holds. An executable
registers `release_frozen` to run at exit when it starts (`release_at_exit`: runtime/spin.py's
start of every node executable, wrist_bringup, the orthowrist command, the tools, the test
session), not an import: importing a module has no effect on the end of the process.

The middleware's teardown (destroy_node: rcl_node_fini, Fast DDS deleting its participant;
rclpy.shutdown) can hang on a loaded host. An executable does what it owes first (the bag
closed, the summary printed), then tears down under `bounded_teardown`: past the bound the
process prints every thread's stack and ends with status 1, instead of hanging until somebody
kills it. (No ROS import: the bound is faulthandler's own thread, which runs without
the interpreter lock that a hung call into rclpy's C++ holds.)
"""

import atexit
import contextlib
import faulthandler
import gc
import sys
from typing import Iterator

_registered = False
TEARDOWN_TIMEOUT_S = 15.0  # [s] far beyond a teardown's normal fraction of a second


def release_at_exit() -> None:
    """Have release_frozen run at exit, once per process however often this is called."""
    global _registered
    if not _registered:
        atexit.register(release_frozen)
        _registered = True


def release_frozen() -> None:
    """Before the interpreter exits, let go of what ruckig holds (nanobind instances).

    nanobind reports every instance still alive at shutdown as "leaked": the ruckig
    trajectories of the plans and profiles of model/ that a node holds. Unfreeze and collect
    what runtime.settle_gc froze; then, for the nodes that stay alive anyway (an executor
    never shut down holds its nodes from C++, where the collector cannot see the cycle), drop
    the ruckig Trajectory attributes of every model/ object (`_traj`, `_ramp`). Nothing runs
    after it.
    """
    gc.unfreeze()
    gc.collect()
    try:
        from ruckig import Trajectory
    except ImportError:
        return
    for obj in gc.get_objects():
        module = type(obj).__dict__.get('__module__')  # a str for classes defined in Python
        if isinstance(module, str) and module.startswith('orthowrist_ros.model.'):
            state = getattr(obj, '__dict__', None)
            if isinstance(state, dict):
                for name in [k for k, v in state.items() if isinstance(v, Trajectory)]:
                    state[name] = None


@contextlib.contextmanager
def bounded_teardown(seconds: float = None) -> Iterator[None]:
    """Run the body, a process's last ROS calls, within `seconds` [s]; past it the process ends.

    Past the bound faulthandler writes 'Timeout (h:mm:ss)!' and every thread's stack (where
    the teardown hung) to stderr and exits with status 1; no Python code runs then (the
    interpreter lock may be held by the hung call), so the body holds nothing the run owes but
    the teardown. A process without a usable stderr is not bounded.
    """
    seconds = TEARDOWN_TIMEOUT_S if seconds is None else seconds
    armed = False
    try:
        faulthandler.dump_traceback_later(seconds, repeat=False, file=sys.stderr, exit=True)
        armed = True
    except (AttributeError, OSError, RuntimeError, ValueError):  # no usable stderr fd
        pass
    try:
        yield
    finally:
        if armed:
            faulthandler.cancel_dump_traceback_later()
