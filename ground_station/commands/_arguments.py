"""Arguments several subcommands share (the leading underscore keeps cli.py from taking it for a command)."""

from __future__ import annotations

import argparse


def add_run_arguments(p: argparse.ArgumentParser, json_help: str | None = None) -> None:
    """MISSION, --out DIR and (when json_help is given) --json PATH, worded the same in every command."""
    p.add_argument("mission", help="mission file, e.g. missions/paper_dense_cubes.toml")
    p.add_argument("--out", metavar="DIR", help="run directory (default: logs/<time>-<mission>/)")
    if json_help is not None:
        p.add_argument("--json", metavar="PATH", help=json_help)
