"""The greedy walk that both the Stage I shortcut and Stage II's knot merging use."""

from __future__ import annotations

from ground_station.farthest_reach import farthest_reachable, greedy_walk


def test_farthest_reachable_finds_the_limit_of_a_monotone_test():
    for limit in range(1, 40):
        reach = lambda i, j, limit=limit: j - i <= limit  # noqa: E731
        assert farthest_reachable(0, 50, reach) == min(limit, 50)


def test_next_point_is_always_taken_and_the_walk_ends_at_the_last_point():
    never = lambda i, j: False  # noqa: E731
    assert farthest_reachable(3, 9, never) == 4
    assert greedy_walk(6, never) == [0, 1, 2, 3, 4, 5]
    assert greedy_walk(20, lambda i, j: j - i <= 7) == [0, 7, 14, 19]
