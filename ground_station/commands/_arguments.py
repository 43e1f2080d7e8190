"""Arguments several subcommands share (the leading underscore keeps cli.py from taking it for a command).

Flags are checked like mission keys: each numeric or list flag has an argparse `type=` below that
refuses a bad value with its rule and a hint (argparse then prints usage and one error line, exit 2).
Flags that set a mission key (`--seed`, `--budget`, `--time-limit`) reuse that key's own rule
(`key_flag`), so a flag and its key can never disagree. Output paths are checked before any work
starts (`check_outputs`), never over an input, and the default run directory's name stays short
enough for any file system (`run_dir_label`).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import math
import os
import re
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from rich.markup import escape

from cable_lift_common.errors import UserError
from cable_lift_common.schema import MAX_MAGNITUDE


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


# ------------------------------------------------------------------ flag types
def _int(text: str, hint: str) -> int:
    try:
        value = int(text.strip(), 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer (got {text!r}); {hint}") from None
    if abs(value) > MAX_MAGNITUDE:
        raise argparse.ArgumentTypeError(f"must be at most {MAX_MAGNITUDE:g} in size (got {text!r}); {hint}")
    return value


def _float(text: str, hint: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number (got {text!r}); {hint}") from None
    if not math.isfinite(value) or abs(value) > MAX_MAGNITUDE:
        raise argparse.ArgumentTypeError(f"must be a finite number of at most {MAX_MAGNITUDE:g} in size "
                                         f"(got {text!r}); {hint}")
    return value


def int_range(lo: int, hi: int | None = None, hint: str = "") -> Callable[[str], int]:
    """An integer lo <= n (<= hi)."""
    rule = f"must be at least {lo}" if hi is None else f"must lie in [{lo}, {hi}]"
    hint = hint or f"e.g. {max(lo, 1)}"

    def parse(text: str) -> int:
        value = _int(text, hint)
        if value < lo or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"{rule} (got {value}); {hint}")
        return value
    parse.__name__ = "integer"  # argparse names the type in its own messages
    return parse


positive_int = int_range(1)
non_negative_int = int_range(0, hint="e.g. 0")


def float_range(lo: float, hi: float | None = None, *, open_lo: bool = True, hint: str = "") -> Callable[[str], float]:
    """A finite number lo < x (<= hi) (lo <= x with open_lo=False)."""
    rule = (f"must be {'greater than' if open_lo else 'at least'} {lo:g}" if hi is None
            else f"must lie in {'(' if open_lo else '['}{lo:g}, {hi:g}]")
    hint = hint or "e.g. 1"

    def parse(text: str) -> float:
        value = _float(text, hint)
        if (value <= lo if open_lo else value < lo) or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"{rule} (got {text}); {hint}")
        return value
    parse.__name__ = "number"
    return parse


finite_positive_float = float_range(0.0)


def name_list(known: Sequence[str], what: str = "names") -> Callable[[str], tuple[str, ...]]:
    """A comma-separated, non-empty list of known names (repeats dropped, order kept)."""
    hint = f"give one or more of {', '.join(known)}, separated by commas"

    def parse(text: str) -> tuple[str, ...]:
        names = [n.strip() for n in text.split(",") if n.strip()]
        if not names:
            raise argparse.ArgumentTypeError(f"must name at least one of the {what} (got {text!r}); {hint}")
        unknown = [n for n in names if n not in known]
        if unknown:
            raise argparse.ArgumentTypeError(f"unknown {what} {', '.join(map(repr, unknown))}; {hint}")
        return tuple(dict.fromkeys(names))
    parse.__name__ = "list"
    return parse


def key_flag(cls: type, key: str) -> Callable[[str], Any]:
    """The type of a flag that overrides mission key `key` of params dataclass `cls`: the key's own rule and hint."""
    field = next(f for f in dataclasses.fields(cls) if f.name == key)
    check, hint = field.metadata.get("check"), field.metadata.get("hint") or field.metadata.get("doc", "")
    kind = field.type if isinstance(field.type, type) else {"int": int, "float": float}[str(field.type)]
    hint = f"{hint} (as the mission key {key})"

    def parse(text: str) -> Any:
        value = _int(text, hint) if kind is int else _float(text, hint)
        broken = check(value) if check is not None else None
        if broken:
            raise argparse.ArgumentTypeError(f"{broken} (got {text}); {hint}")
        return value
    parse.__name__ = kind.__name__
    return parse


def set_type(p: argparse.ArgumentParser, option: str, kind: Callable[[str], Any]) -> None:
    """Give an option that a shared helper (outside this package) added the checked type `kind`."""
    p._option_string_actions[option].type = kind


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
