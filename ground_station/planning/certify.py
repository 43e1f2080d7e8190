"""The tube's edge rule: a chain of obstacle-free balls that certifies a whole segment.

Two balls of clearance r_p, r_q (each capped at r_max) whose centres are d apart certify the
segment between them for a system of radius r_min when d <= r_p + r_q - 2 r_min (field notes,
section 2: every point of the segment then has clearance >= (r_p + r_q - d) / 2 >= r_min).
"""

from __future__ import annotations

import numpy as np

from cable_lift_common.so3 import Array

from .probe import ClearanceProbe
from .vec import norm3


def certify_chain(probe: ClearanceProbe, r_min: float, r_max: float, a: Array, ca: float, b: Array, cb: float,
                  depth: int, known: dict[float, tuple[Array, float]]) -> list[tuple[Array, float]] | None:
    """Balls (centre, clearance) after a, ending with b, forming a chain of overlapping balls, or None.

    Consecutive balls certify their piece if |q - p| <= r_p + r_q - 2 r_min (the edge rule).
    Otherwise the failing pieces are bisected: a midpoint comes from `known` (fraction along
    a..b -> the point and its clearance, already queried) or is queried (one vectorized call
    per level), for at most `depth` levels; a blocked midpoint refutes the edge. Every
    returned centre is exactly the point whose clearance was queried.
    """
    cap = r_max
    if norm3(b - a) <= min(ca, cap) + min(cb, cap) - 2.0 * r_min:
        return [(b, cb)]
    t, pts, clr = np.array([0.0, 1.0]), np.stack([a, b]), np.array([ca, cb])
    for level in range(depth + 1):
        rad = np.minimum(clr, cap)
        step = np.diff(pts, axis=0)
        gap = np.sqrt(np.einsum("ij,ij->i", step, step))
        bad = gap > rad[:-1] + rad[1:] - 2.0 * r_min
        if not bad.any():
            return list(zip(pts[1:], clr[1:].tolist()))
        if level == depth:
            return None
        mid_t = (t[:-1][bad] + t[1:][bad]) / 2.0
        mid_p = (pts[:-1][bad] + pts[1:][bad]) / 2.0
        cm = np.full(len(mid_t), np.nan)
        for i, m in enumerate(mid_t.tolist()):
            if m in known:
                mid_p[i], cm[i] = known[m]
        ask = np.isnan(cm)
        if ask.any():
            cm[ask] = probe(mid_p[ask])
        if not np.all(cm > r_min):
            return None
        order = np.argsort(np.concatenate([t, mid_t]), kind="stable")
        t, pts = np.concatenate([t, mid_t])[order], np.concatenate([pts, mid_p])[order]
        clr = np.concatenate([clr, cm])[order]
    return None
