"""Spinning a bench's executor: for a time or until a condition, and the settle before a window.

The pipeline's runs and the floor's (pipeline.py, floor_chain.py) spin alike: `spin_for`
spins an executor for a time [s] (monotonic clock), until a condition, polling between
callbacks, with the real-time set-up's ticks; `settle` collects and freezes before a measured
window and waits for the stream to catch up; `make_probe` is the probe that measures them.
"""

import time
from typing import Callable, Optional


def make_probe(rate_hz: float, context):
    """Return a probe.StampProbe of the set-point rate rate_hz [Hz] on `context`."""
    from .probe import StampProbe
    return StampProbe(rate_hz, context=context)


def spin_for(executor, seconds: float, until: Optional[Callable[[], bool]] = None,
             poll: Optional[Callable[[], None]] = None, setup=None) -> None:
    """Spin `executor` for `seconds` [s], or until until() is true; poll() between callbacks.

    setup: a runtime.realtime.RealtimeSetup (its executor wait and helper-thread ticks).
    """
    end = time.monotonic() + seconds
    spin_once = executor.spin_once
    timeout = 0.01 if setup is None else setup.timeout
    while True:
        now = time.monotonic()
        if now >= end:
            return
        if setup is not None:
            setup.tick(now)
        if until is not None and until():
            return
        if poll is not None:
            poll()
        spin_once(timeout_sec=timeout)


SETTLE_MAX_S = 2.0  # [s] the longest wait for the stream to catch up after settle_gc


def settle(executor, probe, setup=None) -> None:
    """Collect and freeze (runtime.settle_gc), then spin until the stream has caught up.

    The collection is a full one (several periods of the one-process pipeline) and the ticks
    it holds up come late. The probe counts from the set-point after the last
    one it saw, so a window started right after it counted that stall (a run of 15 - 40 late
    cycles in every run, the floor's too): the start-up's cost, not the steady state's. The
    window opens once the probe has seen a set-point due after the collection (the held-up
    ticks go out oldest first), at most SETTLE_MAX_S s later.
    """
    from ..runtime.spin import settle_gc
    settle_gc()
    after_ns = time.time_ns()  # the set-points' clock: the node clock, system time
    spin_for(executor, SETTLE_MAX_S, until=lambda: probe.last_setpoint_ns >= after_ns,
             setup=setup)
