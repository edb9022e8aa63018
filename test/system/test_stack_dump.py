"""SIGUSR1 makes a node process print every thread's stack and go on (runtime.STACKS_SIGNAL).

What a user (and the system tests) asks of a node that does not come up or does not stop: the
stack of each of its threads on stderr, the process left running.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rclpy.node import Node

from helpers import dump_stacks, pids_running, ros_env
from orthowrist_ros.runtime.spin import dump_stacks_on, STACKS_SIGNAL

pytestmark = [pytest.mark.ros, pytest.mark.slow]
BIN = Path(sys.executable).parent


def test_a_running_node_prints_its_stacks_and_goes_on(ros_context, domain_id, tmp_path):
    err_path = tmp_path / 'ik_node.err'
    with open(err_path, 'w') as err:
        proc = subprocess.Popen([str(BIN / 'ik_node')], env=ros_env(domain_id),
                                stdout=subprocess.DEVNULL, stderr=err)
    probe = Node('stack_probe', context=ros_context)
    try:
        deadline = time.monotonic() + 30.0  # a failure bound: the node comes up
        while probe.count_publishers('/joint_commands') < 1:
            assert proc.poll() is None and time.monotonic() < deadline, err_path.read_text()
            time.sleep(0.02)
        assert proc.pid in pids_running(str(BIN / 'ik_node'))
        # The publisher exists once the node is built, before spin_nodes: a loaded host may
        # take longer than any fixed pause to get there, so ask again until a dump shows it.
        deadline = time.monotonic() + 20.0  # a failure bound
        while 'spin_nodes' not in err_path.read_text():
            assert time.monotonic() < deadline, err_path.read_text()
            assert dump_stacks([proc.pid], settle=0.5) == [], 'SIGUSR1 not caught once built'
        text = err_path.read_text()
        assert 'Current thread' in text and 'run_main' in text, text
        # It went on: still there, still published, and it ends cleanly on SIGINT.
        assert proc.poll() is None and probe.count_publishers('/joint_commands') == 1
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20.0) == 0, err_path.read_text()
    finally:
        probe.destroy_node()
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10.0)


def test_dump_stacks_on_refuses_what_it_cannot_register():
    assert dump_stacks_on(None) is False
    assert STACKS_SIGNAL == signal.SIGUSR1
    assert pids_running('no process has this in its command line \x01') == []


def test_dump_stacks_leaves_a_process_that_does_not_catch_sigusr1_alone(tmp_path):
    # Its default action ends a process: a node still importing (before _begin registers
    # the dump), or a shell or a `timeout` whose command line names the node, would die.
    marker = str(tmp_path / 'lib' / 'orthowrist_ros' / 'ik_node')
    proc = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(30)', marker])
    try:
        deadline = time.monotonic() + 10.0
        while proc.pid not in pids_running(marker):
            assert time.monotonic() < deadline and proc.poll() is None
            time.sleep(0.02)
        left = dump_stacks(pids_running(marker), settle=0.2)
        assert proc.poll() is None, proc.returncode  # -10 (SIGUSR1) when it was signalled
        assert left == [proc.pid]
    finally:
        proc.kill()
        proc.wait(timeout=10.0)
    assert os.getpid() not in pids_running('pytest') and os.getppid() not in pids_running('')
