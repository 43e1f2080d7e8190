"""`sim-bridge MISSION [--lockstep | --realtime [--speed X]] [--port-base N] [--zenoh ENDPOINT] [--initial FILE]`.

Simulates the mission's payload, cables and vehicles behind one MAVLink 2 endpoint per vehicle
(PX4's multi-vehicle SITL ports from --port-base) and publishes its ground truth on zenoh.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from cable_lift_common.errors import UserError, exit_code_of
from cable_lift_common.flag_types import float_range
from cable_lift_common.mission import Mission, load_mission
from cable_lift_common.process_signals import exit_without_teardown, stop_with_parent
from cable_lift_common.reference import PayloadSetpoint
from cable_lift_common.system_model import hover_equilibrium
from cable_lift_common.trajectory_file import Trajectory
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

from .initial_state import initial_state
from .runtime import BridgeOptions, run_bridge


def build_parser() -> argparse.ArgumentParser:
    """Arguments of `sim-bridge`."""
    p = argparse.ArgumentParser(prog="sim-bridge", description=__doc__.split("\n\n")[1].replace("\n", " "))
    p.add_argument("mission", help="mission file, e.g. missions/quick_small.toml")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", action="store_true", default=True,
                      help="advance only when every vehicle's command for the tick has arrived (default)")
    mode.add_argument("--realtime", action="store_true", help="pace the simulation to the wall clock")
    p.add_argument("--speed", type=float_range(0.0, 1000.0, hint="e.g. 1 (real time) or 10"), default=1.0,
                   metavar="X", help="real-time factor with --realtime (default 1)")
    add_port_arguments(p)
    p.add_argument("--initial", metavar="FILE", help="start hovering on the first setpoint of this trajectory file "
                   "(default: hovering at the mission's tracking start)")
    p.add_argument("--onboard-host", default="127.0.0.1", metavar="HOST", help="host of the onboard computer")
    p.add_argument("--gcs-host", default="127.0.0.1", metavar="HOST", help="host of the ground control station")
    add_signing_arguments(p)
    add_zenoh_security_arguments(p)
    return p


def first_setpoint(mission: Mission, path: str | None) -> PayloadSetpoint:
    """The first setpoint of a trajectory file, or hover at the tracking start."""
    if path is None:
        return PayloadSetpoint.hover(mission.tracking_start, hover_equilibrium(mission.system).tensions)
    try:
        return Trajectory.load(path).sample(0.0)
    except (OSError, ValueError, KeyError) as exc:
        raise UserError(f"--initial {path} is not a readable trajectory file ({exc}); give the trajectory.npz of "
                        "a run directory") from None


def options(mission: Mission, args: argparse.Namespace) -> BridgeOptions:
    """Options from the (type-checked) flags: ports, endpoint, signing, zenoh access."""
    key = signing_key_from(args, "sim-bridge")
    identity = identity_from(args, "sim_bridge", "sim-bridge")
    ports, endpoint = run_ports(mission, args.port_base, args.zenoh, tls=identity is not None)
    return BridgeOptions(lockstep=not args.realtime, speed=args.speed, ports=ports, zenoh_endpoint=endpoint,
                         onboard_host=args.onboard_host, gcs_host=args.gcs_host,
                         signing_key=key,
                         zenoh_access=ZenohAccess(identity, args.zenoh_router))


def run(args: argparse.Namespace) -> int:
    """Load the mission, build the initial state, run the bridge."""
    mission = load_mission(args.mission)
    opts = options(mission, args)
    state = initial_state(mission, first_setpoint(mission, args.initial))
    mode = "lockstep" if opts.lockstep else f"real time x{opts.speed:g}"
    print(f"sim-bridge: {mission.name}, {mission.system.n} vehicles, {mode}, ports from {opts.ports.base}, "
          f"zenoh {opts.zenoh_endpoint}", flush=True)
    return run_bridge(mission, state, opts)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: errors as one paragraph and an exit code, no traceback."""
    stop_with_parent()
    args = build_parser().parse_args(argv)
    return exit_code_of(lambda: run(args))


def entry_point() -> None:
    """The `sim-bridge` console script and `python -m sim_bridge`: main(), then the process ends without the
    interpreter's teardown (process_signals.exit_without_teardown)."""
    exit_without_teardown(main())


if __name__ == "__main__":
    entry_point()
