"""Stage II benchmark: `python -m ground_station.smoothing.bench [--reps N] [--seeds N] [--json PATH]`.

Prints (1) the paper mission on the committed fixture path: median compile, solve, dense check and
their sum (the goal: <= 0.3 s), plus the whole smooth_path call; (2) growth with S = 5, 10, 20, 40
segments on a zigzag in an obstacle-free world (waypoint merging off, so S is exact), with the
closed-form unconstrained solve (the floor) measured in the same run and the ratio to it; (3) the
whole plan (Stage I, shortcut, Stage II) of the paper mission for seeds 0..N-1 in this warm
process, and a 52 m free line: duration against the rest-to-rest bound L / v_max + v_max / a_max
of the path, attempts, pinned knots and stops, Stage II and whole-plan times (issue 14's goals).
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

from cable_lift_common.errors import NoSolutionError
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
    """An obstacle-free world with a zigzag path of `segments` 4 m legs; merging and cutting off so S is exact."""
    x = 5.0 + 4.0 * np.arange(segments + 1)
    y = 10.0 + 1.5 * (-1.0) ** np.arange(segments + 1)
    waypoints = np.stack([x, y, np.full_like(x, 5.0)], axis=1)
    path = folder / f"zigzag_{segments}.toml"
    path.write_text(f'name = "zigzag_{segments}"\nstart = {waypoints[0].tolist()}\ngoal = {waypoints[-1].tolist()}\n'
                    f"[workspace]\nlower = [0.0, 0.0, 0.0]\nupper = [{x[-1] + 5.0}, 20.0, 10.0]\n"
                    "[smoother]\nmerge_waypoints = false\nmax_segment_length = 1000.0\n")
    mission = load_mission(path)
    return mission, waypoints, mission.world.clearance(waypoints)


def _duration_ratio(mission: Mission, waypoints: np.ndarray, duration: float) -> float:
    """Duration over the rest-to-rest bound L / v_max + v_max / a_max of the path."""
    lim = mission.limits
    length = float(np.linalg.norm(np.diff(waypoints, axis=0), axis=1).sum())
    return duration / (length / lim.v_max + lim.v_max / lim.a_max)


def _pipeline_row(mission: Mission, res: Any, plan_s: float) -> dict[str, Any]:
    """One trajectory's figures for the seed table."""
    s = res.summary()
    return {"ratio": _duration_ratio(mission, res.waypoints, res.poly.duration), "duration_s": res.poly.duration,
            "attempts": s["attempts"], "pinned": len(res.pinned_knots) - 2,
            "stops": sum(f == 0.0 for f in res.pinned_knots.values()) - 2, "segments": s["segments"],
            "stage2_s": s["total_compile_time_s"] + s["total_solve_time_s"] + s["dense_check_time_s"],
            "plan_s": plan_s, "max_speed_mps": s["max_speed_mps"]}


def _whole_plan(mission: Mission, seed: int | None = None) -> dict[str, Any]:
    """Stage I + shortcut + Stage II of one mission, timed (the planner compiled already)."""
    from ground_station.planning import plan_path
    from ground_station.planning.shortcut import shortcut_result

    params = mission.spec.planner
    t0 = time.perf_counter()
    result = shortcut_result(plan_path(mission, params, seed=seed), mission.world, mission.r_min, params)
    res = smooth_path(mission, result.waypoints, result.radii)
    return _pipeline_row(mission, res, time.perf_counter() - t0)


def seed_sweep(seeds: int) -> list[dict[str, Any]]:
    """The whole plan of the paper mission for planner seeds 0..seeds-1, in a warm process."""
    from ground_station.planning import warm_up

    warm_up()
    mission = load_mission(REPO / "missions" / "paper_dense_cubes.toml")
    return [_whole_plan(mission, seed) | {"seed": seed} for seed in range(seeds)]


def other_worlds(forests: int, folder: Path) -> list[dict[str, Any]]:
    """The whole plan of every shipped mission, and of the paper mission with forest seeds 1..forests."""
    shipped = sorted((REPO / "missions").glob("*.toml"))
    rows = [_whole_plan(load_mission(path)) | {"world": path.stem} for path in shipped]
    text = (REPO / "missions" / "paper_dense_cubes.toml").read_text()
    if "seed = 11\n" not in text:
        raise RuntimeError("missions/paper_dense_cubes.toml no longer has its forest's 'seed = 11' line")
    for forest in range(1, forests + 1):
        path = folder / f"paper_forest_{forest}.toml"
        path.write_text(text.replace("seed = 11\n", f"seed = {forest}\n", 1))
        mission = load_mission(path)
        try:
            row = _whole_plan(mission)
        except NoSolutionError as exc:  # Stage I: a forest can seal the goal off; Stage II failing would show here
            row = {"failed": str(exc).split(":")[0]}
        rows.append(row | {"world": f"paper forest seed {forest}"})
    return rows


def free_line(folder: Path) -> dict[str, Any]:
    """Stage II on a 52 m obstacle-free straight line (issue 14's case)."""
    path = folder / "line.toml"
    path.write_text('name = "line"\nstart = [4.0, 10.0, 5.0]\ngoal = [56.0, 10.0, 5.0]\n[workspace]\n'
                    'lower = [0.0, 0.0, 0.0]\nupper = [60.0, 20.0, 10.0]\n')
    mission = load_mission(path)
    ends = np.array([mission.start, mission.goal])
    t0 = time.perf_counter()
    res = smooth_path(mission, ends, mission.world.clearance(ends))
    return _pipeline_row(mission, res, time.perf_counter() - t0)


def run(reps: int, seeds: int = 20, forests: int = 10) -> dict[str, Any]:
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
        line = free_line(Path(tmp))
        sweep = seed_sweep(seeds)
        worlds = other_worlds(forests, Path(tmp))
    return {"machine": f"{platform.processor() or platform.machine()}, Python {platform.python_version()}",
            "reps": reps, "paper": paper, "paper_exact_clearance": paper_exact, "scaling": scaling,
            "seeds": sweep, "free_line": line, "worlds": worlds}


def _spread(values: list[float], fmt: str) -> str:
    """median (min .. max)."""
    return f"{statistics.median(values):{fmt}} ({min(values):{fmt}} .. {max(values):{fmt}})"


def _with_smoother(mission: Mission, **changes: Any) -> Mission:
    """The mission with some [smoother] fields changed."""
    spec = replace(mission.spec, smoother=replace(mission.spec.smoother, **changes))
    return replace(mission, spec=spec)


def main() -> None:
    """Run and print the tables."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=7, help="repetitions per figure (median reported)")
    ap.add_argument("--seeds", type=int, default=20, help="paper-mission plans in the seed table (seeds 0..N-1)")
    ap.add_argument("--forests", type=int, default=10, help="paper missions with forest seeds 1..N in the world table")
    ap.add_argument("--json", help="also write the figures as JSON")
    args = ap.parse_args()
    out = run(args.reps, args.seeds, args.forests)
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
    rows = out["seeds"]
    t = Table(title=f"Whole plan of the paper mission, seeds 0..{args.seeds - 1} (warm process): median (min .. max)")
    for c in ("what", "figure"):
        t.add_column(c)
    t.add_row("duration / (L / v_max + v_max / a_max)", _spread([r["ratio"] for r in rows], ".2f")
              + f"; at most 1.6 on {sum(r['ratio'] <= 1.6 for r in rows)} of {len(rows)}")
    t.add_row("attempts", f"1 on {sum(r['attempts'] == 1 for r in rows)} of {len(rows)}, at most "
              f"{max(r['attempts'] for r in rows)}")
    t.add_row("pinned interior knots (of them stops)", _spread([r["pinned"] for r in rows], "g")
              + f"; stops on {sum(r['stops'] > 0 for r in rows)} of {len(rows)}")
    t.add_row("segments", _spread([r["segments"] for r in rows], "g"))
    t.add_row("Stage II (compile + solve + dense check), s", _spread([r["stage2_s"] for r in rows], ".3f"))
    t.add_row("whole plan (Stage I + shortcut + Stage II), s", _spread([r["plan_s"] for r in rows], ".3f"))
    line = out["free_line"]
    t.add_row("52 m free line", f"{line['duration_s']:.1f} s = {line['ratio']:.2f} x the bound, peak "
              f"{line['max_speed_mps']:.2f} m/s, {line['attempts']} attempt(s)")
    con.print(t)
    t = Table(title="Whole plan of other worlds (their own planner seed)")
    for c in ("world", "duration / bound", "attempts", "pinned (stops)", "segments", "Stage II ms", "plan ms"):
        t.add_column(c, justify="right")
    for row in out["worlds"]:
        if "failed" in row:
            t.add_row(row["world"], row["failed"], "", "", "", "", "")
            continue
        t.add_row(row["world"], f"{row['ratio']:.2f}", str(row["attempts"]), f"{row['pinned']} ({row['stops']})",
                  str(row["segments"]), f"{row['stage2_s'] * 1e3:.0f}", f"{row['plan_s'] * 1e3:.0f}")
    con.print(t)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
