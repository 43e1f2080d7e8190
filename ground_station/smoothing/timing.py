"""Time allocation: a trapezoidal velocity profile along the path, then one scale for all durations.

The profile accelerates at a_max to v_max (or to the triangular peak), cruises, and decelerates,
rest to rest, along the polyline through the knots; segment s gets the time the profile needs for
its arc length. Stretching every duration by alpha scales velocity by 1/alpha and acceleration by
1/alpha^2 but keeps the unconstrained minimum-derivative shape (field notes, section 4: ETH's
stretch by max(v_ratio, sqrt(a_ratio))). `feasible_time_scale` picks the smallest alpha at which
that shape meets speed, acceleration and the cable-force cone with r_k / n_C per cable
(eq:F0_guess_cn), so the initialization is feasible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cable_lift_common.so3 import Array
from cable_lift_common.system_model import E3, GRAVITY
from cable_lift_common.trajectory_file import PiecewisePolynomial

from .basis import segment_samples


@dataclass(frozen=True)
class SampleLimits:
    """Bounds imposed at the samples (already tightened by the margins)."""

    v_max: float
    a_max: float
    tension_min: float
    tension_max: float
    tilt_max_rad: float


def trapezoid_durations(knots: Array, v_max: float, a_max: float) -> Array:
    """(S,) durations from a rest-to-rest trapezoidal profile along the knot polyline."""
    lengths = np.linalg.norm(np.diff(knots, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(lengths)])
    total = s[-1]
    v_peak = min(v_max, np.sqrt(a_max * total))
    d_ramp = v_peak**2 / (2.0 * a_max)
    t_ramp = v_peak / a_max
    t_cruise = (total - 2.0 * d_ramp) / v_peak

    def time_at(x: Array) -> Array:
        up = np.sqrt(2.0 * np.clip(x, 0.0, d_ramp) / a_max)
        cruise = np.clip(x - d_ramp, 0.0, total - 2.0 * d_ramp) / v_peak
        rest = np.clip(x - (total - d_ramp), 0.0, d_ramp)
        down = t_ramp - np.sqrt(np.clip(t_ramp**2 - 2.0 * rest / a_max, 0.0, None))
        return up + cruise + down

    times = time_at(s)
    times[-1] = 2.0 * t_ramp + t_cruise
    return np.diff(times)


def cone_contains(forces: Array, lim: SampleLimits) -> Array:
    """Which per-cable force vectors (..., 3) satisfy |F| <= T_u, e3'F >= T_l and the tilt cone."""
    norm = np.linalg.norm(forces, axis=-1)
    fz = forces[..., 2]
    return (norm <= lim.tension_max) & (fz >= lim.tension_min) & (fz >= np.cos(lim.tilt_max_rad) * norm)


def feasible_time_scale(shape: PiecewisePolynomial, lim: SampleLimits, payload_mass: float, cables: int,
                        per_segment: int) -> float:
    """Smallest alpha with speed, acceleration and r_k / n_C inside the cone for the stretched shape."""
    seg, tau, t = segment_samples(shape.durations, per_segment)
    v = np.linalg.norm(shape.evaluate(t, 1), axis=1).max()
    acc = shape.evaluate(t, 2)
    alpha = max(v / lim.v_max, np.sqrt(np.linalg.norm(acc, axis=1).max() / lim.a_max), 1e-3)

    def ok(a: float) -> bool:
        return bool(np.all(cone_contains(payload_mass * (acc / a**2 + GRAVITY * E3) / cables, lim)))

    if not ok(alpha):
        lo, hi = alpha, 2.0 * alpha
        while not ok(hi):
            lo, hi = hi, 2.0 * hi
            if hi > 1e6:
                raise ValueError("no time scale makes the cable forces feasible")
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if ok(mid) else (mid, hi)
        alpha = hi
    return float(alpha)


def project_to_tilt_cone(forces: Array, tilt_max_rad: float) -> Array:
    """Euclidean projection of force vectors (..., 3) onto the cone about e3 of half-angle tilt_max (eq:F0_guess_cn)."""
    horiz = np.linalg.norm(forces[..., :2], axis=-1)
    fz = forces[..., 2]
    tan_a = np.tan(tilt_max_rad)
    inside = horiz <= fz * tan_a
    polar = horiz * tan_a <= -fz
    safe = np.where(horiz > 0.0, horiz, 1.0)
    axis = np.concatenate([np.sin(tilt_max_rad) * forces[..., :2] / safe[..., None],
                           np.full(fz.shape + (1,), np.cos(tilt_max_rad))], axis=-1)
    along = np.clip(np.sum(forces * axis, axis=-1), 0.0, None)
    out = along[..., None] * axis
    out = np.where(inside[..., None], forces, out)
    return np.where(polar[..., None], 0.0, out)
