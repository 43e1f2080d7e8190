"""`ground-station fly MISSION [--out DIR]`: check, plan (Stage I), smooth (Stage II) and fly the closed loop."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console
from rich.table import Table

from cable_lift_common.run_output import write_json

from ..pipeline import fly_closed_loop, plan_and_smooth, start_run
from ._arguments import add_run_arguments
from .check import summarize


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `fly` subcommand."""
    p = sub.add_parser("fly", help="run a mission end to end (check, plan, smooth, simulate)",
                       description="Validate MISSION and run every stage in order (Stage I, Stage II, the closed "
                                   "loop), writing all outputs and fly.json into one run directory; stops at the "
                                   "first stage that fails, with its exit code.")
    add_run_arguments(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Every stage in order; fly.json collects each stage's summary."""
    console = Console()
    mission, out = start_run(args.mission, args.out)
    console.rule(f"[bold]fly {mission.name}[/bold] -> {out}")
    report = {"mission": mission.name, "check": summarize(mission)}
    for warning in mission.warnings:
        console.print(f"[yellow]warning:[/yellow] {warning}")
    write_json(out / "check.json", report["check"])
    console.print(f"check: valid; {report['check']['obstacles']['count']} obstacles, "
                  f"r_min {report['check']['r_min_m']:.3f} m")
    plan, stage2 = plan_and_smooth(mission, out, console)
    report["stage1"], report["stage2"] = plan.metrics, stage2.summary()
    report["simulate"] = fly_closed_loop(args.mission, out, Path(stage2.files["trajectory"]))
    write_json(out / "fly.json", report)
    console.print(_summary(report, out))
    return 0


def _summary(report: dict, out: Path) -> Table:
    """One table of the headline figures of every stage."""
    s1, s2, tr = report["stage1"], report["stage2"], report["simulate"]["tracking"]
    t = Table(title=f"fly {report['mission']}: done", show_header=False)
    t.add_column("stage", style="bold")
    t.add_column("result")
    shortcut = s1.get("shortcut")
    t.add_row("Stage I", f"path {s1['path_length_m']:.1f} m ({s1['path_length_ratio']:.2f} x straight), first "
              f"solution {s1['t_first_s']:.2f} s" + (f"; shortcut {shortcut['path_length_m']:.1f} m "
                                                      f"({shortcut['path_length_ratio']:.2f} x)" if shortcut else ""))
    t.add_row("Stage II", f"{s2['status']}, {'verified' if s2['verified'] else 'NOT verified'}, "
              f"{s2['duration_s']:.1f} s, tension {s2['min_tension_n']:.1f}..{s2['max_tension_n']:.1f} N")
    t.add_row("closed loop", f"position RMS {100 * tr['pos_rms_m']:.2f} cm (max {100 * tr['pos_max_m']:.2f}), "
              f"attitude RMS {tr['att_rms_deg']:.2f} deg, swing max {tr['max_swing_deg']:.1f} deg, "
              f"slack {tr['slack_events']}, collision-free {tr['collision_free']}")
    t.add_row("outputs", str(out))
    return t
