"""`ground-station bench planners MISSION [--seeds 50] [--budget N] [--peers ompl] [--out DIR] [--json PATH]`."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
)
from rich.table import Table

from cable_lift_common.flag_types import int_range, key_flag, name_list
from cable_lift_common.params.planner import VARIANTS, PlannerParams
from cable_lift_common.run_output import default_run_dir, run_dir, write_json

from ._arguments import check_outputs, plain, run_dir_label

MAX_WORKERS = 256  # one process per seed at a time; more than this is never more cores
MAX_SEEDS = 100_000  # the task list is built up front; at ~1 s per seed this is already a day on 2 cores


def register(sub: argparse._SubParsersAction) -> None:
    """Add `bench` with its `planners` study."""
    p = sub.add_parser("bench", help="benchmark studies", description="Benchmark studies.")
    studies = p.add_subparsers(dest="study", metavar="STUDY", required=True)
    q = studies.add_parser("planners", help="the paper's multi-seed Stage I study, with OMPL peers",
                           description="Run the four Tube-RRT* variants (and the OMPL peers) on SEEDS seeds; "
                                       "write table.md, runs.json, summary.json and PNG plots into DIR.")
    q.add_argument("mission", help="mission file, e.g. missions/paper_dense_cubes.toml")
    q.add_argument("--seeds", type=int_range(1, MAX_SEEDS, hint="e.g. 50"), default=50,
                   help="number of seeds 0..N-1 (default 50)")
    q.add_argument("--budget", type=key_flag(PlannerParams, "max_iterations"), default=20000,
                   help="iteration budget of our planners (default 20000)")
    q.add_argument("--time-limit", type=key_flag(PlannerParams, "time_limit_s"), default=30.0,
                   help="time cap per run, s, for all planners (default 30)")
    q.add_argument("--peers", choices=("ompl", "none"), default="ompl", help="peer planners (default ompl)")
    q.add_argument("--variants", type=name_list(VARIANTS, "planner variants"), default=VARIANTS,
                   help="comma-separated variants (default all four)")
    q.add_argument("--anytime", action="store_true", help="run our planners to the budget instead of stopping at "
                                                           "the first solution")
    q.add_argument("--workers", type=int_range(1, MAX_WORKERS, hint="e.g. 2, at most one per core"), default=2,
                   help="worker processes (default 2)")
    q.add_argument("--out", metavar="DIR", help="output directory (default logs/<time>-<mission>/)")
    q.add_argument("--json", metavar="PATH", help="also write the summary JSON here")
    q.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the study, print the table, write the files."""
    from cable_lift_common.mission import load_mission

    from ..benchmark.ompl_peers import PEERS
    from ..benchmark.report import REFERENCE, markdown_table, runs_json, save_box_plots, save_top_views, summarize
    from ..benchmark.study import StudySpec, run_study

    console = Console()
    check_outputs([args.mission], out_dir=args.out, files={"--json": args.json})
    mission = load_mission(args.mission)
    variants = args.variants
    spec = StudySpec(mission=Path(args.mission), seeds=args.seeds, budget=args.budget,
                     time_limit_s=args.time_limit, variants=variants,
                     peers=PEERS if args.peers == "ompl" else (), anytime=args.anytime, workers=args.workers)
    out = run_dir(args.out) if args.out else default_run_dir(run_dir_label(mission.name, "bench-"))
    columns = (TextColumn("[bold]seeds"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=console) as bar:
        task = bar.add_task("seeds", total=spec.seeds)
        runs = run_study(spec, progress=lambda k: bar.advance(task, k))
    summary = summarize(runs)
    straight = float(((mission.goal - mission.start) ** 2).sum() ** 0.5)
    table = markdown_table(summary, straight)
    header = (f"Mission {mission.name}, {spec.seeds} seeds, budget {spec.budget} iterations, time cap "
              f"{spec.time_limit_s} s, {'anytime' if spec.anytime else 'stop at first solution'}, "
              f"straight line {straight:.2f} m, r_min {mission.r_min:.3f} m.\n\n")
    (out / "table.md").write_text(header + table, encoding="utf-8")
    doc = {"planners": summary, "seeds": spec.seeds, "budget": spec.budget, "time_limit_s": spec.time_limit_s,
           "anytime": spec.anytime, "mission": mission.name, "straight_line_m": straight}
    write_json(out / "summary.json", doc)
    write_json(out / "runs.json", runs_json(runs))
    save_box_plots(runs, out / "box_plots.png")
    save_top_views(runs, mission, list(variants), out / "top_views.png")
    if args.json:
        write_json(args.json, doc)
    t = Table(title=f"bench planners: {plain(mission.name)}, {spec.seeds} seeds, budget {spec.budget}")
    for col in ("planner", "success", "T_first med (s)", f"vs {REFERENCE}", "path mean (m)", "turning mean (rad)",
                "checks med", "eff. ratio"):
        t.add_column(col)
    for name, s in summary.items():
        vs = s[f"t_first_median_vs_{REFERENCE}"]
        t.add_row(name, f"{100 * s['success_rate']:.0f} %",
                  f"{s['t_first_median_s']:.3f}" if s["t_first_median_s"] is not None else "n/a",
                  f"{vs:.2f} x" if vs is not None else "n/a",
                  *(f"{v:.3f}" if isinstance(v, float) else "n/a" for v in
                    (s["path_length_m_mean"], s["turning_angle_sum_mean"])),
                  f"{s['collision_checks_median']:.0f}",
                  f"{s['effective_sampling_ratio']:.3f}" if s["effective_sampling_ratio"] is not None else "n/a")
    console.print(t)
    console.print(f"written: {plain(out)}")
    return 0
