"""`onboard MISSION [--port-base N] [--zenoh ENDPOINT] [--realtime]`: the centralized controller as a process.

Listens for the vehicles' and the payload tracker's MAVLink telemetry, flies the setpoint stream the
ground station uploads over zenoh, and commands each vehicle with SET_ATTITUDE_TARGET.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from cable_lift_common.errors import exit_code_of
from cable_lift_common.flag_types import non_negative_int
from cable_lift_common.mission import load_mission
from cable_lift_common.process_signals import exit_without_teardown, stop_with_parent
from cable_lift_common.wire.mavlink_signing import (
    add_signing_arguments,
    signing_key_from,
)
from cable_lift_common.wire.ports import add_port_arguments, run_ports
from cable_lift_common.wire.zenoh_security import (
    add_zenoh_security_arguments,
    identity_from,
)
from cable_lift_common.wire.zenoh_session import ZenohAccess

from .runtime import OnboardOptions, run_onboard


def build_parser() -> argparse.ArgumentParser:
    """Arguments of `onboard`."""
    p = argparse.ArgumentParser(prog="onboard", description=__doc__.split("\n\n")[1].replace("\n", " "))
    p.add_argument("mission", help="mission file (the system, controller gains and [runtime] settings)")
    add_port_arguments(p)
    p.add_argument("--realtime", action="store_true", help="the bridge runs in real time: an underrun holds the "
                   "last setpoint instead of waiting for it")
    p.add_argument("--vehicle-host", default="127.0.0.1", metavar="HOST", help="host of the sim bridge")
    p.add_argument("--drop-chunk", type=non_negative_int, action="append", default=[], metavar="INDEX",
                   help="test hook: ignore the first arrival of this setpoint chunk (the ground station resends it)")
    add_signing_arguments(p)
    add_zenoh_security_arguments(p)
    return p


def run(args: argparse.Namespace) -> int:
    """Load the mission, open the links, fly."""
    mission = load_mission(args.mission)
    key = signing_key_from(args, "onboard")
    identity = identity_from(args, "onboard", "onboard")
    ports, endpoint = run_ports(mission, args.port_base, args.zenoh, tls=identity is not None)
    opts = OnboardOptions(lockstep=not args.realtime, ports=ports, zenoh_endpoint=endpoint,
                          vehicle_host=args.vehicle_host, drop_chunks=frozenset(args.drop_chunk),
                          signing_key=key,
                          zenoh_access=ZenohAccess(identity, args.zenoh_router))
    print(f"onboard: {mission.name}, {mission.system.n} vehicles, ports from {ports.base}, zenoh {endpoint}",
          flush=True)
    return run_onboard(mission, opts)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: errors as one paragraph and an exit code, no traceback."""
    stop_with_parent()
    args = build_parser().parse_args(argv)
    return exit_code_of(lambda: run(args))


def entry_point() -> None:
    """The `onboard` console script and `python -m onboard`: main(), then the process ends without the interpreter's
    teardown (process_signals.exit_without_teardown)."""
    exit_without_teardown(main())


if __name__ == "__main__":
    entry_point()
