"""Shared fixtures: repository paths and the shipped missions."""

from __future__ import annotations

from pathlib import Path

import pytest

from cable_lift_common.mission import Mission, load_mission

REPO = Path(__file__).resolve().parents[1]
MISSIONS = REPO / "missions"


@pytest.fixture(scope="session")
def paper_mission() -> Mission:
    """missions/paper_dense_cubes.toml, loaded once."""
    return load_mission(MISSIONS / "paper_dense_cubes.toml")


@pytest.fixture(scope="session")
def quick_mission() -> Mission:
    """missions/quick_small.toml, loaded once."""
    return load_mission(MISSIONS / "quick_small.toml")
