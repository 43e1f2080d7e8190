"""Obstacle corridor: knots from the Stage I tube and one safe ball per optimization sample.

Soundness: world clearance is 1-Lipschitz, so for any centre c the ball B(c, clearance(c) - r_min)
holds only payload positions with clearance >= r_min, i.e. where the whole system (inside its
sphere of radius r_min about the payload centre) stays clear. A Stage I tube sphere B(w_k, r_k)
with r_k <= clearance(w_k) is the special case c = w_k. A union of balls is not convex, so each
sample gets one ball, fixed before solving, among candidate centres on its segment's chord, the
tube waypoints the segment spans and one of its own (assign_balls says which). Knots: consecutive
tube waypoints are merged into one polynomial segment while the chord between the kept ends has
clearance >= r_min + room + h / 2, room = min(slack, half the smaller end waypoint's clearance
above r_min) (a tight tube asks for less), checked at points h = min(spacing, room) apart (the
Lipschitz allowance h / 2 then covers the gaps between them, and a tight tube is checked densely
enough to merge at all). A merged chord longer than `max_length` is then cut into equal pieces, so
a long free stretch has the knots it needs to cruise near v_max (one rest-to-rest polynomial
spends most of its time accelerating); every piece keeps its chord's candidate balls.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cable_lift_common.so3 import Array
from cable_lift_common.world import World

from ..farthest_reach import greedy_walk

_MIN_SPACING = 0.01  # m: the densest chord check (a room below it merges nothing anyway)


@dataclass(frozen=True)
class Corridor:
    """Kept knots and, per segment, candidate ball centres with their safe radii clearance - r_min."""

    knot_indices: Array  # (K,) the tube waypoints kept by merging
    knots: Array  # (S+1, 3) the polynomial's knots: those waypoints, and the points that cut long chords
    centres: tuple[Array, ...]  # per segment (C_s, 3)
    radii: tuple[Array, ...]  # per segment (C_s,)


def _chord(a: Array, b: Array, spacing: float) -> Array:
    """Points from a to b at most `spacing` apart, both ends included."""
    count = max(2, int(np.ceil(np.linalg.norm(b - a) / spacing)) + 1)
    return a + np.linspace(0.0, 1.0, count)[:, None] * (b - a)


def build_corridor(world: World, waypoints: Array, r_min: float, slack: float, merge: bool = True,
                   max_length: float = np.inf, spacing: float = 0.25) -> Corridor:
    """Greedy knot selection (doubling then bisection over the next knot), long chords cut, the candidate balls."""
    count = len(waypoints)
    way_clear = world.clearance(waypoints)
    cache: dict[tuple[int, int, float], tuple[Array, Array]] = {}

    def chord(i: int, j: int, step: float = spacing) -> tuple[Array, Array]:
        if (i, j, step) not in cache:
            pts = _chord(waypoints[i], waypoints[j], step)
            cache[(i, j, step)] = (pts, world.clearance(pts))
        return cache[(i, j, step)]

    def ok(i: int, j: int) -> bool:
        room = min(slack, 0.5 * (min(way_clear[i], way_clear[j]) - r_min))  # tight tubes ask for less
        step = float(np.clip(room, _MIN_SPACING, spacing))
        return bool(chord(i, j, step)[1].min() >= r_min + room + step / 2.0)

    # The Stage I edge i -> i+1 is certified by the tube overlap rule; without merging, keep every waypoint.
    kept = greedy_walk(count, ok) if merge else list(range(count))
    knots, centres, radii = [waypoints[0]], [], []
    for a, b in zip(kept[:-1], kept[1:]):
        pts, clear = chord(a, b)
        c = np.vstack([pts, waypoints[a:b + 1]])
        rad = np.concatenate([clear, way_clear[a:b + 1]]) - r_min
        pieces = max(1, int(np.ceil(np.linalg.norm(waypoints[b] - waypoints[a]) / max_length)))
        knots.extend(waypoints[a] + (j / pieces) * (waypoints[b] - waypoints[a]) for j in range(1, pieces))
        knots.append(waypoints[b])
        centres.extend([c] * pieces)
        radii.extend([rad] * pieces)
    return Corridor(np.array(kept), np.array(knots), tuple(centres), tuple(radii))


def assign_balls(corridor: Corridor, reference: Array, room: Array, segments: Array, tau: Array, min_room: float,
                 margin: float) -> tuple[Array, Array]:
    """(N, 3) centres and (N,) radii (margin already taken off): one ball per sample, of its segment.

    `reference` is a trajectory inside the program's feasible set for the other constraints (the
    pinned shape of pinned_knots.py) and `room` its clearance - r_min at the samples (>= 0).
    Candidates are the segment's chord and tube balls plus one "own" ball centred on the reference
    sample with that room. Among the balls holding the reference with room >= min(min_room, half its
    own ball), the one with the most room for the reference wins, and the margin shrinks to half the
    reference's room in its ball where the tube is tight, so the reference stays feasible and the
    program with it. Samples at knots (tau = 0) are pinned to their knot (clearance >= r_min) by
    the parameterization: their ball is centred there and the constraint is vacuous.
    """
    centre = np.empty_like(reference)
    radius = np.empty(len(reference))
    for s, (c, r) in enumerate(zip(corridor.centres, corridor.radii)):
        sel = np.flatnonzero(segments == s)
        own_r = room[sel]
        cand_c = np.concatenate([np.broadcast_to(c, (len(sel),) + c.shape), reference[sel, None, :]], axis=1)
        cand_r = np.concatenate([np.broadcast_to(r, (len(sel), len(r))), own_r[:, None]], axis=1)
        inside = cand_r - np.linalg.norm(reference[sel, None, :] - cand_c, axis=2)
        need = np.minimum(min_room, 0.5 * np.maximum(own_r, 0.0))[:, None]
        best = np.argmax(np.where(inside >= need, inside, -np.inf), axis=1)
        rows = np.arange(len(sel))
        centre[sel] = cand_c[rows, best]
        radius[sel] = cand_r[rows, best] - np.minimum(margin, 0.5 * np.maximum(inside[rows, best], 0.0))
    at_knot = tau == 0.0
    centre[at_knot] = reference[at_knot]
    radius[at_knot] = np.maximum(radius[at_knot], min_room)
    return centre, radius
