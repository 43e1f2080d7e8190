"""`ground-station smooth MISSION --path PATH.json [--out DIR] [--json PATH]`: Stage II on a Stage I path."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

from cable_lift_common.errors import UserError
from cable_lift_common.run_output import write_json

from ._arguments import add_run_arguments, plain


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `smooth` subcommand."""
    p = sub.add_parser("smooth", help="Stage II: optimize a verified trajectory through a Stage I path",
                       description="Read a Stage I path.json (waypoints and tube radii), solve the tension-aware "
                                   "SOCP, check it densely and write trajectory.npz plus plots. Exit 3 when no "
                                   "trajectory exists within the limits.")
    add_run_arguments(p, 'also write {"stage2": {...}} as JSON')
    p.add_argument("--path", required=True, metavar="PATH.json", help="Stage I output: waypoints and radii")
    p.set_defaults(run=run)


def read_path(path: str | Path) -> dict[str, Any]:
    """Load and shape-check a Stage I path.json (exit 2 on bad input)."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UserError(f"path file {path} not found; run Stage I first (ground-station plan)") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise UserError(f"path file {path} cannot be read as JSON ({exc})") from None
    if not isinstance(data, dict) or "waypoints" not in data or "radii" not in data:
        raise UserError(f"path file {path} needs the keys \"waypoints\" and \"radii\"")
    try:
        waypoints, radii = np.asarray(data["waypoints"], dtype=float), np.asarray(data["radii"], dtype=float)
    except (TypeError, ValueError):
        raise UserError(f"path file {path}: \"waypoints\" must be a list of [x, y, z] numbers and \"radii\" a "
                        "list of numbers") from None
    if waypoints.ndim != 2 or waypoints.shape[1:] != (3,) or radii.shape != (len(waypoints),):
        raise UserError(f"path file {path}: needs K waypoints [x, y, z] and K radii (got shapes "
                        f"{waypoints.shape} and {radii.shape})")
    if not (np.all(np.isfinite(waypoints)) and np.all(np.isfinite(radii))):
        raise UserError(f"path file {path}: waypoints and radii must be finite numbers")
    return {**data, "waypoints": waypoints, "radii": radii}


def run(args: argparse.Namespace) -> int:
    """Load mission and path, run Stage II, print the summary, write outputs."""
    from ..pipeline import run_stage2, start_run

    console = Console()
    data = read_path(args.path)
    mission, out = start_run(args.mission, args.out, args.json, inputs=(args.path,))
    if data.get("mission") not in (None, mission.name):
        console.print(f"[yellow]warning:[/yellow] the path was planned for mission {plain(repr(data['mission']))}, "
                      f"not {plain(repr(mission.name))}")
    s = run_stage2(mission, data["waypoints"], data["radii"], out, console).summary()
    if args.json:
        write_json(args.json, {"stage2": s})
    return 0
