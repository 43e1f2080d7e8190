"""Aggregating the study: per-planner statistics, the paper's penalized median, table.md, JSON, PNGs."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cable_lift_common.mission import Mission  # noqa: E402

from ..planning.plot import draw_top_view  # noqa: E402

REFERENCE = "RRTstar"  # the peer whose median T_first the goal names


def penalized_median(values: list[float | None]) -> float | None:
    """Median of m~_s: a failed run (None) counts 1.1 x the largest successful value (the paper's rule)."""
    ok = [v for v in values if v is not None]
    if not ok:
        return None
    penalty = 1.1 * max(ok)
    return float(np.median([penalty if v is None else v for v in values]))


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def _median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


def summarize(runs: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per planner: success rate, T_first, path length, turning, effective sampling ratio, clearance queries."""
    out: dict[str, dict[str, Any]] = {}
    for name in dict.fromkeys(r["planner"] for r in runs):
        rs = [r for r in runs if r["planner"] == name]
        ok = [r for r in rs if r["success"]]
        esr = [r["effective_sampling_ratio"] for r in rs if r["effective_sampling_ratio"] is not None]
        checks = [r["collision_checks"] for r in rs]
        out[name] = {
            "runs": len(rs),
            "success_rate": len(ok) / len(rs),
            "t_first_median_s": _median([r["t_first_s"] for r in ok]),
            "t_first_mean_s": _mean([r["t_first_s"] for r in ok]),
            "setup_median_s": _median([r["setup_s"] for r in rs if r.get("setup_s") is not None]),
            "t_first_penalized_median_s": penalized_median([r["t_first_s"] if r["success"] else None for r in rs]),
            "effective_sampling_ratio": _mean(esr),
            "path_length_m_mean": _mean([r["path_length_m"] for r in ok]),
            "path_length_m_penalized_median": penalized_median(
                [r["path_length_m"] if r["success"] else None for r in rs]),
            "turning_angle_sum_mean": _mean([r["turning_angle_sum_rad"] for r in ok]),
            "turning_angle_sum_penalized_median": penalized_median(
                [r["turning_angle_sum_rad"] if r["success"] else None for r in rs]),
            "collision_checks_median": _median(checks),
            "collision_checks_mean": _mean(checks),
            "iterations_per_s_median": _median([r["iterations_per_s"] for r in rs if r.get("iterations_per_s")]),
        }
    reference = out.get(REFERENCE, {}).get("t_first_median_s")
    for stats in out.values():  # the goal compares medians measured in the same run
        mine = stats["t_first_median_s"]
        stats[f"t_first_median_vs_{REFERENCE}"] = mine / reference if mine is not None and reference else None
    return out


def _fmt(v: Any, digits: int = 2) -> str:
    if v is None:
        return "n/a"
    return f"{v:.{digits}f}" if isinstance(v, float) else str(v)


def markdown_table(summary: dict[str, dict[str, Any]], straight: float) -> str:
    """The study's table in markdown (one row per planner)."""
    head = ("| planner | success | eff. sampling ratio | T_first median (s) | T_first mean (s) | setup median (ms) "
            "| path length mean (m) "
            "| path length pen. median (m) | path / straight line | turning mean (rad) | turning pen. median (rad) "
            "| collision checks median | it/s median |")
    rows = [head, "|" + "---|" * 13]
    for name, s in summary.items():
        ratio = s["path_length_m_mean"] / straight if s["path_length_m_mean"] is not None else None
        rows.append(f"| {name} | {100 * s['success_rate']:.0f} % | {_fmt(s['effective_sampling_ratio'], 3)} "
                    f"| {_fmt(s['t_first_median_s'], 3)} | {_fmt(s['t_first_mean_s'], 3)} "
                    f"| {_fmt(None if s['setup_median_s'] is None else 1e3 * s['setup_median_s'], 2)} "
                    f"| {_fmt(s['path_length_m_mean'])} | {_fmt(s['path_length_m_penalized_median'])} "
                    f"| {_fmt(ratio, 3)} | {_fmt(s['turning_angle_sum_mean'])} "
                    f"| {_fmt(s['turning_angle_sum_penalized_median'])} | {_fmt(s['collision_checks_median'], 0)} "
                    f"| {_fmt(s['iterations_per_s_median'], 0)} |")
    ratios = [f"{name} {s[f't_first_median_vs_{REFERENCE}']:.2f} x" for name, s in summary.items()
              if s.get(f"t_first_median_vs_{REFERENCE}") is not None and name != REFERENCE]
    if ratios:
        rows += ["", f"Median T_first relative to {REFERENCE}'s in this run: " + ", ".join(ratios) + "."]
    return "\n".join(rows) + "\n"


def save_box_plots(runs: list[dict[str, Any]], path: Path) -> Path:
    """Box plots of T_first, path length and turning-angle sum over the successful runs of each planner."""
    names = list(dict.fromkeys(r["planner"] for r in runs))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    for ax, key, label in zip(axes, ("t_first_s", "path_length_m", "turning_angle_sum_rad"),
                              ("T_first (s)", "path length (m)", "turning-angle sum (rad)")):
        data = [[r[key] for r in runs if r["planner"] == n and r["success"]] for n in names]
        ax.boxplot([d if d else [np.nan] for d in data], tick_labels=names)
        ax.set_ylabel(label)
        ax.tick_params(axis="x", rotation=35)
        if key == "t_first_s":
            ax.set_yscale("log")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def representative(runs: list[dict[str, Any]], name: str) -> dict[str, Any] | None:
    """The successful run of `name` nearest the medians of path length and turning (normalized)."""
    ok = [r for r in runs if r["planner"] == name and r["success"] and "tree" in r]
    if not ok:
        return None
    length = np.array([r["path_length_m"] for r in ok])
    turn = np.array([r["turning_angle_sum_rad"] for r in ok])
    score = np.abs(length - np.median(length)) / (length.std() + 1e-9) + \
        np.abs(turn - np.median(turn)) / (turn.std() + 1e-9)
    return ok[int(np.argmin(score))]


def save_top_views(runs: list[dict[str, Any]], mission: Mission, names: list[str], path: Path) -> Path:
    """One representative top view per variant side by side, like the paper's Fig. 2."""
    fig, axes = plt.subplots(1, len(names), figsize=(6 * len(names), 6), squeeze=False)
    for ax, name in zip(axes[0], names):
        r = representative(runs, name)
        if r is None:
            ax.set_title(f"{name}: no success")
            continue
        draw_top_view(ax, mission.world, r["tree"], r["waypoints"], r["radii"], mission.start, mission.goal,
                      f"{name}, seed {r['seed']}: {r['path_length_m']:.1f} m, turning "
                      f"{r['turning_angle_sum_rad']:.1f} rad")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def runs_json(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The runs without arrays (trees, waypoints), for the JSON file."""
    return [{k: v for k, v in r.items() if k not in ("tree", "waypoints", "radii")} for r in runs]
