"""`ground-station plan MISSION [...]`: Stage I (Enhanced Tube-RRT*), then Stage II (tension-aware SOCP)."""

from __future__ import annotations

import argparse

from rich.console import Console

from cable_lift_common.flag_types import key_flag
from cable_lift_common.params.planner import VARIANTS, PlannerParams
from cable_lift_common.run_output import write_json

from ._arguments import add_run_arguments


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `plan` subcommand."""
    p = sub.add_parser("plan", help="plan a path, its tube and the trajectory (Stage I, then Stage II)",
                       description="Run Stage I on MISSION (path.json, metrics.json, top_view.png), then Stage II "
                                   "on its tube (trajectory.npz and plots), all into DIR. Exit 3 when no path or "
                                   "no trajectory exists within the budget or the limits.")
    add_run_arguments(p, 'also write the Stage I metrics (and a "stage2" object)')
    p.add_argument("--planner", choices=VARIANTS, help="variant (default: the mission's [planner] variant)")
    p.add_argument("--seed", type=key_flag(PlannerParams, "seed"),
                   help="random seed (default: the mission's [planner] seed)")
    p.add_argument("--budget", type=key_flag(PlannerParams, "max_iterations"),
                   help="iteration budget (default: [planner] max_iterations)")
    p.add_argument("--anytime", action="store_true", help="refine to the whole budget instead of stopping at the "
                                                           "first solution ([planner] stop_at_first)")
    p.add_argument("--stage1-only", action="store_true", help="stop after Stage I")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Load the mission, run Stage I and (unless --stage1-only) Stage II."""
    from ..pipeline import plan_and_smooth, run_stage1, start_run

    console = Console()
    mission, out = start_run(args.mission, args.out, args.json)
    options = {"variant": args.planner, "seed": args.seed, "budget": args.budget, "anytime": args.anytime}
    if args.stage1_only:
        report = dict(run_stage1(mission, out, console, **options).metrics)
    else:
        plan, stage2 = plan_and_smooth(mission, out, console, **options)
        report = {**plan.metrics, "stage2": stage2.summary()}
    if args.json:
        write_json(args.json, report)
    return 0
