"""The tube's edge rule: a chain of obstacle-free balls that certifies a whole segment.

Two balls of clearance r_p, r_q (each capped at r_max) whose centres are d apart certify the
segment between them for a system of radius r_min when d <= r_p + r_q - 2 r_min (field notes,
section 2: every point of the segment then has clearance >= (r_p + r_q - d) / 2 >= r_min).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from cable_lift_common.clearance_kernel import ClearanceTables, point_clearance
from cable_lift_common.compiled import njit_no_arrays
from cable_lift_common.so3 import Array
from cable_lift_common.vec_kernels import dist3
from cable_lift_common.world import World


@njit_no_arrays
def _overlap(p: Array, cp: float, q: Array, cq: float, r_min: float, r_max: float) -> bool:
    """The edge rule for balls (p, cp) and (q, cq): |q - p| <= min(cp, r_max) + min(cq, r_max) - 2 r_min."""
    return dist3(p, q) <= min(cp, r_max) + min(cq, r_max) - 2.0 * r_min


class ChainWork(NamedTuple):
    """Scratch of `chain_balls`: two generations of (fractions, centres, clearances), 2^depth + 1 each."""

    t: Array
    p: Array
    c: Array
    next_t: Array
    next_p: Array
    next_c: Array


def chain_work(depth: int) -> ChainWork:
    """Scratch for `chain_balls` with `depth` bisection levels (allocated once, reused every call)."""
    size = 2**depth + 1
    return ChainWork(np.empty(size), np.empty((size, 3)), np.empty(size), np.empty(size), np.empty((size, 3)),
                     np.empty(size))


@njit_no_arrays
def chain_balls(tables: ClearanceTables, r_min: float, r_max: float, a: Array, ca: float, b: Array, cb: float,
                depth: int, known_t: Array, known_p: Array, known_c: Array, out_p: Array, out_c: Array,
                queries: Array, work: ChainWork) -> int:
    """Balls after a, ending with b, forming a chain of overlapping balls; returns their count, 0 if none.

    Consecutive balls certify their piece by the edge rule. Otherwise the failing pieces are
    bisected, for at most `depth` levels: a midpoint at fraction t of a..b comes from the known
    points (`known_t` fractions, their points and clearances, already queried) or is queried
    (`queries[0]` counts); a blocked midpoint refutes the edge. Every returned centre is exactly
    the point whose clearance was queried. `out_p`, `out_c` need room for 2^depth balls; `work`
    comes from `chain_work(depth)`.
    """
    if _overlap(a, ca, b, cb, r_min, r_max):
        for d in range(3):
            out_p[0, d] = b[d]
        out_c[0] = cb
        return 1
    t, p, c, nt, np_, nc = work
    t[0], t[1], c[0], c[1] = 0.0, 1.0, ca, cb
    for d in range(3):
        p[0, d], p[1, d] = a[d], b[d]
    n = 2
    for level in range(depth + 1):
        m, bad = 0, False
        for i in range(n - 1):
            nt[m], nc[m] = t[i], c[i]
            for d in range(3):
                np_[m, d] = p[i, d]
            m += 1
            if _overlap(p[i], c[i], p[i + 1], c[i + 1], r_min, r_max):
                continue
            bad = True
            if level == depth:
                return 0
            mt = (t[i] + t[i + 1]) / 2.0
            found = -1
            for k in range(known_t.shape[0]):
                if known_t[k] == mt:
                    found = k
            if found >= 0:
                for d in range(3):
                    np_[m, d] = known_p[found, d]
                nc[m] = known_c[found]
            else:
                for d in range(3):
                    np_[m, d] = (p[i, d] + p[i + 1, d]) / 2.0
                nc[m] = point_clearance(tables, np_[m, 0], np_[m, 1], np_[m, 2])
                queries[0] += 1
            if not nc[m] > r_min:
                return 0
            nt[m] = mt
            m += 1
        if not bad:
            for q in range(n - 1):
                for d in range(3):
                    out_p[q, d] = p[q + 1, d]
                out_c[q] = c[q + 1]
            return n - 1
        nt[m], nc[m] = t[n - 1], c[n - 1]
        for d in range(3):
            np_[m, d] = p[n - 1, d]
        n = m + 1
        t, nt = nt, t
        p, np_ = np_, p
        c, nc = nc, c
    return 0


def certify_chain(world: World, r_min: float, r_max: float, a: Array, ca: float, b: Array, cb: float,
                  depth: int) -> list[tuple[Array, float]] | None:
    """`chain_balls` from Python: the balls (centre, clearance) after a, ending with b, or None."""
    out_p, out_c = np.empty((2**depth, 3)), np.empty(2**depth)
    none = np.empty(0)
    n = chain_balls(world.clearance_tables, r_min, r_max, np.asarray(a, float), float(ca), np.asarray(b, float),
                    float(cb), depth, none, np.empty((0, 3)), none, out_p, out_c, np.zeros(1, dtype=np.int64),
                    chain_work(depth))
    return [(out_p[i].copy(), float(out_c[i])) for i in range(n)] or None
