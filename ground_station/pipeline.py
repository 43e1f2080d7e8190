"""The mission pipeline the commands share: Stage I, Stage II and the closed-loop flight.

Each step writes its files into the run directory and prints its rich summary table;
`plan`, `smooth`, `simulate` and `fly` are thin wrappers that choose which steps run.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from cable_lift_common.errors import UserError
from cable_lift_common.mission import Mission, load_mission
from cable_lift_common.run_output import check_writable, default_run_dir, run_dir, write_json

from .commands._arguments import check_outputs, plain, run_dir_label
from .planning import PlanResult, plan_path, warm_up
from .planning.shortcut import shortcut_result

if TYPE_CHECKING:
    from .smoothing import Stage2Result


def start_run(mission_path: str, out: str | None, json_path: str | None = None, *,
              inputs: tuple[str | Path | None, ...] = (), prefix: str = "") -> tuple[Mission, Path]:
    """Refuse unwritable outputs (--out, --json) and ones that would overwrite an input (the mission, `inputs`)
    before any work, load and validate the mission, create the run directory (default
    logs/<time>-<prefix><mission>/, its name cut and hashed when long)."""
    check_outputs((mission_path, *inputs), out_dir=out, files={"--json": json_path})
    if json_path:
        check_writable(json_path)
    mission = load_mission(mission_path)
    return mission, run_dir(out) if out else default_run_dir(run_dir_label(mission.name, prefix))


def run_stage1(mission: Mission, out: Path, console: Console, *, variant: str | None = None,
               seed: int | None = None, budget: int | None = None, anytime: bool = False) -> PlanResult:
    """Stage I: plan, print the summary, write path.json, metrics.json and top_view.png into out."""
    params = mission.spec.planner
    if variant:
        params = dataclasses.replace(params, variant=variant)
    if anytime:
        params = dataclasses.replace(params, stop_at_first=False)
    budget = budget if budget is not None else params.max_iterations
    with console.status("Loading the compiled planner (the first run on a machine compiles it, about 20 s)"):
        warm_up()
    with Progress(console=console, transient=True) as bar:
        task = bar.add_task(f"Stage I ({params.variant})", total=budget)
        result = plan_path(mission, params, seed=seed, budget=budget,
                           progress=lambda done, total: bar.update(task, completed=done))
    raw_waypoints = len(result.waypoints)
    if params.shortcut:
        result = shortcut_result(result, mission.world, mission.r_min, params)
    m = result.metrics
    write_json(out / "path.json", result.path_json(mission.name))
    write_json(out / "metrics.json", m)
    from .planning.plot import save_top_view  # matplotlib only when a plan is drawn
    save_top_view(out / "top_view.png", mission.world, result.tree, result.waypoints, result.radii,
                  mission.start, mission.goal, f"{mission.name}: {result.variant}, seed {result.seed}")
    t = Table(title=f"Stage I: {result.variant} on {plain(mission.name)} (seed {result.seed})", show_header=False)
    t.add_column("what", style="bold")
    t.add_column("value")
    t.add_row("iterations / nodes", f"{m['iterations']} / {m['nodes']} ({m['iterations_per_s']:.0f} it/s)")
    t.add_row("first solution", f"{m['t_first_s']:.3f} s at iteration {m['iteration_first']}")
    t.add_row("path", f"{m['path_length_m']:.2f} m ({m['path_length_ratio']:.3f} x straight line), "
              f"{raw_waypoints} waypoints, turning {m['turning_angle_sum_rad']:.2f} rad")
    if "shortcut" in m:
        sc = m["shortcut"]
        t.add_row("after shortcut", f"{sc['path_length_m']:.2f} m ({sc['path_length_ratio']:.3f} x straight line), "
                  f"{sc['waypoints']} waypoints, turning {sc['turning_angle_sum_rad']:.2f} rad")
    t.add_row("clearance queries", f"{m['collision_checks']} (+{m['setup_collision_checks']} for the densities)")
    t.add_row("effective sampling ratio", f"{m['effective_sampling_ratio']:.3f}")
    t.add_row("final cost", f"{m['final_cost']:.3f}")
    t.add_row("written", plain(out))
    console.print(t)
    return result


def plan_and_smooth(mission: Mission, out: Path, console: Console, **stage1: Any) -> tuple[PlanResult, "Stage2Result"]:
    """Stage I (keyword options of run_stage1), then Stage II on its tube."""
    plan = run_stage1(mission, out, console, **stage1)
    return plan, run_stage2(mission, plan.waypoints, plan.radii, out, console)


def run_stage2(mission: Mission, waypoints: Any, radii: Any, out: Path, console: Console) -> "Stage2Result":
    """Stage II on a Stage I tube: verified trajectory.npz and plots into out, summary printed."""
    from .smoothing import smooth_path  # cvxpy is imported only when Stage II runs

    with console.status("Stage II: tension-aware SOCP and dense check"):
        result = smooth_path(mission, np.asarray(waypoints, float), np.asarray(radii, float), out_dir=out,
                             console=console)
    print_stage2(console, mission, result.summary())
    return result


def print_stage2(console: Console, mission: Mission, s: dict[str, Any]) -> None:
    """The Stage II summary table."""
    verified = "verified" if s["verified"] else "NOT verified"
    t = Table(title=f"Stage II on {plain(mission.name)}: {s['status']}, {verified}", show_header=False)
    t.add_column("what", style="bold")
    t.add_column("value")
    t.add_row("duration", f"{s['duration_s']:.2f} s over {s['segments']} segments "
              f"({s['tube_waypoints']} tube waypoints)")
    t.add_row("solver", f"{s['solver']} {s['solver_status']}, {s['iterations']} iterations, compile "
              f"{s['compile_time_s'] * 1e3:.0f} ms, solve {s['solve_time_s'] * 1e3:.0f} ms, {s['attempts']} attempt(s)")
    t.add_row("speed / accel", f"max {s['max_speed_mps']:.3f} m/s, {s['max_accel_mps2']:.3f} m/s^2")
    t.add_row("tension", f"{s['min_tension_n']:.2f} .. {s['max_tension_n']:.2f} N; "
              f"tilt max {s['max_tilt_deg']:.2f} deg")
    t.add_row("clearance", f"system >= {s['min_clearance_m']:.3f} m (fcl, {s['fcl_checks']} checks of "
              f"{s['dense_samples']} dense samples)")
    for k, v in s["files"].items():
        t.add_row(plain(k), plain(v))
    console.print(t)


def fly_closed_loop(mission_path: str | Path, out: Path, reference: Path | None,
                    json_path: str | Path | None = None, record: bool = True) -> dict[str, Any]:
    """Run `python -m closed_loop` as a child process (by command, not import); return its metrics. It writes
    `out/flight.mcap` unless `record` is False.

    Its console output passes through; its one-paragraph error becomes a UserError with its exit code.
    """
    metrics_path = Path(json_path) if json_path else out / "simulate.json"
    check_writable(metrics_path)
    cmd = [sys.executable, "-m", "closed_loop", str(mission_path), "--out", str(out), "--json", str(metrics_path)]
    if reference is not None:
        cmd += ["--reference", str(reference)]
    if not record:
        cmd.append("--no-record")
    proc = subprocess.run(cmd, stderr=subprocess.PIPE, text=True)
    if proc.returncode != 0:
        code = proc.returncode if proc.returncode > 0 else 128 - proc.returncode  # killed by a signal
        msg = proc.stderr.strip().removeprefix("error: ") or f"closed loop exited with code {code}"
        raise UserError(msg, code)
    return json.loads(metrics_path.read_text(encoding="utf-8"))
