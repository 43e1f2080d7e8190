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
from cable_lift_common.process_signals import exit_without_teardown

from . import commands


def command_names() -> list[str]:
    """Every subcommand: the modules of ground_station/commands/ (each module is named after its command)."""
    return sorted(m.name for m in pkgutil.iter_modules(commands.__path__) if not m.name.startswith("_"))


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The argument parser. When argv names a subcommand only that command's module is imported (a command's
    imports cost up to a second, and one run needs one command); otherwise, for the help and for a misspelt
    command, every one is, so argparse lists them all."""
    parser = argparse.ArgumentParser(
        prog="ground-station",
        description="Plan, smooth, simulate and fly cable-suspended payload missions (missions/*.toml).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    names = command_names()
    args = list(sys.argv[1:] if argv is None else argv)
    first = args[0] if args else None  # the top level's only option is -h: a command is the first argument
    for name in [first] if first in names else names:
        importlib.import_module(f"{commands.__name__}.{name}").register(sub)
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
    args = build_parser(argv).parse_args(argv)
    signal.signal(signal.SIGTERM, _interrupt)
    return exit_code_of(lambda: _run(args))


def entry_point() -> None:
    """The `ground-station` console script and `python -m ground_station.cli`: main(), then the process ends without
    the interpreter's teardown (about half a second once numba's kernels are loaded; every file is closed by now)."""
    exit_without_teardown(main())


if __name__ == "__main__":
    entry_point()
