"""`python -m closed_loop MISSION [--reference FILE] [--json PATH] [--out DIR] [--duration S]`."""

from __future__ import annotations

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
