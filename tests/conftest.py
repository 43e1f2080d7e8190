"""Shared fixtures: repository paths and the shipped missions."""

from __future__ import annotations

from pathlib import Path

import pytest
from numba_cache_warm_up import warm_up_numba_cache

from cable_lift_common.mission import Mission, load_mission

REPO = Path(__file__).resolve().parents[1]
MISSIONS = REPO / "missions"


def pytest_xdist_setupnodes(config: pytest.Config, specs: list) -> None:
    """A parallel session (`-n`) fills numba's cache before its workers start, so they do not compile the same
    kernels side by side (tests/numba_cache_warm_up.py); a session in one process compiles as it goes."""
    said = warm_up_numba_cache()
    reporter = config.pluginmanager.get_plugin("terminalreporter")
    if said and reporter is not None:
        reporter.write_line(said)


@pytest.fixture(scope="session")
def paper_mission() -> Mission:
    """missions/paper_dense_cubes.toml, loaded once."""
    return load_mission(MISSIONS / "paper_dense_cubes.toml")


@pytest.fixture(scope="session")
def quick_mission() -> Mission:
    """missions/quick_small.toml, loaded once."""
    return load_mission(MISSIONS / "quick_small.toml")
