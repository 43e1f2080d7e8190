"""Dense verification of a solved trajectory: kinematics, cable forces and system-volume clearance.

Samples are `dense_factor` times denser than the optimization samples. Forces between
optimization samples are interpolated linearly in time and then corrected by sharing the
force-balance residual equally, so sum_i F_i = m0 (a(t) + g e3) holds at every dense sample and
the check tests the forces the payload actually needs (interpolation alone would stay inside
the convex cone trivially). Clearance: fcl (`SystemVolume.check_trajectory`) with cable
directions q_i = F_i / |F_i| and the payload at R_ref. A sample whose payload centre has
clearance c is certified without fcl when c - R_sys >= the required clearance, R_sys being the
system radius at the checked tilt bounds (system_radius); fcl runs on every uncertified sample and,
best first (smallest lower bound first), on others until the minimum distance is exact or the
budget `fcl_max_checks` is spent.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cable_lift_common.mission import Mission
from cable_lift_common.so3 import Array
from cable_lift_common.system_model import E3, GRAVITY, system_radius
from cable_lift_common.system_volume import SystemVolume
from cable_lift_common.trajectory_file import PiecewisePolynomial

from .attitude import AttitudeReference, payload_tilt

_CHUNK = 32
_TOL = 1e-9


def interpolate_forces(sample_times: Array, forces: Array, times: Array, acceleration: Array,
                       payload_mass: float) -> Array:
    """(M, n_C, 3) forces at `times`: linear in time, plus an equal share of the force-balance residual."""
    nc = forces.shape[1]
    flat = forces.reshape(len(sample_times), -1)
    out = np.stack([np.interp(times, sample_times, flat[:, j]) for j in range(flat.shape[1])], axis=1)
    out = out.reshape(len(times), nc, 3)
    required = payload_mass * (acceleration + GRAVITY * E3)
    return out + ((required - out.sum(axis=1)) / nc)[:, None, :]


@dataclass
class DenseCheck:
    """Extremes over the dense samples and the violated bounds (empty when verified)."""

    samples: int
    max_speed: float
    max_accel: float
    min_tension: float
    max_tension: float
    min_vertical: float
    max_tilt_deg: float
    max_payload_tilt_deg: float
    min_clearance: float
    min_clearance_exact: bool
    fcl_checks: int
    violations: list[str] = field(default_factory=list)
    kinds: set[str] = field(default_factory=set)

    @property
    def ok(self) -> bool:
        """True when every bound held at every dense sample."""
        return not self.violations


def _clearance(volume: SystemVolume, times: Array, pos: Array, rot: Array, dirs: Array, lower: Array,
               need: float, budget: int) -> tuple[float, bool, int, tuple[float, float, str] | None]:
    """Best-first fcl sweep: (min distance or its certified lower bound, exact?, checks, first violation)."""
    order = np.argsort(lower)
    must = int(np.sum(lower < need))
    best, checked, violation = np.inf, 0, None
    while checked < len(order):
        nxt = lower[order[checked]]
        if checked >= must and (nxt >= best or (budget and checked >= must + budget)):
            break
        idx = order[checked:checked + _CHUNK]
        res = volume.check_trajectory(times[idx], pos[idx], rot[idx], dirs[idx], min_clearance=need)
        checked += len(idx)
        best = min(best, res.min_distance)
        if violation is None and not res.ok:
            violation = (float(res.first_violation_time), float(res.first_violation_distance),
                         str(res.first_violation_part))
    unchecked = lower[order[checked:]]
    bound = min(best, float(unchecked.min())) if len(unchecked) else best
    return float(bound), bool(len(unchecked) == 0 or unchecked.min() >= best), checked, violation


def dense_check(mission: Mission, volume: SystemVolume, poly: PiecewisePolynomial, sample_times: Array,
                forces: Array, attitude_at, times: Array, fcl_max_checks: int) -> DenseCheck:
    """Check speed, acceleration, tension, tilt, payload tilt and fcl clearance at `times`."""
    lim, system = mission.limits, mission.system
    pos, vel, acc = (poly.evaluate(times, q) for q in range(3))
    f = interpolate_forces(sample_times, forces, times, acc, system.payload_mass)
    tension = np.linalg.norm(f, axis=2)
    tilt = np.degrees(np.arccos(np.clip(f[..., 2] / np.maximum(tension, 1e-12), -1.0, 1.0)))
    att: AttitudeReference = attitude_at(times)
    ptilt = np.degrees(payload_tilt(att))
    speed, accel = np.linalg.norm(vel, axis=1), np.linalg.norm(acc, axis=1)
    need = lim.clearance_margin
    r_sys = system_radius(system, np.deg2rad(lim.tilt_max_deg), np.deg2rad(lim.payload_tilt_max_deg))
    lower = mission.world.clearance(pos) - r_sys
    dirs = f / np.maximum(tension, 1e-12)[..., None]
    clear, exact, checks, hit = _clearance(volume, times, pos, att.rotations, dirs, lower, need, fcl_max_checks)
    chk = DenseCheck(samples=len(times), max_speed=float(speed.max()), max_accel=float(accel.max()),
                     min_tension=float(tension.min()), max_tension=float(tension.max()),
                     min_vertical=float(f[..., 2].min()), max_tilt_deg=float(tilt.max()),
                     max_payload_tilt_deg=float(ptilt.max()), min_clearance=clear, min_clearance_exact=exact,
                     fcl_checks=checks)

    def bound(kind: str, values: Array, limit: float, upper: bool, unit: str, what: str) -> None:
        bad = values > limit + _TOL if upper else values < limit - _TOL
        if np.any(bad):
            k = int(np.argmax(values) if upper else np.argmin(values))
            chk.violations.append(f"{what} {values.flat[k]:.4g} {unit} {'exceeds' if upper else 'is below'} "
                                  f"{limit:.4g} {unit} at t = {times[np.unravel_index(k, values.shape)[0]]:.2f} s")
            chk.kinds.add(kind)

    bound("speed", speed, lim.v_max, True, "m/s", "speed")
    bound("accel", accel, lim.a_max, True, "m/s^2", "acceleration")
    bound("tension", tension, lim.tension_max, True, "N", "cable tension")
    bound("tension", f[..., 2], lim.tension_min, False, "N", "vertical cable force")
    bound("tilt", tilt, lim.tilt_max_deg, True, "deg", "cable tilt")
    bound("payload_tilt", ptilt, lim.payload_tilt_max_deg, True, "deg", "payload tilt")
    if hit is not None:
        chk.violations.append(f"system clearance {hit[1]:.3f} m ({hit[2]}) is below {need:.3f} m at t = {hit[0]:.2f} s")
        chk.kinds.add("clearance")
    return chk
