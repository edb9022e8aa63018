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
