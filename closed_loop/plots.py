"""PNG plots of a flown closed loop, after the paper's Figs. 4 to 8 (matplotlib, Agg)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cable_lift_common.mission import Mission  # noqa: E402
from cable_lift_common.so3 import Array  # noqa: E402

from .metrics import cable_config_errors, swing_angles_rad, uav_config_errors  # noqa: E402
from .runner import FlightLog  # noqa: E402


def euler_zyx_deg(r: Array) -> Array:
    """(K, 3) roll, pitch, yaw in degrees (Z-Y-X convention) of rotations (K, 3, 3)."""
    roll = np.arctan2(r[:, 2, 1], r[:, 2, 2])
    pitch = -np.arcsin(np.clip(r[:, 2, 0], -1.0, 1.0))
    yaw = np.arctan2(r[:, 1, 0], r[:, 0, 0])
    return np.degrees(np.stack([roll, pitch, yaw], axis=1))


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_plots(mission: Mission, log: FlightLog, out_dir: str | Path) -> list[Path]:
    """Write the five figures into out_dir; return their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t, n, paths = log.t, log.cable_directions.shape[1], []
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for k, (ax, name) in enumerate(zip(axes, "xyz")):
        ax.plot(t, log.ref_position[:, k], "k--", label="reference")
        ax.plot(t, log.position[:, k], "C0", label="payload")
        ax.set_ylabel(f"{name} (m)")
    axes[0].legend()
    axes[-1].set_xlabel("t (s)")
    fig.suptitle("Payload position tracking (cf. paper Fig. 4a)")
    paths.append(_save(fig, out / "payload_position.png"))
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    eul, eul_ref = euler_zyx_deg(log.rotation), euler_zyx_deg(log.ref_rotation)
    for k, (ax, name) in enumerate(zip(axes, ("roll phi", "pitch theta", "yaw psi"))):
        ax.plot(t, eul_ref[:, k], "k--", label="reference")
        ax.plot(t, eul[:, k], "C1", label="payload")
        ax.set_ylabel(f"{name} (deg)")
    axes[0].legend()
    axes[-1].set_xlabel("t (s)")
    fig.suptitle("Payload attitude tracking (cf. paper Fig. 4b)")
    paths.append(_save(fig, out / "payload_attitude.png"))
    floor = 1e-12
    for name, data, title in (("cable_config_errors.png", cable_config_errors(log), "Cable-direction error 1 - q_d.q"),
                              ("uav_config_errors.png", uav_config_errors(log), "UAV attitude error tr(I - R_d^T R)/2")):
        fig, axes = plt.subplots(n, 1, figsize=(8, 2.2 * n), sharex=True)
        for i, ax in enumerate(np.atleast_1d(axes)):
            ax.semilogy(t, np.maximum(data[:, i], floor), f"C{i}")
            ax.set_ylabel(f"{i + 1}")
        np.atleast_1d(axes)[-1].set_xlabel("t (s)")
        fig.suptitle(f"{title} (cf. paper Fig. 7)")
        paths.append(_save(fig, out / name))
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    swing = np.degrees(swing_angles_rad(log.cable_directions))
    lim = mission.limits
    for i in range(n):
        a1.plot(t, swing[:, i], f"C{i}", label=f"cable {i + 1}")
        a2.plot(t[1:], log.tensions[1:, i], f"C{i}", label=f"cable {i + 1}")
    a1.axhline(lim.tilt_max_deg, color="r", ls=":", label="alpha_u")
    a2.axhline(lim.tension_min, color="r", ls=":", label="T_l, T_u")
    a2.axhline(lim.tension_max, color="r", ls=":")
    a1.set_ylabel("swing (deg)")
    a2.set_ylabel("tension (N)")
    a2.set_xlabel("t (s)")
    a1.legend(fontsize=8)
    a2.legend(fontsize=8)
    fig.suptitle("Cable swing angles and tensions (cf. paper Fig. 8)")
    paths.append(_save(fig, out / "swing_tension.png"))
    return paths
