"""The end of a process that holds the model's ruckig plans (no ROS import).

nanobind reports every instance still alive at shutdown as "leaked": the ruckig trajectories
of the plans and profiles of model/ that a node, a benchmark or a test holds. An executable
registers `release_frozen` to run at exit when it starts (`release_at_exit`: runtime/spin.py's
start of every node executable, wrist_bringup, the orthowrist command, the tools, the test
session), not an import: importing a module has no effect on the end of the process.
"""

import atexit
import gc

_registered = False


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
