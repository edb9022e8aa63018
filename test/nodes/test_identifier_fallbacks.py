"""identifier_node's own failures are reported as failures, never as success or silence.

Deterministic, without the worker thread or a peer: a set_parameters_atomically call whose
future fails, a motor_node that is not there for the learned friction, a worker step that
raises, and decisions judged against a configuration that has since changed.
"""

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.task import Future

from orthowrist_ros.model.gate import Decision
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.nodes.identifier_node import IdentifierNode
from orthowrist_ros.runtime.diagnostics import level_of, WARN

pytestmark = pytest.mark.ros


def _accepted(ident: IdentifierNode) -> Decision:
    ident_model = ident.identifier
    return Decision(True, '', 'test', default_parameters(), (0.1, 0.1, 0.6, 0.6),
                    np.array(ident_model.configured_theta, dtype=float))


class _Answer:
    def __init__(self, successful: bool, reason: str = '') -> None:
        self.result = type('R', (), {'successful': successful, 'reason': reason})()


def _answered(successful: bool = True) -> Future:
    # A set_parameters_atomically call's future, done with its answer.
    future = Future()
    future.set_result(type('A', (), {'result': _Answer(successful).result})())
    return future


@pytest.fixture
def ident(ros_context):
    """An identifier_node without its worker thread, destroyed after the test."""
    node = IdentifierNode(context=ros_context, start_worker=False)
    yield node
    node.destroy_node()


def _status(ident: IdentifierNode, name: str):
    return next(s for s in ident._statuses(0.0) if s.name == f'identifier_node: {name}')


def test_a_failed_application_call_is_counted_and_does_not_raise(ident):
    future = Future()
    future.set_exception(RuntimeError('the service call failed'))
    ident._pending = future
    # A done callback: it must not raise.
    ident._applied(future, _accepted(ident), ident.generation)
    assert ident._pending is None and ident.failed == 1 and ident.applied == 0
    assert 'the service call failed' in ident.decision_text


def test_friction_not_delivered_is_not_reported_as_applied(ident):
    ident._applied(_answered(), _accepted(ident), ident.generation)
    # No motor_node serves set_parameters_atomically: the friction did not go.
    assert ident.applied == 1 and ident.failed == 1
    assert 'friction not applied' in ident.decision_text


def test_a_worker_that_raises_is_reported_as_not_ok(ident):
    def broken(*_):
        raise FloatingPointError('numerics')

    ident.identifier.add = broken
    ident._queue.append((1.0, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0)))
    ident.work_step(10)
    worker = _status(ident, 'worker')
    assert level_of(worker) == WARN and 'FloatingPointError' in worker.message


def test_decisions_of_a_configuration_that_changed_are_dropped(ident):
    ident._decisions.append((ident.generation, _accepted(ident)))
    ident.set_parameters([Parameter('memory', value=20.0)])  # the identifier is rebuilt
    assert not ident._decisions
    ident._apply_timer()
    assert ident._pending is None and ident.applied == 0


def test_an_application_in_flight_across_a_rebuild_is_not_adopted(ident):
    decision = _accepted(ident)
    generation = ident.generation
    ident.set_parameters([Parameter('memory', value=20.0)])
    assert ident.generation != generation
    ident._applied(_answered(), decision, generation)
    assert ident.applied == 0 and ident.failed == 1
    assert 'reconfigured' in ident.decision_text


class _Client:
    """set_parameters_atomically of a dynamics_node that takes every set at once."""

    def __init__(self) -> None:
        self.requests = []

    def service_is_ready(self) -> bool:
        return True

    def call_async(self, request) -> Future:
        self.requests.append(request)
        return _answered()


def test_a_decision_judged_before_a_rollback_is_not_applied_after_it(ident):
    # A decision waits for the executor (judged against the set in force then, its step
    # bounded from it) when ~/rollback puts the configured set back: applying it next would
    # undo the rollback with a step never judged from the set now in force.
    from std_srvs.srv import Trigger
    ident._dyn_client = client = _Client()
    ident._motor_client = None
    ident._decisions.append((ident.generation, _accepted(ident)))
    response = ident.rollback_callback(Trigger.Request(), Trigger.Response())
    assert response.success and len(client.requests) == 1  # the rollback's set
    assert 'rolled back' in ident.decision_text
    ident._apply_timer()
    assert len(client.requests) == 1 and ident._pending is None and ident.applied == 0
    # An application in flight when the rollback was asked for is not adopted either.
    decision = _accepted(ident)
    generation = ident.generation
    ident.rollback_callback(Trigger.Request(), Trigger.Response())
    ident._applied(_answered(), decision, generation)
    assert ident.applied == 0 and 'not adopted' in ident.decision_text
