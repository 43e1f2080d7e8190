"""Stage II plots (PNG, matplotlib Agg): kinematics, tensions and tilts against their bounds, the tube views."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402

from cable_lift_common.mission import Mission  # noqa: E402
from cable_lift_common.plot_text import literal  # noqa: E402

if TYPE_CHECKING:
    from .pipeline import Stage2Result


def _bound(ax: plt.Axes, value: float, label: str, color: str = "red") -> None:
    ax.axhline(value, color=color, linestyle="--", linewidth=1.0, label=label)


def _kinematics(mission: Mission, res: "Stage2Result", path: Path) -> None:
    s = res.reference.samples
    t = s["t"]
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for k, name in enumerate("xyz"):
        axes[0].plot(t, s["position"][:, k], label=name)
    axes[0].set_ylabel("position, m")
    axes[1].plot(t, np.linalg.norm(s["velocity"], axis=1), label="|v|")
    _bound(axes[1], mission.limits.v_max, "v_max")
    axes[1].set_ylabel("speed, m/s")
    axes[2].plot(t, np.linalg.norm(s["acceleration"], axis=1), label="|a|")
    _bound(axes[2], mission.limits.a_max, "a_max")
    axes[2].set_ylabel("acceleration, m/s^2")
    axes[2].set_xlabel("t, s")
    for ax in axes:
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(f"{literal(mission.name)}: payload kinematics")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _forces(mission: Mission, res: "Stage2Result", tension_path: Path, tilt_path: Path) -> None:
    s = res.reference.samples
    t, f = s["t"], s["cable_forces"]
    mag = np.linalg.norm(f, axis=2)
    tilt = np.degrees(np.arccos(np.clip(f[..., 2] / mag, -1.0, 1.0)))
    for data, bounds, ylabel, path in (
            (mag, (("T_u", mission.limits.tension_max, "red"),
                   ("T_l (bounds the vertical part e3'F_i)", mission.limits.tension_min, "darkorange")),
             "tension |F_i|, N", tension_path),
            (tilt, (("alpha_u", mission.limits.tilt_max_deg, "red"),), "cable tilt from e3, deg", tilt_path)):
        fig, ax = plt.subplots(figsize=(9, 4))
        for i in range(data.shape[1]):
            ax.plot(t, data[:, i], label=f"cable {i + 1}")
        for label, value, color in bounds:
            _bound(ax, value, label, color)
        ax.set_xlabel("t, s")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
        ax.set_title(f"{literal(mission.name)}: planned cable forces")
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)


def _tube(mission: Mission, res: "Stage2Result", path: Path) -> None:
    pos = res.reference.samples["position"]
    world = mission.world
    fig, axes = plt.subplots(1, 2, figsize=(14, 6))
    for ax, (i, j), title in ((axes[0], (0, 1), "top view (x, y)"), (axes[1], (0, 2), "side view (x, z)")):
        for c, h in zip(world.centers, world.half_sizes):
            ax.add_patch(Rectangle((c[i] - h[i], c[j] - h[j]), 2 * h[i], 2 * h[j], color="0.6", alpha=0.5))
        for w, r in zip(res.waypoints, res.radii):
            ax.add_patch(Circle((w[i], w[j]), r, fill=False, color="tab:green", alpha=0.35, linewidth=0.8))
            ax.add_patch(Circle((w[i], w[j]), r - mission.r_min, fill=False, color="tab:green", alpha=0.8,
                                linewidth=0.8, linestyle=":"))
        ax.plot(res.waypoints[:, i], res.waypoints[:, j], "g.--", linewidth=0.8, label="Stage I path")
        ax.plot(res.knots[:, i], res.knots[:, j], "ko", markersize=4, label="knots")
        ax.plot(pos[:, i], pos[:, j], "b-", linewidth=1.5, label="Stage II trajectory")
        ax.set_xlim(world.lower[i], world.upper[i])
        ax.set_ylim(world.lower[j], world.upper[j])
        ax.set_aspect("equal")
        ax.set_xlabel("xyz"[i] + ", m")
        ax.set_ylabel("xyz"[j] + ", m")
        ax.set_title(title + "; tube spheres (solid) and r - r_min (dotted)")
        ax.legend(loc="upper left", fontsize=8)
    fig.suptitle(f"{literal(mission.name)}: trajectory in the tube (boxes projected, grey)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_plots(mission: Mission, res: "Stage2Result", out_dir: Path) -> dict[str, str]:
    """Write the four PNGs into out_dir; returns {name: path}."""
    out_dir.mkdir(parents=True, exist_ok=True)
    files = {k: out_dir / f"stage2_{k}.png" for k in ("kinematics", "tension", "tilt", "tube")}
    _kinematics(mission, res, files["kinematics"])
    _forces(mission, res, files["tension"], files["tilt"])
    _tube(mission, res, files["tube"])
    return {f"plot_{k}": str(v) for k, v in files.items()}
