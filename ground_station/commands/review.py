"""`ground-station review RUN [--rrd FILE] [--png] [--spawn] [--out DIR]`: a run from its MCAP alone.

RUN is a run directory or its flight.mcap. Prints a summary of the log (span, channels with their
counts, rates and gaps, events); `--png` draws the tracking figures (the paper's Figs. 4 to 8) from
the log; the rerun recording (3D scene on simulated time, the same figures as time series, a
blueprint) goes to `--rrd FILE`, or to a viewer with `--spawn`; with neither, it is saved as
review.rrd in the output directory when there is no display, else the viewer opens. A log cut short
by a crash is reviewed as far as it goes, with a warning.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from cable_lift_common.errors import UserError

from ._arguments import check_outputs

if TYPE_CHECKING:
    from ..review.load import ReviewedRun
    from ..review.summary import LogSummary


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `review` subcommand."""
    p = sub.add_parser("review", help="review a run from its MCAP: summary, figures, rerun recording",
                       description="Read RUN (a run directory or its flight.mcap) and print a summary of the log; "
                                   "--png draws the tracking figures from the log alone; the rerun recording goes "
                                   "to --rrd FILE, or to a viewer with --spawn (default: review.rrd in the output "
                                   "directory on a machine without a display, else the viewer).")
    p.add_argument("target", metavar="RUN", help="run directory (logs/<time>-<mission>/) or an MCAP file")
    p.add_argument("--rrd", metavar="FILE", help="save the rerun recording to FILE")
    p.add_argument("--png", action="store_true", help="draw the paper's figures (Figs. 4 to 8) from the log")
    p.add_argument("--spawn", action="store_true", help="open the recording in a rerun viewer")
    p.add_argument("--out", metavar="DIR", help="where --png and the default .rrd go (default: RUN/review/)")
    p.set_defaults(run=run)


def _output_dir(args: argparse.Namespace, reviewed: ReviewedRun) -> Path:
    out = Path(args.out) if args.out else reviewed.mcap.parent / "review"
    if out.exists() and not out.is_dir():
        raise UserError(f"review: --out {out} is a file; give a directory")
    return out


def _print_summary(console: Console, reviewed: ReviewedRun, summary: LogSummary) -> None:
    meta = reviewed.metadata.get("run", {})
    console.print(f"[bold]{escape(str(reviewed.mcap))}[/bold]: mission {escape(reviewed.mission.name)}, "
                  f"{escape(meta.get('mode', '?'))}, {summary.messages} messages over {summary.duration_s:.2f} s "
                  f"of simulated time ({summary.first_s:.2f} .. {summary.last_s:.2f} s)")
    table = Table(title="channels")
    table.add_column("topic", overflow="fold")
    for column in ("messages", "rate Hz", "gaps > 2 periods", "longest gap s"):
        table.add_column(column, justify="right")
    for c in summary.channels:
        table.add_row(escape(c.topic), str(c.count), f"{1.0 / c.period_s:.1f}" if c.period_s else "-",
                      str(c.gaps) if c.period_s else "-", f"{c.longest_gap_s:.3f}" if c.gaps else "-")
    console.print(table)
    events = reviewed.record.events
    if events:
        table = Table(title="events")
        for column in ("t s", "source", "level", "event"):
            table.add_column(column, justify="right" if column == "t s" else "left")
        for e in events:
            table.add_row(f"{e.t:.3f}", escape(e.source), escape(e.level), escape(f"{e.kind}: {e.text}"))
        console.print(table)
    if summary.truncated:
        console.print(f"[yellow]warning:[/yellow] the log was cut short (its writer was killed): reviewing its "
                      f"{summary.messages} messages up to t = {summary.last_s:.2f} s; what was written after the "
                      "last complete chunk is lost")
    gaps = summary.channels_with_gaps
    if gaps:
        console.print(f"[yellow]warning:[/yellow] {len(gaps)} channel(s) have gaps longer than two periods: "
                      + escape(", ".join(c.topic for c in gaps[:5])) + (" ..." if len(gaps) > 5 else ""))


def _figures(console: Console, reviewed: ReviewedRun, out: Path) -> None:
    from cable_lift_common.flight.from_mcap import FlightLogError, flight_log
    from cable_lift_common.flight.plots import write_plots

    try:
        duration = reviewed.tracked_duration()
        log = flight_log(reviewed.record, duration, reviewed.rate_hz, path=reviewed.mcap)
    except FlightLogError as exc:
        console.print(f"[yellow]warning:[/yellow] no figures: {escape(str(exc))}")
        return
    for path in write_plots(reviewed.mission, log, out):
        console.print(f"wrote {escape(str(path))}")


def run(args: argparse.Namespace) -> int:
    """Summary, then the figures and the recording asked for."""
    from ..review.load import open_run
    from ..review.recording import send_recording
    from ..review.summary import summarize

    console = Console()
    check_outputs([args.target], out_dir=args.out, files={"--rrd": args.rrd})
    reviewed = open_run(args.target)
    out = _output_dir(args, reviewed)
    _print_summary(console, reviewed, summarize(reviewed.record))
    if args.png:
        _figures(console, reviewed, out)
    send_recording(console, reviewed, args.rrd, args.spawn, out)
    return 0
