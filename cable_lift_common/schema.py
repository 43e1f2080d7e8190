"""Typed TOML tables -> frozen dataclasses, refusing bad input with one clear message.

Every mission section is a dataclass whose fields carry their rule and a hint
(`param(...)`). `load_table` walks a parsed TOML table against such a class and
raises `MissionError` naming the file, the key path (and its line when it can be
found), the rule that was broken and how to fix it.
"""

from __future__ import annotations

import dataclasses
import functools
import re
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

Check = Callable[[Any], str | None]  # returns the broken rule, or None when fine
MAX_MAGNITUDE = 1e9  # no quantity in a mission (m, s, kg, N, deg) is larger; bigger ones overflow the models
# Longest list a mission may hold unless its field says less (`max_length`): the obstacle cap (10 000 boxes,
# ~1 MB of TOML). Checked before the elements are converted, so a million-element list costs no time.
MAX_LIST_LENGTH = 10_000
MAX_ECHO = 80  # a value echoed into a message is cut to about this many characters


def short(value: Any, limit: int = MAX_ECHO) -> str:
    """repr(value), cut to about `limit` characters (a million-element list is not echoed whole)."""
    if isinstance(value, (list, tuple, dict)) and len(value) > limit:  # do not build a huge repr to cut it
        head = list(value)[:limit] if not isinstance(value, dict) else list(value.items())[:limit]
        text = repr(head)
        return text[: limit - 3] + f"... ({len(value)} elements)"
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class MissionError(Exception):
    """A mission file broke a rule; str() is the one-paragraph message for the user."""

    def __init__(self, path: str | Path, key: str, rule: str, hint: str, line: int | None = None) -> None:
        self.path = str(path)
        self.key = key
        self.rule = rule
        self.hint = hint
        self.line = line
        super().__init__(str(self))

    def __str__(self) -> str:
        where = f"{self.path}" + (f", line {self.line}" if self.line else "")
        key = f" key '{self.key}':" if self.key else ""
        return f"error in mission {where}:{key} {self.rule}. Hint: {self.hint}"


# ------------------------------------------------------------------ fields
def param(default: Any = dataclasses.MISSING, *, doc: str, check: Check | None = None,
          hint: str = "", length: int | None = None, choices: tuple[str, ...] | None = None,
          factory: Callable[[], Any] | None = None, max_length: int | None = None) -> Any:
    """A mission field: its default, what it means, the rule it must satisfy and a hint.

    `max_length` caps a variable-length list (default MAX_LIST_LENGTH)."""
    meta = {"doc": doc, "check": check, "hint": hint, "length": length, "choices": choices,
            "max_length": max_length}
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def positive(x: Any) -> str | None:
    """Rule: strictly positive (every element for vectors)."""
    vals = _flat(x)
    return None if all(v > 0 for v in vals) else "must be positive"


def non_negative(x: Any) -> str | None:
    """Rule: zero or more (every element for vectors)."""
    return None if all(v >= 0 for v in _flat(x)) else "must not be negative"


def probability(x: Any) -> str | None:
    """Rule: a probability in [0, 1]."""
    return None if 0.0 <= x <= 1.0 else "must be a probability in [0, 1]"


def in_range(lo: float, hi: float, *, open_lo: bool = False) -> Check:
    """Rule: lo <= x <= hi (or lo < x with open_lo)."""
    def check(x: Any) -> str | None:
        ok = (x > lo if open_lo else x >= lo) and x <= hi
        return None if ok else f"must lie in {'(' if open_lo else '['}{lo}, {hi}]"
    return check


def at_least(lo: float) -> Check:
    """Rule: x >= lo."""
    return lambda x: None if x >= lo else f"must be at least {lo}"


def _flat(x: Any) -> list[float]:
    if isinstance(x, (list, tuple)):
        out: list[float] = []
        for v in x:
            out.extend(_flat(v))
        return out
    return [x]


# ------------------------------------------------------------ line lookup
@dataclass
class Source:
    """The file being loaded and its text, for messages that point at a line."""

    path: str
    text: str = ""

    def line_of(self, keypath: str) -> int | None:
        """Best-effort line of `a.b[2].c` in the TOML text (None when not found).

        Scans the lines as TOML does: table headers ([a.b], [[a.b]] counted per parent element), dotted and
        quoted keys (a.b = 1, "b" = 1, 'b' = 1), skipping multi-line strings. The key's own line wins; else the
        line of the key whose value holds the target (an inline table or an array element); else the header
        of the table that holds it (a missing key)."""
        if not self.text or not keypath:
            return None
        current: list[str] = []  # the current table, as path parts with element indices ("box[2]")
        counts: dict[str, int] = {}  # array-of-tables path -> elements seen
        best: tuple[int, int] | None = None  # (prefix length, line) of the closest container found
        in_string: str | None = None
        for number, raw in enumerate(self.text.splitlines(), start=1):
            if in_string is not None:
                if raw.count(in_string) % 2 == 1:
                    in_string = None
                continue
            line = raw.strip()
            header = _HEADER.match(line)
            if header:
                names = _key_parts(header.group(2))
                if names is None:
                    continue
                current = []
                for name in names[:-1]:
                    path = _dotted(current + [name])
                    current.append(f"{name}[{counts[path] - 1}]" if path in counts else name)
                path = _dotted(current + [names[-1]])
                if header.group(1) == "[[":
                    counts[path] = counts.get(path, 0) + 1
                    current.append(f"{names[-1]}[{counts[path] - 1}]")
                else:
                    current.append(f"{names[-1]}[{counts[path] - 1}]" if path in counts else names[-1])
                full = _dotted(current)
                if path == keypath:  # the table (or the first element of the array of tables) itself
                    return number
            else:
                m = _KEY.match(line)
                if not m:
                    continue
                names = _key_parts(m.group(1))
                if names is None:
                    continue
                full = _dotted(current + names)
                value = line[m.end():]
                for quote in ('"""', "'''"):
                    if value.count(quote) % 2 == 1:
                        in_string = quote
                        break
                if full == keypath:
                    return number
            if keypath.startswith(full) and keypath[len(full):len(full) + 1] in (".", "["):
                if best is None or len(full) > best[0] or (len(full) == best[0] and not header):
                    best = (len(full), number)
            elif header and full == keypath:
                best = (len(full), number)
        return best[1] if best else None

    def error(self, key: str, rule: str, hint: str) -> MissionError:
        """A MissionError for `key`, with its line when the text shows it."""
        return MissionError(self.path, key, rule, hint, self.line_of(key) if key else None)


_HEADER = re.compile(r"^(\[\[|\[)\s*(.+?)\s*\]\]?\s*(#.*)?$")
_KEY_PART = r"""(?:[A-Za-z0-9_-]+|"(?:[^"\\]|\\.)*"|'[^']*')"""
_KEY = re.compile(rf"^({_KEY_PART}(?:\s*\.\s*{_KEY_PART})*)\s*=")
_ONE_PART = re.compile(_KEY_PART)


def _key_parts(text: str) -> list[str] | None:
    """The parts of a (dotted, maybe quoted) TOML key, unquoted; None when it is not one."""
    parts = []
    for piece in re.findall(rf"{_KEY_PART}", text):
        parts.append(piece[1:-1] if piece[:1] in "\"'" else piece)
    return parts or None


def _dotted(parts: list[str]) -> str:
    return ".".join(parts)


# ---------------------------------------------------------------- loading
_TYPE_NAMES = {float: "a number", int: "an integer", bool: "true or false", str: "a string"}


@functools.cache
def _fields_and_hints(cls: type) -> tuple[dict[str, dataclasses.Field], dict[str, Any]]:
    """A params dataclass's fields by name and its resolved type hints, once per class (resolving the hints
    took 0.3 ms a call: 3 s of loading a mission of 10 000 boxes)."""
    return {f.name: f for f in dataclasses.fields(cls)}, typing.get_type_hints(cls)


def load_table(cls: type, table: Any, keypath: str, src: Source) -> Any:
    """Build dataclass `cls` from a TOML table, checking keys, types and rules."""
    if not isinstance(table, dict):
        raise src.error(keypath, "must be a table", f"write it as [{keypath}] with key = value lines")
    fields, hints = _fields_and_hints(cls)
    for key in table:
        if key not in fields:
            close = _closest(key, list(fields))
            raise src.error(_join(keypath, key), "unknown key",
                            f"valid keys here are {', '.join(sorted(fields))}" + (f"; did you mean '{close}'?" if close else ""))
    values = {}
    for name, f in fields.items():
        if name not in table:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise src.error(_join(keypath, name), "is required but missing",
                                f.metadata.get("hint") or f.metadata.get("doc", ""))
            continue
        kp = _join(keypath, name)
        values[name] = _convert(hints[name], table[name], kp, f.metadata, src)
        check = f.metadata.get("check")
        if check is not None and values[name] is not None:
            broken = check(values[name])
            if broken:
                raise src.error(kp, f"{broken} (got {short(table[name])})",
                                f.metadata.get("hint") or f.metadata.get("doc", ""))
    return cls(**values)


def _convert(tp: Any, value: Any, kp: str, meta: dict, src: Source) -> Any:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    hint = meta.get("hint") or meta.get("doc", "")
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        if value is None:
            return None
        return _convert(inner[0], value, kp, meta, src)
    if dataclasses.is_dataclass(tp):
        return load_table(tp, value, kp, src)
    if origin is tuple:
        if not isinstance(value, list):
            raise src.error(kp, f"must be a list (got {type(value).__name__} {short(value)})", hint)
        if len(args) == 2 and args[1] is Ellipsis:
            length = meta.get("length")
            if length is not None and len(value) != length:
                raise src.error(kp, f"must have {length} elements (got {len(value)})", hint)
            most = meta.get("max_length") or MAX_LIST_LENGTH
            if len(value) > most:
                raise src.error(kp, f"must have at most {most} elements (got {len(value)})", hint)
            inner_meta = {**meta, "length": None, "check": None, "max_length": None}
            return tuple(_convert(args[0], v, f"{kp}[{i}]", inner_meta, src)
                         for i, v in enumerate(value))
        if len(value) != len(args):
            raise src.error(kp, f"must have {len(args)} elements (got {len(value)})", hint)
        return tuple(_convert(a, v, f"{kp}[{i}]", meta, src) for i, (a, v) in enumerate(zip(args, value)))
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise src.error(kp, f"must be a number (got {type(value).__name__} {short(value)})", hint)
        if value != value or abs(value) > MAX_MAGNITUDE:
            raise src.error(kp, f"must be a finite number of at most {MAX_MAGNITUDE:g} in size "
                            f"(got {short(value)})", hint)
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise src.error(kp, f"must be an integer (got {type(value).__name__} {short(value)})", hint)
        if abs(value) > MAX_MAGNITUDE:
            raise src.error(kp, f"must be at most {MAX_MAGNITUDE:g} in size (got {short(value)})", hint)
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise src.error(kp, f"must be true or false (got {short(value)})", hint)
        return value
    if tp is str:
        if not isinstance(value, str):
            raise src.error(kp, f"must be a string (got {type(value).__name__} {short(value)})", hint)
        choices = meta.get("choices")
        if choices and value not in choices:
            raise src.error(kp, f"must be one of {', '.join(choices)} (got {short(value)})", hint)
        return value
    raise TypeError(f"schema type {tp!r} at {kp} is not supported")  # programming error


def _join(keypath: str, key: str) -> str:
    return f"{keypath}.{key}" if keypath else key


def _closest(word: str, options: list[str]) -> str | None:
    import difflib

    found = difflib.get_close_matches(word, options, n=1, cutoff=0.6)
    return found[0] if found else None


def describe(cls: type) -> list[tuple[str, Any, str]]:
    """(name, default, doc) of every field: used to document mission sections."""
    rows = []
    for f in dataclasses.fields(cls):
        default = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else None)  # type: ignore[misc]
        rows.append((f.name, default, f.metadata.get("doc", "")))
    return rows
