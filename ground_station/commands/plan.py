"""`ground-station plan MISSION [--planner ...] [--seed N] [--budget N] [--out DIR] [--json PATH]`: Stage I."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from cable_lift_common.mission import Mission, load_mission
from cable_lift_common.params.planner import VARIANTS

from ..output import default_run_dir, write_json
from ..planning import PlanResult, plan_path
from ..planning.plot import save_top_view


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `plan` subcommand."""
    p = sub.add_parser("plan", help="plan a path and its tube (Stage I, Enhanced Tube-RRT*)",
                       description="Run Stage I on MISSION; write path.json, metrics.json and top_view.png into "
                                   "DIR. Exit 3 when no path is found within the budget.")
    p.add_argument("mission", help="mission file, e.g. missions/paper_dense_cubes.toml")
    p.add_argument("--planner", choices=VARIANTS, help="variant (default: the mission's [planner] variant)")
    p.add_argument("--seed", type=int, help="random seed (default: the mission's [planner] seed)")
    p.add_argument("--budget", type=int, help="iteration budget (default: [planner] max_iterations)")
    p.add_argument("--anytime", action="store_true", help="refine to the whole budget instead of stopping at the "
                                                           "first solution ([planner] stop_at_first)")
    p.add_argument("--out", metavar="DIR", help="output directory (default: logs/<time>-<mission>/)")
    p.add_argument("--json", metavar="PATH", help="also write the metrics as one JSON object")
    p.set_defaults(run=run)


def run_stage1(mission: Mission, args: argparse.Namespace, out: Path, console: Console) -> PlanResult:
    """Stage I: plan, print the summary, write path.json, metrics.json and top_view.png into out."""
    params = mission.spec.planner
    if args.planner:
        params = dataclasses.replace(params, variant=args.planner)
    if args.anytime:
        params = dataclasses.replace(params, stop_at_first=False)
    budget = args.budget if args.budget is not None else params.max_iterations
    with Progress(console=console, transient=True) as bar:
        task = bar.add_task(f"Stage I ({params.variant})", total=budget)
        result = plan_path(mission, params, seed=args.seed, budget=budget,
                           progress=lambda done, total: bar.update(task, completed=done))
    m = result.metrics
    write_json(out / "path.json", result.path_json(mission.name))
    write_json(out / "metrics.json", m)
    save_top_view(out / "top_view.png", mission.world, result.tree, result.waypoints, result.radii,
                  mission.start, mission.goal, f"{mission.name}: {result.variant}, seed {result.seed}")
    if args.json:
        write_json(args.json, m)
    t = Table(title=f"Stage I: {result.variant} on {mission.name} (seed {result.seed})", show_header=False)
    t.add_column("what", style="bold")
    t.add_column("value")
    t.add_row("iterations / nodes", f"{m['iterations']} / {m['nodes']} ({m['iterations_per_s']:.0f} it/s)")
    t.add_row("first solution", f"{m['t_first_s']:.3f} s at iteration {m['iteration_first']}")
    t.add_row("path", f"{m['path_length_m']:.2f} m ({m['path_length_ratio']:.3f} x straight line), "
              f"{len(result.waypoints)} waypoints, turning {m['turning_angle_sum_rad']:.2f} rad")
    t.add_row("clearance queries", f"{m['collision_checks']} (+{m['setup_collision_checks']} for the densities)")
    t.add_row("effective sampling ratio", f"{m['effective_sampling_ratio']:.3f}")
    t.add_row("final cost", f"{m['final_cost']:.3f}")
    t.add_row("written", str(out))
    console.print(t)
    return result


def run(args: argparse.Namespace) -> int:
    """Load the mission and run the pipeline stages (Stage I so far)."""
    console = Console()
    mission = load_mission(args.mission)
    out = Path(args.out) if args.out else default_run_dir(mission.name)
    out.mkdir(parents=True, exist_ok=True)
    run_stage1(mission, args, out, console)
    return 0
