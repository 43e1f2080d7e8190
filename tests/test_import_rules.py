"""Imports point one way: process packages depend on the shared package, never on each other."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from conftest import REPO

PROCESS_PACKAGES = {"ground_station", "onboard", "sim_bridge"}
ALLOWED = {
    "cable_lift_common": set(),
    "ground_station": {"cable_lift_common"},
    "onboard": {"cable_lift_common"},
    "sim_bridge": {"cable_lift_common"},
    # The in-process closed loop is the one place where onboard and sim_bridge meet (issue 4).
    "closed_loop": {"cable_lift_common", "onboard", "sim_bridge"},
}
PROJECT = set(ALLOWED)


def imported_packages(path: Path) -> set[str]:
    """Top-level project packages a module imports (absolute imports only; relative stay inside)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.split(".")[0])
    return found & PROJECT


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_package_imports_only_what_it_may(package):
    offenders = []
    for path in sorted((REPO / package).rglob("*.py")):
        bad = imported_packages(path) - ALLOWED[package] - {package}
        if bad:
            offenders.append(f"{path.relative_to(REPO)} imports {sorted(bad)}")
    assert not offenders, "\n".join(offenders)
