"""Arguments several subcommands share (the leading underscore keeps cli.py from taking it for a command).

Flags are checked like mission keys, with the argparse types of cable_lift_common.flag_types (shared with
the onboard and sim-bridge processes). Output paths are checked before any work starts
(`check_outputs`), never over an input, and the default run directory's name stays short enough for
any file system (`run_dir_label`).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import re
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from rich.markup import escape

from cable_lift_common.errors import UserError


def add_run_arguments(p: argparse.ArgumentParser, json_help: str | None = None) -> None:
    """MISSION, --out DIR and (when json_help is given) --json PATH, worded the same in every command."""
    p.add_argument("mission", help="mission file, e.g. missions/paper_dense_cubes.toml")
    p.add_argument("--out", metavar="DIR", help="run directory (default: logs/<time>-<mission>/)")
    if json_help is not None:
        p.add_argument("--json", metavar="PATH", help=json_help)


# ------------------------------------------------------------------ user text in rich output
def plain(text: Any) -> str:
    """User text (mission names, paths, messages) made safe to embed in rich markup: printed as is."""
    return escape(str(text))


# ------------------------------------------------------------------ output paths
VIRTUAL_ROOTS = (Path("/proc"), Path("/sys"), Path("/dev"))
MAX_LABEL = 60  # characters of a mission name kept in a default run directory's name (NAME_MAX is 255 bytes)


def run_dir_label(name: str, prefix: str = "") -> str:
    """A mission name as a run directory name: [A-Za-z0-9_.-] only; a long one is cut and tagged with its hash."""
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", prefix + name).strip("._") or "mission"
    if len(safe) <= MAX_LABEL:
        return safe
    tag = hashlib.sha256(name.encode("utf-8", "surrogatepass")).hexdigest()[:10]
    return f"{safe[:MAX_LABEL - 11].rstrip('._-')}-{tag}"


def _same(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and os.path.samefile(a, b))
    except OSError:
        return False


def _virtual(path: Path) -> Path | None:
    resolved = path.resolve()
    return next((root for root in VIRTUAL_ROOTS if resolved == root or root in resolved.parents), None)


def _writable_place(flag: str, path: Path, what: str) -> None:
    """The nearest existing ancestor of `path` is a writable directory, and path is not in /proc, /sys, /dev."""
    root = _virtual(path)
    if root is not None:
        raise UserError(f"{flag} {path}: {root} is a virtual file system, not a place for {what}; choose a path "
                        "in a normal directory")
    ancestor = path.parent if what == "a file" else path
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise UserError(f"{flag} {path}: {ancestor} is a file, not a directory, so it cannot hold {what}; choose "
                        "another path")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise UserError(f"{flag} {path}: the directory {ancestor} is not writable; choose another path")


def check_outputs(inputs: Iterable[str | Path | None] = (), *, out_dir: str | Path | None = None,
                  files: dict[str, str | Path | None] | None = None, out_flag: str = "--out") -> None:
    """Refuse, before any work and without creating anything, outputs that cannot be written or would overwrite an
    input: `out_dir` (--out) must be or become a writable directory, each of `files` ({flag: path}) a writable
    file; neither may be an input file (compared by resolved path and by inode) or lie in /proc, /sys or /dev."""
    ins = [Path(p) for p in inputs if p]
    flag = out_flag
    if out_dir:
        out = Path(out_dir)
        if out.exists() and not out.is_dir():
            what = "an input of this run" if any(_same(out, i) for i in ins) else "a file"
            raise UserError(f"{flag} {out} is {what}, not a directory; give a directory (it is made if missing)")
        _writable_place(flag, out, "a directory")
    for flag, name in (files or {}).items():
        if not name:
            continue
        path = Path(name)
        for i in ins:
            if _same(path, i):
                raise UserError(f"{flag} {path} is an input of this run ({i}); writing there would overwrite it, "
                                "so give another file name")
        if path.is_dir():
            raise UserError(f"{flag} {path} is a directory; give a file name, e.g. {path / 'out.json'}")
        if path.exists() and not path.is_file():
            raise UserError(f"{flag} {path} is not a regular file; give a file name in a normal directory")
        _writable_place(flag, path, "a file")
        if path.exists() and not os.access(path, os.W_OK):
            raise UserError(f"{flag} {path} exists and is not writable; choose another path")
