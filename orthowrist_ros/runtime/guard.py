"""Callbacks that never raise: the last line of every node on the control path.

An exception escaping an rclpy callback ends the executor's spin and, in wrist_bringup, every
node of the process with it. These wrappers catch it, hand it to the node's fault handler
(which logs it and puts the node in a safe state) and, for services, answer the request with
the error instead of leaving the client waiting.
"""

from typing import Any, Callable

from .fast_log import logger_of


def guarded(callback: Callable, on_fault: Callable[[str], None]) -> Callable:
    """Wrap a topic or timer callback: an exception goes to on_fault(reason), not the executor."""
    def wrapper(*args: Any) -> Any:
        try:
            return callback(*args)
        except Exception as exc:  # the last line: the node never dies of a callback
            on_fault(f'{callback.__name__} raised {type(exc).__name__}: {exc}')
        return None
    wrapper.__name__ = callback.__name__
    wrapper.__wrapped__ = callback  # what it guards (chain.py finds a subscription by it)
    return wrapper


def guarded_service(callback: Callable, on_fault: Callable[[str], None]) -> Callable:
    """Wrap a service callback whose response has `success` and `message` (std_srvs style)."""
    def wrapper(request: Any, response: Any) -> Any:
        try:
            return callback(request, response)
        except Exception as exc:
            reason = f'{callback.__name__} raised {type(exc).__name__}: {exc}'
            on_fault(reason)
            response.success = False
            if hasattr(response, 'message'):
                response.message = reason
            return response
    wrapper.__name__ = callback.__name__
    return wrapper


def guard_lifecycle_service(node: Any) -> None:
    """Answer a transition the lifecycle state machine refuses with success = False.

    node: a NodeBase (its log_throttle logs the refusals, one a second).

    rclpy (7.1.6) lets the RCLError of a transition the current state does not have (e.g.
    activate while unconfigured, or an unknown id) escape the change_state service callback,
    which ends the spin. The service's callback is wrapped so it answers instead.
    """
    service = getattr(node, '_service_change_state', None)
    if service is None:
        return
    inner = service.callback

    def change_state(request: Any, response: Any) -> Any:
        try:
            return inner(request, response)
        except Exception as exc:
            first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            node.log_throttle.error(
                'lifecycle', f'lifecycle transition {request.transition.id} '
                f'{request.transition.label!r} refused: {first}')
            response.success = False
            return response
    service.callback = change_state


def trigger_transition(node: Any, name: str) -> bool:
    """Call node.trigger_<name>() (configure, activate, ...); False, logged, when refused."""
    try:
        node.__getattribute__(f'trigger_{name}')()
    except Exception as exc:
        logger_of(node).error(f'{name} refused: {exc}'.splitlines()[0])
        return False
    return True
