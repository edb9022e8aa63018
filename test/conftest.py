"""Shared test fixtures: a private rclpy Context and ROS domain per test, bounded spinning."""

import os
from pathlib import Path
from typing import Callable, Iterator

import pytest

from helpers import LEAKS, lease_domain_id, release_when_clear, ROOT, settle_leases
from helpers import spin_until, watch_context, watch_every_context
from orthowrist_ros.runtime.process_exit import release_at_exit

# The test session is a process that holds the model's ruckig plans, as an executable is.
release_at_exit()

# The action's tests need control_msgs (no wheel has it: make ros-tools, or a ROS 2 install).
# Without it they are not collected, but where CI requires the tools: there the import fails.
try:
    import control_msgs  # noqa: F401
except ImportError:
    if os.environ.get('ORTHOWRIST_REQUIRE_ROS_TOOLS') != '1':
        collect_ignore = ['nodes/test_follow_joint_trajectory.py',
                          'nodes/test_follow_fallbacks.py']

# DDS stays on loopback whatever the caller's environment says.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


@pytest.fixture
def domain_id(request) -> Iterator[int]:
    """Own ROS_DOMAIN_ID for a test (and for the subprocesses it starts).

    A test marked fresh_domain gets one no earlier test of this process has used.
    """
    # The earlier test's lease goes back now (pytest let go of its fixture values), its
    # context's nodes destroyed first if they outlived it (helpers.settle_leases).
    settle_leases()
    watch_every_context()  # its own contexts on the domain too, not only ros_context's
    domain, release = lease_domain_id(fresh=request.node.get_closest_marker('fresh_domain')
                                      is not None)
    try:
        yield domain
    finally:
        release_when_clear(domain, release)


@pytest.fixture
def ros_context(request, domain_id: int) -> Iterator['object']:
    """Private rclpy Context initialised on the test's own domain, shut down after it."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    watch_context(context, domain_id, request.node.nodeid)
    try:
        yield context
    finally:
        if context.ok():
            rclpy.shutdown(context=context)


@pytest.fixture
def spin() -> Callable[..., bool]:
    """Provide the bounded spin helper; call it with (executor, condition, timeout=5.0)."""
    return spin_until


@pytest.fixture(scope='session')
def colcon_install(tmp_path_factory) -> Path:
    """`colcon build` of the package into a temporary tree, once per session: its prefix."""
    import subprocess
    import sys
    colcon = Path(sys.executable).parent / 'colcon'
    if not colcon.is_file():
        pytest.fail(f'no colcon beside {sys.executable}: requirements.txt installs it')
    base = tmp_path_factory.mktemp('colcon')
    build = subprocess.run(
        [str(colcon), 'build', '--base-paths', str(ROOT), '--build-base', str(base / 'build'),
         '--install-base', str(base / 'install')],
        cwd=base, capture_output=True, text=True, timeout=240)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    return base / 'install' / 'orthowrist_ros'


def pytest_sessionfinish(session) -> None:
    """Settle the last test's lease too (no next test starts to), before the summary."""
    settle_leases()


def pytest_terminal_summary(terminalreporter) -> None:
    """Name the tests whose ROS context outlived them (helpers.settle_leases)."""
    if LEAKS:
        terminalreporter.write_sep('-', f'{len(LEAKS)} test(s) left ROS nodes alive')
        for test, domain, what in LEAKS:
            terminalreporter.write_line(f'{test} (domain {domain}): {what}')
