"""PNG plots of a flown closed loop, after the paper's Figs. 4 to 8 (matplotlib, Agg)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..mission import Mission  # noqa: E402
from ..so3 import Array  # noqa: E402
from .log import FlightLog  # noqa: E402
from .metrics import cable_config_errors, swing_angles_rad, uav_config_errors  # noqa: E402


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


def _box_outline(center: Array, half: Array, rot: Array, axes: tuple[int, int]) -> Array:
    """(4, 2) outline of a box projected on two world axes (exact for boxes rotated about the third)."""
    signs = np.array([[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1], [-1, -1, 1], [1, -1, 1], [1, 1, 1],
                      [-1, 1, 1]], dtype=float)
    pts = (center + (signs * half) @ rot.T)[:, list(axes)]
    hull = pts[np.argsort(np.arctan2(*(pts - pts.mean(axis=0)).T[::-1]))]
    return hull


def _views(mission: Mission, log: FlightLog, path: Path) -> Path:
    """Top and side views of reference, payload and UAV paths among the obstacles (cf. paper Fig. 5)."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.5))
    pts = np.concatenate([log.position, log.uav_positions.reshape(-1, 3)])
    lo, hi = pts.min(axis=0) - 4.0, pts.max(axis=0) + 4.0
    w = mission.world
    near = np.all((w.centers + w.half_sizes.max(axis=1)[:, None] >= lo) & (w.centers - w.half_sizes.max(axis=1)[:, None]
                                                                            <= hi), axis=1)
    for ax, (a, b), title in ((axes[0], (0, 1), "top view"), (axes[1], (0, 2), "side view")):
        for k in np.nonzero(near)[0]:
            outline = _box_outline(w.centers[k], w.half_sizes[k], w.rotations[k], (a, b))
            ax.fill(outline[:, 0], outline[:, 1], color="0.75", ec="0.5", lw=0.5)
        ax.plot(log.ref_position[:, a], log.ref_position[:, b], "k--", lw=1, label="reference")
        ax.plot(log.position[:, a], log.position[:, b], "C0", lw=1.5, label="payload")
        for i in range(log.uav_positions.shape[1]):
            ax.plot(log.uav_positions[:, i, a], log.uav_positions[:, i, b], f"C{i + 1}", lw=0.8, label=f"UAV {i + 1}")
        ax.set_xlim(lo[a], hi[a])
        ax.set_ylim(lo[b], hi[b])
        ax.set_aspect("equal")
        ax.set_xlabel("xyz"[a] + " (m)")
        ax.set_ylabel("xyz"[b] + " (m)")
        ax.set_title(title)
    axes[0].legend(fontsize=8)
    fig.suptitle("Spatial trajectories (cf. paper Fig. 5)")
    return _save(fig, path)


def write_plots(mission: Mission, log: FlightLog, out_dir: str | Path) -> list[Path]:
    """Write the six figures into out_dir; return their paths."""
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
        a2.plot(t, log.tensions[:, i], f"C{i}", label=f"cable {i + 1}")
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
    paths.append(_views(mission, log, out / "trajectory_views.png"))
    return paths
