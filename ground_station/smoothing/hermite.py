"""Knot-derivative (Hermite) parameterization: waypoints and C^(r-1) continuity hold by construction.

eq:waypoint_continuity_cn is met exactly by writing each segment's normalized coefficients as a
linear map of its end-knot data instead of imposing A_eq c = b_eq on free coefficients:
p_s = H0 g_s(0) Y_{s-1} + H1 g_s(1) Y_s + Hb Z_s. Y_k (r rows) holds xi^(q)(t_k) h_k^q, q < r,
h_k being a time unit of knot k (the mean of its adjacent durations), so every variable is O(the
segment length) whatever the durations; g_s scales it to segment s's normalized time by
(T_s / h_k)^q. H0, H1 are the degree-(2r-1) Hermite polynomials (d^q/dtau^q at 0 and 1), Hb the
bubbles tau^(r+j) (1 - tau)^r (zero derivatives up to r-1 at both ends) when n > 2r - 1. Fixed:
Y_k[0] = w_k and, rest to rest, Y_0[q] = Y_S[q] = 0 for q >= 1. Free: interior-knot derivatives
1..r-1 and the bubble weights. So P = G U + P_fixed with G sparse; the equality constraints
vanish from the SOCP (better conditioned) and the unconstrained problem is one SPD solve.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.polynomial.polynomial as npoly
import scipy.sparse as sp

from cable_lift_common.so3 import Array
from cable_lift_common.trajectory_file import PiecewisePolynomial, derivative_rows


def hermite_columns(degree: int, r: int) -> tuple[Array, Array, Array]:
    """(H0, H1, Hb): coefficient columns for end data at tau = 0, tau = 1 and the bubbles."""
    ends = np.vstack([derivative_rows(0.0, 2 * r - 1, q) for q in range(r)]
                     + [derivative_rows(1.0, 2 * r - 1, q) for q in range(r)])
    h = np.zeros((degree + 1, 2 * r))
    h[:2 * r] = np.linalg.inv(ends)
    base = npoly.polymul(np.eye(r + 1)[r], npoly.polypow([1.0, -1.0], r))  # tau^r (1 - tau)^r
    bubbles = np.zeros((degree + 1, degree + 1 - 2 * r))
    for j in range(degree + 1 - 2 * r):
        bubbles[j:j + 2 * r + 1, j] = base
    return h[:, :r], h[:, r:], bubbles


@dataclass(frozen=True)
class KnotParameterization:
    """P = G @ U + fixed, P (S (n+1), 3) the stacked normalized coefficients, U the free rows."""

    G: sp.csr_matrix
    fixed: Array
    durations: Array
    degree: int

    @property
    def free_rows(self) -> int:
        """Number of free 3-vectors (rows of U)."""
        return self.G.shape[1]

    def polynomial(self, u: Array) -> PiecewisePolynomial:
        """The piecewise polynomial for free rows U (V, 3)."""
        p = self.G @ u + self.fixed
        return PiecewisePolynomial(p.reshape(len(self.durations), self.degree + 1, 3), self.durations.copy())


def knot_rows(k: int, r: int) -> slice:
    """The free rows U holding interior knot k's derivatives 1..r-1 (scaled by its time unit)."""
    return slice((k - 1) * (r - 1), k * (r - 1))


def pinned_rows(knots: Array, pinned: Mapping[int, float], r: int, free_rows: int) -> tuple[Array, Array]:
    """(which free rows U the pinned knots fix, their values (V, 3)).

    At a pinned interior knot k with fraction f the scaled tangent is Y_k[1] = f d_k b_k, b_k the unit
    bisector of its two chords and d_k the shorter chord (the speed is then about f times the mean
    speed of the shorter neighbouring segment), and derivatives 2..r-1 are zero; f = 0 is a stop.
    Scaled rows are unchanged when all durations stretch together, so the pinned shape stretches too.
    """
    fixed = np.zeros(free_rows, dtype=bool)
    values = np.zeros((free_rows, 3))
    for k, fraction in pinned.items():
        if not 0 < k < len(knots) - 1:
            continue  # the ends are at rest by construction
        rows = knot_rows(k, r)
        fixed[rows] = True
        before, after = knots[k] - knots[k - 1], knots[k + 1] - knots[k]
        bisector = before / np.linalg.norm(before) + after / np.linalg.norm(after)
        size = np.linalg.norm(bisector)
        if fraction > 0.0 and size > 1e-9:  # a U-turn has no bisector: it stops
            values[rows.start] = fraction * min(np.linalg.norm(before), np.linalg.norm(after)) * bisector / size
    return fixed, values


def knot_parameterization(knots: Array, durations: Array, degree: int, r: int) -> KnotParameterization:
    """The sparse map from free knot derivatives and bubble weights to all segment coefficients."""
    s_count, width = len(durations), degree + 1
    h0, h1, hb = hermite_columns(degree, r)
    unit = np.empty(s_count + 1)
    unit[0], unit[-1] = durations[0], durations[-1]
    unit[1:-1] = 0.5 * (durations[:-1] + durations[1:])
    interior = (s_count - 1) * (r - 1)
    nb = width - 2 * r

    def knot_var(k: int, q: int) -> int | None:
        return knot_rows(k, r).start + (q - 1) if 0 < k < s_count and q >= 1 else None

    rows, cols, vals = [], [], []
    fixed = np.zeros((s_count * width, 3))
    for s in range(s_count):
        for k, h in ((s, h0), (s + 1, h1)):
            for q in range(r):
                col = h[:, q] * (durations[s] / unit[k]) ** q
                var = knot_var(k, q)
                if var is not None:
                    rows.append(s * width + np.arange(width))
                    cols.append(np.full(width, var))
                    vals.append(col)
                elif q == 0:
                    fixed[s * width:(s + 1) * width] += np.outer(col, knots[k])
        for j in range(nb):
            rows.append(s * width + np.arange(width))
            cols.append(np.full(width, interior + s * nb + j))
            vals.append(hb[:, j])
    shape = (s_count * width, interior + s_count * nb)
    if rows:
        g = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=shape)
    else:
        g = sp.csr_matrix(shape)
    g.eliminate_zeros()
    return KnotParameterization(g, fixed, np.asarray(durations, float), degree)
