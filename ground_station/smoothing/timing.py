"""Time allocation: a trapezoidal velocity profile along the path, then per-block scales to the limits.

The profile accelerates at a_max to v_max (or to the triangular peak), cruises, and decelerates,
rest to rest, along the polyline through the knots; segment s gets the time the profile needs for
its arc length. Stretching every duration of a block by alpha scales velocity by 1/alpha and
acceleration by 1/alpha^2 but keeps the unconstrained minimum-derivative shape (field notes,
section 4: ETH's stretch by max(v_ratio, sqrt(a_ratio))). A block is a run of segments between
pinned knots (pinned_knots.py); blocks hardly interact, so each gets its own stretch.
`allocate_durations` picks, per block, the smallest alpha at which that shape meets speed,
acceleration and the cable-force cone with r_k / n_C per cable (eq:F0_guess_cn), a few damped
per-segment rescalings before it shortening the segments that stay far below the limits, and a
last common stretch makes the shape it returns meet them exactly, so the initialization is
feasible. `stop_and_go_allocation` gives the durations at which the
stop-at-every-knot shape is feasible (the fallback); `paper_durations` is the paper's constant
reference speed (Table I, v_ref), for reproducing its case.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from cable_lift_common.so3 import Array
from cable_lift_common.system_model import E3, GRAVITY
from cable_lift_common.trajectory_file import PiecewisePolynomial, derivative_rows

from .basis import segment_samples
from .closed_form import min_derivative_trajectory
from .hermite import hermite_columns

_MAX_SCALE = 1e3  # a segment needing more stretch than this means the rescaling diverged
_FLOOR_FRACTION = 0.25  # of the rest-to-rest time at a_max: the shortest duration a tiny segment gets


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


def segment_time_scales(shape: PiecewisePolynomial, lim: SampleLimits, payload_mass: float, cables: int,
                        per_segment: int | Array) -> Array:
    """(S,) smallest alpha_s with speed, acceleration and r_k / n_C in the cone on segment s of the stretched shape.

    Stretching by alpha divides velocity by alpha and acceleration by alpha^2; the force part is a
    bisection per segment, valid because the cone is convex and holds the hover force inside.
    """
    seg, _, t = segment_samples(shape.durations, per_segment)
    s_count = len(shape.durations)
    v = np.linalg.norm(shape.evaluate(t, 1), axis=1)
    acc = shape.evaluate(t, 2)
    v_peak, a_peak = np.zeros(s_count), np.zeros(s_count)
    np.maximum.at(v_peak, seg, v)
    np.maximum.at(a_peak, seg, np.linalg.norm(acc, axis=1))
    lo = np.maximum(np.maximum(v_peak / lim.v_max, np.sqrt(a_peak / lim.a_max)), 1e-3)

    def bad(alpha: Array) -> Array:
        share = payload_mass * (acc / alpha[seg, None] ** 2 + GRAVITY * E3) / cables
        return np.bincount(seg, weights=~cone_contains(share, lim), minlength=s_count) > 0

    hi = lo.copy()
    failing = bad(hi)
    while np.any(failing):
        hi[failing] *= 2.0
        if hi.max() > 1e6:
            raise ValueError("no time scale makes the cable forces feasible")
        failing = bad(hi)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        b = bad(mid)
        lo, hi = np.where(b, mid, lo), np.where(b, hi, mid)
    return hi


def stop_and_go_durations(lengths: Array, v_max: float, a_max: float, degree: int, r: int) -> Array:
    """(S,) time to cover each chord from rest to rest along the Hermite smoothstep under v_max and a_max."""
    h1 = hermite_columns(degree, r)[1][:, 0]
    tau = np.linspace(0.0, 1.0, 201)
    g1 = np.abs(derivative_rows(tau, degree, 1) @ h1).max()
    g2 = np.abs(derivative_rows(tau, degree, 2) @ h1).max()
    return np.maximum(g1 * lengths / v_max, np.sqrt(g2 * lengths / a_max))


def stop_and_go_allocation(knots: Array, lim: SampleLimits, payload_mass: float, cables: int,
                           per_segment: int | Array, degree: int, r: int) -> Array:
    """(S,) shortest durations at which the stop-at-every-knot shape meets every bound.

    With every knot at rest each segment is a block of its own (a straight run along its chord),
    so each segment's own feasible scale applies exactly.
    """
    lengths = np.linalg.norm(np.diff(knots, axis=0), axis=1)
    durations = stop_and_go_durations(lengths, lim.v_max, lim.a_max, degree, r)
    reference = min_derivative_trajectory(knots, durations, degree, r, every_knot_stops(len(knots)))
    return durations * segment_time_scales(reference, lim, payload_mass, cables, per_segment)


def every_knot_stops(count: int) -> dict[int, float]:
    """The pinned set of the stop-and-go reference: every knot a stop."""
    return dict.fromkeys(range(count), 0.0)


def paper_durations(knots: Array, v_ref: float) -> Array:
    """(S,) the paper's allocation: each chord flown at the reference speed v_ref (Table I)."""
    return np.linalg.norm(np.diff(knots, axis=0), axis=1) / v_ref


def blocks(segments: int, pinned: Iterable[int]) -> Array:
    """(S,) block index of each segment: a new block starts at every interior pinned knot."""
    starts = np.zeros(segments, dtype=int)
    interior = [k for k in pinned if 0 < k < segments]
    starts[interior] = 1
    return np.cumsum(starts)


def block_max(values: Array, block: Array) -> Array:
    """(S,) the largest value of each segment's block, per segment."""
    peak = np.full(block.max() + 1, -np.inf)
    np.maximum.at(peak, block, values)
    return peak[block]


def limit_ratio(durations: Array, ratio: float) -> Array:
    """Lengthen short segments until neighbours differ by at most `ratio` (forward and backward sweeps).

    Adjacent durations far apart make the minimum-derivative problem ill-conditioned (its cost
    scales as T^(1-2r)) and its solution swing wildly through the short segments; lengthening only
    slows the payload, so feasibility is kept.
    """
    out = np.array(durations, dtype=float)
    for s in range(1, len(out)):
        out[s] = max(out[s], out[s - 1] / ratio)
    for s in range(len(out) - 2, -1, -1):
        out[s] = max(out[s], out[s + 1] / ratio)
    return out


def allocate_durations(knots: Array, lim: SampleLimits, payload_mass: float, cables: int, per_segment: int | Array,
                       degree: int, r: int, iterations: int, ratio: float,
                       pinned: Mapping[int, float] | None = None) -> Array:
    """Trapezoid, then `iterations` damped per-segment rescalings, each followed by one scale per block; then
    one common scale, so the shape meets every bound at these durations.

    Neighbouring durations are kept within `ratio` of each other (limit_ratio) throughout.

    Each pass computes the closed-form shape (pinned at the knots `pinned`) and every segment's own
    feasible scale alpha_s and multiplies T_s by sqrt(alpha_s / the block's max alpha), so segments
    far below the limits get shorter. Stretching a block's durations by its max alpha_s makes each
    of its segments feasible: exactly when the block ends in stops, nearly when a pinned knot's
    tangent couples it to its neighbour (its time unit mixes both blocks' durations). The shortest
    allocation seen is kept (the rescaling can diverge when a long segment sits between short
    ones, so it is never trusted blindly), and its shape's own largest scale, applied to all
    durations alike (which keeps the shape), closes the gap.
    """
    pinned = dict(pinned or {})
    lengths = np.linalg.norm(np.diff(knots, axis=0), axis=1)
    block = blocks(len(lengths), pinned)
    floor = _FLOOR_FRACTION * stop_and_go_durations(lengths, np.inf, lim.a_max, degree, r)
    durations = limit_ratio(np.maximum(trapezoid_durations(knots, lim.v_max, lim.a_max), floor), ratio)

    def scales_at(d: Array) -> Array:
        return segment_time_scales(min_derivative_trajectory(knots, d, degree, r, pinned), lim, payload_mass,
                                   cables, per_segment)

    best: Array | None = None
    for _ in range(iterations + 1):
        scales = scales_at(durations)
        if not np.all(np.isfinite(scales)) or scales.max() > _MAX_SCALE:
            break  # the rescaling diverged: keep the best allocation so far
        peak = block_max(scales, block)
        feasible = durations * peak
        if best is None or feasible.sum() < best.sum():
            best = feasible
        durations = limit_ratio(feasible * np.sqrt(scales / peak), ratio)
    if best is None:
        raise ValueError("no time scale makes the initial trajectory feasible")
    return best * max(1.0, float(scales_at(best).max()))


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
