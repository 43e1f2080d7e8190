"""Stage II benchmark: `python -m ground_station.smoothing.bench [--reps N] [--json PATH]`.

Prints (1) the paper mission on the committed fixture path: median compile, solve, dense check and
their sum (the goal: <= 0.3 s), plus the whole smooth_path call; (2) growth with S = 5, 10, 20, 40
segments on a zigzag in an obstacle-free world (waypoint merging off, so S is exact), with the
closed-form unconstrained solve (the floor) measured in the same run and the ratio to it.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from cable_lift_common.mission import Mission, load_mission

from .closed_form import min_derivative_trajectory
from .pipeline import smooth_path

REPO = Path(__file__).resolve().parents[2]


def _stage2_times(mission: Mission, waypoints: np.ndarray, radii: np.ndarray, reps: int) -> dict[str, float]:
    """Median compile, solve, dense-check, their sum and wall time of smooth_path over reps runs."""
    rows = []
    for _ in range(reps):
        t0 = time.perf_counter()
        res = smooth_path(mission, waypoints, radii)
        wall = time.perf_counter() - t0
        s = res.summary()
        rows.append((s["total_compile_time_s"], s["total_solve_time_s"], s["dense_check_time_s"], wall,
                     s["attempts"], s["segments"], s["samples"], s["iterations"]))
    cols = list(zip(*rows))
    med = [statistics.median(c) for c in cols]
    stage2 = statistics.median([a + b + c for a, b, c, *_ in rows])
    return {"compile_s": med[0], "solve_s": med[1], "dense_check_s": med[2], "stage2_s": stage2, "wall_s": med[3],
            "attempts": max(cols[4]), "segments": int(med[5]), "samples": int(med[6]), "iterations": int(med[7])}


def _closed_form_time(mission: Mission, waypoints: np.ndarray, reps: int) -> float:
    """Median time of the closed-form unconstrained solve through all waypoints (trapezoid durations)."""
    from .timing import trapezoid_durations

    p = mission.spec.smoother
    durations = trapezoid_durations(waypoints, mission.limits.v_max, mission.limits.a_max)
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        min_derivative_trajectory(waypoints, durations, p.poly_degree, p.derivative_order)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _zigzag_mission(segments: int, folder: Path) -> tuple[Mission, np.ndarray, np.ndarray]:
    """An obstacle-free world with a zigzag path of `segments` 4 m legs; merging off so S is exact."""
    x = 5.0 + 4.0 * np.arange(segments + 1)
    y = 10.0 + 1.5 * (-1.0) ** np.arange(segments + 1)
    waypoints = np.stack([x, y, np.full_like(x, 5.0)], axis=1)
    path = folder / f"zigzag_{segments}.toml"
    path.write_text(f'name = "zigzag_{segments}"\nstart = {waypoints[0].tolist()}\ngoal = {waypoints[-1].tolist()}\n'
                    f"[workspace]\nlower = [0.0, 0.0, 0.0]\nupper = [{x[-1] + 5.0}, 20.0, 10.0]\n"
                    "[smoother]\nmerge_waypoints = false\n")
    mission = load_mission(path)
    return mission, waypoints, mission.world.clearance(waypoints)


def run(reps: int) -> dict[str, Any]:
    """All figures as a dict."""
    mission = load_mission(REPO / "missions" / "paper_dense_cubes.toml")
    data = json.loads((REPO / "tests" / "data" / "paper_dense_cubes_path.json").read_text())
    w, r = np.array(data["waypoints"]), np.array(data["radii"])
    smooth_path(mission, w, r)  # warm-up: imports, cvxpy caches
    paper = _stage2_times(mission, w, r, reps)
    paper["tube_waypoints"] = len(w)
    exact = _with_smoother(mission, fcl_max_checks=0)
    paper_exact = _stage2_times(exact, w, r, reps)
    scaling = []
    with tempfile.TemporaryDirectory() as tmp:
        for s_count in (5, 10, 20, 40):
            m, zw, zr = _zigzag_mission(s_count, Path(tmp))
            row = _stage2_times(m, zw, zr, reps)
            row["closed_form_s"] = _closed_form_time(m, zw, 50)
            row["ratio"] = row["stage2_s"] / row["closed_form_s"]
            scaling.append(row)
    return {"machine": f"{platform.processor() or platform.machine()}, Python {platform.python_version()}",
            "reps": reps, "paper": paper, "paper_exact_clearance": paper_exact, "scaling": scaling}


def _with_smoother(mission: Mission, **changes: Any) -> Mission:
    """The mission with some [smoother] fields changed."""
    spec = replace(mission.spec, smoother=replace(mission.spec.smoother, **changes))
    return replace(mission, spec=spec)


def main() -> None:
    """Run and print the tables."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=7, help="repetitions per figure (median reported)")
    ap.add_argument("--json", help="also write the figures as JSON")
    args = ap.parse_args()
    out = run(args.reps)
    con = Console(width=150)
    t = Table(title=f"Stage II, paper mission (fixture path, {out['paper']['tube_waypoints']} tube waypoints), "
                    f"median of {args.reps}")
    for c in ("fcl search", "segments", "samples", "iterations", "attempts", "compile ms", "solve ms",
              "dense check ms", "Stage II ms", "smooth_path ms"):
        t.add_column(c, justify="right")
    for label, p in (("budget 100 (default)", out["paper"]), ("exact minimum", out["paper_exact_clearance"])):
        t.add_row(label, str(p["segments"]), str(p["samples"]), str(p["iterations"]), str(p["attempts"]),
                  f"{p['compile_s'] * 1e3:.0f}", f"{p['solve_s'] * 1e3:.0f}", f"{p['dense_check_s'] * 1e3:.0f}",
                  f"{p['stage2_s'] * 1e3:.0f}", f"{p['wall_s'] * 1e3:.0f}")
    con.print(t)
    t = Table(title="Growth with S (obstacle-free zigzag, 4 m legs)")
    for c in ("S", "samples", "iterations", "compile ms", "solve ms", "dense check ms", "Stage II ms",
              "closed form ms", "Stage II / closed form"):
        t.add_column(c, justify="right")
    for row in out["scaling"]:
        t.add_row(str(row["segments"]), str(row["samples"]), str(row["iterations"]), f"{row['compile_s'] * 1e3:.0f}",
                  f"{row['solve_s'] * 1e3:.0f}", f"{row['dense_check_s'] * 1e3:.0f}", f"{row['stage2_s'] * 1e3:.0f}",
                  f"{row['closed_form_s'] * 1e3:.2f}", f"{row['ratio']:.0f}")
    con.print(t)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
