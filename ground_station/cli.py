"""`ground-station`: the user's command line. Subcommands live in ground_station/commands/."""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence

from cable_lift_common.schema import MissionError

from . import commands
from .errors import EXIT_BAD_INPUT, UserError




def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand found in ground_station/commands/."""
    parser = argparse.ArgumentParser(
        prog="ground-station",
        description="Plan, smooth, simulate and fly cable-suspended payload missions (missions/*.toml).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: run one subcommand; bad input exits 2 with one paragraph and no traceback."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except MissionError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
