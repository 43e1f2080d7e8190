"""argparse types that check a flag like a mission key: the rule and a hint, or usage and one error line (exit 2).

Every process's numeric and list flags use these, so a bad value never reaches the code as a traceback
or a silent nonsense run. Flags that set a mission key (`--seed`, `--budget`, `--time-limit`) reuse
that key's own rule (`key_flag`), so a flag and its key can never disagree.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

from .schema import MAX_MAGNITUDE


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
