"""Obstacle corridor: knots from the Stage I tube and one safe ball per optimization sample.

Soundness: world clearance is 1-Lipschitz, so for any centre c the ball B(c, clearance(c) - r_min)
holds only payload positions with clearance >= r_min, i.e. where the whole system (inside its
sphere of radius r_min about the payload centre) stays clear. A Stage I tube sphere B(w_k, r_k)
with r_k <= clearance(w_k) is the special case c = w_k. A union of balls is not convex, so each
sample gets one ball, fixed before solving, among candidate centres on its segment's chord, the
tube waypoints the segment spans and one of its own (assign_balls says which). Knots: consecutive
tube waypoints are merged into one polynomial segment while the chord between the kept ends has
clearance >= r_min + room,
room = min(slack, half the smaller end waypoint's clearance above r_min) (a tight tube asks for
less), checked at points `spacing` apart with the Lipschitz allowance spacing / 2, so no query
misses a gap between samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cable_lift_common.so3 import Array
from cable_lift_common.trajectory_file import derivative_rows
from cable_lift_common.world import World

from ..farthest_reach import greedy_walk
from .hermite import hermite_columns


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
    cache: dict[tuple[int, int], tuple[Array, Array]] = {}

    def chord(i: int, j: int) -> tuple[Array, Array]:
        if (i, j) not in cache:
            pts = _chord(waypoints[i], waypoints[j], spacing)
            cache[(i, j)] = (pts, world.clearance(pts))
        return cache[(i, j)]

    def ok(i: int, j: int) -> bool:
        room = min(slack, 0.5 * (min(way_clear[i], way_clear[j]) - r_min))  # tight tubes ask for less
        return bool(chord(i, j)[1].min() >= r_min + room + spacing / 2.0)

    # The Stage I edge i -> i+1 is certified by the tube overlap rule; without merging, keep every waypoint.
    knots = greedy_walk(count, ok) if merge else list(range(count))
    centres, radii = [], []
    for a, b in zip(knots[:-1], knots[1:]):
        pts, clear = chord(a, b)
        centres.append(np.vstack([pts, waypoints[a:b + 1]]))
        radii.append(np.concatenate([clear, way_clear[a:b + 1]]) - r_min)
    return Corridor(np.array(knots), tuple(centres), tuple(radii))


def chord_progress(knots: Array, segments: Array, tau: Array, degree: int, r: int) -> Array:
    """(N, 3) positions of the stop-at-every-knot reference: along each chord with the Hermite smoothstep.

    g(tau) has value 0 and 1 and zero derivatives 1..r-1 at the ends, so this reference is inside
    the knot parameterization (all interior knot derivatives zero) and, stretched in time, meets
    any speed, acceleration and force bound: balls containing it keep the program feasible.
    """
    h1 = hermite_columns(degree, r)[1][:, 0]
    g = derivative_rows(tau, degree, 0) @ h1
    return knots[segments] + g[:, None] * (knots[segments + 1] - knots[segments])


def assign_balls(corridor: Corridor, reference: Array, positions: Array, clearance_above_r_min: tuple[Array, Array],
                 segments: Array, tau: Array, min_room: float, margin: float,
                 conservative: bool) -> tuple[Array, Array]:
    """(N, 3) centres and (N,) radii (margin already taken off): one ball per sample, of its segment.

    `clearance_above_r_min` = (clearance - r_min at `reference`, at `positions`). Candidates are
    the segment's chord and tube balls plus one "own" ball per sample. Default rule (first attempt):
    the own ball is centred on the initial trajectory's sample and offered only on segments where
    the initial trajectory is safe at every sample (mixing own balls with distant chord balls in
    one segment pins neighbours far apart); the ball where the initial trajectory has the most
    room wins, balls under `min_room` only if nothing else is left. Conservative rule (after an
    infeasible attempt): the own ball is centred on the stop-at-knots `reference`; among the balls
    holding the reference with room >= min(min_room, half its own ball), the one with the most room
    for the initial trajectory wins, and the margin shrinks to half the reference's room where the
    tube is tight, so the reference stays feasible and stretching time restores feasibility.
    Samples at knots (tau = 0) are pinned to their waypoint (validated clearance >= r_min) by the
    parameterization: their ball is centred there and the constraint is vacuous.
    """
    ref_room, own_init = clearance_above_r_min
    centre = np.empty_like(positions)
    radius = np.empty(len(positions))
    for s, (c, r) in enumerate(zip(corridor.centres, corridor.radii)):
        sel = np.flatnonzero(segments == s)
        own_c = reference[sel] if conservative else positions[sel]
        own_r = ref_room[sel] if conservative else own_init[sel]
        cand_c = np.concatenate([np.broadcast_to(c, (len(sel),) + c.shape), own_c[:, None, :]], axis=1)
        cand_r = np.concatenate([np.broadcast_to(r, (len(sel), len(r))), own_r[:, None]], axis=1)
        room_init = cand_r - np.linalg.norm(positions[sel, None, :] - cand_c, axis=2)
        if conservative:
            room_ref = cand_r - np.linalg.norm(reference[sel, None, :] - cand_c, axis=2)
            need = np.minimum(min_room, 0.5 * np.maximum(own_r, 0.0))[:, None]
            score = np.where(room_ref >= need, room_init, -np.inf)
        else:
            allowed = cand_r >= min_room
            allowed[:, -1] &= bool(np.all(own_r >= min_room))
            score = np.where(allowed, room_init, -np.inf)
            score = np.where(np.isinf(score).all(axis=1)[:, None], room_init, score)  # nothing big enough
        best = np.argmax(score, axis=1)
        rows = np.arange(len(sel))
        centre[sel], chosen = cand_c[rows, best], cand_r[rows, best]
        slack = room_ref[rows, best] if conservative else chosen
        radius[sel] = chosen - np.minimum(margin, 0.5 * np.maximum(slack, 0.0))
    at_knot = tau == 0.0
    centre[at_knot] = reference[at_knot]
    radius[at_knot] = np.maximum(radius[at_knot], min_room)
    return centre, radius
