"""Obstacle corridor: knots from the Stage I tube and one safe ball per optimization sample.

Soundness: world clearance is 1-Lipschitz, so for any centre c the ball B(c, clearance(c) - r_min)
holds only payload positions with clearance >= r_min, i.e. where the whole system (inside its
sphere of radius r_min about the payload centre) stays clear. A Stage I tube sphere B(w_k, r_k)
with r_k <= clearance(w_k) is the special case c = w_k. A union of balls is not convex, so each
sample gets one ball, fixed before solving: among candidate centres (points on its segment's
chord, the tube waypoints the segment spans, and, where safe, the initial trajectory's own
sample), the one where the initial trajectory has the most room. Knots: consecutive tube waypoints are merged into
one polynomial segment while the chord between the kept ends has clearance >= r_min + slack,
checked at points `spacing` apart with the Lipschitz allowance spacing / 2, so no query misses a
gap between samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cable_lift_common.so3 import Array
from cable_lift_common.world import World


@dataclass(frozen=True)
class Corridor:
    """Kept knots and, per segment, candidate ball centres with their safe radii clearance - r_min."""

    knot_indices: Array  # (S+1,) indices into the tube waypoints
    centres: tuple[Array, ...]  # per segment (C_s, 3)
    radii: tuple[Array, ...]  # per segment (C_s,)


def _chord(a: Array, b: Array, spacing: float) -> Array:
    """Points from a to b at most `spacing` apart, both ends included."""
    count = max(2, int(np.ceil(np.linalg.norm(b - a) / spacing)) + 1)
    return a + np.linspace(0.0, 1.0, count)[:, None] * (b - a)


def build_corridor(world: World, waypoints: Array, r_min: float, slack: float, merge: bool = True,
                   spacing: float = 0.25) -> Corridor:
    """Greedy knot selection (doubling then bisection over the next knot) and the candidate balls."""
    count = len(waypoints)
    way_clear = world.clearance(waypoints)
    need = r_min + slack + spacing / 2.0
    cache: dict[tuple[int, int], tuple[Array, Array]] = {}

    def chord(i: int, j: int) -> tuple[Array, Array]:
        if (i, j) not in cache:
            pts = _chord(waypoints[i], waypoints[j], spacing)
            cache[(i, j)] = (pts, world.clearance(pts))
        return cache[(i, j)]

    def ok(i: int, j: int) -> bool:
        return bool(chord(i, j)[1].min() >= need)

    knots = [0]
    i = 0
    while i < count - 1:
        lo, hi = i + 1, None  # the Stage I edge i -> i+1 is certified by the tube overlap rule
        probe = i + 2
        while merge and probe <= count - 1:
            if ok(i, probe):
                lo = probe
                if probe == count - 1:
                    break
                probe = min(i + 2 * (probe - i), count - 1)
            else:
                hi = probe
                break
        while hi is not None and hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (mid, hi) if ok(i, mid) else (lo, mid)
        knots.append(lo)
        i = lo
    centres, radii = [], []
    for a, b in zip(knots[:-1], knots[1:]):
        pts, clear = chord(a, b)
        centres.append(np.vstack([pts, waypoints[a:b + 1]]))
        radii.append(np.concatenate([clear, way_clear[a:b + 1]]) - r_min)
    return Corridor(np.array(knots), tuple(centres), tuple(radii))


def assign_balls(corridor: Corridor, positions: Array, position_radii: Array, segments: Array,
                 min_radius: float) -> tuple[Array, Array]:
    """(N, 3) centres and (N,) radii: per sample the candidate ball with the most room for `positions`.

    Candidates are the segment's chord and tube balls, plus, on segments where the initial
    trajectory is safe at every sample (`position_radii` = clearance - r_min >= min_radius), each
    sample's own ball. Mixing own balls with distant chord balls inside one segment would pin
    neighbouring samples far apart (measured: infeasible programs with dense samples), so a segment
    uses own balls only when none of its samples needs a chord ball. Balls smaller than
    `min_radius` are never chosen (a ball of radius 0 has no interior).
    """
    centre = np.empty_like(positions)
    radius = np.empty(len(positions))
    for s, (c, r) in enumerate(zip(corridor.centres, corridor.radii)):
        sel = np.flatnonzero(segments == s)
        room = r[None, :] - np.linalg.norm(positions[sel, None, :] - c[None, :, :], axis=2)
        room[:, r < min_radius] = -np.inf
        best = np.argmax(room, axis=1)
        centre[sel], radius[sel] = c[best], r[best]
        if np.all(position_radii[sel] >= min_radius):
            own = position_radii[sel] > room[np.arange(len(sel)), best]
            centre[sel[own]], radius[sel[own]] = positions[sel[own]], position_radii[sel[own]]
    return centre, radius
