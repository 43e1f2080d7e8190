"""The rerun recording of a reviewed run: saved to a file, sent to a spawned viewer, or both.

Where it goes: --rrd FILE; a viewer with --spawn; with neither, a viewer when there is a
display, else review.rrd in the output directory. A viewer that cannot start or dies is one message.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import rerun as rr
from rich.console import Console
from rich.markup import escape

from cable_lift_common.errors import UserError

from .load import ReviewedRun
from .scene import record_run

APPLICATION_ID = "cable_lift_review"


def has_display() -> bool:
    """A viewer window can open here (X11 or Wayland)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _spawn_viewer(rec: rr.RecordingStream) -> None:
    """Open a rerun viewer for `rec`: the one installed beside this Python (rerun-sdk ships it), else PATH's."""
    if not has_display():
        raise UserError("review --spawn: no display here (DISPLAY and WAYLAND_DISPLAY are unset) for a viewer; "
                        "save the recording with --rrd FILE and open it with `rerun FILE` where one runs")
    beside = Path(sys.executable).with_name("rerun")
    try:
        rr.spawn(executable_path=str(beside) if beside.is_file() else None, recording=rec)
    except RuntimeError as exc:
        raise UserError(f"review --spawn: cannot start a rerun viewer ({str(exc).splitlines()[0]}); save the "
                        "recording with --rrd FILE instead") from None


def send_recording(console: Console, reviewed: ReviewedRun, rrd: str | None, spawn: bool, out: Path) -> None:
    """Record the run (record_run) into its file and/or viewer; the recording's id is the MCAP's path."""
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=reviewed.mcap.resolve().as_posix())
    target = Path(rrd) if rrd else (None if spawn or has_display() else out / "review.rrd")
    if spawn or target is None:
        _spawn_viewer(rec)
    if target is not None:
        if target.is_dir():
            raise UserError(f"review: --rrd {target} is a directory; give a file name such as review.rrd")
        target.parent.mkdir(parents=True, exist_ok=True)
        rec.save(str(target))
    try:
        record_run(rec, reviewed.record, reviewed.mission)
        rec.flush()
    except RuntimeError as exc:  # a viewer that died (no window) or never listened
        raise UserError(f"review: the rerun viewer did not take the recording ({str(exc).splitlines()[0]}); save "
                        "it with --rrd FILE instead") from None
    if target is not None:
        rec.disconnect()
        console.print(f"wrote {escape(str(target))} (open it with `rerun {escape(str(target))}`)")
