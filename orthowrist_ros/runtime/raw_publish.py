"""A publisher's send of serialized bytes for a per-message path.

rclpy's Publisher.publish checks the message's type on every call and a LifecyclePublisher
wraps it once more; a node whose messages are already serialized (wire.codec) sends them
through the rcl publisher directly, with the same guard against a concurrent destruction and
the same lifecycle rule (nothing goes out while the publisher is not activated).
"""

from typing import Callable

from rclpy.lifecycle import LifecyclePublisher
from rclpy.publisher import Publisher


def raw_sender(publisher: Publisher) -> Callable[[bytes], None]:
    """Return send(data): publish serialized `data` on `publisher` as publish(data) does."""
    handle = publisher.handle
    publish_raw = handle.publish_raw
    if isinstance(publisher, LifecyclePublisher):
        def send(data: bytes) -> None:
            if publisher.is_activated:
                with handle:
                    publish_raw(data)
    else:
        def send(data: bytes) -> None:
            with handle:
                publish_raw(data)
    return send
