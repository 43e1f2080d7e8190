"""Opening a run for review: its MCAP (from a run directory or the file itself), the mission stored inside it,
and its messages, with one clear error for anything that is not a readable flight log."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mcap.exceptions import McapError

from cable_lift_common.errors import UserError
from cable_lift_common.flight.from_mcap import RunRecord, read_run, tracking_release
from cable_lift_common.flight.mcap_reader import read_metadata
from cable_lift_common.mission import Mission, mission_from_text

MCAP_NAME = "flight.mcap"


@dataclass(frozen=True)
class ReviewedRun:
    """A run's log, read."""

    mcap: Path
    mission: Mission
    record: RunRecord
    metadata: dict[str, dict[str, str]]

    @property
    def rate_hz(self) -> float:
        """The controller rate the flight ticked at."""
        return float(self.mission.spec.controller.rate_hz)

    def tracked_duration(self) -> float:
        """Mission time of the tracked window the log holds without a gap: the planned duration (trajectory plus
        settle, from the onboard's status), or less when the flight or the file ended early."""
        run, rate = self.record, self.rate_hz
        release = tracking_release(run, rate, self.mcap)
        planned = float(run.status.duration) if run.status is not None and run.status.duration else float("inf")
        k = 0
        while release + k + 1 in run.truth and release + k + 1 in run.control and (k + 1) / rate <= planned + 1e-9:
            k += 1
        return k / rate


def mcap_of(target: str | Path, command: str = "review") -> Path:
    """The MCAP a command's argument names: a run directory (its flight.mcap) or an MCAP file."""
    path = Path(target)
    if path.is_dir():
        path = path / MCAP_NAME
        if not path.is_file():
            raise UserError(f"{command}: {target} has no {MCAP_NAME}; give a run directory that `ground-station "
                            "fly` wrote (logs/<time>-<mission>/) or an MCAP file")
    elif not path.is_file():
        raise UserError(f"{command}: {target} not found; give a run directory (logs/<time>-<mission>/) or its "
                        f"{MCAP_NAME}")
    return path


def open_run(target: str | Path) -> ReviewedRun:
    """Read a run's MCAP and the mission stored in it; UserError when it is not a readable flight log."""
    path = mcap_of(target)
    try:
        metadata = read_metadata(path)
        record = read_run(path)
    except (McapError, ValueError, OSError) as exc:
        raise UserError(f"review: {path} is not a readable MCAP file ({type(exc).__name__}: {exc}); give the "
                        f"{MCAP_NAME} of a run") from None
    stored = metadata.get("mission", {})
    if "text" not in stored:
        raise UserError(f"review: {path} holds no mission record, so it is not a flight log of this project "
                        "(the ground station's recorder stores the mission file's text in it)")
    mission = mission_from_text(stored["text"], stored.get("path") or f"{path} (stored mission)")
    if not record.truth:
        cut = " and was cut short: its writer was killed before the first chunk was complete" if record.truncated \
            else ""
        raise UserError(f"review: {path} holds no ground truth{cut}; nothing to review")
    return ReviewedRun(path, mission, record, metadata)
