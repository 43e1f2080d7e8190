"""`ground-station fly MISSION [--trajectory FILE] [--realtime [--speed X]] [--attach] [--live [PORT]]
[--no-plots] [--out DIR] [--json PATH]`.

Check, plan (Stage I) and smooth (Stage II), or take --trajectory; then fly the trajectory in the
SITL: sim-bridge and onboard as child processes (or, with --attach, ones already running) over
zenoh and MAVLink, in lockstep unless --realtime. Everything lands in one run directory:
the stage outputs, flight.mcap, the tracking plots and fly.json.
"""

from __future__ import annotations

import argparse
import socket
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from cable_lift_common.errors import EXIT_FLIGHT_FAILED, UserError
from cable_lift_common.flag_types import float_range, int_range
from cable_lift_common.flight.live_view import LIVE_HOST
from cable_lift_common.run_output import write_json
from cable_lift_common.wire.ports import add_port_arguments
from cable_lift_common.wire.zenoh_security import add_zenoh_security_arguments

from ._arguments import add_run_arguments, plain
from .check import summarize

LIVE_PORT = 8765  # Foxglove's default WebSocket port
MAX_SPEED = 1000.0  # real-time factor cap of --realtime (beyond it the lockstep is faster anyway)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `fly` subcommand."""
    p = sub.add_parser("fly", help="run a mission end to end: check, plan, smooth, fly it in the SITL",
                       description="Validate MISSION, run Stage I and Stage II (or take --trajectory), then fly the "
                                   "trajectory with the sim-bridge and onboard processes over zenoh and MAVLink, "
                                   "recording flight.mcap; writes every output and fly.json into one run directory "
                                   "and stops at the first stage that fails, with its exit code (5: a SITL process "
                                   "or link failed).")
    add_run_arguments(p, "also write the report (fly.json's content) to PATH")
    p.add_argument("--trajectory", metavar="FILE", help="fly this Stage II trajectory file instead of planning")
    p.add_argument("--realtime", action="store_true", help="pace the simulation to the wall clock (for watching "
                   "in a ground control station) instead of lockstep")
    p.add_argument("--speed", type=float_range(0.0, MAX_SPEED, hint="e.g. 1 (real time) or 10"), default=1.0,
                   metavar="X", help="real-time factor with --realtime")
    p.add_argument("--attach", action="store_true", help="use a sim-bridge and an onboard already running "
                   "(started with the same mission and --port-base)")
    p.add_argument("--no-record", action="store_true", help="fly without writing flight.mcap, so without tracking "
                   "metrics or plots (they come from the log): to measure what recording costs")
    p.add_argument("--no-plots", action="store_true", help="skip the tracking plots, about 2 s of matplotlib "
                   "(`ground-station review RUN --png` draws them from flight.mcap later)")
    p.add_argument("--no-signing", action="store_true", help="unsigned MAVLink between onboard and vehicles (for "
                   "stock tools that cannot sign); by default each run makes a key (mavlink_signing.key, mode 0600)")
    p.add_argument("--live", type=int_range(0, 65535, hint="give 1 to 65535, or 0 for any free one"),
                   nargs="?", const=LIVE_PORT, metavar="PORT",
                   help=f"also stream the recorded channels live to Foxglove (WebSocket on 127.0.0.1:PORT, default "
                        f"{LIVE_PORT}; 0 picks a free port, printed)")
    add_port_arguments(p, "the zenoh endpoint this ground station listens on (its log session takes the next port)")
    add_zenoh_security_arguments(p, required=False)
    p.set_defaults(run=run)


def check_live_port(port: int | None, no_record: bool) -> None:
    """--live's port is usable before any work starts (it streams the recording, so it needs one)."""
    if port is None:
        return
    if no_record:
        raise UserError("fly: --live streams the recorded channels, so it cannot go with --no-record; drop one")
    if not 0 <= port <= 65535:
        raise UserError(f"fly: --live {port} is not a port; give 1 to 65535, or 0 for any free one")
    with socket.socket() as s:
        try:
            s.bind((LIVE_HOST, port))
        except OSError as exc:
            raise UserError(f"fly: --live {port}: cannot listen on {LIVE_HOST}:{port} ({exc.strerror}); give "
                            "another port, or 0 for any free one") from None


def run(args: argparse.Namespace) -> int:
    """Every stage in order; fly.json collects each stage's summary and the flight's figures."""
    from cable_lift_common.flight.metrics import finite_part, tracking_metrics

    from ..pipeline import plan_and_smooth, start_run
    from ..runtime.sitl import SitlFlight, SitlOptions

    console = Console()
    check_live_port(args.live, args.no_record)
    if args.attach and not (args.zenoh_tls or args.no_zenoh_tls):
        raise UserError("--attach: the running sim-bridge and onboard hold their zenoh certificates already; give "
                        "the same --zenoh-tls DIR (made with `ground-station pki DIR`), or --no-zenoh-tls for all")
    mission, out = start_run(args.mission, args.out, args.json, inputs=(args.trajectory,))
    console.rule(f"[bold]fly {plain(mission.name)}[/bold] -> {plain(out)}")
    report: dict[str, Any] = {"mission": mission.name, "check": summarize(mission)}
    for warning in mission.warnings:
        console.print(f"[yellow]warning:[/yellow] {plain(warning)}")
    write_json(out / "check.json", report["check"])
    console.print(f"check: valid; {report['check']['obstacles']['count']} obstacles, "
                  f"r_min {report['check']['r_min_m']:.3f} m")
    tree_segments = None
    if args.trajectory:
        trajectory = Path(args.trajectory)  # checked by SitlFlight before any child starts
    else:
        plan, stage2 = plan_and_smooth(mission, out, console)
        report["stage1"], report["stage2"] = plan.metrics, stage2.summary()
        trajectory = Path(stage2.files["trajectory"])
        tree_segments = plan.tree.positions[plan.tree.edges()]  # (E, 2, 3), for the plan in the log
    opts = SitlOptions(realtime=args.realtime, speed=args.speed, attach=args.attach, port_base=args.port_base,
                       zenoh_endpoint=args.zenoh, record=not args.no_record, live_port=args.live,
                       signing=not args.no_signing, zenoh_tls=not args.no_zenoh_tls, zenoh_tls_dir=args.zenoh_tls,
                       zenoh_router=args.zenoh_router)
    if args.no_zenoh_tls:
        console.print("[yellow]warning:[/yellow] zenoh TLS and access control are off (--no-zenoh-tls): anyone who "
                      "reaches the zenoh endpoints can upload setpoints and command the onboard")
    if args.no_signing:
        console.print("[yellow]warning:[/yellow] MAVLink signing is off (--no-signing): anyone on the network can "
                      "command the vehicles")
    result = SitlFlight(mission, Path(args.mission), trajectory, out, opts, console, tree_segments).fly()
    report["tracking"] = tracking_metrics(mission, result.log)["tracking"] if result.log is not None else None
    report["runtime"] = result.runtime
    report["sim_time_s"], report["wall_time_s"] = result.sim_time_s, result.wall_time_s
    report["failsafe"] = result.failsafe or None
    drawn = result.log is not None and not args.no_plots
    plots = []
    if drawn:
        from cable_lift_common.flight.plots import write_plots  # matplotlib: a flight with --no-plots (every
        # SITL test) need not import it
        plots = write_plots(mission, finite_part(result.log), out)
    report["files"] = {"mcap": str(result.mcap) if result.mcap else None, "plots": [str(p) for p in plots]}
    write_json(out / "fly.json", report)
    if args.json:
        write_json(args.json, report)
    console.print(_summary(report, out))
    result.raise_for_failsafe(out / "fly.json")
    failed = (report["tracking"] or {}).get("failed")
    if failed:  # fly.json and the plots are written: the exit code says the flight failed, and why
        raise UserError(f"flight failed: {'; '.join(failed)} (report: {out / 'fly.json'})", EXIT_FLIGHT_FAILED)
    return 0


def _summary(report: dict, out: Path) -> Table:
    """One table of the headline figures of every stage."""
    ending = "ended by the onboard failsafe" if report.get("failsafe") else "done"
    t = Table(title=f"fly {plain(report['mission'])}: {ending}", show_header=False)
    t.add_column("stage", style="bold")
    t.add_column("result")
    if "stage1" in report:
        s1, s2 = report["stage1"], report["stage2"]
        sc = s1.get("shortcut")
        t.add_row("Stage I", f"path {s1['path_length_m']:.1f} m ({s1['path_length_ratio']:.2f} x straight), first "
                  f"solution {s1['t_first_s']:.2f} s" + (f"; shortcut {sc['path_length_m']:.1f} m "
                                                          f"({sc['path_length_ratio']:.2f} x)" if sc else ""))
        t.add_row("Stage II", f"{s2['status']}, {'verified' if s2['verified'] else 'NOT verified'}, "
                  f"{s2['duration_s']:.1f} s, tension {s2['min_tension_n']:.1f}..{s2['max_tension_n']:.1f} N")
    tr, rt = report["tracking"], report["runtime"]
    if tr is None:
        t.add_row("SITL flight", "not recorded (--no-record): no tracking figures")
    else:
        t.add_row("SITL flight", f"position RMS {100 * tr['pos_rms_m']:.2f} cm (max {100 * tr['pos_max_m']:.2f}), "
                  f"attitude RMS {tr['att_rms_deg']:.2f} deg, swing max {tr['max_swing_deg']:.1f} deg, "
                  f"slack {tr['slack_events']}, collision-free {tr['collision_free']}")
    chunks = rt["setpoint_chunks"]
    rtf = f"x{rt['real_time_factor']:.1f}" if rt["real_time_factor"] else "x?"
    t.add_row("runtime", f"{rt['mode']}, {rtf} real time ({report['sim_time_s']:.1f} s in "
              f"{report['wall_time_s']:.1f} s); setpoint chunks {chunks['acknowledged']}/{chunks['sent']} "
              f"(resent {chunks['resent']})")
    t.add_row("outputs", plain(out))
    return t
