"""The set-point tick grid on chosen clock times (integer ns): catch-up, skip, re-anchor."""

import pytest

from orthowrist_ros.model.ticks import TickGrid

MS = 1_000_000


def test_on_time_callbacks_owe_one_tick_each_on_the_absolute_grid():
    grid = TickGrid(MS, 500 * MS)
    grid.start(0)
    assert grid.due(MS + 30_000) == [MS]  # a callback 30 us late: the tick's own stamp
    assert grid.due(2 * MS + 5_000) == [2 * MS]
    assert grid.due(2 * MS + 900_000) == []  # early for the next one: nothing owed


def test_a_stall_is_caught_up_five_ticks_a_callback_oldest_first():
    grid = TickGrid(MS, 500 * MS, max_catch_up=5)
    grid.start(0)
    assert grid.due(12 * MS) == [1 * MS, 2 * MS, 3 * MS, 4 * MS, 5 * MS]
    assert grid.due(12 * MS + 10) == [6 * MS, 7 * MS, 8 * MS, 9 * MS, 10 * MS]
    assert grid.due(12 * MS + 20) == [11 * MS, 12 * MS]
    assert grid.skipped == 0


def test_a_backlog_beyond_max_backlog_skips_to_the_last_tick_due_and_counts():
    grid = TickGrid(MS, 100 * MS)
    grid.start(0)
    assert grid.due(301 * MS + 7) == [301 * MS]  # 300 ticks owed, 299 skipped
    assert grid.skipped == 300 - 0
    assert grid.due(302 * MS) == [302 * MS]


def test_a_clock_that_jumped_re_anchors_without_counting():
    grid = TickGrid(MS, 100 * MS)
    grid.start(10_000 * MS)
    assert grid.due(5 * MS) == [5 * MS]  # back in time (a replay started over): on its grid
    assert grid.next_tick <= 6 * MS and grid.skipped == 0
    grid2 = TickGrid(MS, 100 * MS)
    grid2.start(0)
    assert grid2.due(10 ** 6 * MS) == [10 ** 6 * MS]  # a jump of 1000 s: not a stall
    assert grid2.skipped == 0


def test_a_fresh_stream_owes_only_the_last_tick_due():
    grid = TickGrid(MS, 500 * MS)
    grid.start(0)
    assert grid.due(40 * MS + 3, fresh=True) == [40 * MS]


def test_the_grid_refuses_a_period_it_cannot_step():
    with pytest.raises(ValueError):
        TickGrid(0, MS)


def _stream(grid, times):
    out = []
    for now in times:
        out += grid.due(now)
    return out


def test_a_coarse_clock_gives_a_gap_free_stream_without_skips():
    # /clock at 100 Hz under a 1 kHz grid: 10 ticks fall due at every callback. At most 5 a
    # callback left 5 behind each time, the backlog reached max_backlog after a second and the
    # stream skipped 0.5 s (the motor's 'gap of 0.505 s ... controlled stop').
    grid = TickGrid(MS, 500 * MS, max_catch_up=5)
    grid.start(0)
    ticks = _stream(grid, [k * 10 * MS for k in range(1, 501)])  # 5 s of sim time
    assert ticks == list(range(MS, 5000 * MS + 1, MS))  # every tick once, in order, none late
    assert grid.skipped == 0 and grid.jumps == 0 and not grid.coarse
    assert grid.step_ns == 10 * MS


def test_a_coarse_clock_still_catches_up_a_stall_boundedly():
    grid = TickGrid(MS, 500 * MS, max_catch_up=5)
    grid.start(0)
    _stream(grid, [k * 10 * MS for k in range(1, 21)])
    assert grid.due(400 * MS) == list(range(201 * MS, 215 * MS, MS))  # 10 + 4 of 200 owed
    assert grid.skipped == 0


def test_a_clock_too_coarse_to_catch_up_skips_counted_and_says_so():
    grid = TickGrid(MS, 500 * MS, max_catch_up=5, max_step_ticks=50)
    grid.start(0)
    ticks = _stream(grid, [k * 100 * MS for k in range(1, 11)])  # /clock at 10 Hz
    assert grid.coarse and grid.step_ns == 100 * MS
    assert grid.skipped > 0 and ticks[-1] == 1000 * MS


def test_a_clock_that_loops_re_anchors_once_and_the_stream_goes_on():
    grid = TickGrid(MS, 500 * MS)
    grid.start(0)
    first = _stream(grid, [k * 10 * MS for k in range(1, 201)])  # 2 s at 100 Hz
    assert first[-1] == 2000 * MS
    looped = _stream(grid, [130 * MS + k * 10 * MS for k in range(0, 100)])  # back to 0.13 s
    assert grid.jumps == 1 and grid.last_jump_ns == 130 * MS - 2001 * MS
    assert looped[0] == 130 * MS  # the last tick due at the jump, then every tick from it
    assert looped == list(range(130 * MS, 1120 * MS + 1, MS))
    assert grid.skipped == 0
