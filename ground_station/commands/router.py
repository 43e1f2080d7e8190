"""`ground-station router ENDPOINT (--zenoh-tls DIR | --no-zenoh-tls)`: the zenoh router of a run on several hosts.

The ground station, the onboard and the sim bridge then run with `--zenoh-router ENDPOINT` and meet
only through it, each its client. It enforces the run's access-control list on what its clients
send (cable_lift_common/wire/zenoh_security.py), so only the ground station's certificate may upload
setpoints or command the onboard. Runs until Ctrl-C or SIGTERM.
"""

from __future__ import annotations

import argparse
import time

from cable_lift_common.wire.zenoh_security import add_zenoh_security_arguments, identity_from


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `router` subcommand."""
    p = sub.add_parser("router", help="run the zenoh router that the processes of a multi-host run meet through",
                       description=__doc__.split("\n\n")[1].replace("\n", " "))
    p.add_argument("endpoint", help="where to listen, e.g. tls/0.0.0.0:7447 (tcp/... with --no-zenoh-tls)")
    add_zenoh_security_arguments(p, router=False)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Open the router session and keep it until interrupted."""
    from cable_lift_common.wire.zenoh_session import ZenohAccess, open_session

    identity = identity_from(args, "router", "ground-station router")
    session = open_session(listen=[args.endpoint], access=ZenohAccess(identity), router=True)
    how = "mutual TLS, access control" if identity is not None else "plain TCP, no access control"
    print(f"router: listening on {args.endpoint} ({how}); Ctrl-C to stop", flush=True)
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        session.close()
    print("router: stopped", flush=True)
    return 0
