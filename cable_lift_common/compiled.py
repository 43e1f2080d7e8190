"""numba's `njit`, with its on-disk cache keyed by every compiled source: import njit from here.

numba checks a cached function only against its own file, so a kernel that inlines functions
from other modules (Stage I's search calls cost, certify, extension, sampling, the node grid and
the clearance) would keep running their old code after they change, e.g. after a git checkout.
Here the cache directory is named by a hash of all modules that use `njit`, so any change to
compiled code starts a fresh cache (one compile, about 20 s). A NUMBA_CACHE_DIR set by the user
wins. Caches live in `.numba_cache/` at the repository root (git-ignored), else in the temp dir.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import sys
import tempfile
from pathlib import Path

import numba
from numba import njit

__all__ = ["njit", "njit_no_arrays", "sources_digest"]

PACKAGES = ("cable_lift_common", "ground_station", "onboard", "sim_bridge", "closed_loop")


def sources_digest(root: Path) -> str:
    """Hash of the path and text of every module under PACKAGES that uses njit."""
    digest = hashlib.sha256()
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            text = path.read_bytes()
            if b"njit" in text:
                digest.update(path.relative_to(root).as_posix().encode() + b"\0" + text)
    return digest.hexdigest()[:16]


def _configure_cache() -> None:
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    root = Path(__file__).resolve().parents[1]
    for base in (root / ".numba_cache", Path(tempfile.gettempdir()) / "cable-lift-numba-cache"):
        try:
            base.mkdir(parents=True, exist_ok=True)
        except OSError:
            continue
        if os.access(base, os.W_OK):
            numba.config.CACHE_DIR = str(base / sources_digest(root))
            return


_configure_cache()

BLAS_MODULE = "scipy.linalg.cython_blas"


def _load_blas_alone() -> None:
    """Load scipy's cython_blas extension by itself, before numba needs it.

    numba's first compile or cache load in a process checks for BLAS with `import scipy.linalg.cython_blas`,
    which runs all of scipy.linalg's package init first: about 0.3 s of every process start, for an extension
    that needs none of it (docs/design.md, "Start and end of a process"). Loaded here from its file, it is
    already in sys.modules when numba asks, and numba takes BLAS from the same module as before. Anything
    unexpected (no scipy, another layout) leaves numba's import to happen as it always did.
    """
    if BLAS_MODULE in sys.modules:
        return
    scipy_spec = importlib.util.find_spec("scipy")
    if scipy_spec is None or not scipy_spec.submodule_search_locations:
        return
    folder = os.path.join(list(scipy_spec.submodule_search_locations)[0], "linalg")
    loader = (importlib.machinery.ExtensionFileLoader, importlib.machinery.EXTENSION_SUFFIXES)
    spec = importlib.machinery.FileFinder(folder, loader).find_spec(BLAS_MODULE)
    if spec is None:
        return
    module = importlib.util.module_from_spec(spec)
    sys.modules[BLAS_MODULE] = module
    try:
        spec.loader.exec_module(module)
    except Exception:  # noqa: BLE001 - any failure: numba imports it the usual way
        del sys.modules[BLAS_MODULE]


_load_blas_alone()


def njit_no_arrays(fn):  # noqa: ANN001, ANN201 - a decorator
    """`njit(cache=True)` without numba's reference counting, for functions that create no arrays.

    On every call numba atomically increments and decrements the count of each array reachable from
    the arguments (nine for a `ClearanceTables`): without them a clearance query takes 73 instead of
    121 ns. Such counts were 13 % of a Stage I search (perf, 2026-12-12). A function that allocates
    nothing does not need them, and numba refuses to compile one that allocates without them.
    """
    return njit(cache=True, _nrt=False)(fn)
