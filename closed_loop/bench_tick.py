"""`python -m closed_loop.bench_tick [MISSION] [--reference FILE] [--ticks N] [--port-base N]`: the CPU cost of
one lockstep tick of the SITL runtime's own code, without the operating system's process switching.

The sim bridge's and the onboard's runtime objects (`SimBridge`, `Onboard`) run in this one thread over
real UDP sockets on loopback (zenoh sessions open, nobody listening): each tick the onboard reads the
telemetry and answers, then the bridge reads the commands, steps the plant and sends the next tick. Thread
CPU time is measured per side, so a change to the per-tick path shows here as microseconds, free of the
scheduling noise of a three-process flight (docs/benchmarks.md, "SITL runtime").
"""

from __future__ import annotations

import argparse
import secrets
import statistics
import sys
import time
from collections.abc import Sequence

from rich.console import Console
from rich.table import Table

from cable_lift_common.errors import UserError, exit_code_of
from cable_lift_common.mission import Mission, load_mission
from cable_lift_common.wire import mavlink as mav
from cable_lift_common.wire.mavlink_signing import KEY_BYTES
from cable_lift_common.wire.ports import PortMap
from cable_lift_common.wire.setpoint_stream import encode_chunks, sample_reference
from onboard.runtime import Onboard, OnboardOptions
from sim_bridge.initial_state import initial_state
from sim_bridge.runtime import BridgeOptions, SimBridge

from .reference import choose_reference

WAIT_S = 1.0  # longest wait for a datagram that the other side has already sent


def _onboard_half(onboard: Onboard) -> None:
    """Read this tick's telemetry and answer it."""
    ticks = []
    deadline = time.perf_counter() + WAIT_S
    while not ticks:
        if time.perf_counter() > deadline:
            raise UserError("bench_tick: the onboard got no complete tick within 1 s (is the port base free?)")
        onboard.receive(WAIT_S)
        ticks = onboard.assembler.complete()
    for tick in ticks:
        onboard.fly_tick(tick)


def _bridge_half(bridge: SimBridge) -> None:
    """Read every vehicle's command, step the plant, send the next tick."""
    deadline = time.perf_counter() + WAIT_S
    while not bridge.commands_complete:
        if time.perf_counter() > deadline:
            raise UserError("bench_tick: the bridge got no commands within 1 s")
        bridge.receive(WAIT_S)
    bridge.step_and_send()


def run(args: argparse.Namespace) -> int:
    """Build both sides, fly past the pre-flight sequence, then time `--ticks` ticks of tracking."""
    mission = load_mission(args.mission)
    reference = choose_reference(mission, args.reference)
    rate = float(mission.spec.controller.rate_hz)
    ports = PortMap(args.port_base)
    endpoint = f"tcp/127.0.0.1:{args.port_base + 20}"
    warmup = int(round(mission.spec.runtime.hover_stream_s * rate)) + 100  # hover, arming, OFFBOARD, then tracking
    available = int(reference.duration * rate) - warmup
    if args.ticks > available:
        raise UserError(f"bench_tick: --ticks {args.ticks} is more than the {available} ticks of tracking this "
                        "reference gives after the pre-flight sequence; ask for fewer")
    trajectory_id, chunks = encode_chunks(sample_reference(reference, rate), mission.spec.runtime.setpoint_chunk_s,
                                          rate)
    key = None if args.no_signing else secrets.token_bytes(KEY_BYTES)
    bridge = SimBridge(mission, initial_state(mission, reference.sample(0.0)),
                       BridgeOptions(ports=ports, zenoh_endpoint=endpoint, signing_key=key))
    try:
        onboard = Onboard(mission, OnboardOptions(ports=ports, zenoh_endpoint=endpoint, signing_key=key))
        try:
            _time_ticks(args, mission, bridge, onboard, trajectory_id, chunks, warmup)
        finally:
            onboard.close()
    finally:
        bridge.close()
    return 0


def _time_ticks(args: argparse.Namespace, mission: Mission, bridge: SimBridge, onboard: Onboard, trajectory_id: str,
                chunks: list[bytes], warmup: int) -> None:
    """Upload, start, fly `warmup` ticks, then time `args.ticks` and print the table."""
    rate = float(mission.spec.controller.rate_hz)
    for chunk in chunks:
        onboard.buffer.add(chunk)
    accepted, reason = onboard.command("start", trajectory_id)
    if not accepted:
        raise UserError(f"bench_tick: the onboard refused to start: {reason}")
    bridge.load_kernels()
    onboard.load_kernels()
    for link in onboard.links:
        link.send(mav.heartbeat(vehicle=False))
    bridge.wait_for_onboard(5.0)
    bridge.send_telemetry()
    for _ in range(warmup):
        _onboard_half(onboard)
        _bridge_half(bridge)
    onboard_us, bridge_us = [], []
    wall0 = time.perf_counter()
    for _ in range(args.ticks):
        c0 = time.thread_time()
        _onboard_half(onboard)
        c1 = time.thread_time()
        _bridge_half(bridge)
        c2 = time.thread_time()
        onboard_us.append(1e6 * (c1 - c0))
        bridge_us.append(1e6 * (c2 - c1))
    wall = time.perf_counter() - wall0
    state = onboard.sequence.state.value
    table = Table(title=f"one lockstep tick of {mission.name} ({args.ticks} ticks, state {state}), thread CPU")
    for column in ("side", "median us", "mean us", "p90 us"):
        table.add_column(column, justify="right" if column != "side" else "left")
    for side, values in (("onboard: telemetry in, controller, commands out, log", onboard_us),
                         ("sim bridge: commands in, plant, telemetry out, log", bridge_us),
                         ("both", [a + b for a, b in zip(onboard_us, bridge_us)])):
        values = sorted(values)
        table.add_row(side, f"{statistics.median(values):.0f}", f"{statistics.fmean(values):.0f}",
                      f"{values[int(0.9 * (len(values) - 1))]:.0f}")
    Console().print(table)
    print(f"wall {1e6 * wall / args.ticks:.0f} us per tick: at most x{1.0 / (rate * wall / args.ticks):.1f} real time "
          "if the two processes never overlapped")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point."""
    p = argparse.ArgumentParser(prog="python -m closed_loop.bench_tick", description=__doc__.split("\n\n")[0])
    p.add_argument("mission", nargs="?", default="missions/quick_small.toml")
    p.add_argument("--reference", metavar="FILE", help="a Stage II trajectory.npz (default: the analytic tour)")
    p.add_argument("--ticks", type=int, default=2000, help="ticks to time (default 2000)")
    p.add_argument("--port-base", type=int, default=45540, help="base of the UDP and zenoh ports (default 45540)")
    p.add_argument("--no-signing", action="store_true", help="unsigned MAVLink (by default the links are signed "
                   "with a random key, as `fly` runs them)")
    args = p.parse_args(argv)
    if args.ticks < 1:
        p.error("--ticks must be at least 1")
    return exit_code_of(lambda: run(args))


if __name__ == "__main__":
    sys.exit(main())
