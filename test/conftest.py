"""Shared test fixtures: a private rclpy Context and ROS domain per test, bounded spinning."""

import itertools
import os
import time
from typing import Callable, Iterator

import pytest

# DDS stays on loopback whatever the caller's environment says.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

# Domains 100..199 for this pytest process, starting at an offset drawn from ROS_DOMAIN_ID and
# the process id, so that concurrent suites on one machine rarely share a domain at a time.
_DOMAINS = itertools.cycle(range(100, 200))
for _ in range((int(os.environ.get('ROS_DOMAIN_ID', '0')) * 37 + os.getpid()) % 100):
    next(_DOMAINS)


def next_domain_id() -> int:
    """Return a ROS domain id no other test of this run is using."""
    return next(_DOMAINS)


@pytest.fixture
def domain_id() -> int:
    """Own ROS_DOMAIN_ID for a test (and for the subprocesses it starts)."""
    return next_domain_id()


@pytest.fixture
def ros_context(domain_id: int) -> Iterator['object']:
    """Private rclpy Context initialised on the test's own domain, shut down after it."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        yield context
    finally:
        if context.ok():
            rclpy.shutdown(context=context)


def spin_until(executor, condition: Callable[[], bool], timeout: float = 5.0,
               step: float = 0.005) -> bool:
    """Spin `executor` with spin_once until `condition()` holds or `timeout` s pass."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        executor.spin_once(timeout_sec=step)
    return condition()


@pytest.fixture
def spin() -> Callable[..., bool]:
    """Provide the bounded spin helper; call it with (executor, condition, timeout=5.0)."""
    return spin_until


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
