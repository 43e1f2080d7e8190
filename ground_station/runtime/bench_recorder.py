"""`python -m ground_station.runtime.bench_recorder RUN [--repeat N]`: the recorder's CPU per stream, offline.

Reads a recorded flight (a run directory or its flight.mcap), rebuilds the zenoh samples the sim bridge and
the onboard published (per-tick streams in batches of BATCH_TICKS, as they send them), and feeds them to a
fresh Recorder's writer work in this thread, timing each stream's CPU. A change to the recording path shows
here in milliseconds, free of a three-process flight's scheduling noise (docs/benchmarks.md, "Review").
"""

from __future__ import annotations

import argparse
import socket
import statistics
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

from rich.console import Console
from rich.table import Table

from cable_lift_common.errors import exit_code_of
from cable_lift_common.flight.mcap_reader import decode_with_schema, read_messages, read_metadata
from cable_lift_common.flight.run_writer import stream_topic
from cable_lift_common.flight.scene_messages import CableScene
from cable_lift_common.mission import mission_from_text
from cable_lift_common.wire import messages, topics
from cable_lift_common.wire.zenoh_session import open_session

from ..review.load import mcap_of
from .recorder import Recorder

_BATCHED = {topics.TRUTH: ("GroundTruth", "ticks"), topics.CONTROL: ("ControlOutput", "outputs")}


def published_samples(mcap: Path) -> list[tuple[topics.Topic, bytes]]:
    """The stream samples a recorded flight was made from, in about the order they were published."""
    by_topic = {stream_topic(t.key): t for t in topics.STREAMS}
    batches: dict[tuple[topics.Topic, int], list] = defaultdict(list)
    order: list[tuple[topics.Topic, int]] = []
    singles: list[tuple[int, topics.Topic, bytes]] = []
    stream = read_messages(mcap)
    for m in stream:
        if m.topic.startswith("/mavlink/"):
            frame = decode_with_schema(stream.schemas[m.schema_name], m.schema_name, m.data)  # the file's schema
            key = (topics.MAVLINK, frame.frame_tick // topics.BATCH_TICKS)
            item = (frame.frame_tick, frame.frame_t, frame.frame_link, frame.frame_to_vehicle,
                    frame.frame_vehicle_system_id, frame.frame_raw)
        elif by_topic.get(m.topic) in _BATCHED:
            topic = by_topic[m.topic]
            item_message = _BATCHED[topic][0]
            key = (topic, messages.decode(item_message, m.data).tick // topics.BATCH_TICKS)
            item = (m.log_time_ns, m.data)
        else:
            if m.topic in by_topic:
                singles.append((m.log_time_ns, by_topic[m.topic], m.data))
            continue
        if key not in batches:
            order.append(key)
        batches[key].append(item)
    samples: list[tuple[topics.Topic, bytes]] = []
    for topic, index in order:
        items = batches[topic, index]
        if topic is topics.MAVLINK:
            tick, t, link, to_vehicle, system_id, raw = map(list, zip(*items))
            samples.append((topic, messages.encode("MavlinkFrames", t=t[-1], tick=tick, time=t, link=link,
                                                   to_vehicle=to_vehicle, system_id=system_id, raw=raw)))
        else:
            samples.append((topic, messages.encode_batch(topic.message, items[-1][0] / 1e9, [d for _, d in items])))
    return samples + [(topic, data) for _, topic, data in sorted(singles, key=lambda s: s[0])]


def _free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def cable_scene(mcap: Path) -> CableScene | None:
    """The cable scene `fly` records, from the mission in the file's metadata (None without one)."""
    text = read_metadata(mcap).get("mission", {}).get("text")
    if text is None:
        return None
    return CableScene.for_mission(mission_from_text(text, mcap))


def time_recorder(samples: list[tuple[topics.Topic, bytes]], cables: CableScene | None,
                  out: Path) -> tuple[dict[str, float], int, int]:
    """(CPU seconds per stream, messages written, MCAP size) for one pass of the samples through a Recorder."""
    session = open_session(listen=[_free_endpoint()])
    try:
        recorder = Recorder(out, session, cables=cables)
        handlers = {topic: recorder.stream_handler(topic) for topic in topics.STREAMS}
        cpu: dict[str, float] = defaultdict(float)
        for topic, data in samples:
            t0 = time.thread_time()
            handlers[topic](data)
            cpu[topic.message] += time.thread_time() - t0
        t0 = time.thread_time()
        written = sum(recorder.close().values())
        cpu["close"] = time.thread_time() - t0
    finally:
        session.close()
    return dict(cpu), written, out.stat().st_size


def run(args: argparse.Namespace) -> None:
    """Time the passes and print the table."""
    mcap = mcap_of(args.run, "bench_recorder")
    samples, cables = published_samples(mcap), cable_scene(mcap)
    counts: dict[str, int] = defaultdict(int)
    for topic, _ in samples:
        counts[topic.message] += 1
    with tempfile.TemporaryDirectory() as tmp:
        time_recorder(samples, cables, Path(tmp) / "warm.mcap")  # kernels, schemas, caches
        runs = [time_recorder(samples, cables, Path(tmp) / f"run{k}.mcap") for k in range(args.repeat)]
    table = Table(title=f"recorder CPU per stream, median of {args.repeat} passes over {args.run}")
    for column in ("stream", "samples", "CPU ms", "us per sample"):
        table.add_column(column, justify="left" if column == "stream" else "right")
    for name in sorted(runs[0][0], key=lambda n: -runs[0][0][n]):
        ms = statistics.median(r[0][name] for r in runs) * 1e3
        n = counts.get(name, 0)
        table.add_row(name, str(n) if n else "-", f"{ms:.1f}", f"{1e3 * ms / n:.0f}" if n else "-")
    total = statistics.median(sum(r[0].values()) for r in runs) * 1e3
    table.add_row("total", str(len(samples)), f"{total:.1f}", "", style="bold")
    console = Console()
    console.print(table)
    written, size = runs[0][1], runs[0][2]
    console.print(f"{written} messages written ({1e3 * total / written:.2f} us each), MCAP {size / 1e6:.2f} MB")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point."""
    p = argparse.ArgumentParser(prog="python -m ground_station.runtime.bench_recorder",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("run", type=Path, help="a run directory (logs/<run>) or its flight.mcap")
    p.add_argument("--repeat", type=int, default=5, help="passes over the samples (median reported; default 5)")
    args = p.parse_args(argv)
    if args.repeat < 1:
        p.error("--repeat must be at least 1")
    return exit_code_of(lambda: run(args))


if __name__ == "__main__":
    sys.exit(main())
