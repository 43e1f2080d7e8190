"""Greedy skipping along a chain of points: the farthest later point reachable from a given one.

Both the Stage I shortcut and Stage II's knot merging walk a path and jump, from each kept
point, as far ahead as a test allows; this is that walk, written once.
"""

from __future__ import annotations

from collections.abc import Callable


def farthest_reachable(i: int, last: int, reachable: Callable[[int, int], bool]) -> int:
    """Largest j in (i, last] with reachable(i, j), by doubling then bisection over j.

    j = i + 1 is taken as reachable (the next point of the chain). Reachability need not be
    monotone in j, so this is greedy: it returns a reachable j, not always the largest one.
    """
    lo, hi, probe = i + 1, None, i + 2
    while probe <= last:
        if not reachable(i, probe):
            hi = probe
            break
        lo = probe
        if probe == last:
            break
        probe = min(i + 2 * (probe - i), last)
    while hi is not None and hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if reachable(i, mid) else (lo, mid)
    return lo


def greedy_walk(count: int, reachable: Callable[[int, int], bool]) -> list[int]:
    """Indices kept when walking from 0 to count - 1, each time to the farthest reachable point."""
    kept, i = [0], 0
    while i < count - 1:
        i = farthest_reachable(i, count - 1, reachable)
        kept.append(i)
    return kept
