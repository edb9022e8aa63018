"""A subscription a thread of the node takes from in batches, without the executor.

The executor wakes for every message of a subscription and dispatches it on its own thread; at
1 kHz that costs a reader that only collects samples (identifier_node) more than what it does
with them. A `PolledSubscription` is on the node's graph like any of its subscriptions
(`ros2 topic info`, the bench's start wait see it), but no executor waits on it: its owner
takes the serialized messages that wait, in one call, when it wants them. What arrives in
between waits in the middleware's reader history (`qos` depth, the oldest dropped first).
"""

import threading
from typing import Any, Callable

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.type_support import check_is_valid_msg_type


class PolledSubscription:
    """A raw subscription of `node` outside every executor, taken from by `take_all`."""

    def __init__(self, node: Node, msg_type: Any, topic: str, qos: QoSProfile) -> None:
        """Subscribe `topic` (relative names resolve in the node's namespace) with `qos`."""
        self.msg_type = msg_type
        self.topic = topic
        self._lock = threading.Lock()  # take_all (the owner's thread) against destroy
        check_is_valid_msg_type(msg_type)  # imports its type support, as create_subscription
        with node.handle:
            self._handle = _rclpy.Subscription(node.handle, msg_type, topic,
                                               qos.get_c_qos_profile())

    def take_all(self, on_data: Callable[[bytes], None], most: int) -> int:
        """Hand each waiting message's CDR bytes to on_data, oldest first, at most `most`.

        Return how many were taken (0 once destroyed).
        """
        taken = 0
        with self._lock:
            handle = self._handle
            if handle is None:
                return 0
            msg_type = self.msg_type
            with handle:
                while taken < most:
                    got = handle.take_message(msg_type, True)
                    if got is None:
                        break
                    taken += 1
                    on_data(got[0])
        return taken

    def destroy(self) -> None:
        """Destroy the subscription (before its node): take_all takes nothing after it."""
        with self._lock:
            handle, self._handle = self._handle, None
        if handle is not None:
            handle.destroy_when_not_in_use()
