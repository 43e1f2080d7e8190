"""Top views of a Stage I result (obstacles, tree, path, tube circles), like the paper's Fig. 2."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.collections import LineCollection, PatchCollection  # noqa: E402
from matplotlib.patches import Circle, Polygon  # noqa: E402

from cable_lift_common.plot_text import literal  # noqa: E402
from cable_lift_common.so3 import Array  # noqa: E402
from cable_lift_common.world import World  # noqa: E402

from .result import TreeSnapshot  # noqa: E402


def draw_top_view(ax: Axes, world: World, tree: TreeSnapshot, waypoints: Array, radii: Array,
                  start: Array, goal: Array, title: str) -> None:
    """Draw obstacles (footprints), the tree edges, the path and its tube circles on one axes."""
    corners = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], dtype=float)
    polys = [Polygon((c + (r @ (corners * h).T).T)[:, :2], closed=True)
             for c, h, r in zip(world.centers, world.half_sizes, world.rotations)]
    ax.add_collection(PatchCollection(polys, facecolor="0.55", edgecolor="0.35", alpha=0.45, linewidth=0.5))
    e = tree.edges()
    if len(e):
        segs = np.stack([tree.positions[e[:, 0], :2], tree.positions[e[:, 1], :2]], axis=1)
        ax.add_collection(LineCollection(segs, colors="tab:green", linewidths=0.4, alpha=0.6))
    if len(waypoints):
        ax.add_collection(PatchCollection([Circle(p[:2], r) for p, r in zip(waypoints, radii)],
                                          facecolor="none", edgecolor="tab:blue", linewidth=0.6, alpha=0.8))
        ax.plot(waypoints[:, 0], waypoints[:, 1], color="tab:red", linewidth=2.2)
    ax.plot(*start[:2], "o", color="k", markersize=6)
    ax.plot(*goal[:2], "*", color="tab:red", markersize=12)
    ax.set_xlim(world.lower[0], world.upper[0])
    ax.set_ylim(world.lower[1], world.upper[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(literal(title), fontsize=9)


def save_top_view(path: str | Path, world: World, tree: TreeSnapshot, waypoints: Array, radii: Array,
                  start: Array, goal: Array, title: str) -> Path:
    """One top view as a PNG."""
    fig, ax = plt.subplots(figsize=(7, 7))
    draw_top_view(ax, world, tree, waypoints, radii, start, goal, title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
