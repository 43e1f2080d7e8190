"""What a run's log holds: its span, each channel's count and rate, the gaps in periodic channels, the events.

A channel counts as periodic when it has at least MIN_PERIODIC messages and is not an event channel
(`.../events`: those come when something happens); its period is the median spacing of its log
times, and a gap is a spacing longer than GAP_PERIODS periods (a lost or late batch, a stall, a cut
file).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cable_lift_common.flight.from_mcap import RunRecord

MIN_PERIODIC = 10
GAP_PERIODS = 2.0


@dataclass(frozen=True)
class ChannelSummary:
    """One channel of the log."""

    topic: str
    count: int
    first_s: float
    last_s: float
    period_s: float | None  # None for a sparse channel
    gaps: int  # spacings longer than GAP_PERIODS periods
    longest_gap_s: float


@dataclass(frozen=True)
class LogSummary:
    """The whole log."""

    channels: list[ChannelSummary]
    messages: int
    first_s: float
    last_s: float
    truncated: bool

    @property
    def duration_s(self) -> float:
        """Simulated time from the first message to the last."""
        return self.last_s - self.first_s

    @property
    def channels_with_gaps(self) -> list[ChannelSummary]:
        """The periodic channels that have a gap."""
        return [c for c in self.channels if c.gaps]


def _channel(topic: str, times_ns: list[int]) -> ChannelSummary:
    t = np.sort(np.asarray(times_ns, dtype=np.int64)) * 1e-9
    period, gaps, longest = None, 0, 0.0
    if len(t) >= MIN_PERIODIC and not topic.endswith("events"):
        spacing = np.diff(t)
        positive = spacing[spacing > 0]
        if positive.size:
            period = float(np.median(positive))
            long = spacing > GAP_PERIODS * period
            gaps, longest = int(long.sum()), float(spacing.max())
    return ChannelSummary(topic, len(t), float(t[0]), float(t[-1]), period, gaps, longest if gaps else 0.0)


def summarize(run: RunRecord) -> LogSummary:
    """The summary of a read run (every topic it read)."""
    channels = [_channel(topic, times) for topic, times in sorted(run.times_ns.items()) if times]
    if not channels:
        return LogSummary([], 0, 0.0, 0.0, run.truncated)
    return LogSummary(channels, sum(c.count for c in channels), min(c.first_s for c in channels),
                      max(c.last_s for c in channels), run.truncated)
