"""`ground-station fly MISSION [--out DIR]`: run a mission end to end through every stage that exists."""

from __future__ import annotations

import argparse

from rich.console import Console

from cable_lift_common.mission import load_mission

from ..output import default_run_dir, run_dir, write_json
from .check import summarize


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `fly` subcommand."""
    p = sub.add_parser("fly", help="run a mission end to end (check, plan, smooth, simulate)",
                       description="Validate MISSION and run every stage in order, writing all outputs "
                                   "into one run directory.")
    p.add_argument("mission", help="mission file, e.g. missions/paper_dense_cubes.toml")
    p.add_argument("--out", metavar="DIR", help="run directory (default logs/<time>-<mission>/)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Check the mission, then run each stage, stopping at the first failure."""
    console = Console()
    mission = load_mission(args.mission)
    out = default_run_dir(mission.name) if args.out is None else run_dir(args.out)
    console.rule(f"[bold]fly {mission.name}[/bold] -> {out}")
    summary = summarize(mission)
    write_json(out / "check.json", summary)
    console.print(f"check: valid; {summary['obstacles']['count']} obstacles, r_min {summary['r_min_m']:.3f} m")
    return 0

