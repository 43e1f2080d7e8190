"""Edge cost of the planners (paper eq:turn_accel2 .. eq:total_cost_taes) and path metrics.

The composite cost of an edge p -> x whose parent edge is pp -> p is
    w_L |x - p| / d_ref  +  w_A A_e,   A_e = |a|^2 dt,   a = v_ref (u_out - u_in) / dt,
with u_in, u_out the unit directions of pp -> p and p -> x (eq:uin_def, eq:uout_def).
A node's cost J is the sum over the edges from the root (eq:total_cost_taes), so the
turning term of an edge depends on the parent of its parent. `edge_increment` is the one
compiled formula; the search kernel and the checks both call it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from cable_lift_common.compiled import njit_no_arrays
from cable_lift_common.so3 import Array

from .vec import row_norms, row_units


class CostModel(NamedTuple):
    """Weights of eq:total_cost_taes; w_a = 0 gives the plain length cost of Tube-RRT*."""

    w_l: float
    w_a: float
    d_ref: float
    v_ref: float
    dt: float

    def turn_energy(self, pp: Array, p: Array, x: Array, has_pp: Array) -> Array:
        """A_e of eq:turn_accel_energy for rows of edges p -> x, zero where p has no parent."""
        return self._rows(turn_energy, pp, p, x, has_pp)

    def edge_cost(self, pp: Array, p: Array, x: Array, has_pp: Array) -> Array:
        """Cost increment of edges p -> x (rows of (M, 3) arrays, broadcast), eq:total_cost_taes."""
        return self._rows(edge_increment, pp, p, x, has_pp)

    def _rows(self, fn, pp: Array, p: Array, x: Array, has_pp: Array) -> Array:
        rows = np.broadcast_arrays(np.atleast_2d(pp), np.atleast_2d(p), np.atleast_2d(x))
        flags = np.broadcast_to(has_pp, rows[0].shape[:1])
        return np.array([fn(self, bool(h), a, b, c) for h, a, b, c in zip(flags, *rows)])


@njit_no_arrays
def turn_energy(w: CostModel, has_pp: bool, pp: Array, p: Array, x: Array) -> float:
    """A_e = |a|^2 dt with a = v_ref (u_out - u_in) / dt (eq:turn_accel2), i.e. v_ref^2 (2 - 2 cos theta) / dt."""
    if not has_pp:
        return 0.0
    ix, iy, iz = p[0] - pp[0], p[1] - pp[1], p[2] - pp[2]
    ox, oy, oz = x[0] - p[0], x[1] - p[1], x[2] - p[2]
    denom = math.sqrt(ix * ix + iy * iy + iz * iz) * math.sqrt(ox * ox + oy * oy + oz * oz)
    cos = (ix * ox + iy * oy + iz * oz) / denom if denom > 0.0 else 1.0
    return (w.v_ref * w.v_ref / w.dt) * (2.0 - 2.0 * cos)


@njit_no_arrays
def edge_increment(w: CostModel, has_pp: bool, pp: Array, p: Array, x: Array) -> float:
    """w_L |x - p| / d_ref + w_A A_e for the edge p -> x with parent edge pp -> p (eq:total_cost_taes)."""
    ox, oy, oz = x[0] - p[0], x[1] - p[1], x[2] - p[2]
    cost = w.w_l * math.sqrt(ox * ox + oy * oy + oz * oz) / w.d_ref
    if w.w_a > 0.0:
        cost += w.w_a * turn_energy(w, has_pp, pp, p, x)
    return cost


def path_length(points: Array) -> float:
    """Sum of segment lengths of a polyline (K, 3), m."""
    return float(row_norms(np.diff(points, axis=0)).sum())


def turning_angle_sum(points: Array) -> float:
    """Sum of the angles between consecutive segments of a polyline, rad (the paper's turning-angle sum)."""
    seg = row_units(np.diff(points, axis=0))
    if len(seg) < 2:
        return 0.0
    cos = np.clip(np.einsum("ij,ij->i", seg[:-1], seg[1:]), -1.0, 1.0)
    return float(np.arccos(cos).sum())
