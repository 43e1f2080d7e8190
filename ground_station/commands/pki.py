"""`ground-station pki DIR [--host HOST ...]`: the certificates of a zenoh run on several hosts.

Writes a new CA certificate and one certificate with its key per role (ground_station, onboard,
sim_bridge, router) into DIR (mode 0700, files 0600), valid for the hosts given; the CA's key is not
kept. Copy DIR to each host and pass `--zenoh-tls DIR` to every process (`fly` makes such a
directory in each run by itself when the processes share one host).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from cable_lift_common.errors import UserError
from cable_lift_common.wire.zenoh_security import CA_FILE, create_pki

from ._arguments import check_outputs


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `pki` subcommand."""
    p = sub.add_parser("pki", help="make the zenoh certificates of a run on several hosts",
                       description=__doc__.split("\n\n")[1].replace("\n", " "))
    p.add_argument("directory", type=Path, help="where to write them (must not hold a CA already)")
    p.add_argument("--host", action="append", metavar="HOST", help="an address or DNS name the certificates are "
                   "valid for (repeat for each host; default 127.0.0.1 and localhost)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Make the directory's certificates."""
    check_outputs(out_dir=args.directory, out_flag="pki DIR")
    if (args.directory / CA_FILE).exists():
        raise UserError(f"{args.directory / CA_FILE} exists: certificates from another CA would not let the "
                        "processes that hold the old ones in; remove the directory first, or choose another")
    hosts = tuple(args.host or ("127.0.0.1", "localhost"))
    try:
        create_pki(args.directory, hosts)
    except (OSError, ValueError) as exc:
        raise UserError(f"cannot write certificates into {args.directory}: {exc}") from None
    print(f"pki: a CA and certificates for ground_station, onboard, sim_bridge, router in {args.directory}, "
          f"valid for {', '.join(hosts)}", flush=True)
    return 0
