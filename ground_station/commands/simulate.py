"""`ground-station simulate MISSION [--reference FILE] [--json PATH] [--out DIR]`: the in-process closed loop.

Starts `python -m closed_loop ...` as a subprocess (a process starts another by command,
never by import); its console output passes through, its error message becomes ours.
"""

from __future__ import annotations

import argparse
import subprocess
import sys

from cable_lift_common.mission import load_mission

from ..errors import UserError
from ..output import default_run_dir


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `simulate` subcommand."""
    p = sub.add_parser("simulate", help="fly the mission's reference in one simulated closed loop",
                       description="Fly MISSION's payload reference with the cascaded dynamics, the UAV attitude "
                                   "loops and the centralized controller in one process; print tracking metrics "
                                   "and write plots (default logs/<time>-<mission>/).")
    p.add_argument("mission", help="mission file, e.g. missions/paper_dense_cubes.toml")
    p.add_argument("--reference", metavar="FILE", help="Stage II trajectory file (default: analytic reference)")
    p.add_argument("--json", metavar="PATH", help="also write the metrics as a JSON object")
    p.add_argument("--out", metavar="DIR", help="directory for the plots (default: logs/<time>-<mission>/)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Validate the mission here (clear errors early), then run the closed loop as a child process."""
    mission = load_mission(args.mission)
    out = args.out or str(default_run_dir(mission.name))
    cmd = [sys.executable, "-m", "closed_loop", args.mission, "--out", out]
    if args.reference:
        cmd += ["--reference", args.reference]
    if args.json:
        cmd += ["--json", args.json]
    proc = subprocess.run(cmd, stderr=subprocess.PIPE, text=True)
    if proc.returncode != 0:
        msg = proc.stderr.strip().removeprefix("error: ") or f"closed loop exited with code {proc.returncode}"
        raise UserError(msg, proc.returncode)
    return 0
