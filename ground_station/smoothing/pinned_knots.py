"""The first attempt's starting point: the fastest allocated shape that stays in the tube, slowing where it must.

The SOCP is feasible when some trajectory meets every constraint; corridor.assign_balls makes that
true for a reference trajectory that already meets the speed, acceleration and force bounds and
lies in the tube. The unconstrained minimum-derivative shape, allocated to the limits, flies
through every knot at speed and so bulges out of a tight tube at sharp turns; a shape at rest at
every knot stays on the chords but is slow. Between the two: pin knots (hermite.pinned_rows), its
tangent along the bisector of the chords at a fraction of the neighbouring speed, or a stop.
Start with the two ends stopped and allocate; in every segment where the shape's room above r_min
at a sample falls below `PIN_ROOM`, pin the knot nearer to the deepest such sample at the first
of `TANGENT_FRACTIONS`, or, if it is pinned already, at the next; allocate again. Fractions only
fall, so this ends, at worst with every knot a stop (the stop-and-go fallback, whose chords are
clear).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from cable_lift_common.so3 import Array

from .basis import segment_samples
from .closed_form import min_derivative_trajectory

PIN_ROOM = 0.02  # m: the room above r_min the reference keeps at its samples; below it the nearer knot is pinned
TANGENT_FRACTIONS = (1.0, 0.5, 0.25, 0.0)  # a pinned knot's tangent, stepped down each time it is still too wide


@dataclass(frozen=True)
class PinnedAllocation:
    """Durations, the pinned knots (knot -> tangent fraction, 0 a stop) and how many allocations it took."""

    durations: Array
    pinned: dict[int, float]
    rounds: int


def pinned_allocation(knots: Array, allocate: Callable[[Mapping[int, float]], Array],
                      samples: Callable[[Array], Array], room: Callable[[Array], Array], degree: int,
                      r: int) -> PinnedAllocation:
    """Pin knots, from the two ends on, until the allocated reference keeps PIN_ROOM at its samples.

    `allocate(pinned)` gives durations for a pinned set, `samples(durations)` the samples per
    segment the SOCP will use, `room(points)` the clearance above r_min.
    """
    pinned, rounds = {0: 0.0, len(knots) - 1: 0.0}, 0
    while True:
        rounds += 1
        durations = allocate(pinned)
        seg, tau, times = segment_samples(durations, samples(durations))
        clear = room(min_derivative_trajectory(knots, durations, degree, r, pinned).evaluate(times))
        low = np.flatnonzero(clear < PIN_ROOM)
        nearer = {int(seg[i]) + int(tau[i] >= 0.5) for i in _deepest_per_segment(seg[low], clear[low], low)}
        changed = _slow_down(pinned, nearer)
        if not changed:  # the nearer knots already stop: stop at the other ends too
            changed = _slow_down(pinned, {k for i in low for k in (int(seg[i]), int(seg[i]) + 1)})
        if not changed:
            return PinnedAllocation(durations, pinned, rounds)


def _slow_down(pinned: dict[int, float], knots: set[int]) -> bool:
    """Pin each knot at the first tangent fraction, or step an already pinned one down; whether any changed."""
    changed = False
    for k in sorted(knots):
        if k not in pinned:
            pinned[k] = TANGENT_FRACTIONS[0]
        elif pinned[k] > 0.0:
            pinned[k] = next(f for f in TANGENT_FRACTIONS if f < pinned[k])
        else:
            continue
        changed = True
    return changed


def _deepest_per_segment(segments: Array, values: Array, index: Array) -> Array:
    """index[j] of the smallest value within each segment that appears in `segments`."""
    order = np.lexsort((values, segments))
    first = np.concatenate([[True], segments[order][1:] != segments[order][:-1]]) if len(order) else order
    return index[order[first]]
