"""`ground-station simulate MISSION [--reference FILE | --analytic] [--no-record] [--json PATH] [--out DIR]`:
the closed loop.

Without a reference file it plans one first (Stage I, then Stage II) into the run directory.
The flight itself runs in a child process, `python -m closed_loop ...` (a process starts
another by command, never by import); its console output passes through. It writes flight.mcap
with the SITL's channels, so `review` works on it. A flight that left the workspace, diverged, went slack
or collided exits EXIT_FLIGHT_FAILED (4) after its JSON and plots are written (`tracking.failed` says why).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console

from ._arguments import add_run_arguments


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `simulate` subcommand."""
    p = sub.add_parser("simulate", help="fly the mission's payload reference in one simulated closed loop",
                       description="Fly MISSION's payload reference with the cascaded dynamics, the UAV attitude "
                                   "loops and the centralized controller in one process; print tracking metrics "
                                   "and write plots and flight.mcap (default logs/<time>-<mission>/; `review` "
                                   "reads it). Without --reference, Stage I and Stage II run first and their "
                                   "trajectory is flown. Exit 4 when the flight failed (left the workspace, "
                                   "diverged, a cable went slack, a collision): the report says why.")
    add_run_arguments(p, "also write the metrics as a JSON object")
    source = p.add_mutually_exclusive_group()
    source.add_argument("--reference", metavar="FILE", help="Stage II trajectory file (trajectory.npz)")
    source.add_argument("--analytic", action="store_true",
                        help="fly the analytic reference from the tracking start (no planning)")
    p.add_argument("--no-record", action="store_true", help="do not write flight.mcap")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Validate the mission here (clear errors early), get a reference, fly it in a child process."""
    from ..pipeline import fly_closed_loop, plan_and_smooth, start_run

    console = Console()
    mission, out = start_run(args.mission, args.out, args.json, inputs=(args.reference,))
    reference = Path(args.reference) if args.reference else None
    if reference is None and not args.analytic:
        _, stage2 = plan_and_smooth(mission, out, console)
        reference = Path(stage2.files["trajectory"])
    fly_closed_loop(args.mission, out, reference, args.json, record=not args.no_record)
    return 0
