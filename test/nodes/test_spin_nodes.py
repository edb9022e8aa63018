"""runtime.spin_nodes: until() and the context looked at every CHECK_PERIOD, a shutdown ends it.

The loop no longer reads the node clock and the context after every callback (they cost ~15 %
of wrist_bringup's main thread). A fake monotonic clock that the test advances makes the
looks countable without any wall-clock assertion; a context shut down from a callback, between
two looks, must end the loop for either executor instead of raising out of spin_once.
"""

import types

import pytest
import rclpy

from orthowrist_ros.runtime import spin as runtime

pytestmark = pytest.mark.ros


class _FakeTime:
    """time for runtime: monotonic() advances 1 ms a read; the rest is the real module."""

    def __init__(self) -> None:
        import time
        self._time = time
        self.now = 0.0

    def monotonic(self) -> float:
        self.now += 0.001
        return self.now

    def __getattr__(self, name):
        return getattr(self._time, name)


def test_until_is_looked_at_every_check_period_not_every_callback(ros_context, monkeypatch):
    fake = _FakeTime()
    monkeypatch.setattr(runtime, 'time', types.SimpleNamespace(
        monotonic=fake.monotonic, sleep=fake.sleep, time_ns=fake.time_ns))
    node = rclpy.create_node('spin_nodes_test', context=ros_context)
    fired, looks = [], []
    node.create_timer(0.0005, lambda: fired.append(1))

    def until() -> bool:
        looks.append(fake.now)
        return len(fired) >= 200

    assert runtime.spin_nodes([node], ros_context, runtime.make_executor(ros_context),
                              until=until, handle_signals=False) is False
    assert len(fired) >= 200
    # One look per CHECK_PERIOD of the (fake) monotonic clock: at least 10 reads apart.
    gaps = [b - a for a, b in zip(looks, looks[1:])]
    assert gaps and min(gaps) >= runtime.CHECK_PERIOD - 1e-9
    assert len(looks) < len(fired)
    node.destroy_node()


@pytest.mark.parametrize('kind', ['events', 'single'])
def test_a_context_shut_down_in_a_callback_ends_the_loop(ros_context, kind):
    node = rclpy.create_node('spin_nodes_shutdown', context=ros_context)
    calls = []

    def shut_down() -> None:
        calls.append(1)
        if len(calls) == 3:
            rclpy.shutdown(context=ros_context)
    node.create_timer(0.002, shut_down)
    assert runtime.spin_nodes([node], ros_context, runtime.make_executor(ros_context, kind),
                              handle_signals=False) is False
    assert len(calls) >= 3 and not ros_context.ok()
