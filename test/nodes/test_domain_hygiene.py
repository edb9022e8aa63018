"""A test's nodes leave its ROS domain once collected (conftest.py's domain_id teardown).

rclpy's Context.shutdown keeps the DDS participant while the context and its nodes are
referenced, and nodes hold reference cycles: without a collection a later test leasing the
domain saw the earlier test's /motor_node and its transient-local drive_state.
"""

import gc
import os
import time

import pytest

from helpers import lease_domain_id

pytestmark = pytest.mark.ros


def _names(domain: int):
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        probe = rclpy.create_node('hygiene_probe', context=context)
        deadline = time.monotonic() + 3.0
        names = set()
        while time.monotonic() < deadline:  # discovery of what is there, bounded
            names = {n for n, _ in probe.get_node_names_and_namespaces()}
            if 'motor_node' in names:
                break
            time.sleep(0.1)
        probe.destroy_node()
        return names
    finally:
        rclpy.shutdown(context=context)


def test_a_destroyed_node_leaves_the_domain_once_collected():
    import rclpy
    from rclpy.context import Context

    from orthowrist_ros.nodes.motor_node import MotorNode

    domain, release = lease_domain_id()
    try:
        context = Context()
        rclpy.init(context=context, domain_id=domain)
        motor = MotorNode(context=context)
        motor.destroy_node()
        rclpy.shutdown(context=context)
        assert 'motor_node' in _names(domain)  # destroyed and shut down, still there
        del motor, context
        gc.collect()
        assert 'motor_node' not in _names(domain)
    finally:
        gc.collect()
        release()


def _locked(domain: int) -> bool:
    # Whether a lease of `domain` is held (by any open file description: this process too).
    import fcntl
    import os

    import helpers
    fd = os.open(helpers._LEASES / f'{domain}.lock', os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)  # also drops the lock just taken
    return False


def test_the_nodes_of_a_context_that_outlives_its_test_leave_its_domain():
    # conftest gives a test's lease back at the next test's start: a context still referenced
    # then (its nodes in a cycle through an executor) has its nodes destroyed and its handle
    # released first, so no later test, of this suite or another, sees them; and it is named.
    # (The graph of a new context may still list the node a while: not asserted here.)
    import rclpy
    from rclpy.context import Context

    import helpers
    from orthowrist_ros.nodes.motor_node import MotorNode

    domain, release = lease_domain_id()
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    helpers.watch_context(context, domain, 'a test that keeps its node')
    kept = MotorNode(context=context)
    rclpy.shutdown(context=context)
    helpers.release_when_clear(domain, release)
    assert _locked(domain) and 'motor_node' in _names(domain)
    helpers.settle_leases()
    try:
        assert ('a test that keeps its node', domain, 'destroyed /motor_node') in helpers.LEAKS
        assert not _locked(domain)
        with pytest.raises(Exception):  # its handle is gone: nothing of it on the graph
            kept.get_fully_qualified_name()
    finally:
        helpers.LEAKS.remove(('a test that keeps its node', domain, 'destroyed /motor_node'))
        del kept


def _outlived(domain: int, context) -> object:
    # A motor_node on `context` (of `domain`) that outlives its test: referenced, shut down.
    import rclpy

    from orthowrist_ros.nodes.motor_node import MotorNode
    rclpy.init(context=context, domain_id=domain)
    kept = MotorNode(context=context)
    rclpy.shutdown(context=context)
    return kept


def test_a_context_a_test_makes_itself_on_its_domain_is_settled_as_the_fixtures():
    # Beside ros_context, a participant of the test's own on its domain (an outsider on a
    # chained topic, a bring-up's context): watched too, its nodes destroyed before the lease
    # goes back, and named with the test.
    import rclpy
    from rclpy.context import Context

    import helpers
    helpers.watch_every_context()  # as the domain_id fixture does
    domain, release = lease_domain_id()
    fixture = Context()
    rclpy.init(context=fixture, domain_id=domain)
    helpers.watch_context(fixture, domain, 'the fixture')
    rclpy.shutdown(context=fixture)
    kept = _outlived(domain, Context())
    helpers.release_when_clear(domain, release)
    del fixture  # collected: only the test's own context outlives it
    helpers.settle_leases()
    entry = (os.environ['PYTEST_CURRENT_TEST'].rsplit(' (', 1)[0], domain,
             'destroyed /motor_node')
    try:
        assert entry in helpers.LEAKS
        assert not _locked(domain)
        with pytest.raises(Exception):  # its handle is gone: nothing of it on the graph
            kept.get_fully_qualified_name()
    finally:
        if entry in helpers.LEAKS:
            helpers.LEAKS.remove(entry)
        del kept


def test_the_last_tests_lease_is_settled_when_the_session_finishes():
    # No next test starts to settle the last one's lease: the session's end does, before the
    # summary names what was left.
    from rclpy.context import Context

    import conftest
    import helpers
    domain, release = lease_domain_id()
    context = Context()
    kept = _outlived(domain, context)
    helpers.watch_context(context, domain, 'the last test')
    helpers.release_when_clear(domain, release)
    del context
    conftest.pytest_sessionfinish(None)
    entry = ('the last test', domain, 'destroyed /motor_node')
    try:
        assert entry in helpers.LEAKS and not _locked(domain)
        with pytest.raises(Exception):
            kept.get_fully_qualified_name()
    finally:
        if entry in helpers.LEAKS:
            helpers.LEAKS.remove(entry)
        del kept
