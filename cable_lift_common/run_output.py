"""Writing run outputs safely (any process): atomic JSON writes, checked paths, run directories."""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from .errors import UserError


def json_safe(data: Any) -> Any:
    """`data` with every non-finite float (NaN, +-inf) as None (JSON null), recursively through dicts, lists,
    tuples, numpy arrays and numpy scalars (JSON has no NaN; a diverged flight must still give valid JSON)."""
    if isinstance(data, dict):
        return {k: json_safe(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [json_safe(v) for v in data]
    if isinstance(data, np.ndarray):
        return json_safe(data.tolist())
    if isinstance(data, np.generic):
        return json_safe(data.item())
    if isinstance(data, float) and not math.isfinite(data):
        return None
    return data


def write_json(path: str | Path, data: Any) -> Path:
    """Write JSON atomically (temp file + rename), so a crash never leaves half a file.

    Non-finite floats become null (json_safe); anything left that JSON cannot hold raises (allow_nan=False).
    """
    path = check_writable(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    safe = json_safe(data)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(safe, f, indent=2, sort_keys=False, allow_nan=False)
            f.write("\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def check_writable(path: str | Path) -> Path:
    """Refuse, before any work is done, an output file path that cannot be written (creates nothing)."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"output path {path} is a directory; give a file name, e.g. {path / 'out.json'}")
    ancestor = path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise UserError(f"cannot write {path}: {ancestor} is a file, not a folder; choose another path")
    if not os.access(ancestor, os.W_OK):
        raise UserError(f"cannot write into {ancestor}; choose another path")
    return path


def run_dir(path: str | Path) -> Path:
    """Create (if needed) and return a run directory given by the user (--out DIR)."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UserError(f"--out {path} is a file, not a directory; give a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create the run directory {path} ({exc.strerror}); choose another --out") from None
    return path


def default_run_dir(mission_name: str, root: str | Path = "logs") -> Path:
    """logs/<YYYYmmdd-HHMMSS>-<mission>/ (created), unique even within one second.

    The mission name is reduced to [A-Za-z0-9_.-] so it can never leave `root`.
    """
    safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", mission_name).strip("._") or "mission"
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = Path(root) / f"{stamp}-{safe}"
    run_dir(base.parent)
    for k in range(1, 1000):
        path = base if k == 1 else base.with_name(f"{base.name}-{k}")
        try:
            path.mkdir()  # atomic: two runs started in the same second get different directories
            return path
        except FileExistsError:
            continue
    raise UserError(f"cannot find a free run directory next to {base}; give --out DIR")
