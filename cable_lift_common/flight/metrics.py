"""Tracking metrics of a flown closed loop (the `--json` keys of `ground-station simulate`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..mission import Mission
from ..so3 import Array, rotation_error_angle
from ..system_volume import SystemVolume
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


def collision_check(mission: Mission, log: FlightLog) -> tuple[bool, float]:
    """(collision_free, min distance) of the flown system volume (python-fcl), subsampled in time."""
    dt = float(log.t[1] - log.t[0]) if len(log.t) > 1 else 1.0
    step = max(1, int(round(COLLISION_CHECK_PERIOD / dt)))
    idx = np.unique(np.append(np.arange(0, len(log.t), step), len(log.t) - 1))
    vol = SystemVolume(mission.world, mission.system)
    res = vol.check_trajectory(log.t[idx], log.position[idx], log.rotation[idx], log.cable_directions[idx],
                               log.uav_rotations[idx])
    return bool(res.ok), float(res.min_distance)


def tracking_metrics(mission: Mission, log: FlightLog) -> dict[str, Any]:
    """The JSON report: tracking figures, sim and wall time, real-time factor."""
    e = np.linalg.norm(log.position - log.ref_position, axis=1)
    att = np.degrees(attitude_errors_rad(log.rotation, log.ref_rotation))
    free, _ = collision_check(mission, log)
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
            "collision_free": free,
            "final_pos_err_m": float(e[-1]),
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
