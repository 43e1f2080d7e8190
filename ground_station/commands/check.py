"""`ground-station check MISSION [--json PATH]`: validate a mission and summarize it."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

import numpy as np
from rich.console import Console
from rich.table import Table

from cable_lift_common.run_output import write_json
from cable_lift_common.system_model import GRAVITY, hover_equilibrium

from ._arguments import check_outputs, plain

if TYPE_CHECKING:
    from cable_lift_common.mission import Mission


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `check` subcommand."""
    p = sub.add_parser("check", help="validate a mission file and print its summary",
                       description="Validate MISSION (exit 2 with one message on any broken rule) and print "
                                   "workspace, obstacles, clearances, system radius and force margins.")
    p.add_argument("mission", help="mission file, e.g. missions/paper_dense_cubes.toml")
    p.add_argument("--json", metavar="PATH", help="also write the summary as a JSON object")
    p.set_defaults(run=run)


def summarize(m: Mission) -> dict[str, Any]:
    """The figures `check` prints, as a JSON-ready dict."""
    hover = hover_equilibrium(m.system)
    lim = m.limits
    tilt = np.deg2rad(lim.tilt_max_deg)
    return {
        "mission": m.name,
        "file": str(m.path),
        "workspace": {"lower": m.world.lower.tolist(), "upper": m.world.upper.tolist(),
                      "volume_m3": float(np.prod(m.world.upper - m.world.lower))},
        "obstacles": {"count": m.world.num_obstacles,
                      "occupied_volume_fraction": m.world.occupied_volume_fraction()},
        "start": {"position": m.start.tolist(), "clearance_m": m.world.clearance_at(m.start)},
        "goal": {"position": m.goal.tolist(), "clearance_m": m.world.clearance_at(m.goal)},
        "tracking_start": {"position": m.tracking_start.tolist(),
                           "clearance_m": m.world.clearance_at(m.tracking_start)},
        "straight_line_clearance_m": m.world.segment_clearance(m.start, m.goal),
        "r_min_m": m.r_min,
        "hover_tension_n": hover.tensions.tolist(),
        "tension_at_tilt_limit_n": float(m.system.payload_mass * GRAVITY / m.system.n / np.cos(tilt)),
        "tension_margin_n": float(lim.tension_max - hover.tensions.max()),
        "hover_thrust_n": hover.thrusts.tolist(),
        "max_thrust_n": [u.max_thrust for u in m.system.uavs],
        "thrust_margin_n": [float(u.max_thrust - f) for u, f in zip(m.system.uavs, hover.thrusts)],
        "warnings": list(m.warnings),
    }


def run(args: argparse.Namespace) -> int:
    """Validate, print the summary table, optionally write JSON."""
    from cable_lift_common.mission import load_mission

    console = Console()
    check_outputs([args.mission], files={"--json": args.json})
    m = load_mission(args.mission)
    s = summarize(m)
    for w in s["warnings"]:
        console.print(f"[yellow]warning:[/yellow] {plain(w)}")
    t = Table(title=f"mission {plain(s['mission'])} ({plain(s['file'])}): valid", show_header=False)
    t.add_column("what", style="bold")
    t.add_column("value")
    ws = s["workspace"]
    t.add_row("workspace", f"{ws['lower']} .. {ws['upper']} m ({ws['volume_m3']:.0f} m^3)")
    ob = s["obstacles"]
    t.add_row("obstacles", f"{ob['count']} boxes, {100 * ob['occupied_volume_fraction']:.1f} % of the volume")
    for key in ("start", "goal", "tracking_start"):
        t.add_row(key.replace("_", " "), f"{s[key]['position']} m, clearance {s[key]['clearance_m']:.3f} m")
    t.add_row("straight line", f"clearance {s['straight_line_clearance_m']:.3f} m"
              + (" (blocked)" if s["straight_line_clearance_m"] < s["r_min_m"] else " (free)"))
    t.add_row("system radius r_min", f"{s['r_min_m']:.3f} m")
    t.add_row("hover tension / cable", ", ".join(f"{x:.2f}" for x in s["hover_tension_n"])
              + f" N (at the tilt limit {s['tension_at_tilt_limit_n']:.2f} N); margin to T_u "
              f"{s['tension_margin_n']:.2f} N")
    t.add_row("hover thrust / UAV", ", ".join(f"{x:.2f}" for x in s["hover_thrust_n"]) + " N")
    t.add_row("thrust margin / UAV", ", ".join(f"{x:.2f}" for x in s["thrust_margin_n"]) + " N")
    console.print(t)
    if args.json:
        write_json(args.json, s)
    return 0
