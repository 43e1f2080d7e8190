"""Command line of the in-process closed loop: fly, print metrics (rich), write JSON and plots."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from cable_lift_common.errors import EXIT_FLIGHT_FAILED, UserError, exit_code_of
from cable_lift_common.flight.metrics import fidelity_violations, finite_part, finite_samples, tracking_metrics
from cable_lift_common.flight.plots import write_plots
from cable_lift_common.flight.run_writer import RunWriter
from cable_lift_common.flight.scene_messages import CableScene, plan_scene
from cable_lift_common.mission import Mission, load_mission
from cable_lift_common.reference import PayloadReference
from cable_lift_common.run_output import write_json

from .reference import choose_reference
from .runner import run_closed_loop

SOURCE = "closed_loop"  # the events' source, on /closed_loop/events


def build_parser() -> argparse.ArgumentParser:
    """Arguments of `python -m closed_loop`."""
    p = argparse.ArgumentParser(prog="python -m closed_loop",
                                description="Fly MISSION's payload reference in one process (dynamics, UAV "
                                            "attitude loops, centralized controller) and report tracking metrics.")
    p.add_argument("mission", help="mission file, e.g. missions/paper_dense_cubes.toml")
    p.add_argument("--reference", metavar="FILE", help="Stage II trajectory file (default: analytic reference)")
    p.add_argument("--json", metavar="PATH", help="write the metrics as JSON")
    p.add_argument("--out", metavar="DIR", help="write the PNG plots and flight.mcap (the SITL's channels, for "
                   "`ground-station review`) into DIR")
    p.add_argument("--no-record", action="store_true", help="with --out, do not write flight.mcap")
    p.add_argument("--duration", type=float, metavar="S", help="fly S seconds instead of reference + settle time")
    return p


def print_metrics(console: Console, mission: Mission, metrics: dict[str, Any]) -> None:
    """One table with every metric and the fidelity verdict."""
    tr = metrics["tracking"]
    t = Table(title=f"closed loop on {mission.name}", show_header=False)
    t.add_column("what", style="bold")
    t.add_column("value")
    t.add_row("position error", f"RMS {100 * tr['pos_rms_m']:.2f} cm, max {100 * tr['pos_max_m']:.2f} cm, "
              f"final {100 * tr['final_pos_err_m']:.2f} cm")
    t.add_row("attitude error", f"RMS {tr['att_rms_deg']:.2f} deg, max {tr['att_max_deg']:.2f} deg")
    t.add_row("tensions", f"{tr['min_tension_n']:.2f} .. {tr['max_tension_n']:.2f} N "
              f"(T_l {mission.limits.tension_min}, T_u {mission.limits.tension_max}); slack events "
              f"{tr['slack_events']}")
    t.add_row("max swing", f"{tr['max_swing_deg']:.2f} deg (alpha_u {mission.limits.tilt_max_deg})")
    t.add_row("collision free", str(tr["collision_free"]))
    t.add_row("flight", "[red]FAILED: " + escape("; ".join(tr["failed"])) + "[/red]" if tr["failed"] else "ok")
    t.add_row("time", f"sim {metrics['sim_time_s']:.2f} s, wall {metrics['wall_time_s']:.2f} s, "
              f"{metrics['real_time_factor']:.1f}x real time")
    bad = fidelity_violations(mission, metrics)
    t.add_row("fidelity bounds", "all met" if not bad else "[red]" + "; ".join(bad) + "[/red]")
    console.print(t)


def _open_log(args: argparse.Namespace, mission: Mission, reference: PayloadReference) -> RunWriter:
    """The run's flight.mcap, opened with the mission, the plan and the release event (as `fly` writes it)."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    mcap = out / "flight.mcap"
    mcap.unlink(missing_ok=True)
    writer = RunWriter(mcap, metadata={"mission": mission.name, "trajectory": str(args.reference or "analytic"),
                                       "mode": "in-process"}, cables=CableScene.for_mission(mission))
    writer.write_mission(Path(args.mission).read_text(encoding="utf-8"), path=str(args.mission))
    path_json = Path(args.reference).parent / "path.json" if args.reference else None
    writer.log_plan(plan_scene(mission, reference, path_json))
    writer.write_event(SOURCE, 0.0, "info", "released", "in-process closed loop: tracking from t = 0")
    return writer


def run(args: argparse.Namespace) -> int:
    """Load, fly, report."""
    console = Console()
    mission = load_mission(args.mission)
    reference = choose_reference(mission, args.reference)
    console.print(f"flying {reference.duration:.2f} s of reference (+ {mission.spec.simulation.settle_time_s} s "
                  "settle)")
    writer = _open_log(args, mission, reference) if args.out and not args.no_record else None
    try:
        log = run_closed_loop(mission, reference, duration=args.duration, writer=writer)
        if writer is not None:
            if finite_samples(log) < len(log.t):
                writer.write_event(SOURCE, float(log.t[-1]), "error", "diverged",
                                   f"the state turned non-finite at t = {log.t[-1]:.2f} s: flight stopped")
            else:
                writer.write_event(SOURCE, float(log.t[-1]), "info", "done", f"flew {log.t[-1]:.2f} s")
    finally:
        if writer is not None:
            writer.finish()
    metrics = tracking_metrics(mission, log)
    print_metrics(console, mission, metrics)
    if args.json:
        write_json(args.json, metrics)
    if args.out:
        for path in write_plots(mission, finite_part(log), args.out):
            console.print(f"wrote {path}")
    failed = metrics["tracking"]["failed"]
    if failed:  # report, plots and log are written: now the exit code says the flight failed
        where = f" (report: {args.json})" if args.json else ""
        raise UserError("flight failed: " + "; ".join(failed) + where, EXIT_FLIGHT_FAILED)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: bad input exits 2 with one paragraph, no traceback; a failed flight (left the workspace,
    diverged, slack cable, collision) exits EXIT_FLIGHT_FAILED (4) after writing its report."""
    args = build_parser().parse_args(argv)
    return exit_code_of(lambda: run(args))
