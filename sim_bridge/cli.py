"""`sim-bridge` process entry point (the runtime issue fills it in; for now it only has --help)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    """Parse arguments; the process loop arrives with the SITL runtime."""
    parser = argparse.ArgumentParser(prog="sim-bridge", description=__doc__)
    parser.parse_args(argv)
    parser.print_help()
    return 0


if __name__ == "__main__":
    sys.exit(main())
