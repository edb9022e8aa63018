"""A process whose middleware teardown hangs ends anyway (runtime.process_exit.bounded_teardown).

Seen on a loaded host: ik_node, stopped by SIGHUP, hung in rclpy's destroy_node (Fast DDS
deleting its participant) until the test killed it. Here a node's destroy_node blocks for
ever: the process must end by itself, status 1, with the stack that shows where it hung.
"""

import select
import signal
import subprocess
import sys
import textwrap

import pytest

from helpers import catches, ros_env, stop_process
from orthowrist_ros.runtime.process_exit import bounded_teardown

pytestmark = [pytest.mark.ros, pytest.mark.slow]

_HANGING_NODE = textwrap.dedent('''
    import sys
    import time

    from rclpy.node import Node

    from orthowrist_ros.runtime import process_exit
    from orthowrist_ros.runtime.spin import run_main

    process_exit.TEARDOWN_TIMEOUT_S = 1.0


    class Hanging(Node):
        def __init__(self):
            super().__init__('hanging_teardown')
            self.up = self.create_timer(0.05, self.up_callback)

        def up_callback(self):
            print('spinning', flush=True)  # the stop signals are ours from here
            self.destroy_timer(self.up)

        def destroy_node(self):
            print('destroying', flush=True)
            while True:  # a teardown that never returns
                time.sleep(0.1)


    sys.exit(run_main(lambda: [Hanging()], args=['hanging']))
''')


def test_a_hung_teardown_ends_the_process_with_status_1_and_its_stack(domain_id):
    proc = subprocess.Popen([sys.executable, '-c', _HANGING_NODE], env=ros_env(domain_id),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # a failure bound: the node comes up (its first line, once it spins)
        ready, _, _ = select.select([proc.stdout], [], [], 60.0)
        assert ready and proc.stdout.readline() == 'spinning\n', proc.poll()
        assert catches(proc.pid, signal.SIGINT)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60.0)  # a failure bound: 1 s in the process
    finally:
        stop_process(proc)
    assert 'destroying' in out
    assert proc.returncode == 1, err
    assert 'Timeout (0:00:01)!' in err and 'in destroy_node' in err and 'run_main' in err, err


def test_a_teardown_within_its_bound_leaves_the_process_alone():
    script = textwrap.dedent('''
        import time
        from orthowrist_ros.runtime.process_exit import bounded_teardown
        with bounded_teardown(0.2):
            pass
        time.sleep(0.6)  # three bounds later: still running, the bound was disarmed
        print('went on', flush=True)
    ''')
    done = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                          timeout=60.0)
    assert done.returncode == 0 and done.stdout == 'went on\n', done.stderr
    assert 'Timeout' not in done.stderr


def test_a_process_without_stderr_is_not_bounded(monkeypatch):
    monkeypatch.setattr(sys, 'stderr', None)
    with bounded_teardown(0.01):
        pass  # no faulthandler armed on a missing stream: nothing to cancel, nothing raised
