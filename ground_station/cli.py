"""`ground-station`: the user's command line. Subcommands live in ground_station/commands/."""

from __future__ import annotations

import argparse
import errno
import importlib
import pkgutil
import signal
import sys
from collections.abc import Sequence

from cable_lift_common.errors import UserError, exit_code_of

from . import commands


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand found in ground_station/commands/."""
    parser = argparse.ArgumentParser(
        prog="ground-station",
        description="Plan, smooth, simulate and fly cable-suspended payload missions (missions/*.toml).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):  # helpers shared by commands, not commands
            continue
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        module.register(sub)
    return parser


def _interrupt(signum: int, frame: object) -> None:
    """SIGTERM ends a run like Ctrl-C: every cleanup (children reaped, files finished) runs."""
    raise KeyboardInterrupt


# a file system that refuses a write the checks up front could not foresee (full disk, quota, read-only mount)
WRITE_ERRORS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EFBIG, errno.ENAMETOOLONG, errno.EACCES,
                          errno.EPERM})


def _run(args: argparse.Namespace) -> int | None:
    """The subcommand; a refused write becomes one message (exit 2) instead of a traceback."""
    try:
        return args.run(args)
    except OSError as exc:
        if exc.errno not in WRITE_ERRORS:
            raise
        where = f" {exc.filename}" if exc.filename else ""
        raise UserError(f"cannot write{where}: {exc.strerror}; free space or choose another --out / --json") from None


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: run one subcommand; bad input exits 2 with one paragraph and no traceback."""
    args = build_parser().parse_args(argv)
    signal.signal(signal.SIGTERM, _interrupt)
    return exit_code_of(lambda: _run(args))


if __name__ == "__main__":
    sys.exit(main())
