"""Tracking metrics of a flown closed loop (the `--json` keys of `ground-station simulate`)."""

from __future__ import annotations

from dataclasses import fields, replace
from typing import Any

import numpy as np

from ..mission import Mission
from ..so3 import Array, rotation_error_angle
from ..system_volume import SystemVolume, TrajectoryCheck
from .log import FlightLog

#: the flown system volume is checked at this spacing (s): at v_max = 2 m/s the payload moves 0.1 m between checks
COLLISION_CHECK_PERIOD = 0.05


def attitude_errors_rad(r: Array, r_ref: Array) -> Array:
    """(K,) geodesic angle between R_0 and R_ref at each sample."""
    return np.array([rotation_error_angle(a, b) for a, b in zip(r_ref, r)])


def swing_angles_rad(cable_directions: Array) -> Array:
    """(K, n) angle between each cable and the vertical e3."""
    return np.arccos(np.clip(cable_directions[..., 2], -1.0, 1.0))


def cable_config_errors_of(q: Array, q_desired: Array) -> Array:
    """(K, n) Psi_q = 1 - q_d . q per cable (so3.config_error_s2, batched), from directions (K, n, 3) and their
    desired ones."""
    return 1.0 - np.einsum("kni,kni->kn", np.asarray(q_desired), np.asarray(q))


def uav_config_errors_of(r: Array, r_desired: Array) -> Array:
    """(K, n) Psi = tr(I - R_d^T R) / 2 per UAV (so3.config_error_so3, batched: the trace is the sum of the
    entrywise product), from attitudes (K, n, 3, 3) and their desired ones."""
    return 0.5 * (3.0 - np.einsum("knij,knij->kn", np.asarray(r_desired), np.asarray(r)))


def cable_config_errors(log: FlightLog) -> Array:
    """(K, n) Psi_q = 1 - q_d . q per cable of a flown log."""
    return cable_config_errors_of(log.cable_directions, log.cable_directions_desired)


def uav_config_errors(log: FlightLog) -> Array:
    """(K, n) Psi = tr(I - R_d^T R) / 2 per UAV of a flown log."""
    return uav_config_errors_of(log.uav_rotations, log.uav_rotations_desired)


def collision_report(mission: Mission, log: FlightLog) -> TrajectoryCheck:
    """The flown system volume checked against the obstacles (python-fcl), subsampled in time."""
    dt = float(log.t[1] - log.t[0]) if len(log.t) > 1 else 1.0
    step = max(1, int(round(COLLISION_CHECK_PERIOD / dt)))
    idx = np.unique(np.append(np.arange(0, len(log.t), step), len(log.t) - 1))
    vol = SystemVolume(mission.world, mission.system)
    return vol.check_trajectory(log.t[idx], log.position[idx], log.rotation[idx], log.cable_directions[idx],
                                log.uav_rotations[idx])


def collision_check(mission: Mission, log: FlightLog) -> tuple[bool, float]:
    """(collision_free, min distance) of the flown system volume (python-fcl), subsampled in time."""
    res = collision_report(mission, log)
    return bool(res.ok), float(res.min_distance)


def finite_samples(log: FlightLog) -> int:
    """How many leading samples have a finite state (payload, cables, UAVs, tensions): len(log.t) unless the
    simulation diverged."""
    k = len(log.t)
    flat = [np.asarray(a).reshape(k, -1) for a in (log.position, log.rotation, log.cable_directions,
                                                  log.uav_rotations, log.uav_positions, log.tensions)]
    bad = ~np.isfinite(np.concatenate(flat, axis=1)).all(axis=1)
    return int(np.argmax(bad)) if bad.any() else k


def finite_part(log: FlightLog) -> FlightLog:
    """The log up to its first non-finite sample (at least one sample), for figures and plots."""
    k = max(1, finite_samples(log))
    if k == len(log.t):
        return log
    per_sample = {f.name: getattr(log, f.name)[:k] for f in fields(log)
                  if isinstance(getattr(log, f.name), np.ndarray) and f.name not in ("min_tensions", "max_tensions")}
    return replace(log, **per_sample)


def _where(p: Array) -> str:
    return "[" + ", ".join(f"{x:.1f}" for x in p) + "] m"


def flight_failures(mission: Mission, log: FlightLog, collision: TrajectoryCheck | None = None) -> list[str]:
    """Why the flight failed, in time order of each kind (empty when it did not): it diverged (non-finite
    state), left the workspace (payload or any UAV outside mission.world's bounds), a cable went slack, or the
    system volume hit an obstacle (`collision`: collision_report of the finite part, computed when None)."""
    failed = []
    k = finite_samples(log)
    if k < len(log.t):
        failed.append(f"diverged (non-finite state) at t = {log.t[k]:.2f} s")
    if k == 0:
        return failed
    pts = np.concatenate([log.position[:k, None, :], log.uav_positions[:k]], axis=1)  # (k, n + 1, 3)
    lo, hi = mission.world.lower, mission.world.upper
    outside = ((pts < lo) | (pts > hi)).any(axis=2)  # (k, n + 1)
    if outside.any():
        i, body = np.argwhere(outside)[0]
        who = "the payload" if body == 0 else f"UAV {body - 1}"
        failed.append(f"left the workspace at t = {log.t[i]:.2f} s ({who} at {_where(pts[i, body])})")
    if log.slack_events > 0:
        failed.append(f"a cable went slack ({log.slack_events} slack events)")
    res = collision if collision is not None else collision_report(mission, finite_part(log))
    if not res.ok:
        failed.append(f"collided at t = {res.first_violation_time:.2f} s ({res.first_violation_part}, distance "
                      f"{res.first_violation_distance:.3f} m)")
    return failed


def tracking_metrics(mission: Mission, log: FlightLog) -> dict[str, Any]:
    """The JSON report: tracking figures (of the finite part of a diverged flight), why the flight failed
    (`tracking.failed`, empty when it did not), sim and wall time, real-time factor."""
    full, log = log, finite_part(log)
    e = np.linalg.norm(log.position - log.ref_position, axis=1)
    att = np.degrees(attitude_errors_rad(log.rotation, log.ref_rotation))
    collision = collision_report(mission, log) if finite_samples(log) > 0 else None
    failed = flight_failures(mission, full, collision)
    sim_time = float(log.t[-1] - log.t[0])
    return {
        "tracking": {
            "pos_rms_m": float(np.sqrt(np.mean(e**2))),
            "pos_max_m": float(e.max()),
            "att_rms_deg": float(np.sqrt(np.mean(att**2))),
            "att_max_deg": float(att.max()),
            "min_tension_n": float(log.min_tensions.min()),
            "max_tension_n": float(log.max_tensions.max()),
            "max_swing_deg": float(np.degrees(swing_angles_rad(log.cable_directions).max())),
            "slack_events": int(log.slack_events),
            "collision_free": None if collision is None else bool(collision.ok),
            "final_pos_err_m": float(e[-1]),
            "failed": failed,
        },
        "sim_time_s": sim_time,
        "wall_time_s": float(log.wall_time_s),
        "real_time_factor": sim_time / log.wall_time_s if log.wall_time_s > 0 else float("inf"),
    }


def fidelity_violations(mission: Mission, metrics: dict[str, Any]) -> list[str]:
    """The issue's fidelity bounds that these metrics break (empty when all hold)."""
    tr, lim = metrics["tracking"], mission.limits
    checks = [
        (tr["pos_rms_m"] <= 0.05, f"position RMS {tr['pos_rms_m']:.3f} m > 0.05 m"),
        (tr["pos_max_m"] <= 0.15, f"position max {tr['pos_max_m']:.3f} m > 0.15 m"),
        (tr["att_rms_deg"] <= 2.0, f"attitude RMS {tr['att_rms_deg']:.2f} deg > 2 deg"),
        (tr["min_tension_n"] >= lim.tension_min, f"min tension {tr['min_tension_n']:.2f} N < T_l"),
        (tr["max_tension_n"] <= lim.tension_max, f"max tension {tr['max_tension_n']:.2f} N > T_u"),
        (tr["max_swing_deg"] <= lim.tilt_max_deg + 2.0, f"swing {tr['max_swing_deg']:.1f} deg > alpha_u + 2"),
        (tr["slack_events"] == 0, f"{tr['slack_events']} slack events"),
        (tr["collision_free"], "collision"),
        (tr["final_pos_err_m"] < 0.1, f"final error {tr['final_pos_err_m']:.3f} m >= 0.1 m"),
    ]
    return [msg for ok, msg in checks if not ok]
