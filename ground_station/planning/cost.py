"""Edge cost of the planners (paper eq:turn_accel2 .. eq:total_cost_taes) and path metrics.

The composite cost of an edge p -> x whose parent edge is pp -> p is
    w_L |x - p| / d_ref  +  w_A A_e,   A_e = |a|^2 dt,   a = v_ref (u_out - u_in) / dt,
with u_in, u_out the unit directions of pp -> p and p -> x (eq:uin_def, eq:uout_def).
A node's cost J is the sum over the edges from the root (eq:total_cost_taes), so the
turning term of an edge depends on the parent of its parent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cable_lift_common.so3 import Array

from .vec import row_norms, row_units


@dataclass(frozen=True)
class CostModel:
    """Weights of eq:total_cost_taes; w_a = 0 gives the plain length cost of Tube-RRT*."""

    w_l: float
    w_a: float
    d_ref: float
    v_ref: float
    dt: float

    def turn_energy(self, pp: Array, p: Array, x: Array, has_pp: Array) -> Array:
        """A_e of eq:turn_accel_energy for edges p -> x (rows, broadcast), zero where p has no parent."""
        out = np.atleast_2d(x - p)
        return self._turn(np.atleast_2d(p - pp), out, row_norms(out), has_pp)

    def _turn(self, inc: Array, out: Array, out_norm: Array, has_pp: Array) -> Array:
        """A_e from the incoming and outgoing edge vectors (rows) and the outgoing lengths.

        a = v_ref (u_out - u_in) / dt (eq:turn_accel2) with unit u_in, u_out, so
        A_e = |a|^2 dt = v_ref^2 |u_out - u_in|^2 / dt and |u_out - u_in|^2 = 2 - 2 cos(theta).
        """
        denom = row_norms(inc) * out_norm
        cos = np.divide(np.einsum("ij,ij->i", inc, out), denom, out=np.ones_like(denom), where=denom > 0.0)
        return np.where(has_pp, (self.v_ref**2 / self.dt) * (2.0 - 2.0 * cos), 0.0)

    def edge_cost(self, pp: Array, p: Array, x: Array, has_pp: Array) -> Array:
        """Cost increment of edges p -> x (rows of (M, 3) arrays or broadcast 3-vectors), eq:total_cost_taes."""
        out = np.atleast_2d(x - p)
        length = row_norms(out)
        cost = self.w_l * length / self.d_ref
        if self.w_a > 0.0:
            cost = cost + self.w_a * self._turn(np.atleast_2d(p - pp), out, length, has_pp)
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
